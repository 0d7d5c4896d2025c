"""Time to validate all six bundled trips, with the fused engine and with the composed graph.

Runs `dtwin validate bags/*.mcap --engine E` for each engine in one process and prints the wall
time, the simulated time and the real-time factor of each, side by side.

Run: .venv/bin/python benchmarks/bench_validate.py [--engines fused composed]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from dtwin_ros.cli.main import main as dtwin

BAGS = sorted((Path(__file__).resolve().parents[1] / 'bags').glob('*.mcap'))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--engines', nargs='+', default=['fused', 'composed'])
    args = parser.parse_args()
    rows = []
    for engine in args.engines:
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            code = dtwin(['validate', *map(str, BAGS), '--engine', engine, '--out', out])
            wall_s = time.perf_counter() - start
            summary = json.loads((Path(out) / 'summary.json').read_text())
        trips = summary['trips'] if isinstance(summary, dict) and 'trips' in summary else summary
        sim_s = sum(t['duration_s'] for t in trips)
        engine_s = sum(t['sim']['wall_s'] for t in trips)
        rows.append((engine, code, len(trips), sim_s, engine_s, wall_s))
    print(f'\n{"engine":<10} {"exit":>4} {"trips":>5} {"sim s":>8} {"engine s":>9} '
          f'{"total s":>8} {"x real time":>11}')
    for engine, code, n, sim_s, engine_s, wall_s in rows:
        print(f'{engine:<10} {code:>4} {n:>5} {sim_s:>8.0f} {engine_s:>9.1f} {wall_s:>8.1f} '
              f'{sim_s / engine_s:>11.1f}')


if __name__ == '__main__':
    main()

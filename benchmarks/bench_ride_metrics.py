"""Benchmark: seconds per study call on the fused engine (numba cache warm, one warm-up first).

Prints, per ride, the wall time of `ride_metrics(config, ride, to_cutoff=False)` (one ride,
records every 10 ms), of the range to the cut-off (the whole discharge from a full pack), and of
`performance_metrics(config)` (120 s full throttle), with the figures they produce (Wh/km,
range to the cut-off against the usable-Wh estimate, top speed, 0-50 km/h). docs/STUDIES.md
quotes them.

Run: .venv/bin/python benchmarks/bench_ride_metrics.py [--no-range] [RIDE ...]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from dtwin_ros.params import load_config
from dtwin_ros.studies.rides import performance_metrics, ride_metrics, ride_spec

ROOT = Path(__file__).resolve().parents[1]
RIDES = ('cycles/wmtc_part1.csv', 'cycles/wmtc_part2.csv',
         'bags/trip6_flat_rider_and_passenger.mcap')


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('rides', nargs='*', default=list(RIDES))
    p.add_argument('--no-range', action='store_true', help='skip the range to the cut-off')
    args = p.parse_args()
    config = load_config()
    performance_metrics(config)  # warm-up: numba cache load
    start = time.perf_counter()
    perf = performance_metrics(config)
    print(f'performance_metrics: {time.perf_counter() - start:.2f} s; top speed '
          f'{perf["top_speed_kmh"]:.1f} km/h, 0-50 km/h {perf["t_0_50_s"]:.2f} s')
    for entry in args.rides:
        ride = ride_spec(entry, ROOT)
        ride_metrics(config, ride, to_cutoff=False)  # reads a bag once per process
        start = time.perf_counter()
        row = ride_metrics(config, ride, to_cutoff=False)
        one_s = time.perf_counter() - start
        line = (f'{ride.name}: ride {one_s:.2f} s ({row["duration_s"] / one_s:.0f}x real time),'
                f' {row["wh_per_km"]:.1f} Wh/km, trace missed {row["trace_missed"]}')
        if not args.no_range:
            start = time.perf_counter()
            row = ride_metrics(config, ride)
            range_s = time.perf_counter() - start - one_s
            line += (f'; range {range_s:.1f} s: {row["range_km"]:.1f} km to the cut-off '
                     f'({row["range_laps"]:.1f} laps, {row["range_stop"]}) against '
                     f'{row["usable_range_km"]:.1f} km usable-Wh estimate')
        print(line, flush=True)


if __name__ == '__main__':
    main()

"""Quasistatic engine against the 1 kHz fused engine: Wh/km, every breakdown term and the range to
the cut-off, on UDDS, both WMTC parts and the six bundled trips followed by speed.

Per ride: Wh/km of each engine and the difference; the breakdown term that differs most (of the
terms above TERM_FLOOR of the ride's chemical energy, relative to itself) and the largest
difference of any term as a share of the chemical energy; the range to the cut-off
(studies/cutoff.py) on each engine (--no-range to skip it: the fused engine rides each ride down
to the cut-off, minutes on a busy machine); and each engine's own wall_s. Targets
(docs/PERFORMANCE.md): Wh/km within 1 %, range within 2 %, terms within 2 %.

Run: .venv/bin/python benchmarks/bench_quasistatic_accuracy.py [--no-range] [--rides udds ...]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from dtwin_ros.models.breakdown import BREAKDOWN_TERMS, energy_breakdown
from dtwin_ros.params import build_models, load_config
from dtwin_ros.studies.cutoff import range_to_cutoff
from dtwin_ros.studies.loading import load_ride, ride_run
from dtwin_ros.studies.metrics import record_every
from dtwin_ros.studies.ridespec import RideSpec

ROOT = Path(__file__).resolve().parents[1]
RIDES = [ROOT / 'cycles' / 'udds.csv', ROOT / 'cycles' / 'wmtc_part1.csv',
         ROOT / 'cycles' / 'wmtc_part2.csv', *sorted((ROOT / 'bags').glob('*.mcap'))]
TERM_FLOOR = 0.05  # terms below 5 % of the ride's chemical energy: judged against that instead


def compare(path: Path, with_range: bool) -> dict:
    loaded = load_ride(load_config(), RideSpec(path))
    models = build_models(loaded.config)
    runs, breakdowns, ranges = {}, {}, {}
    for name in ('fused', 'quasistatic'):
        result = ride_run(models, loaded.config, loaded.drive,
                          record_every(loaded.config, name), name)
        soc = result['soc']
        runs[name] = result
        breakdowns[name] = energy_breakdown(result.energy_j, models.battery, soc[0], soc[-1])
        if with_range:
            ranges[name] = range_to_cutoff(loaded, models,
                                           lap_ocv_wh=breakdowns[name]['ocv_side_wh'],
                                           first_lap_missed=False, engine=name)['range_km']
    bf, bq = breakdowns['fused'], breakdowns['quasistatic']
    ocv_wh = abs(bf['ocv_side_wh'])
    big = [t for t in BREAKDOWN_TERMS if abs(bf[f'{t}_wh']) >= TERM_FLOOR * ocv_wh]
    worst = max(big, key=lambda t: abs(bq[f'{t}_wh'] / bf[f'{t}_wh'] - 1.0))
    any_term = max(BREAKDOWN_TERMS, key=lambda t: abs(bq[f'{t}_wh'] - bf[f'{t}_wh']))
    wh_km = {n: r.energy_j['battery'] / 3.6 / r['distance_m'][-1] for n, r in runs.items()}
    return {
        'ride': path.stem[:24], 'wh_km_f': wh_km['fused'], 'wh_km_q': wh_km['quasistatic'],
        'worst': worst, 'worst_pct': 100 * (bq[f'{worst}_wh'] / bf[f'{worst}_wh'] - 1.0),
        'any': any_term, 'any_pct_ocv': 100 * abs(bq[f'{any_term}_wh'] - bf[f'{any_term}_wh'])
        / ocv_wh,
        'range_f': ranges.get('fused'), 'range_q': ranges.get('quasistatic'),
        'wall_f': runs['fused'].wall_s, 'wall_q': runs['quasistatic'].wall_s,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--no-range', action='store_true', help='skip the range to the cut-off')
    parser.add_argument('--rides', nargs='*', help='ride stems to keep (default: all)')
    args = parser.parse_args()
    rides = [p for p in RIDES if not args.rides or p.stem in args.rides]
    print(f'load average before: {os.getloadavg()[0]:.2f} (2 cores, shared)')
    print(f'{"ride":<24} {"Wh/km f":>8} {"Wh/km q":>8} {"diff %":>7}  {"worst term (>5 %)":<22}'
          f' {"any term":<22} {"range f":>8} {"range q":>8} {"diff %":>7} {"wall f s":>8} '
          f'{"wall q ms":>9}')
    for path in rides:
        r = compare(path, not args.no_range)
        range_diff = (100 * (r['range_q'] / r['range_f'] - 1.0) if r['range_f'] else None)
        worst = f'{r["worst"]} {r["worst_pct"]:+.2f} %'
        any_term = f'{r["any"]} {r["any_pct_ocv"]:.2f} %ocv'
        print(f'{r["ride"]:<24} {r["wh_km_f"]:8.3f} {r["wh_km_q"]:8.3f} '
              f'{100 * (r["wh_km_q"] / r["wh_km_f"] - 1):+7.2f}  '
              f'{worst:<22} {any_term:<22} '
              + (f'{r["range_f"]:8.2f} {r["range_q"]:8.2f} {range_diff:+7.2f} '
                 if range_diff is not None else f'{"-":>8} {"-":>8} {"-":>7} ')
              + f'{r["wall_f"]:8.3f} {1000 * r["wall_q"]:9.2f}', flush=True)
    print(f'load average after: {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
    main()

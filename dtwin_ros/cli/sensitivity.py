"""`dtwin sensitivity`: sensitivity studies of the twin (docs/SENSITIVITY.md).

`dtwin sensitivity figure18 [BAG]`: the paper's Figure 18 for a trip (default the bundled trip 6):
the recorded throttle replayed open loop with the wind and the road grade each changed by
--changes percent; writes OUT/figure18.csv, figure18.md, figure18.png, figure18.svg and prints
the table. `dtwin sensitivity SPEC.yaml`: a global design (Morris, Sobol or one-at-a-time, the
spec's `design:` block) over the parameters the spec's `vary:` ranges name, on its rides;
writes OUT/sensitivity.csv, sensitivity.json, tornado.png and runs.csv and prints the ranking.
Bundled specs: config/studies/*.yaml. Importing this module registers morris, sobol and oat as
`sample:` methods, so `dtwin sweep` (whose parser is built with every sub-command) runs them too.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from dtwin_ros.cli.common import add_cluster_arguments, default_out, print_stats, task_progress
from dtwin_ros.errors import DtwinError
from dtwin_ros.params import config_layers, load_config
from dtwin_ros.studies.sensitivity import RANK_BY, SIGNED  # registers the sample methods

PACKAGE_ROOT = Path(__file__).resolve().parents[2]
TRIP6 = PACKAGE_ROOT / 'bags' / 'trip6_flat_rider_and_passenger.mcap'


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        'sensitivity', help='sensitivity studies: Figure 18 (wind, grade) or a Morris/Sobol '
        'design over a spec\'s parameters, with a tornado plot',
        description=__doc__.split('\n\n')[1] if __doc__ else None)
    p.add_argument('target', metavar='figure18|SPEC.yaml',
                   help="'figure18', or a sweep spec with {from, to} ranges under vary: and "
                        'sample: {method: morris|sobol|oat, ...} (e.g. '
                        'config/studies/morris_roam_air.yaml)')
    p.add_argument('bag', nargs='?', type=Path, metavar='BAG',
                   help='figure18: the trip bag (default: the bundled trip 6)')
    p.add_argument('--changes', default='-50,-25,25,50', metavar='PCT,...',
                   help='figure18: changes of wind and grade, percent (default -50,-25,25,50)')
    p.add_argument('--config', type=Path, action='append', default=[], metavar='YAML',
                   help='figure18: parameter file layered over config/roam_air.yaml '
                        '(repeatable; a spec names its own)')
    p.add_argument('--out', type=Path, metavar='DIR',
                   help='output directory (default dtwin_out/figure18_<trip> or '
                        'dtwin_out/sensitivity_<spec>)')
    add_cluster_arguments(p)
    p.set_defaults(func=run)


def _changes(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(',') if x.strip()]
    except ValueError:
        raise DtwinError(f'--changes: expected numbers separated by commas, got {text!r}') from None


def _figure18(args: argparse.Namespace) -> int:
    from dtwin_ros.studies.figure18 import figure18_rows, write_figure18
    bag = args.bag or TRIP6
    if not Path(bag).exists():
        raise DtwinError(f'{bag}: trip bag not found')
    config = load_config(*config_layers(args.config))
    out = args.out or default_out('figure18', Path(bag).stem)
    start_s = time.perf_counter()
    changes = _changes(args.changes)
    progress = task_progress('figure18 replays', 2 * len(set(changes) - {0.0}) + 1)
    try:
        rows = figure18_rows(config, bag, [0.0, *changes], scheduler=args.scheduler,
                             workers=args.workers, progress=progress)
    finally:
        progress.finish()
    paths = write_figure18(out, rows, Path(bag).stem)
    print(paths['md'].read_text(), end='')
    print(f'\n{len(rows) - 1} replays in {time.perf_counter() - start_s:.1f} s; wrote '
          + ', '.join(str(p) for p in paths.values()))
    return 0


def _spec(args: argparse.Namespace) -> int:
    from dtwin_ros.studies.runner import RunStats
    from dtwin_ros.studies.sensitivity_run import load_sensitivity, run_sensitivity
    if args.bag is not None:
        raise DtwinError(f'{args.bag}: a spec names its rides; BAG is for figure18 only')
    path = Path(args.target)
    spec, design = load_sensitivity(path)
    out = args.out or default_out('sensitivity', path.stem)
    n_tasks = len(spec.variants) * (len(spec.rides) + 1)
    stats = RunStats()
    progress = task_progress(f'{design.method} tasks', n_tasks)
    try:
        rows, paths = run_sensitivity(spec, design, out, scheduler=args.scheduler,
                                      workers=args.workers, progress=progress, stats=stats)
    finally:
        progress.finish()
    rank_by, signed = RANK_BY[design.method], SIGNED[design.method]
    extra = 'sigma' if design.method == 'morris' else None
    print(f"{'ride':<20} {'output':<16} {'#':>2} {'parameter':<26} {rank_by:>10} {signed:>10}"
          + (f' {extra:>10}' if extra else ''))
    for row in rows:
        print(f"{row['ride']:<20} {row['output']:<16} {row['rank']:>2} {row['parameter']:<26} "
              f"{row[rank_by]:>10.4g} {row[signed]:>10.4g}"
              + (f' {row[extra]:>10.4g}' if extra else ''))
    print(f'{len(spec.variants)} variants x {len(spec.rides)} ride(s)')
    print_stats(stats)
    print('wrote ' + ', '.join(str(p) for p in paths.values()))
    return 0


def run(args: argparse.Namespace) -> int:
    if args.target == 'figure18':
        return _figure18(args)
    return _spec(args)

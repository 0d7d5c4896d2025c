"""`dtwin sensitivity`: sensitivity studies of the twin (docs/SENSITIVITY.md).

`dtwin sensitivity figure18 [BAG]`: the paper's Figure 18 for a trip (default the bundled trip 6):
the recorded throttle replayed open loop with the wind and the road grade each changed by
--changes percent; writes OUT/figure18.csv, figure18.md, figure18.png, figure18.svg and prints
the table. `dtwin sensitivity SPEC.yaml`: a global design (Morris, Sobol or one-at-a-time, the
spec's `design:` block) over the parameters the spec's `vary:` ranges name, on its rides;
writes OUT/sensitivity.csv, sensitivity.json, tornado.png and runs.csv and prints the ranking.
Bundled specs: config/studies/*.yaml.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import config_layers, load_config
from dtwin_ros.progress import Progress

PACKAGE_ROOT = Path(__file__).resolve().parents[2]
TRIP6 = PACKAGE_ROOT / 'bags' / 'trip6_flat_rider_and_passenger.mcap'


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        'sensitivity', help='sensitivity studies: Figure 18 (wind, grade) or a Morris/Sobol '
        'design over a spec\'s parameters, with a tornado plot',
        description=__doc__.split('\n\n')[1] if __doc__ else None)
    p.add_argument('target', metavar='figure18|SPEC.yaml',
                   help="'figure18', or a spec with config, rides, vary ranges and a design "
                        'block (e.g. config/studies/morris_roam_air.yaml)')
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
    p.set_defaults(func=run)


def _changes(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(',') if x.strip()]
    except ValueError:
        raise DtwinError(f'--changes: expected numbers separated by commas, got {text!r}') from None


def progress_map(label: str) -> Callable[..., Iterable[Any]]:
    """The builtin map with a progress line (runs done/total, ETA) on a terminal."""
    def mapper(func: Callable[..., Any], *iterables: Iterable[Any]) -> list[Any]:
        args = list(zip(*iterables, strict=True))
        progress = Progress(total_steps=len(args), label=f'{label} runs')
        out = []
        for i, a in enumerate(args):
            out.append(func(*a))
            progress.update(i + 1)
        progress.finish()
        return out
    return mapper


def _figure18(args: argparse.Namespace) -> int:
    from dtwin_ros.studies.figure18 import figure18_rows, write_figure18
    bag = args.bag or TRIP6
    if not Path(bag).exists():
        raise DtwinError(f'{bag}: trip bag not found')
    config = load_config(*config_layers(args.config))
    out = args.out or Path('dtwin_out') / f'figure18_{Path(bag).stem}'
    start_s = time.perf_counter()
    rows = figure18_rows(config, bag, [0.0, *_changes(args.changes)],
                         mapper=progress_map('figure18'))
    paths = write_figure18(out, rows, Path(bag).stem)
    print(paths['md'].read_text(), end='')
    print(f'\n{len(rows) - 1} replays in {time.perf_counter() - start_s:.1f} s; wrote '
          + ', '.join(str(p) for p in paths.values()))
    return 0


def _spec(args: argparse.Namespace) -> int:
    from dtwin_ros.studies.sensitivity import RANK_BY
    from dtwin_ros.studies.sensitivity_run import load_study, run_study
    if args.bag is not None:
        raise DtwinError(f'{args.bag}: a spec names its rides; BAG is for figure18 only')
    spec = Path(args.target)
    study = load_study(spec)
    out = args.out or Path('dtwin_out') / f'sensitivity_{spec.stem}'
    start_s = time.perf_counter()
    rows, paths = run_study(study, out, runner=progress_map(study.design.method))
    rank_by = RANK_BY[study.design.method]
    signed = {'morris': 'mu', 'sobol': 'S1', 'oat': 'base'}[study.design.method]
    print(f"{'ride':<24} {'output':<14} {'#':>2} {'parameter':<26} {rank_by:>10} {signed:>10}")
    for row in rows:
        print(f"{row['ride']:<24} {row['output']:<14} {row['rank']:>2} {row['parameter']:<26} "
              f"{row[rank_by]:>10.4g} {row[signed]:>10.4g}")
    print(f'{len(study.design.variants())} variants x {len(study.rides)} rides in '
          f'{time.perf_counter() - start_s:.1f} s; wrote '
          + ', '.join(str(p) for p in paths.values()))
    return 0


def run(args: argparse.Namespace) -> int:
    if args.target == 'figure18':
        return _figure18(args)
    return _spec(args)

"""`dtwin age RIDE --years Y --rides-per-day N --ambient-c T [--model NAME]`: the pack after years
of the ride's use, on NREL's BLAST-Lite (studies/ageing.py, docs/AGEING.md).

RIDE is a trip bag, drive cycle or route (studies/rides.py; followed by the rider model). Prints
capacity_retention, resistance_growth, range_km_new and range_km_aged (the range ridden to the
cut-off, studies/cutoff.py, with the aged capacity and resistance); --json the whole report;
--out DIR writes report.json and ageing.png (retention, resistance and range over the years).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import config_layers, load_config
from dtwin_ros.replay.reports.report import jsonable
from dtwin_ros.studies import ageing
from dtwin_ros.studies.ridespec import ride_spec

FIGURE_NAME = 'ageing.png'


def _models_help() -> str:
    defaults = ', '.join(f'{chem}: {name}' for chem, name in ageing.DEFAULT_MODELS.items())
    try:
        known = ', '.join(ageing.available_models())
    except ImportError:  # the epilog must not need BLAST-Lite
        known = '(install blast-lite)'
    return f'Cell models (BLAST-Lite): {known}. Default per battery.chemistry: {defaults}.'


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        'age', help='pack capacity, resistance and range after years of a ride (BLAST-Lite)',
        description='Age the pack with NREL BLAST-Lite on the duty of a ride (SoC swing, C-rate, '
        'temperature) repeated N times a day for Y years; ride the aged pack to the cut-off.',
        epilog=_models_help())
    p.add_argument('ride', type=Path, metavar='RIDE', help='trip bag, drive cycle CSV or route')
    p.add_argument('--years', type=float, required=True, metavar='Y', help='age, years (> 0)')
    p.add_argument('--rides-per-day', type=float, required=True, metavar='N',
                   help='rides a day (whole number), each from where the last ended; the pack '
                   'is charged back to full after the last')
    p.add_argument('--ambient-c', type=float, required=True, metavar='T',
                   help='ambient temperature, deg C (rest and charge; the ride too unless the '
                   'run records a pack temperature)')
    p.add_argument('--model', metavar='NAME',
                   help='BLAST-Lite cell model (default: the one for battery.chemistry)')
    p.add_argument('--config', type=Path, action='append', default=[], metavar='YAML',
                   help='parameter file layered over config/roam_air.yaml (repeatable)')
    p.add_argument('--out', type=Path, metavar='DIR', help='write report.json and ageing.png')
    p.add_argument('--json', action='store_true', help='print the report as JSON')
    p.set_defaults(func=run)


def plot_ageing(report: dict[str, Any], path: Path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    rows = report['over_years']
    years = [r['years'] for r in rows]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax1.plot(years, [100 * r['capacity_retention'] for r in rows], 'o-', label='capacity')
    if report['resistance_growth'] is not None:
        ax1.plot(years, [100 * r['resistance_growth'] for r in rows], 's--', label='resistance')
    ax1.set_ylabel('% of new')
    ax1.legend()
    ax1.grid(alpha=0.3)
    ax1.set_title(f'{report["ride"]}: {report["rides_per_day"]} a day at '
                  f'{report["ambient_c"]:g} \u00b0C ({report["model"]})', fontsize=9)
    ax2.plot(years, [r['range_km'] for r in rows], 'o-', color='C2')
    ax2.set_ylabel('range to cut-off, km')
    ax2.set_xlabel('years')
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    ageing.check_use(args.years, args.rides_per_day, args.ambient_c)
    if args.model is not None:
        ageing.check_model(args.model)
    config = load_config(*config_layers(args.config))
    ride = ride_spec(args.ride, Path.cwd())

    def progress(done: int, total: int) -> None:
        print(f'dtwin age: range to the cut-off at age {done} of {total}', file=sys.stderr)

    report = ageing.age_ride(config, ride, years=args.years, rides_per_day=int(args.rides_per_day),
                             ambient_c=args.ambient_c, model=args.model, progress=progress)
    report = jsonable(report)
    if args.out is not None:
        try:
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / 'report.json').write_text(json.dumps(report, indent=2) + '\n',
                                                  encoding='utf-8')
            plot_ageing(report, args.out / FIGURE_NAME)
        except OSError as exc:
            raise DtwinError(f'--out {args.out}: cannot write ({exc.strerror or exc})') from None
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    r = report['resistance_growth']
    print(f'{report["ride"]}: after {args.years:g} years ({report["rides_per_day"]} a day, '
          f'{args.ambient_c:g} C, {report["model"]}): capacity '
          f'{100 * report["capacity_retention"]:.1f} %, resistance '
          + ('n/a' if r is None else f'{100 * r:.0f} %')
          + f'; range {report["range_km_new"]:.1f} -> {report["range_km_aged"]:.1f} km'
          + (f'; {args.out / FIGURE_NAME}' if args.out is not None else ''))
    return 0

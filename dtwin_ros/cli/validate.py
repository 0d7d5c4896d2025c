"""`dtwin validate BAG...`: replay several trips, print one summary table, write summary.json.

Every bag is read and prepared first (a bad bag fails before any long run), then replayed in
turn into OUT/<bag name>/ (report.json, report.md, PNG, outputs.mcap). OUT/summary.json holds
{'engine', 'trips': [per-trip report], 'summary': {...}} and OUT/summary.md the tables. Ctrl-C
stops after the current trip's files are written (complete: false) and exits 130.
Graph engines run on a private ROS domain held for the whole batch (printed, with how to join;
`--domain-id N` chooses one). Progress: one line per trip (`[2/6] trip2`), its ETA for the
whole batch (terminal only).
--dashboard [PORT]: each trip served live to Foxglove in turn (a new session per trip).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from dtwin_ros.cli.replay import (
    EXIT_INTERRUPTED,
    add_common_arguments,
    choose_engine,
    dashboard,
    dashboard_hooks,
    load,
    print_stamp_issues,
    progress_printer,
    run_domain,
    serve_result,
)
from dtwin_ros.params import rates
from dtwin_ros.trips.pipeline import replay_prepared
from dtwin_ros.trips.replay import prepare_trip
from dtwin_ros.trips.report import breakdown_summary, jsonable, summary_table, tables


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        'validate', help='replay several trip bags and summarise the scores (Table 12 + r)',
        description='Replay several trip bags through the twin; one summary table, '
                    'summary.json and a report folder per trip.')
    p.add_argument('bags', nargs='+', type=Path, metavar='BAG', help='trip bags')
    add_common_arguments(p)
    p.add_argument('--out', type=Path, default=Path('dtwin_out') / 'validate', metavar='DIR',
                   help='output directory (default: dtwin_out/validate)')
    p.add_argument('--no-outputs', action='store_true',
                   help='skip outputs.mcap (faster; reports and plots only)')
    p.set_defaults(func=run)


def _values(reports: list[dict[str, Any]], path: str) -> list[float]:
    found = []
    for report in reports:
        value: Any = report
        for key in path.split('.'):
            value = value.get(key) if isinstance(value, dict) else None
        if isinstance(value, int | float) and math.isfinite(value):
            found.append(float(value))
    return found


def summarise(reports: list[dict[str, Any]]) -> dict[str, Any]:
    """Across trips: |Wh/km error %| mean and max, min r and mean NRMSE per signal."""
    errors = [abs(v) for v in _values(reports, 'energy.error_pct')]
    summary: dict[str, Any] = {
        'trips': len(reports),
        'complete': all(r.get('complete') for r in reports),
        'mean_abs_error_pct': sum(errors) / len(errors) if errors else None,
        'max_abs_error_pct': max(errors) if errors else None,
    }
    for signal in ('battery_power', 'motor_speed', 'terminal_voltage'):
        r_values = _values(reports, f'{signal}.r')
        nrmse = _values(reports, f'{signal}.nrmse')
        summary[f'min_r_{signal}'] = min(r_values) if r_values else None
        summary[f'mean_nrmse_{signal}'] = sum(nrmse) / len(nrmse) if nrmse else None
    return summary


def _folders(bags: list[Path]) -> list[str]:
    names: list[str] = []
    for bag in bags:
        name = bag.stem or bag.name
        names.append(name if name not in names else f'{name}_{len(names) + 1}')
    return names


def run(args: argparse.Namespace) -> int:
    config = load(args.config)
    engine = choose_engine(args.engine)
    prepared_trips = [prepare_trip(bag, config) for bag in args.bags]
    dt_s, _ = rates(config)
    steps = [round(min(args.duration or p.duration_s, p.duration_s) / dt_s)
             for p in prepared_trips]
    progress = progress_printer(config, overall_steps=sum(steps))
    reports: list[dict[str, Any]] = []
    interrupted = False
    for prepared in prepared_trips:
        print_stamp_issues(prepared)
    with dashboard(args.dashboard) as dash, run_domain(args, engine) as domain_id:
        for i, (prepared, folder) in enumerate(zip(prepared_trips, _folders(args.bags),
                                                   strict=True)):
            progress.start(f'[{i + 1}/{len(prepared_trips)}] {prepared.name}', steps[i])
            try:
                outcome = replay_prepared(prepared, engine, args.out / folder, args.duration,
                                          progress=progress, write_outputs=not args.no_outputs,
                                          options={**dashboard_hooks(dash, prepared),
                                                   **({} if domain_id is None else
                                                      {'domain_id': domain_id})})
            finally:
                progress.finish()
            serve_result(dash, outcome.result)
            reports.append(outcome.report)
            if outcome.interrupted:
                interrupted = True
                break
    summary = {'engine': engine, 'trips': reports, 'summary': summarise(reports)}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / 'summary.json').write_text(
        json.dumps(jsonable(summary), indent=2, allow_nan=False) + '\n')
    (args.out / 'summary.md').write_text(
        f'# Validation summary ({engine} engine)\n\n' + summary_table(reports, markdown=True)
        + '\n' + tables(reports, markdown=True)
        + '\n\n## Energy breakdown (twin, Wh)\n\n' + breakdown_summary(reports, markdown=True)
        + '\n')
    print(f'{len(reports)} trip(s), {engine} engine\n')
    print(summary_table(reports))
    print(f'wrote {args.out / "summary.json"}, {args.out / "summary.md"} and one folder per trip')
    if interrupted:
        print('dtwin: interrupted; the last trip is incomplete', file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0

"""`dtwin validate BAG...`: replay several trips, print one summary table, write summary.json.

Every bag is read and prepared first (a bad bag fails before any long run), then replayed into
OUT/<bag name>/ (report.json, report.md, PNG, outputs.mcap). OUT/summary.json holds
{'engine', 'trips': [per-trip report], 'summary': {...}} and OUT/summary.md the tables.
Several trips are Dask tasks (studies/runner.py, as `dtwin sweep`): an embedded LocalCluster of
one worker per trip up to the CPU count (`--workers N`), or `--scheduler ADDRESS`; each graph
run takes its own private ROS domain; progress counts trips. Ctrl-C keeps the trips finished.
In this process, one trip after another (one trip, `--workers 0`, `--dashboard`, `--domain-id`):
graph engines on one private ROS domain held for the batch (printed, with how to join;
`--domain-id N` chooses one); progress one line per trip (`[2/6] trip2`) with the batch's ETA;
Ctrl-C stops after the current trip's files are written (complete: false). Either way the
scores are the same to the bit. Ctrl-C exits 130.
--dashboard [PORT]: each trip served live to Foxglove in turn (a new session per trip).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from dtwin_ros.cli.common import (
    EXIT_INTERRUPTED,
    add_cluster_arguments,
    add_common_arguments,
    choose_engine,
    dashboard,
    dashboard_hooks,
    default_out,
    load,
    print_stamp_issues,
    progress_printer,
    run_domain,
    serve_result,
)
from dtwin_ros.engines.domains import isolated_domain
from dtwin_ros.params import rates
from dtwin_ros.progress import Progress
from dtwin_ros.replay.pipeline import get_engine, replay_prepared
from dtwin_ros.replay.prepare import prepare_trip
from dtwin_ros.replay.reports.report import breakdown_summary, jsonable, summary_table, tables
from dtwin_ros.studies.runner import Task, run_tasks


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        'validate', help='replay several trip bags and summarise the scores (Table 12 + r)',
        description='Replay several trip bags through the twin; one summary table, '
                    'summary.json and a report folder per trip.')
    p.add_argument('bags', nargs='+', type=Path, metavar='BAG', help='trip bags')
    add_common_arguments(p)
    p.add_argument('--out', type=Path, default=default_out('validate'), metavar='DIR',
                   help='output directory (default: dtwin_out/validate)')
    p.add_argument('--no-outputs', action='store_true',
                   help='skip outputs.mcap (faster; reports and plots only)')
    add_cluster_arguments(p)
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


def replay_trip(prepared: Any, engine: str, out_dir: Path, duration_s: float | None,
                write_outputs: bool, private_domain: bool = False,
                options: dict[str, Any] | None = None, progress: Any = None,
                keep_result: bool = False) -> dict[str, Any]:
    """One trip of the batch (a Dask task, or in this process): replay, score, write its
    folder. `private_domain`: a graph engine takes a free private ROS domain for this trip
    (trips replayed side by side by several workers never share one)."""
    options = dict(options or {})
    with ExitStack() as stack:
        if private_domain and get_engine(engine).graph:
            options['domain_id'] = stack.enter_context(isolated_domain())
        outcome = replay_prepared(prepared, engine, out_dir, duration_s, progress=progress,
                                  write_outputs=write_outputs, options=options)
    return {'report': outcome.report, 'interrupted': outcome.interrupted,
            'result': outcome.result if keep_result else None}


def on_workers(args: argparse.Namespace, n_trips: int) -> bool:
    """Dask workers replay the trips unless one trip, --workers 0, a dashboard or --domain-id
    (one domain, one trip at a time) keep them in this process."""
    if args.dashboard is not None or args.domain_id is not None or args.workers == 0:
        return False
    return n_trips > 1 or args.scheduler is not None or bool(args.workers)


def run(args: argparse.Namespace) -> int:
    config = load(args.config)
    engine = choose_engine(args.engine)
    prepared_trips = [prepare_trip(bag, config) for bag in args.bags]
    folders = _folders(args.bags)
    for prepared in prepared_trips:
        print_stamp_issues(prepared)
    if on_workers(args, len(prepared_trips)):
        reports, interrupted = _run_on_workers(args, engine, prepared_trips, folders)
    else:
        reports, interrupted = _run_here(args, config, engine, prepared_trips, folders)
    summary = {'engine': engine, 'trips': reports, 'summary': summarise(reports)}
    if len(reports) < len(prepared_trips):  # interrupted
        summary['summary']['complete'] = False
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / 'summary.json').write_text(
        json.dumps(jsonable(summary), indent=2, allow_nan=False) + '\n')
    if not reports:  # interrupted before the first trip finished
        (args.out / 'summary.md').write_text(f'# Validation summary ({engine} engine)\n\n'
                                             'No trip finished.\n')
        print('dtwin: interrupted before the first trip finished', file=sys.stderr)
        return EXIT_INTERRUPTED
    (args.out / 'summary.md').write_text(
        f'# Validation summary ({engine} engine)\n\n' + summary_table(reports, markdown=True)
        + '\n' + tables(reports, markdown=True)
        + '\n\n## Energy breakdown (twin, Wh)\n\n' + breakdown_summary(reports, markdown=True)
        + '\n')
    print(f'{len(reports)} trip(s), {engine} engine\n')
    print(summary_table(reports))
    print(f'wrote {args.out / "summary.json"}, {args.out / "summary.md"} and one folder per trip')
    if interrupted:
        print(f'dtwin: interrupted; {len(reports)} of {len(prepared_trips)} trip(s) in the '
              'summary (the last may be incomplete)', file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0


def _run_on_workers(args: argparse.Namespace, engine: str, prepared_trips: list[Any],
                    folders: list[str]) -> tuple[list[dict[str, Any]], bool]:
    """Each trip a task of the Dask runner (studies/runner.py); reports in trip order."""
    tasks = [Task(f'{i}:{folder}', replay_trip,
                  (prepared, engine, args.out / folder, args.duration, not args.no_outputs, True))
             for i, (prepared, folder) in enumerate(zip(prepared_trips, folders, strict=True))]
    done: dict[str, dict[str, Any]] = {}
    progress = Progress(total_steps=len(tasks), label='validate trips')
    workers = (args.workers if args.workers is not None or args.scheduler
               else min(len(tasks), os.cpu_count() or 1))
    interrupted = False
    try:
        run_tasks(tasks, scheduler=args.scheduler, workers=workers, progress=progress,
                  on_result=lambda task, outcome: done.__setitem__(task.key, outcome))
    except KeyboardInterrupt:
        interrupted = True
    finally:
        progress.finish()
    outcomes = [done[t.key] for t in tasks if t.key in done]
    return ([o['report'] for o in outcomes],
            interrupted or any(o['interrupted'] for o in outcomes))


def _run_here(args: argparse.Namespace, config: Any, engine: str, prepared_trips: list[Any],
              folders: list[str]) -> tuple[list[dict[str, Any]], bool]:
    """The trips one after another in this process: per-trip progress, the live dashboard,
    one ROS domain held for the batch."""
    dt_s, _ = rates(config)
    steps = [round(min(args.duration or p.duration_s, p.duration_s) / dt_s)
             for p in prepared_trips]
    progress = progress_printer(config, overall_steps=sum(steps))
    reports: list[dict[str, Any]] = []
    with dashboard(args.dashboard) as dash, run_domain(args, engine) as domain_id:
        for i, (prepared, folder) in enumerate(zip(prepared_trips, folders, strict=True)):
            progress.start(f'[{i + 1}/{len(prepared_trips)}] {prepared.name}', steps[i])
            options = {**dashboard_hooks(dash, prepared),
                       **({} if domain_id is None else {'domain_id': domain_id})}
            try:
                (outcome,) = run_tasks([Task(folder, replay_trip, (
                    prepared, engine, args.out / folder, args.duration, not args.no_outputs),
                    {'options': options, 'progress': progress, 'keep_result': True})],
                    workers=0)
            finally:
                progress.finish()
            serve_result(dash, outcome['result'])
            reports.append(outcome['report'])
            if outcome['interrupted']:
                return reports, True
    return reports, False

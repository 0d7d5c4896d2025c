"""`dtwin sweep SPEC.yaml`: a design study (docs/SWEEP.md) through Dask distributed.

Every variant of the spec rides every ride with the fused engine, plus one full-throttle run per
variant; OUT/results.csv (appended as tasks finish), OUT/results.parquet, OUT/report.html (plots
and the table), OUT/run.json (workers, start-up, throughput). --workers N: an embedded
LocalCluster of N worker processes on 127.0.0.1 (default: one per CPU; 0: this process);
--scheduler tcp://HOST:8786: a running Dask cluster instead. Ctrl-C keeps the rows already
finished (both tables and the report are written) and exits 130.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from dtwin_ros.cli.common import (
    EXIT_INTERRUPTED,
    add_cluster_arguments,
    default_out,
    print_stats,
    task_progress,
)
from dtwin_ros.errors import DtwinError
from dtwin_ros.studies.runner import RunStats
from dtwin_ros.studies.spec import ignored_on_trips, load_spec
from dtwin_ros.studies.sweep import ride_names, run_study
from dtwin_ros.studies.sweep_report import number, pareto_front, pareto_points, write_report


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        'sweep', help='run a design study (variants x rides) on Dask; table and report',
        description=__doc__.split('\n\n')[1] if __doc__ else None)
    p.add_argument('spec', type=Path, metavar='SPEC', help='study spec (YAML, docs/SWEEP.md)')
    p.add_argument('--out', type=Path, metavar='DIR',
                   help='output directory (default: dtwin_out/sweep_<spec name>)')
    add_cluster_arguments(p)
    p.add_argument('--batch', type=int, default=0, metavar='N',
                   help='ride N variants per task in one batch call of the fused engine (the '
                        'same rows); 0: one task per variant and ride (default)')
    p.set_defaults(func=run)


def summary_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Per variant: mean Wh/km and range over its rides, 0-50 time, top speed, missed traces."""
    variants: dict[str, list[Mapping[str, Any]]] = {}
    for row in rows:
        variants.setdefault(str(row['variant']), []).append(row)
    front = set(pareto_front(pareto_points(rows)))
    width = max([len('variant'), *(len(v) for v in variants)])
    lines = [f'{"variant":<{width}}  {"Wh/km":>7}  {"range km":>8}  {"0-50 s":>6}  '
             f'{"top km/h":>8}  notes']

    def mean(key: str, vrows: Sequence[Mapping[str, Any]]) -> str:
        xs = [x for x in (number(r.get(key)) for r in vrows) if x is not None]
        return f'{sum(xs) / len(xs):.1f}' if xs else '-'

    for name, vrows in variants.items():
        t = number(vrows[0].get('t_0_50_s'))
        top = number(vrows[0].get('top_speed_kmh'))
        notes = []
        missed = [str(r['ride']) for r in vrows if r.get('trace_missed')]
        if missed:
            notes.append('missed trace: ' + ', '.join(missed))
        if name in front:
            notes.append('pareto')
        lines.append(f'{name:<{width}}  {mean("wh_per_km", vrows):>7}  '
                     f'{mean("range_km", vrows):>8}  {"-" if t is None else f"{t:.2f}":>6}  '
                     f'{"-" if top is None else f"{top:.1f}":>8}  {"; ".join(notes)}')
    return lines


def run(args: argparse.Namespace) -> int:
    spec = load_spec(args.spec)
    out = args.out if args.out is not None else default_out('sweep', args.spec.stem)
    n_rides = len(ride_names(spec.rides))
    n_tasks = len(spec.variants) * (n_rides + 1)
    if args.batch < 0:
        raise DtwinError(f'--batch {args.batch}: must be >= 0')
    if args.batch > 0:
        n_tasks = len(spec.variants) + n_rides * -(-len(spec.variants) // args.batch)
    print(f'{args.spec}: {len(spec.variants)} variant(s) x {n_rides} ride(s) = '
          f'{len(spec.variants) * n_rides} rows, {n_tasks} tasks', file=sys.stderr)
    for note in ignored_on_trips(spec):
        print(f'dtwin: note: {note}', file=sys.stderr)
    stats = RunStats()
    progress = task_progress('sweep tasks', n_tasks)
    interrupted = False
    try:
        rows = run_study(spec, out, scheduler=args.scheduler, workers=args.workers,
                         progress=progress, stats=stats, batch=args.batch)
    except KeyboardInterrupt:
        interrupted = True
        from dtwin_ros.studies.table import read_table
        rows = read_table(out / 'results.parquet')
    finally:
        progress.finish()
    note = (f'Interrupted: {len(rows)} of {len(spec.variants) * n_rides} rows finished.'
            if interrupted else None)
    report = write_report(out, rows, spec.parameters, f'Design study {args.spec.stem}', note)
    print('\n'.join(summary_lines(rows)))
    print_stats(stats)
    print(f'wrote {out / "results.parquet"}, {out / "results.csv"}, {report}')
    if interrupted:
        print(f'dtwin: interrupted; {len(rows)} finished row(s) kept in {out}', file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0

"""`dtwin compare A.yaml B.yaml [RIDE...]`: two configurations side by side on the same rides.

A and B are parameter files layered over config/roam_air.yaml (as --config). The rides (trip
bags, drive-cycle CSVs, routes; default: the bundled trips and cycles) run through the sweep
machinery (Dask, `--workers`, `--scheduler`): OUT/compare.csv (ride, metric, A, B, change %),
OUT/compare.html (that table and one plot: Wh/km and range per ride), plus the sweep's
results.csv / results.parquet / run.json; the table is printed too.
"""

from __future__ import annotations

import argparse
import base64
import csv
import sys
from html import escape
from pathlib import Path
from typing import Any

from dtwin_ros.cli.common import (
    EXIT_INTERRUPTED,
    add_cluster_arguments,
    bundled_bag_dirs,
    default_out,
    print_stats,
    task_progress,
)
from dtwin_ros.errors import DtwinError
from dtwin_ros.params import DEFAULT_CONFIG
from dtwin_ros.studies.runner import RunStats
from dtwin_ros.studies.spec import REPO_ROOT, StudySpec, ignored_on_trips, resolve_path
from dtwin_ros.studies.sweep import ride_names, run_study
from dtwin_ros.studies.sweep_report import (
    CSS,
    EXTRA_CSS,
    figure,
    number,
    png_bytes,
    range_key,
)
from dtwin_ros.studies.variants import PRESET, Variant

METRICS = (('wh_per_km', 'Wh/km', 2), ('energy_wh', 'energy (Wh)', 1),
           ('range_km', 'range (km)', 1), ('peak_current_a', 'peak current (A)', 0),
           ('peak_power_w', 'peak power (W)', 0), ('soc_end', 'SoC at the end', 3),
           ('trace_rms_kmh', 'trace rms (km/h)', 2))
PERFORMANCE = (('top_speed_kmh', 'top speed (km/h)', 1), ('t_0_50_s', '0-50 km/h (s)', 2))


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        'compare', help='two configurations side by side on the same rides (table + plot)',
        description=__doc__.split('\n\n')[1] if __doc__ else None)
    p.add_argument('a', type=Path, metavar='A.yaml', help='first parameter file')
    p.add_argument('b', type=Path, metavar='B.yaml', help='second parameter file')
    p.add_argument('rides', nargs='*', type=Path, metavar='RIDE',
                   help='trip bags, cycle CSVs or routes (default: bundled trips and cycles)')
    p.add_argument('--out', type=Path, metavar='DIR',
                   help='output directory (default: dtwin_out/compare_<A>_<B>)')
    p.add_argument('--no-cutoff', action='store_true',
                   help='range from one ride\'s consumption instead of riding to the cut-off')
    add_cluster_arguments(p)
    p.set_defaults(func=run)


def default_rides() -> list[Path]:
    """The bundled trips (bags/*.mcap) and drive cycles (cycles/*.csv)."""
    found: list[Path] = []
    for directory in bundled_bag_dirs():
        if directory.is_dir() and not found:
            found = sorted(directory.glob('*.mcap'))
    cycles = REPO_ROOT / 'cycles'
    return found + (sorted(cycles.glob('*.csv')) if cycles.is_dir() else [])


def names_of(a: Path, b: Path) -> tuple[str, str]:
    na, nb = a.stem, b.stem
    return (na, nb) if na != nb else (f'A_{na}', f'B_{nb}')


def compare_spec(a: Path, b: Path, rides: list[Path], to_cutoff: bool = True) -> StudySpec:
    from dtwin_ros.studies.rides import ride_spec
    cwd = Path.cwd()
    na, nb = names_of(a, b)
    files = {}
    for name, path in ((na, a), (nb, b)):
        resolved = resolve_path(path, cwd, name)
        if not resolved.is_file():
            raise DtwinError(f'{path}: parameter file not found')
        files[name] = (resolved,)
    if not rides:
        raise DtwinError('compare: no rides given and none bundled')
    parsed = tuple(ride_spec(resolve_path(r, cwd, 'compare: rides'), cwd) for r in rides)
    spec = StudySpec(None, (DEFAULT_CONFIG.resolve(),), parsed,
                     (Variant(na, {PRESET: na}), Variant(nb, {PRESET: nb})), (), files,
                     to_cutoff)
    spec.configs()  # both load
    return spec


def change_pct(x: float | None, y: float | None) -> float | None:
    return 100.0 * (y - x) / abs(x) if x is not None and y is not None and x != 0 else None


def side_by_side(rows: list[dict[str, Any]], na: str, nb: str) -> list[dict[str, Any]]:
    """(ride, metric, A, B, change %) for every ride and metric, then the performance runs."""
    by = {(r['variant'], r['ride']): r for r in rows}
    ranged = range_key(rows)
    rides = list(dict.fromkeys(r['ride'] for r in rows))
    table = []
    for ride in rides:
        ra, rb = by.get((na, ride), {}), by.get((nb, ride), {})
        for key, label, digits in METRICS:
            if key == 'range_km' and ranged != key:
                key, label = ranged, 'range, usable Wh (km)'
            x, y = number(ra.get(key)), number(rb.get(key))
            table.append({'ride': ride, 'metric': label, 'key': key, 'a': x, 'b': y,
                          'change_pct': change_pct(x, y), 'digits': digits,
                          'missed': bool(ra.get('trace_missed') or rb.get('trace_missed'))})
    first = {v: next((r for r in rows if r['variant'] == v), {}) for v in (na, nb)}
    for key, label, digits in PERFORMANCE:
        x, y = number(first[na].get(key)), number(first[nb].get(key))
        table.append({'ride': 'full throttle, flat', 'metric': label, 'key': key, 'a': x,
                      'b': y, 'change_pct': change_pct(x, y), 'digits': digits, 'missed': False})
    return table


def _text(value: float | None, digits: int) -> str:
    return '-' if value is None else f'{value:,.{digits}f}'


def print_table(table: list[dict[str, Any]], na: str, nb: str) -> None:
    wr = max(len('ride'), *(len(str(t['ride'])) for t in table))
    wm = max(len(t['metric']) for t in table)
    wa, wb = max(10, len(na)), max(10, len(nb))
    print(f'{"ride":<{wr}}  {"metric":<{wm}}  {na:>{wa}}  {nb:>{wb}}  {"change":>8}')
    for t in table:
        change = '-' if t['change_pct'] is None else f'{t["change_pct"]:+.1f} %'
        flag = '  (missed trace)' if t['missed'] and t['key'] == 'wh_per_km' else ''
        print(f'{t["ride"]:<{wr}}  {t["metric"]:<{wm}}  {_text(t["a"], t["digits"]):>{wa}}  '
              f'{_text(t["b"], t["digits"]):>{wb}}  {change:>8}{flag}')


def write_outputs(out: Path, table: list[dict[str, Any]], na: str, nb: str) -> list[Path]:
    csv_path = out / 'compare.csv'
    with csv_path.open('w', newline='') as f:
        writer = csv.writer(f)
        writer.writerow(['ride', 'metric', na, nb, 'change_pct', 'trace_missed'])
        writer.writerows([t['ride'], t['key'], _cell(t['a']), _cell(t['b']),
                          _cell(t['change_pct']), str(t['missed']).lower()] for t in table)
    fig, (ax_wh, ax_range) = figure(2, 10.0, 3.8)
    for ax, key, label in ((ax_wh, 'wh_per_km', 'energy per km (Wh/km)'),
                           (ax_range, 'range_km', 'range (km)')):
        rows = [t for t in table if t['key'] == key or (key == 'range_km' and
                                                         t['key'] == 'usable_range_km')]
        xs = range(len(rows))
        for offset, name, side in ((-0.2, na, 'a'), (0.2, nb, 'b')):
            ax.bar([x + offset for x in xs], [t[side] or 0.0 for t in rows], width=0.4,
                   label=name)
        ax.set_xticks(list(xs), [str(t['ride']) for t in rows], rotation=30, ha='right',
                      fontsize=7)
        ax.set_ylabel(label)
    ax_wh.legend(fontsize=8)
    png = png_bytes(fig)
    (out / 'compare.png').write_bytes(png)
    head = ''.join(f'<th>{escape(h)}</th>' for h in ('ride', 'metric', na, nb, 'change'))
    lines = [f'<table id="compare"><tr>{head}</tr>']
    for t in table:
        change = '\u2013' if t['change_pct'] is None else f'{t["change_pct"]:+.1f} %'
        attribute = ' class="missed"' if t['missed'] else ''
        lines.append(f'<tr{attribute}><td class="trip">{escape(str(t["ride"]))}</td>'
                     f'<td class="trip">{escape(t["metric"])}</td>'
                     f'<td>{_text(t["a"], t["digits"])}</td><td>{_text(t["b"], t["digits"])}'
                     f'</td><td>{change}</td></tr>')
    html_path = out / 'compare.html'
    html_path.write_text(
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{escape(na)} '
        f'against {escape(nb)}</title><style>{CSS}{EXTRA_CSS}</style></head><body>\n'
        f'<h1>{escape(na)} against {escape(nb)}</h1>\n<img id="fig-compare" alt="compare" '
        f'src="data:image/png;base64,{base64.b64encode(png).decode()}">\n'
        + '\n'.join(lines) + '</table>\n<p class="meta">Red rows: a ride that missed its '
        'target trace in one of the two (its Wh/km is not comparable).</p></body></html>\n',
        encoding='utf-8')
    return [csv_path, html_path]


def _cell(value: float | None) -> str:
    return '' if value is None else repr(value)


def run(args: argparse.Namespace) -> int:
    rides = list(args.rides) or default_rides()
    spec = compare_spec(args.a, args.b, rides, not args.no_cutoff)
    na, nb = names_of(args.a, args.b)
    out = args.out if args.out is not None else default_out('compare', f'{na}_{nb}')
    print(f'compare {na} against {nb} on {len(ride_names(spec.rides))} ride(s)', file=sys.stderr)
    for note in ignored_on_trips(spec):
        print(f'dtwin: note: {note}', file=sys.stderr)
    stats = RunStats()
    progress = task_progress('compare tasks', 2 * (len(spec.rides) + 1))
    interrupted = False
    try:
        rows = run_study(spec, out, scheduler=args.scheduler, workers=args.workers,
                         progress=progress, stats=stats)
    except KeyboardInterrupt:
        from dtwin_ros.studies.table import read_table
        interrupted, rows = True, read_table(out / 'results.parquet')
    finally:
        progress.finish()
    table = side_by_side(rows, na, nb)
    print_table(table, na, nb)
    print_stats(stats)
    paths = write_outputs(out, table, na, nb)
    print('wrote ' + ', '.join(str(p) for p in paths))
    if interrupted:
        print('dtwin: interrupted; the finished rides are in the table', file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0

"""OUT/report.html of a study: one self-contained page (PNG figures inline, no network).

Figures (matplotlib, Agg; also written as OUT/*.png):
  per varied parameter   Wh/km and range against the parameter, one line per ride (the mean
                         over the other parameters at each value);
  pareto                 per variant, mean range over the rides against its 0-50 km/h time;
                         the Pareto front (no other variant both quicker and longer-ranged);
  breakdown              per ride, the energy per km by term (aerodynamic, rolling, grade,
                         friction, copper, inverter, battery I^2R) stacked for each variant,
                         regeneration recovered below zero: why a variant wins.
Table: every row's headline metrics; a row whose ride missed its target trace is flagged (red,
and listed at the top). `write_report(out_dir, rows, parameters, title)` returns the path.
"""

from __future__ import annotations

import base64
import io
import math
from collections.abc import Mapping, Sequence
from html import escape
from pathlib import Path
from typing import Any

from dtwin_ros.replay.reports.html_report import CSS
from dtwin_ros.studies.variants import display_name

BREAKDOWN = (('aero_wh', 'aerodynamic'), ('rolling_wh', 'rolling'), ('grade_wh', 'grade'),
             ('friction_wh', 'friction'), ('copper_wh', 'copper'), ('inverter_wh', 'inverter'),
             ('battery_loss_wh', 'battery I\u00b2R'))
REGEN = ('regen_wh', 'regeneration recovered')
TABLE_COLUMNS = (('wh_per_km', 'Wh/km', 1), ('energy_wh', 'energy Wh', 1),
                 ('range_km', 'range km', 1), ('top_speed_kmh', 'top km/h', 1),
                 ('t_0_50_s', '0\u201350 s', 2), ('peak_current_a', 'peak A', 0),
                 ('peak_power_w', 'peak W', 0), ('soc_end', 'SoC end', 3),
                 ('trace_rms_kmh', 'trace rms km/h', 2))
EXTRA_CSS = 'tr.missed td { background: #fde2e1; } img { max-width: 100%; }'


def number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def _cell(value: Any, digits: int) -> str:
    x = number(value)
    if x is None:
        return '\u2013' if value is None or isinstance(value, float) else escape(str(value))
    return f'{x:,.{digits}f}'


def png_bytes(fig: Any) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format='png', dpi=90)
    return buffer.getvalue()


def figure(n_axes: int = 1, width_in: float = 10.0, height_in: float = 3.6) -> tuple[Any, Any]:
    from matplotlib.figure import Figure  # Agg canvas, no pyplot state
    fig = Figure(figsize=(width_in, height_in), layout='constrained')
    return fig, [fig.add_subplot(1, n_axes, i + 1) for i in range(n_axes)]


def _mean(values: Sequence[Any]) -> float | None:
    xs = [x for x in map(number, values) if x is not None]
    return sum(xs) / len(xs) if xs else None


def _group(rows: Sequence[Mapping[str, Any]], key: str) -> dict[Any, list[Mapping[str, Any]]]:
    groups: dict[Any, list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault(row.get(key), []).append(row)
    return groups


def range_key(rows: Sequence[Mapping[str, Any]]) -> str:
    """'range_km' (ridden to the cut-off) where the study computed it, else 'usable_range_km'
    (usable pack energy over the ride's consumption: to_cutoff false)."""
    return 'range_km' if any(number(r.get('range_km')) is not None for r in rows) \
        else 'usable_range_km'


RANGE_LABELS = {'range_km': 'range to the cut-off (km)',
                'usable_range_km': 'range: usable Wh / Wh per km (km)'}


def parameter_figure(rows: Sequence[Mapping[str, Any]], parameter: str) -> Any:
    """Wh/km and range against `parameter`, one line per ride."""
    fig, (ax_wh, ax_range) = figure(2)
    values = list(dict.fromkeys(row.get(parameter) for row in rows))
    numeric = all(number(v) is not None for v in values)
    xs_of = (lambda v: float(v)) if numeric else (lambda v: values.index(v))
    for ride, ride_rows in _group(rows, 'ride').items():
        by_value = _group(ride_rows, parameter)
        xs = sorted(by_value, key=xs_of)
        for ax, key in ((ax_wh, 'wh_per_km'), (ax_range, range_key(rows))):
            ys = [_mean([r.get(key) for r in by_value[v]]) for v in xs]
            ax.plot([xs_of(v) for v in xs], [math.nan if y is None else y for y in ys],
                    marker='o', label=str(ride))
    for ax, label in ((ax_wh, 'energy per km (Wh/km)'),
                      (ax_range, RANGE_LABELS[range_key(rows)])):
        ax.set_xlabel(display_name(parameter))
        ax.set_ylabel(label)
        ax.ticklabel_format(axis='y', useOffset=False)
        ax.grid(True, color='#e3e3e3')
        if not numeric:
            ax.set_xticks(range(len(values)), [str(v) for v in values])
    ax_wh.legend(fontsize=8)
    return fig


def pareto_front(points: Sequence[tuple[str, float, float]]) -> list[str]:
    """Names of the (name, t_0_50_s, range_km) points that no other point beats on both (a
    quicker or equal 0-50 and a longer or equal range, one of them strictly)."""
    front = []
    for name, t, r in points:
        if not any((t2 <= t and r2 >= r) and (t2 < t or r2 > r) for _, t2, r2 in points):
            front.append(name)
    return front


def pareto_points(rows: Sequence[Mapping[str, Any]]) -> list[tuple[str, float, float]]:
    points = []
    key = range_key(rows)
    for variant, vrows in _group(rows, 'variant').items():
        t = _mean([r.get('t_0_50_s') for r in vrows])
        r = _mean([r.get(key) for r in vrows])
        if t is not None and r is not None:
            points.append((str(variant), t, r))
    return points


def pareto_figure(points: Sequence[tuple[str, float, float]],
                  key: str = 'range_km') -> Any:
    fig, (ax,) = figure(1, 7.0, 4.2)
    front = set(pareto_front(points))
    for name, t, r in points:
        on = name in front
        ax.plot(t, r, marker='o', color='#d62728' if on else '#1f77b4', ms=7 if on else 5)
        if len(points) <= 24:
            ax.annotate(name, (t, r), fontsize=7, xytext=(3, 3), textcoords='offset points')
    line = sorted((t, r) for name, t, r in points if name in front)
    if len(line) > 1:
        ax.plot(*zip(*line, strict=True), color='#d62728', lw=1, label='Pareto front')
        ax.legend(fontsize=8)
    ax.set_xlabel('0\u201350 km/h time (s), flat road, full throttle')
    ax.set_ylabel('range (km), mean over the rides')
    ax.set_title(RANGE_LABELS[key].replace(' (km)', ''), fontsize=9)
    ax.grid(True, color='#e3e3e3')
    return fig


def variant_label(name: str) -> str:
    """'sprocket_ratio=3.5,capacity_ah=30' -> 'sprocket_ratio = 3.5, capacity_ah = 30'."""
    return ', '.join(part.replace('=', ' = ', 1) for part in str(name).split(','))


def breakdown_figure(rows: Sequence[Mapping[str, Any]]) -> Any | None:
    """Per ride, one horizontal stacked bar per variant (its name on the left, in full)."""
    rides = _group(rows, 'ride')
    if not any(key in row for row in rows for key, _ in BREAKDOWN):
        return None
    variants = list(dict.fromkeys(str(r['variant']) for r in rows))  # one row of bars each
    at = {v: len(variants) - 1 - i for i, v in enumerate(variants)}  # the first at the top
    longest = max(len(variant_label(v)) for v in variants)
    fig, axes = figure(len(rides), max(7.0, 0.07 * longest + 3.2 * len(rides)),
                       max(2.6, 1.2 + 0.28 * len(variants)))
    colours = ('#1f77b4', '#ff7f0e', '#8c564b', '#7f7f7f', '#2ca02c', '#9467bd', '#d62728')
    for i, (ax, (ride, ride_rows)) in enumerate(zip(axes, rides.items(), strict=True)):
        y = [at[str(r['variant'])] for r in ride_rows]
        per_km = [1.0 / d if (d := number(r.get('distance_km'))) else math.nan for r in ride_rows]
        left = [0.0] * len(ride_rows)
        for (key, label), colour in zip(BREAKDOWN, colours, strict=True):
            widths = [(number(r.get(key)) or 0.0) * k for r, k in zip(ride_rows, per_km,
                                                                      strict=True)]
            ax.barh(y, widths, left=left, color=colour, label=label)
            left = [a + w for a, w in zip(left, widths, strict=True)]
        regen = [-(number(r.get(REGEN[0])) or 0.0) * k for r, k in zip(ride_rows, per_km,
                                                                        strict=True)]
        ax.barh(y, regen, color='#17becf', label=REGEN[1])
        ax.axvline(0.0, color='#444', lw=0.8)
        ax.set_title(str(ride), fontsize=10)
        ax.set_xlabel('energy per km (Wh/km)')
        ax.set_ylim(-0.6, len(variants) - 0.4)
        ax.set_yticks([at[v] for v in variants],
                      [variant_label(v) for v in variants] if i == 0 else [''] * len(variants),
                      fontsize=8)
        ax.grid(axis='x', color='#e3e3e3')
    axes[-1].legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.0, 1.0))
    return fig


def results_table(rows: Sequence[Mapping[str, Any]], parameters: Sequence[str]) -> str:
    head = ''.join(f'<th>{escape(h)}</th>' for h in ('variant', 'ride',
                                                     *map(display_name, parameters),
                                                     *(c[1] for c in TABLE_COLUMNS),
                                                     'trace'))
    lines = [f'<table id="results"><caption>Results, one row per variant and ride</caption>'
             f'<tr>{head}</tr>']
    for row in rows:
        missed = bool(row.get('trace_missed'))
        cells = [f'<td class="trip">{escape(str(row.get("variant")))}</td>',
                 f'<td class="trip">{escape(str(row.get("ride")))}</td>']
        cells += [f'<td>{_cell(row.get(p), 4)}</td>' for p in parameters]
        cells += [f'<td>{_cell(row.get(k), d)}</td>' for k, _, d in TABLE_COLUMNS]
        cells.append('<td>missed</td>' if missed else '<td>ok</td>')
        attribute = ' class="missed"' if missed else ''
        lines.append(f'<tr{attribute}>{"".join(cells)}</tr>')
    return '\n'.join(lines) + '</table>'


def write_report(out_dir: str | Path, rows: Sequence[Mapping[str, Any]],
                 parameters: Sequence[str], title: str, note: str | None = None) -> Path:
    """OUT/report.html (+ the PNGs) for `rows`; returns the report's path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures: list[tuple[str, str, Any]] = []
    for p in parameters:
        stem = 'vs_' + ''.join(c if c.isalnum() else '_' for c in p).strip('_')
        figures.append((stem, f'Wh/km and range against {display_name(p)}',
                        parameter_figure(rows, p)))
    points = pareto_points(rows)
    if points:
        figures.append(('pareto', 'Range against 0\u201350 km/h time',
                        pareto_figure(points, range_key(rows))))
    breakdown = breakdown_figure(rows)
    if breakdown is not None:
        figures.append(('breakdown', 'Energy breakdown per ride (Wh/km)', breakdown))
    body = [f'<h1>{escape(title)}</h1>',
            f'<p class="meta">{len(rows)} rows: {len({r.get("variant") for r in rows})} '
            f'variants \u00d7 {len({r.get("ride") for r in rows})} rides</p>']
    if note:
        body.append(f'<p class="banner" id="incomplete">{escape(note)}</p>')
    missed = [r for r in rows if r.get('trace_missed')]
    if missed:
        listed = ', '.join(f'{r["variant"]} on {r["ride"]}' for r in missed[:20])
        body.append(f'<p class="banner" id="missed">{len(missed)} row(s) missed the target '
                    f'trace (their Wh/km is not comparable): {escape(listed)}</p>')
    front = pareto_front(points)
    if front:
        body.append(f'<p class="meta" id="pareto-front">Pareto front (range against 0\u201350 '
                    f'km/h): {escape(", ".join(front))}</p>')
    for stem, caption, fig in figures:
        png = png_bytes(fig)
        (out / f'{stem}.png').write_bytes(png)
        body.append(f'<h2>{escape(caption)}</h2><img id="fig-{stem}" alt="{escape(caption)}" '
                    f'src="data:image/png;base64,{base64.b64encode(png).decode()}">')
    body += ['<h2>Results</h2>', results_table(rows, parameters),
             '<footer>dtwin_ros design study; results.csv and results.parquet hold every '
             'column.</footer>']
    path = out / 'report.html'
    path.write_text('<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
                    f'<title>{escape(title)}</title><style>{CSS}{EXTRA_CSS}</style></head>\n'
                    '<body>\n' + '\n'.join(body) + '\n</body></html>\n', encoding='utf-8')
    return path

"""OUT/report.html: one replay on one self-contained page (inline CSS and SVG, nothing fetched).

- Figure 17-style plots: terminal voltage, battery power and motor speed, predicted against
  measured over sim time (svg#plot-voltage, svg#plot-power, svg#plot-speed);
- the score tables in the Tables 11-14 layout of report.md (`report.TABLES`), filled from
  the report dict (table#table-11 ... table#table-14, table#table-twin);
- the trip's map: the GPS track in a local east-north projection with a scale bar (svg#map), no
  map tiles;
- a headline (section#headline): Wh/km predicted and measured, energy, distance, compared time;
  an incomplete run's reason (p#incomplete: Ctrl-C, or the error naming the node) and a short
  span's note (p#short-span).
The plots cover the compared span only (`validation.compared_stop_s`), like the scores.

    write_html_report(out_dir, report, series_from_replay(prepared, result, battery_only),
                      gps_track_of(prepared))

`series` maps 'terminal_voltage', 'battery_power', 'motor_speed' to {label: (time_s, values)}
with the measured series first (drawn dark) and the predicted ones after it (coloured).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from html import escape
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.models.breakdown import breakdown_rows
from dtwin_ros.models.run import RunResult
from dtwin_ros.replay.prepare import RPM_PER_RAD_S, PreparedTrip
from dtwin_ros.replay.reports.report import TABLES, run_status
from dtwin_ros.replay.reports.svg import line_plot, track_map
from dtwin_ros.replay.scoring import BatteryOnly, compared_stop_s

HTML_NAME = 'report.html'
Series = Mapping[str, Mapping[str, tuple[np.ndarray, np.ndarray]]]
# series key -> (svg id, title, y label)
PLOTS = (('terminal_voltage', 'plot-voltage', 'Terminal voltage', 'terminal voltage (V)'),
         ('battery_power', 'plot-power', 'Battery power (+ discharging)', 'battery power (W)'),
         ('motor_speed', 'plot-speed', 'Motor speed', 'motor speed (rpm)'))

CSS = """
body { font-family: system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif; margin: 24px;
       color: #222; background: #fff; max-width: 1060px; }
h1 { font-size: 22px; margin: 0 0 4px; } h2 { font-size: 17px; margin: 28px 0 8px; }
.meta { color: #555; font-size: 13px; margin: 2px 0; }
.banner { background: #fde2e1; border: 1px solid #d62728; padding: 6px 10px; margin: 10px 0; }
.note { background: #fff4d6; border: 1px solid #d9a400; padding: 6px 10px; margin: 10px 0; }
.headline { display: flex; flex-wrap: wrap; gap: 10px; margin: 14px 0 6px; }
.headline > div { border: 1px solid #ccc; border-radius: 4px; padding: 6px 12px; min-width: 150px; }
.headline .value { font-size: 20px; font-weight: 600; } .headline .label { font-size: 12px;
  color: #555; } .headline .sub { font-size: 12px; color: #333; }
svg.plot, svg.map { display: block; margin: 6px 0 14px; max-width: 100%; height: auto; }
svg .frame { fill: #fcfcfc; stroke: #999; } svg .grid { stroke: #e3e3e3; }
svg .tick, svg .legend { font-size: 11px; fill: #444; } svg .axis { font-size: 12px; fill: #222; }
svg .title { font-size: 13px; font-weight: 600; fill: #222; } svg .land { fill: #eef3ea; }
table { border-collapse: collapse; margin: 4px 0 18px; font-size: 13px; }
caption { text-align: left; font-weight: 600; padding: 4px 0; }
th, td { border: 1px solid #bbb; padding: 4px 8px; } td { text-align: right; }
th { background: #f0f0f0; } td.trip { text-align: left; }
footer { color: #777; font-size: 12px; margin-top: 30px; }
"""


def _number(value: Any, digits: int) -> str:
    if value is None or isinstance(value, bool) or not isinstance(value, int | float):
        return '\u2013' if value is None else escape(str(value))
    if not math.isfinite(value):
        return '\u2013'
    return f'{value:,.{digits}f}'.replace('-', '\u2212')


def _get(report: Mapping[str, Any], path: str) -> Any:
    value: Any = report
    for key in path.split('.'):
        value = value.get(key) if isinstance(value, Mapping) else None
    return value


def table_id(title: str) -> str:
    """'... (Table 13)' -> 'table-13'; a table the paper has not: 'table-twin' etc."""
    found = re.search(r'Table (\d+)', title)
    if found:
        return f'table-{found.group(1)}'
    return 'table-twin' if 'twin' in title else 'table-' + re.sub(r'\W+', '-', title).lower()


def score_tables(report: Mapping[str, Any]) -> str:
    trip = escape(str(report.get('trip')))
    parts = []
    for title, columns in TABLES:
        head = ''.join(f'<th scope="col">{escape(h)}</th>' for h, _, _ in columns)
        cells = ''.join(f'<td>{_number(_get(report, key), digits)}</td>'
                        for _, key, digits in columns)
        parts.append(f'<table id="{table_id(title)}" class="scores"><caption>{escape(title)}'
                     f'</caption><thead><tr><th scope="col">Trip</th>{head}</tr></thead>'
                     f'<tbody><tr><td class="trip">{trip}</td>{cells}</tr></tbody></table>')
    return '\n'.join(parts)


def breakdown_table(breakdown: Mapping[str, Any] | None) -> str:
    """table#table-breakdown: where the energy went (models/breakdown.py); '' without one."""
    if not breakdown:
        return ''
    rows = ''.join(f'<tr><td class="trip">{escape(label)}</td><td>{_number(wh, 1)}</td>'
                   f'<td>{_number(pct, 1)}</td></tr>'
                   for label, wh, pct in breakdown_rows(breakdown))
    return ('<table id="table-breakdown"><caption>Energy breakdown (twin)</caption><thead><tr>'
            '<th scope="col">Where the energy went</th><th scope="col">Wh</th>'
            f'<th scope="col">%</th></tr></thead><tbody>{rows}</tbody></table>')


def _summary(report: Mapping[str, Any]) -> str:
    sim = report.get('sim') or {}
    lines = [f"engine: {escape(str(report.get('engine')))}; {_number(sim.get('steps'), 0)} "
             f"steps in {_number(sim.get('wall_s'), 2)} s wall "
             f"({_number(sim.get('realtime_factor'), 0)}\u00d7 real time)"]
    if report.get('source'):
        lines.append(f"trip bag: {escape(str(report['source']))}")
    return ''.join(f'<p class="meta">{line}</p>' for line in lines)


def _headline(report: Mapping[str, Any]) -> str:
    """The figures a reader wants first: Wh/km predicted vs measured, energy, distance, time."""
    def km(metres: Any) -> Any:
        return metres / 1000.0 if isinstance(metres, int | float) else metres

    def box(key: str, label: str, value: str, sub: str) -> str:
        return (f'<div id="headline-{key}"><div class="label">{label}</div>'
                f'<div class="value">{value}</div><div class="sub">{sub}</div></div>')

    e, d = report.get('energy') or {}, report.get('distance') or {}
    boxes = [
        box('wh-per-km', 'energy use, predicted / measured',
            f"{_number(e.get('predicted_wh_per_km'), 1)} / "
            f"{_number(e.get('measured_wh_per_km'), 1)} Wh/km",
            f"error {_number(e.get('error_pct'), 1)} %"),
        box('energy', 'battery energy, predicted / measured',
            f"{_number(e.get('predicted_wh'), 1)} / {_number(e.get('measured_wh'), 1)} Wh",
            'trapezoidal, + discharging'),
        box('distance', 'distance (GPS)', f"{_number(km(d.get('measured_m')), 2)} km",
            f"twin: {_number(km(d.get('predicted_m')), 2)} km"),
        box('duration', 'time compared', f"{_number(report.get('compared_s'), 0)} s",
            f"of {_number(report.get('duration_s'), 0)} s in the trip"),
    ]
    return '<section class="headline" id="headline">' + ''.join(boxes) + '</section>'


def render_html(report: Mapping[str, Any], series: Series,
                gps_track: tuple[np.ndarray, np.ndarray] | None) -> str:
    name = escape(str(report.get('trip')))
    body = [f'<h1>Replay of {name}: predicted against measured</h1>', _summary(report),
            _headline(report)]
    reason = run_status(dict(report))
    if reason is not None:
        body.append(f'<p class="banner" id="incomplete">Incomplete run: {escape(reason)}. The '
                    'scores and plots cover only the part that ran.</p>')
    span_note = _get(report, 'span.note')
    if span_note and report.get('compared_s'):
        body.append(f'<p class="note" id="short-span">Short comparison: {escape(span_note)}.</p>')
    body.append('<h2>Predicted against measured (paper Figure 17)</h2>')
    for key, svg_id, title, y_label in PLOTS:
        lines = [(label, np.asarray(t, float), np.asarray(v, float))
                 for label, (t, v) in (series.get(key) or {}).items()]
        if lines:
            body.append(line_plot(svg_id, title, y_label, lines))
        else:
            body.append(f'<p class="meta" id="{svg_id}-missing">{escape(title)}: no series.</p>')
    body += ['<h2>Scores (paper Tables 11\u201314)</h2>', score_tables(report)]
    if report.get('breakdown'):
        body += ['<h2>Energy breakdown</h2>', breakdown_table(report['breakdown'])]
    body.append('<h2>Trip map</h2>')
    if gps_track is not None and np.asarray(gps_track[0]).size >= 2:
        body.append(track_map('map', *gps_track))
        body.append('<p class="meta">GPS track in a local east\u2013north projection; '
                    'circle: start, square: end.</p>')
    else:
        body.append('<p class="meta" id="map-missing">No GPS track in this trip.</p>')
    body.append('<footer>dtwin_ros report; self-contained page (no network).</footer>')
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">'
            f'<title>dtwin_ros: {name}</title><style>{CSS}</style></head>\n<body>\n'
            + '\n'.join(body) + '\n</body></html>\n')


def write_html_report(out_dir: str | Path, report: Mapping[str, Any], series: Series,
                      gps_track: tuple[np.ndarray, np.ndarray] | None) -> Path:
    """Write OUT/report.html and return its path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / HTML_NAME
    path.write_text(render_html(report, series, gps_track), encoding='utf-8')
    return path


def series_from_replay(prepared: PreparedTrip, result: RunResult | None,
                       battery_only: BatteryOnly | None = None) -> dict[str, dict[str, Any]]:
    """The plotted series of a replay: measured from the bag, predicted from the run; the
    voltage plot has the battery model fed the measured current (Table 11) and the full twin.
    Only the compared span (all of the trip when nothing was predicted)."""
    m = prepared.measured
    stop_s = compared_stop_s(prepared, result) or prepared.duration_s

    def span(t_s: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        keep = np.asarray(t_s) <= stop_s + 1e-9
        return np.asarray(t_s)[keep], np.asarray(values)[keep]

    series: dict[str, dict[str, Any]] = {
        'terminal_voltage': {'measured': span(m.battery_time_s, m.terminal_voltage_v)},
        'battery_power': {'measured': span(m.battery_time_s, m.battery_power_w)},
        'motor_speed': {'measured': span(m.motor_time_s, m.motor_speed_rpm)},
    }
    if battery_only is not None:
        series['terminal_voltage']['battery model (measured current)'] = span(
            battery_only.time_s, battery_only.voltage_v)
    if result is not None and result.channels.shape[1] > 1:
        t = result['time_s']
        series['terminal_voltage']['full twin'] = (t, result['battery_voltage_v'])
        series['battery_power']['predicted'] = (t, result['battery_power_w'])
        series['motor_speed']['predicted'] = (t, result['motor_speed_rad_s'] * RPM_PER_RAD_S)
    return series


def gps_track_of(prepared: PreparedTrip) -> tuple[np.ndarray, np.ndarray] | None:
    """(lat, lon) of the trip's GPS fixes within the simulated span, or None."""
    if prepared.trip is None or prepared.trip.gps is None:
        return None
    g = prepared.trip.gps
    keep = (g.t_s >= prepared.sim_start_s - 1e-9) & \
        (g.t_s <= prepared.sim_start_s + prepared.duration_s + 1e-9)
    return (g.lat_deg[keep], g.lon_deg[keep]) if np.count_nonzero(keep) >= 2 else None

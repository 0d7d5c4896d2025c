"""OUT/report.html of `dtwin route`: one self-contained page (inline CSS and SVG, nothing fetched).

The route's map (svg#map, local east-north projection), the elevation profile (1 Hz GPS altitude
and the Table 2 smoothed one, svg#plot-elevation), the speed recorded and followed by the rider
model (svg#plot-speed), the predicted battery power (svg#plot-power), the summary table
(table#route-summary) of the report dict, what was modelled (p#modelled: parameter files, mass,
pack) and, when the file has them, the vehicle's own odometer and SoC beside the prediction
(table#recorded, svg#plot-soc).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from html import escape
from typing import Any

import numpy as np

from dtwin_ros.io.route_input import RouteFixes
from dtwin_ros.models.run import RunResult
from dtwin_ros.replay.reports.html_report import CSS
from dtwin_ros.replay.reports.modelled import modelled_text
from dtwin_ros.replay.reports.svg import line_plot, track_map
from dtwin_ros.replay.route import RouteProfile

SUMMARY_ROWS = (('distance (km)', 'distance_m', 1e-3, 2), ('ascent (m)', 'ascent_m', 1, 0),
                ('descent (m)', 'descent_m', 1, 0), ('duration (min)', 'duration_s', 1 / 60, 1),
                ('energy (Wh)', 'energy_wh', 1, 1), ('consumption (Wh/km)', 'wh_per_km', 1, 1),
                ('SoC change (%)', 'soc_change_pct', 1, 2), ('range (km)', 'range_km', 1, 0),
                ('max grade (%)', 'max_grade_pct', 1, 1))


def _cell(value: Any, scale: float, digits: int) -> str:
    if not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
        return '\u2013'
    return f'{value * scale:,.{digits}f}'.replace('-', '\u2212')


def _modelled(vehicle: Mapping[str, Any] | None) -> str:
    if not vehicle:
        return ''
    return f'<p class="meta" id="modelled">{escape(modelled_text(vehicle))}</p>'


def _recorded(report: Mapping[str, Any]) -> str:
    rec = report.get('recorded') or {}
    rows = []
    if 'odometer_m' in rec:
        rows.append(('distance (km)', _cell(rec['odometer_m'], 1e-3, 2),
                     _cell(report.get('distance_m'), 1e-3, 2)))
    if 'soc_change_pct' in rec:
        rows.append(('SoC at the start (%)', _cell(rec['soc_start_pct'], 1, 1),
                     _cell(report.get('soc_start'), 100, 1)))
        rows.append(('SoC at the end (%)', _cell(rec['soc_end_pct'], 1, 1),
                     _cell(report.get('soc_end'), 100, 1)))
        rows.append(('SoC change (%)', _cell(rec['soc_change_pct'], 1, 2),
                     _cell(report.get('soc_change_pct'), 1, 2)))
    if not rows:
        return ''
    body = ''.join(f'<tr><th scope="row">{escape(label)}</th><td>{a}</td><td>{b}</td></tr>'
                   for label, a, b in rows)
    return ('<table id="recorded"><caption>Recorded by the vehicle and '
            'predicted</caption><thead><tr><th></th><th>recorded</th><th>predicted</th></tr>'
            f'</thead><tbody>{body}</tbody></table>')


def render_route_html(report: Mapping[str, Any], profile: RouteProfile,
                      result: RunResult, fixes: RouteFixes | None = None) -> str:
    name = escape(str(report.get('trip')))
    rows = ''.join(f'<tr><th scope="row">{escape(label)}</th><td>{_cell(report.get(key), s, d)}'
                   '</td></tr>' for label, key, s, d in SUMMARY_ROWS)
    t_sim = result['time_s']
    speed_lines = [('followed by the rider model', t_sim, result['vehicle_speed_mps'] * 3.6)]
    if profile.recorded_speed_mps is not None:
        speed_lines.insert(0, ('recorded', profile.time_s, profile.recorded_speed_mps * 3.6))
    else:
        label = 'GPS speed' if profile.timed else 'cruise speed (no timestamps)'
        speed_lines.insert(0, (label, profile.time_s, profile.speed_mps * 3.6))
    notes = ''.join(f'<li>{escape(n)}</li>' for n in report.get('notes', []))
    body = [
        f'<h1>Route prediction: {name}</h1>',
        f'<p class="meta">source: {escape(str(report.get("source")))}; speed followed: '
        f'{escape(str(report.get("speed_source")))}; wind: {escape(str(report.get("wind")))}'
        '</p>',
        _modelled(report.get('vehicle')),
        '<table id="route-summary"><caption>Predicted ride</caption><tbody>' + rows +
        '</tbody></table>',
        _recorded(report),
        '<h2>Map</h2>', track_map('map', profile.lat_deg, profile.lon_deg),
        '<p class="meta">GPS track (1 Hz, jumps left out) in a local east\u2013north '
        'projection; circle: start, square: end.</p>',
        '<h2>Profiles</h2>',
        line_plot('plot-elevation', 'Elevation', 'altitude (m)',
                  [('GPS altitude, 1 Hz', profile.time_s, profile.altitude_raw_m),
                   ('smoothed (Table 2)', profile.time_s, profile.altitude_m)]),
        line_plot('plot-speed', 'Speed: recorded and followed', 'speed (km/h)', speed_lines),
        line_plot('plot-power', 'Predicted battery power (+ discharging)', 'battery power (W)',
                  [('predicted', t_sim, result['battery_power_w'])]),
    ]
    if fixes is not None and fixes.soc_pct is not None and fixes.time_s is not None:
        body.append(line_plot('plot-soc', 'State of charge: recorded and predicted', 'SoC (%)',
                              [('recorded by the vehicle', fixes.time_s, fixes.soc_pct),
                               ('predicted', t_sim, result['soc'] * 100.0)]))
    if notes:
        body.append(f'<h2>Notes</h2><ul id="notes">{notes}</ul>')
    body.append('<footer>dtwin_ros route report; self-contained page (no network).</footer>')
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">'
            f'<title>dtwin_ros route: {name}</title><style>{CSS}</style></head>\n<body>\n'
            + '\n'.join(body) + '\n</body></html>\n')


def profile_csv(profile: RouteProfile, result: RunResult) -> str:
    """route.csv: the 1 Hz profile and the predicted ride, one row per rider step."""
    t = result['time_s']
    columns = {
        'time_s': t,
        'distance_m': np.interp(t, profile.time_s, profile.distance_m),
        'altitude_m': np.interp(t, profile.time_s, profile.altitude_m),
        'grade_rad': np.interp(t, profile.time_s, profile.grade_rad),
        'headwind_mps': np.interp(t, profile.time_s, profile.headwind_mps),
        'target_speed_mps': np.interp(t, profile.time_s, profile.speed_mps),
        'vehicle_speed_mps': result['vehicle_speed_mps'],
        'battery_power_w': result['battery_power_w'],
        'soc': result['soc'],
    }
    lines = [','.join(columns)]
    lines += [','.join(f'{v:.6g}' for v in row) for row in zip(*columns.values(), strict=True)]
    return '\n'.join(lines) + '\n'

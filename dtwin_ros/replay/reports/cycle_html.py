"""OUT/report.html of `dtwin cycle`: one self-contained page (inline CSS and SVG, nothing fetched).

The summary (table#cycle-summary: distance, energy, Wh/km, range, SoC, trace following), what
was modelled (p#modelled: mass, pack), a banner when the trace was missed (p#missed), where the
energy went (table#breakdown, Wh), and the plots: speed against the trace (svg#plot-speed),
battery power (svg#plot-power), terminal voltage (svg#plot-voltage) and SoC (svg#plot-soc).
Inputs: the report dict of cli/cycle.py and the run's records.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from html import escape
from typing import Any

import numpy as np

from dtwin_ros.models.run import RunResult
from dtwin_ros.replay.reports.html_report import CSS
from dtwin_ros.replay.reports.svg import line_plot

BREAKDOWN_LABELS = {'aero_wh': 'aerodynamic drag', 'rolling_wh': 'rolling resistance',
                    'grade_wh': 'grade (potential energy)', 'friction_wh': 'motor friction',
                    'copper_wh': 'motor copper', 'inverter_wh': 'inverter',
                    'battery_loss_wh': 'battery I\u00b2R', 'regen_wh': 'regeneration recovered'}


def _cell(value: Any, digits: int, scale: float = 1.0) -> str:
    if not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
        return '\u2013'
    return f'{value * scale:,.{digits}f}'.replace('-', '\u2212')


def _rows(pairs: list[tuple[str, str]]) -> str:
    return ''.join(f'<tr><th scope="row">{escape(label)}</th><td>{cell}</td></tr>'
                   for label, cell in pairs)


def render_cycle_html(report: Mapping[str, Any], result: RunResult, trace_mps: np.ndarray,
                      rider_dt_s: float, modelled: str = '') -> str:
    name = escape(str(report.get('trip')))
    energy, trace, rng = report['energy'], report['trace'], report['range']
    summary = [('distance (km)', _cell(report.get('distance_km'), 2)),
               ('energy from the battery (Wh)', _cell(energy.get('predicted_wh'), 1)),
               ('consumption (Wh/km)', _cell(energy.get('predicted_wh_per_km'), 1)),
               ('range, usable-energy estimate (km)', _cell(rng.get('usable_estimate_km'), 0))]
    if rng.get('to_cutoff_km') is not None:
        summary.append(('range to the cut-off (km)', _cell(rng['to_cutoff_km'], 1)))
    summary += [('SoC at the start (%)', _cell(report['soc']['start'], 1, 100.0)),
                ('SoC at the end (%)', _cell(report['soc']['end'], 1, 100.0)),
                ('speed error, rms (km/h)', _cell(trace.get('rms_error_kmh'), 2)),
                ('speed error, max (km/h)', _cell(trace.get('max_error_kmh'), 2)),
                ('time outside \u00b12 km/h (s)', _cell(trace.get('time_outside_2kmh_s'), 0))]
    breakdown = report.get('breakdown') or {}
    parts = [(label, _cell(breakdown.get(key), 1)) for key, label in BREAKDOWN_LABELS.items()
             if key in breakdown]
    t = result['time_s']
    grid_s = rider_dt_s * np.arange(trace_mps.size)
    body = [f'<h1>Drive cycle: {name}</h1>',
            f'<p class="meta" id="modelled">{escape(modelled)}; {escape(str(report["engine"]))} '
            'engine</p>']
    if trace.get('missed'):
        body.append(f'<p class="banner" id="missed">Trace missed: '
                    f'{escape(str(trace.get("missed_reason")))}</p>')
    if not report.get('complete', True):
        body.append('<p class="banner" id="incomplete">Incomplete run: the cycle was not '
                    'ridden to its end.</p>')
    body += [
        '<table id="cycle-summary"><caption>Predicted ride</caption><tbody>' + _rows(summary)
        + '</tbody></table>',
    ]
    if parts:
        body.append('<table id="breakdown"><caption>Where the energy went (Wh)</caption><tbody>'
                    + _rows(parts) + '</tbody></table>')
    body += [
        '<h2>Profiles</h2>',
        line_plot('plot-speed', 'Speed: the trace and the twin (rider model)', 'speed (km/h)',
                  [('trace', grid_s, 3.6 * trace_mps),
                   ('twin', t, 3.6 * result['vehicle_speed_mps'])]),
        line_plot('plot-power', 'Battery power (+ discharging)', 'battery power (W)',
                  [('predicted', t, result['battery_power_w'])]),
        line_plot('plot-voltage', 'Terminal voltage', 'terminal voltage (V)',
                  [('predicted', t, result['battery_voltage_v'])]),
        line_plot('plot-soc', 'State of charge', 'SoC (%)',
                  [('predicted', t, 100.0 * result['soc'])]),
        '<footer>dtwin_ros cycle report; timeseries.csv and report.json hold the numbers; '
        'self-contained page (no network).</footer>',
    ]
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">'
            f'<title>dtwin_ros cycle: {name}</title><style>{CSS}</style></head>\n<body>\n'
            + '\n'.join(body) + '\n</body></html>\n')

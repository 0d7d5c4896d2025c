"""Write a replay's report: report.json, report.md (paper Tables 11-14 layout), a Figure 17-style
PNG, and the score tables as text for the terminal. outputs.mcap: `dtwin_ros.io.outputs`.

report.json is `validation.score_run`'s dict with NaN/inf written as null (strict JSON).
Everything covers the compared span only (`report['span']`, the PNG too); a short span's
note and an incomplete run's reason (`run_status`) follow the terminal tables and head
report.md. Power is in W everywhere (tables, PNG, report.html).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dtwin_ros.io.outputs import OutputsWriter
from dtwin_ros.models.breakdown import breakdown_rows
from dtwin_ros.models.run import RunResult
from dtwin_ros.replay.prepare import RPM_PER_RAD_S, PreparedTrip
from dtwin_ros.replay.scoring import SHORT_SPAN_S, BatteryOnly, compared_stop_s

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ['FIGURE_NAME', 'OutputsWriter', 'breakdown_markdown', 'breakdown_summary', 'jsonable',
           'notes', 'plot_trip', 'report_markdown', 'run_status', 'summary_table', 'tables',
           'trip_figure', 'write_report']

FIGURE_NAME = 'predicted_vs_measured.png'
Row = list[str]


def jsonable(value: Any) -> Any:
    """A copy with NaN/inf floats as None and numpy scalars as Python numbers."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _fmt(digits: int) -> Callable[[Any], str]:
    def fmt(value: Any) -> str:
        if value is None or (isinstance(value, float) and not math.isfinite(value)):
            return '-'
        return f'{value:,.{digits}f}'
    return fmt


def _get(report: dict[str, Any], path: str) -> Any:
    value: Any = report
    for key in path.split('.'):
        value = value.get(key) if isinstance(value, dict) else None
    return value


# (title, [(column header, report key path, digits)])
TABLES: tuple[tuple[str, tuple[tuple[str, str, int], ...]], ...] = (
    ('Battery model results (Table 11: battery model fed the measured current)', (
        ('MAE (V)', 'terminal_voltage.mae', 3), ('RMSE (V)', 'terminal_voltage.rmse', 3),
        ('Measured range (V)', 'terminal_voltage.range', 2),
        ('NRMSE', 'terminal_voltage.nrmse', 3), ('r', 'terminal_voltage.r', 4),
        ('Predicted change in SoC (%)', 'soc.predicted_change_pct', 1),
        ('Measured change in SoC (%)', 'soc.measured_change_pct', 1))),
    ('Energy consumption results (Table 12)', (
        ('Wh/km predicted', 'energy.predicted_wh_per_km', 2),
        ('Wh/km measured', 'energy.measured_wh_per_km', 2),
        ('Wh/km error', 'energy.error_wh_per_km', 2), ('Wh/km error (%)', 'energy.error_pct', 2),
        ('Total energy predicted (Wh)', 'energy.predicted_wh', 0),
        ('Total energy measured (Wh)', 'energy.measured_wh', 0))),
    ('Battery power results (Table 13)', (
        ('MAE (W)', 'battery_power.mae', 0), ('RMSE (W)', 'battery_power.rmse', 0),
        ('Measured range (W)', 'battery_power.range', 0), ('NRMSE', 'battery_power.nrmse', 3),
        ('r', 'battery_power.r', 4))),
    ('Motor speed results (Table 14)', (
        ('MAE (rpm)', 'motor_speed.mae', 0), ('RMSE (rpm)', 'motor_speed.rmse', 0),
        ('Measured range (rpm)', 'motor_speed.range', 0), ('NRMSE', 'motor_speed.nrmse', 4),
        ('r', 'motor_speed.r', 4))),
    ('Terminal voltage of the full twin (not in the paper)', (
        ('MAE (V)', 'terminal_voltage_twin.mae', 3), ('RMSE (V)', 'terminal_voltage_twin.rmse', 3),
        ('Measured range (V)', 'terminal_voltage_twin.range', 2),
        ('NRMSE', 'terminal_voltage_twin.nrmse', 3), ('r', 'terminal_voltage_twin.r', 4),
        ('Twin change in SoC (%)', 'soc.twin_change_pct', 1))),
)
SHORT_HEADERS = {  # terminal tables: narrower columns
    'Measured range (V)': 'Range (V)', 'Measured range (W)': 'Range (W)',
    'Measured range (rpm)': 'Range (rpm)', 'Predicted change in SoC (%)': 'dSoC pred %',
    'Measured change in SoC (%)': 'dSoC meas %', 'Twin change in SoC (%)': 'dSoC twin %',
    'Wh/km predicted': 'Wh/km pred', 'Wh/km measured': 'Wh/km meas', 'Wh/km error': 'Err Wh/km',
    'Wh/km error (%)': 'Err %', 'Total energy predicted (Wh)': 'Wh pred',
    'Total energy measured (Wh)': 'Wh meas',
}
SUMMARY_COLUMNS = (*TABLES[1][1], ('r power', 'battery_power.r', 4),
                   ('r speed', 'motor_speed.r', 4))


def _render(headers: Sequence[str], rows: Sequence[Row], markdown: bool) -> str:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]

    def line(cells: Sequence[str]) -> str:
        padded = [c.ljust(w) if i == 0 else c.rjust(w)
                  for i, (c, w) in enumerate(zip(cells, widths, strict=True))]
        return '| ' + ' | '.join(padded) + ' |' if markdown else '  '.join(padded)

    rule = ('|' + '|'.join(('-' * (w + 1) + ':') if i else ('-' * (w + 2))
                           for i, w in enumerate(widths)) + '|') if markdown else \
        '  '.join('-' * w for w in widths)
    return '\n'.join([line(headers), rule, *(line(r) for r in rows)])


def _headers(columns: Sequence[tuple[str, str, int]], markdown: bool) -> list[str]:
    return ['Trip', *(h if markdown else SHORT_HEADERS.get(h, h) for h, _, _ in columns)]


def _rows(reports: Sequence[dict[str, Any]], columns: Sequence[tuple[str, str, int]]) -> list[Row]:
    rows = []
    for report in reports:
        mark = '' if report.get('complete') else ' (incomplete)'
        rows.append([str(report.get('trip')) + mark,
                     *(_fmt(d)(_get(report, key)) for _, key, d in columns)])
    return rows


def run_status(report: dict[str, Any]) -> str | None:
    """Why a run is incomplete, in words (None when complete): interrupted by Ctrl-C, stopped
    by an error (its text names the node or file), or the engine stopped early."""
    if report.get('complete'):
        return None
    ran = f"after {_fmt(1)(report.get('compared_s'))} s of {_fmt(1)(report.get('duration_s'))} s"
    if report.get('aborted'):
        return f"run stopped by an error {ran}: {report['aborted']}"
    if report.get('interrupted'):
        return f'run interrupted by Ctrl-C {ran}'
    return f'the engine stopped early, {ran}'


def notes(reports: Sequence[dict[str, Any]]) -> list[str]:
    """'note:' lines for the terminal: an incomplete run's reason, a short compared span."""
    lines = []
    for report in reports:
        name = report.get('trip')
        status = run_status(report)
        if status is not None:
            lines.append(f'note: {name}: incomplete, {status}')
        span_note = _get(report, 'span.note')
        if span_note:
            lines.append(f'note: {name}: {span_note}')
    return lines


def tables(reports: Sequence[dict[str, Any]], markdown: bool = False) -> str:
    """The five score tables, one row per trip (Tables 11-14 layout, plus the twin's voltage);
    as text, followed by the `notes` lines."""
    parts = []
    for title, columns in TABLES:
        body = _render(_headers(columns, markdown), _rows(reports, columns), markdown)
        parts.append(f'### {title}\n\n{body}' if markdown else f'{title}\n{body}')
    if not markdown and notes(reports):
        parts.append('\n'.join(notes(reports)))
    return '\n\n'.join(parts) + '\n'


def summary_table(reports: Sequence[dict[str, Any]], markdown: bool = False) -> str:
    """Table 12's columns plus Pearson's r for battery power and motor speed, one row per trip."""
    table = _render(_headers(SUMMARY_COLUMNS, markdown), _rows(reports, SUMMARY_COLUMNS),
                    markdown) + '\n'
    return table if markdown or not notes(reports) else table + '\n'.join(notes(reports)) + '\n'


def breakdown_markdown(breakdown: dict[str, Any] | None) -> str:
    """The energy breakdown (models/breakdown.py) as a Markdown table; '' without one."""
    if not breakdown:
        return ''
    lines = ['| Where the energy went | Wh | % |', '|:--|--:|--:|']
    lines += [f'| {label} | {_fmt(1)(wh)} | {_fmt(1)(pct)} |'
              for label, wh, pct in breakdown_rows(breakdown)]
    return '\n'.join(lines) + '\n'


BREAKDOWN_COLUMNS = tuple((f'{t} (Wh)', f'breakdown.{t}_wh', 1) for t in (
    'aero', 'rolling', 'grade', 'friction', 'brake', 'copper', 'inverter', 'battery_loss', 'regen'))


def breakdown_summary(reports: Sequence[dict[str, Any]], markdown: bool = False) -> str:
    """One row per trip: where its energy went (the report's `breakdown`, Wh)."""
    return _render(_headers(BREAKDOWN_COLUMNS, True), _rows(reports, BREAKDOWN_COLUMNS),
                   markdown)


def _km(metres: Any) -> float | None:
    return metres / 1000.0 if isinstance(metres, int | float) else None


def report_markdown(report: dict[str, Any]) -> str:
    sim, dist = report.get('sim', {}), report.get('distance', {})
    soc = report.get('soc', {})
    reason = run_status(report)
    status = 'complete' if reason is None else f'INCOMPLETE: {reason}'
    energy = report.get('energy', {})
    span_note = _get(report, 'span.note')
    lines = [
        f"# Replay of {report.get('trip')}", '',
        f"**{_fmt(1)(energy.get('predicted_wh_per_km'))} Wh/km predicted, "
        f"{_fmt(1)(energy.get('measured_wh_per_km'))} Wh/km measured** "
        f"({_fmt(1)(energy.get('error_pct'))} %); energy {_fmt(1)(energy.get('predicted_wh'))} Wh"
        f" predicted, {_fmt(1)(energy.get('measured_wh'))} Wh measured, over "
        f"{_fmt(2)(_km(dist.get('measured_m')))} km and {_fmt(0)(report.get('compared_s'))} s",
        '', *([f'> **Note:** {span_note}.', ''] if span_note else []),
        f"- source: `{report.get('source')}`; engine: {report.get('engine')}; {status}",
        f"- compared {_fmt(1)(report.get('compared_s'))} s of {_fmt(1)(report.get('duration_s'))}"
        f" s; {sim.get('steps')} steps in {_fmt(2)(sim.get('wall_s'))} s wall "
        f"({_fmt(0)(sim.get('realtime_factor'))}x real time)",
        f"- distance: predicted {_fmt(0)(dist.get('predicted_m'))} m, measured "
        f"{_fmt(0)(dist.get('measured_m'))} m (GPS path; motor speed x r/N gives "
        f"{_fmt(0)(dist.get('measured_motor_m'))} m); Wh/km uses the measured distance for "
        f"both (Table 12); over its own distance the twin uses "
        f"{_fmt(2)(_get(report, 'energy.predicted_wh_per_km_twin_distance'))} Wh/km",
        f"- initial SoC {_fmt(3)(soc.get('initial_soc'))} from {soc.get('initial_soc_source')};"
        f" measured SoC change from {soc.get('measured_source')}",
        '', tables([report], markdown=True),
        *(['## Energy breakdown (twin, whole run)', '', breakdown_markdown(report['breakdown'])]
          if report.get('breakdown') else []),
        f'![predicted vs measured]({FIGURE_NAME})', '',
    ]
    return '\n'.join(lines)


def _window(t_s: np.ndarray, values: np.ndarray, stop_s: float
            ) -> tuple[np.ndarray, np.ndarray]:
    keep = np.asarray(t_s) <= stop_s + 1e-9
    return np.asarray(t_s)[keep], np.asarray(values)[keep]


def trip_figure(prepared: PreparedTrip, result: RunResult,
                battery_only: BatteryOnly | None = None) -> Figure:
    """Figure 17 style: terminal voltage, battery power (W) and motor speed, predicted vs
    measured over the compared span; legends above each panel, 5-8 ticks per axis."""
    from matplotlib.figure import Figure  # Agg canvas, no pyplot state
    from matplotlib.ticker import MaxNLocator

    m = prepared.measured
    t = result['time_s']
    stop_s = compared_stop_s(prepared, result)
    fig = Figure(figsize=(10, 8.6), layout='constrained')
    ax_v, ax_p, ax_n = fig.subplots(3, 1, sharex=True)
    ax_v.plot(*_window(m.battery_time_s, m.terminal_voltage_v, stop_s), color='k', lw=1.0,
              label='measured')
    if battery_only is not None:
        ax_v.plot(*_window(battery_only.time_s, battery_only.voltage_v, stop_s),
                  color='tab:blue', lw=1.0, label='battery model (measured current)')
    ax_v.plot(t, result['battery_voltage_v'], color='tab:orange', lw=0.8, ls='--',
              label='full twin')
    ax_v.set_ylabel('terminal voltage (V)')
    ax_p.plot(*_window(m.battery_time_s, m.battery_power_w, stop_s), color='k', lw=1.0,
              label='measured')
    ax_p.plot(t, result['battery_power_w'], color='tab:blue', lw=1.0, label='predicted')
    ax_p.set_ylabel('battery power (W)')
    ax_n.plot(*_window(m.motor_time_s, m.motor_speed_rpm, stop_s), color='k', lw=1.0,
              label='measured')
    ax_n.plot(t, result['motor_speed_rad_s'] * RPM_PER_RAD_S, color='tab:blue', lw=1.0,
              label='predicted')
    ax_n.set_ylabel('motor speed (rpm)')
    ax_n.set_xlabel('time (s)')
    ax_n.set_xlim(0.0, max(stop_s, 1e-3))
    for ax in (ax_v, ax_p, ax_n):
        ax.grid(alpha=0.3)
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_locator(MaxNLocator(nbins=7, steps=[1, 2, 2.5, 5, 10],
                                               min_n_ticks=5))
        ax.legend(loc='lower right', bbox_to_anchor=(1.0, 1.0), ncol=3, fontsize=8,
                  frameon=False, borderaxespad=0.2)
    ax_p.yaxis.set_major_formatter('{x:,.0f}')
    short = stop_s < SHORT_SPAN_S
    fig.suptitle(f'{prepared.name}: predicted vs measured ({result.engine} engine, '
                 f'{stop_s:.0f} s compared' + ('; a short span: the scores say little)'
                                               if short else ')'))
    return fig


def plot_trip(path: str | Path, prepared: PreparedTrip, result: RunResult,
              battery_only: BatteryOnly | None = None) -> Path:
    """Write `trip_figure` as a PNG."""
    path = Path(path)
    trip_figure(prepared, result, battery_only).savefig(path, dpi=110)
    return path


def write_report(out_dir: str | Path, report: dict[str, Any], prepared: PreparedTrip | None = None,
                 result: RunResult | None = None, battery_only: BatteryOnly | None = None
                 ) -> dict[str, Path]:
    """Write report.json, report.md and (with a result) the PNG into `out_dir`; returns paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {'json': out / 'report.json', 'md': out / 'report.md'}
    paths['json'].write_text(json.dumps(jsonable(report), indent=2, allow_nan=False) + '\n')
    paths['md'].write_text(report_markdown(report))
    if prepared is not None and result is not None and result.channels.shape[1] > 1:
        paths['png'] = plot_trip(out / FIGURE_NAME, prepared, result, battery_only)
    return paths

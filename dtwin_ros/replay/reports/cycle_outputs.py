"""`dtwin cycle` files besides report.json: timeseries.csv and cycle.png.

timeseries.csv: one row every 1 / TIMESERIES_HZ s of sim time (the run's records, thinned):
time_s, target_speed_kmh (the trace, linear between its samples), speed_kmh, battery_voltage_v,
battery_current_a (+ discharging), battery_power_w, soc, motor_speed_rpm, motor_torque_nm,
throttle, brake. cycle.png: bike speed against the trace (shortfalls beyond the missed-trace
threshold shaded), battery power, terminal voltage and SoC, each panel with its legend
(`cycle_figure`). Both are written whole to a .partial file, then renamed into place, so an
interrupt never leaves half a file.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.models.run import RPM_PER_RAD_S, RunResult

TIMESERIES_NAME = 'timeseries.csv'
FIGURE_NAME = 'cycle.png'
TIMESERIES_HZ = 10.0


def _replace(path: Path, write) -> Path:
    partial = path.with_name(path.name + '.partial')
    write(partial)
    os.replace(partial, path)
    return path


def target_kmh(result: RunResult, trace_mps: np.ndarray, rider_dt_s: float) -> np.ndarray:
    """The trace at each record's time, km/h."""
    grid_s = rider_dt_s * np.arange(trace_mps.size)
    return 3.6 * np.interp(result['time_s'], grid_s, trace_mps)


def write_timeseries(path: Path, result: RunResult, trace_mps: np.ndarray,
                     rider_dt_s: float) -> Path:
    t = result['time_s']
    period_s = float(t[1] - t[0]) if t.size > 1 else 1.0
    stride = max(1, int(round(1.0 / (TIMESERIES_HZ * period_s))))
    keep = slice(None, None, stride)
    columns = {
        'time_s': t,
        'target_speed_kmh': target_kmh(result, trace_mps, rider_dt_s),
        'speed_kmh': 3.6 * result['vehicle_speed_mps'],
        'battery_voltage_v': result['battery_voltage_v'],
        'battery_current_a': result['battery_current_a'],
        'battery_power_w': result['battery_power_w'],
        'soc': result['soc'],
        'motor_speed_rpm': result['motor_speed_rad_s'] * RPM_PER_RAD_S,
        'motor_torque_nm': result['motor_torque_nm'],
        'throttle': result['throttle'],
        'brake': result['brake'],
    }
    rows = zip(*(c[keep] for c in columns.values()), strict=True)
    text = ','.join(columns) + '\n' + ''.join(
        ','.join(f'{v:.7g}' for v in row) + '\n' for row in rows)
    return _replace(path, lambda p: p.write_text(text))


def plot_cycle(path: Path, name: str, result: RunResult, trace_mps: np.ndarray,
               rider_dt_s: float, miss_kmh: float, missed: bool) -> Path:
    """cycle.png (see the module docstring)."""
    fig = cycle_figure(name, result, trace_mps, rider_dt_s, miss_kmh, missed)
    return _replace(path, lambda p: fig.savefig(p, dpi=110, format='png'))


def cycle_figure(name: str, result: RunResult, trace_mps: np.ndarray, rider_dt_s: float,
                 miss_kmh: float, missed: bool) -> Any:
    """The matplotlib Figure of cycle.png: three panels sharing the time axis."""
    from matplotlib.figure import Figure  # Agg canvas, no pyplot state

    t = result['time_s']
    target = target_kmh(result, trace_mps, rider_dt_s)
    speed = 3.6 * result['vehicle_speed_mps']
    fig = Figure(figsize=(10, 8.6), layout='constrained')
    ax_s, ax_p, ax_v = fig.subplots(3, 1, sharex=True)
    ax_s.plot(t, target, color='k', lw=1.0, label='trace')
    ax_s.plot(t, speed, color='tab:blue', lw=1.0, label='twin (rider model)')
    ax_s.fill_between(t, speed, target, where=target - speed > miss_kmh, color='tab:red',
                      alpha=0.35, label=f'more than {miss_kmh:g} km/h slower')
    ax_s.set_ylabel('speed (km/h)')
    ax_p.plot(t, result['battery_power_w'], color='tab:blue', lw=0.8,
              label='battery power (+ discharging)')
    ax_p.set_ylabel('battery power (W)')
    ax_v.plot(t, result['battery_voltage_v'], color='tab:orange', lw=0.8,
              label='terminal voltage (left)')
    ax_v.set_ylabel('terminal voltage (V)')
    ax_soc = ax_v.twinx()
    ax_soc.plot(t, 100.0 * result['soc'], color='tab:green', lw=1.0, label='SoC (right)')
    ax_soc.set_ylabel('SoC (%)')
    ax_v.set_xlabel('time (s)')
    ax_v.set_xlim(0.0, max(float(t[-1]), 1e-3))
    for ax in (ax_s, ax_p, ax_v):
        ax.grid(alpha=0.3)
    ax_s.legend(loc='best', fontsize=8)
    ax_p.legend(loc='best', fontsize=8)
    lines = ax_v.get_lines() + ax_soc.get_lines()  # both axes of the panel in one legend
    ax_soc.legend(lines, [line.get_label() for line in lines], loc='lower left', fontsize=8)
    fig.suptitle(f'{name}: {result.engine} engine' + (' - TRACE MISSED' if missed else ''))
    return fig

"""Measured signals for a component run (paper Table 11): read, clean, score.

A CSV (or .csv.gz) with a header row; our column names, or theirs through `column_map`
(`--map THEIRS=OURS`, the reader of `dtwin import`, io/csv_import.py); a battery log's known
cycler names (Bitrode, Arbin) are recognised without a map (io/battery_columns.py):

| role | required | optional |
|---|---|---|
| battery | time_s (s), current_a (A, + = discharge), voltage_v (V) | soc (0-1), temperature_c |
| vehicle | time_s (s), speed_mps, speed_kmh or motor_rpm | grade_rad, headwind_mps, load_force_n |
| motor | time_s, speed_rpm, voltages (below) | i_d_a, i_q_a or i_a_a, i_b_a, i_c_a, torque_nm |

Motor voltages: v_d_v and v_q_v, or v_a_v, v_b_v, v_c_v with theta_e_rad or theta_m_rad.

`current_sign` says how the file counts current: 'discharge-positive' (ours), 'discharge-negative'
(most cyclers) or 'auto' (from the voltage response, the detector `characterise hppc` uses);
`current_scale`, `voltage_scale` convert units (mA: 0.001). Rows stay in file order: time must
not go backwards (DtwinError); repeated stamps keep the last row at that stamp (the latest
reading) and are counted in the notes.
NaN/blank cells in a used column are an error naming the column and the first time (blank soc
cells: not logged there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.io.battery_columns import to_paper_sign, with_vendor_names
from dtwin_ros.io.csv_import import read_csv_columns
from dtwin_ros.models import metrics

BATTERY_REQUIRED = ('time_s', 'current_a', 'voltage_v')
BATTERY_OPTIONAL = ('soc', 'temperature_c')
SPEED_COLUMNS = ('speed_mps', 'speed_kmh', 'motor_rpm')
VEHICLE_OPTIONAL = ('grade_rad', 'headwind_mps', 'load_force_n')
MOTOR_VOLTAGES = (('v_d_v', 'v_q_v'), ('v_a_v', 'v_b_v', 'v_c_v'))
MOTOR_ANGLES = ('theta_e_rad', 'theta_m_rad')
MOTOR_OPTIONAL = ('i_d_a', 'i_q_a', 'i_a_a', 'i_b_a', 'i_c_a', 'torque_nm')
SCORED = ('soc', 'temperature_c', 'load_force_n', *MOTOR_OPTIONAL)  # all-blank: not logged


@dataclass
class Measured:
    """Cleaned samples: `time_s` strictly increasing, every column the same length."""

    path: Path
    time_s: np.ndarray
    columns: dict[str, np.ndarray]
    notes: list[str] = field(default_factory=list)


def read_measured(path: str | Path, role: str, column_map: dict[str, str] | None = None, *,
                  current_sign: str = 'discharge-positive', current_scale: float = 1.0,
                  voltage_scale: float = 1.0, start_s: float | None = None,
                  duration_s: float | None = None) -> Measured:
    """The role's columns of a measured CSV, cleaned (module doc); `start_s`/`duration_s` cut
    a window (in the file's own time)."""
    path = Path(path)
    if role == 'battery':
        required, known = BATTERY_REQUIRED, BATTERY_REQUIRED + BATTERY_OPTIONAL
        column_map = with_vendor_names(column_map, known)
    elif role == 'motor':
        required = ('time_s', 'speed_rpm')
        known = (*required, *(c for group in MOTOR_VOLTAGES for c in group), *MOTOR_ANGLES,
                 *MOTOR_OPTIONAL)
    else:
        required, known = ('time_s',), ('time_s', *SPEED_COLUMNS, *VEHICLE_OPTIONAL)
    raw = read_csv_columns(path, column_map, required=required, known=known)
    if role == 'vehicle' and not any(c in raw for c in SPEED_COLUMNS):
        raise DtwinError(f'{path}: missing a speed column (one of {", ".join(SPEED_COLUMNS)}; '
                         f'rename with --map THEIRS=speed_kmh)')
    if role == 'motor':
        _motor_columns(path, raw)
    notes: list[str] = []
    t_s = raw.pop('time_s')
    _finite(path, 'time_s', t_s)
    steps = np.diff(t_s)
    if np.any(steps < 0):
        first = int(np.flatnonzero(steps < 0)[0])
        raise DtwinError(f'{path}: column time_s goes backwards at row {first + 3} '
                         f'({t_s[first]:.3f} -> {t_s[first + 1]:.3f} s)')
    keep = np.ones(t_s.size, dtype=bool)
    keep[:-1] = steps > 0  # of repeated stamps, the last row (the latest reading) is kept
    if not np.all(keep):
        first = int(np.flatnonzero(~keep)[0])
        notes.append(f'{int((~keep).sum())} repeated time stamp(s), the last row of each kept '
                     f'(first at t={t_s[first]:.3f} s, row {first + 2})')
    window = keep.copy()
    if start_s is not None:
        window &= t_s >= start_s
    if duration_s is not None:
        window &= t_s <= (t_s[window][0] if np.any(window) else 0.0) + duration_s
    if np.count_nonzero(window) < 2:
        raise DtwinError(f'{path}: fewer than 2 samples in the window')
    columns: dict[str, np.ndarray] = {}
    for name, values in raw.items():
        if name in SCORED and np.all(np.isnan(values[window])):
            continue  # not logged
        if name != 'soc':  # blank SoC cells = not logged at that sample (as dtwin import)
            _finite(path, name, values[window], t_s[window])
        columns[name] = values[window]
    if 'voltage_v' in columns:
        columns['voltage_v'] = columns['voltage_v'] * voltage_scale
        if np.any(columns['voltage_v'] <= 0):
            raise DtwinError(f'{path}: column voltage_v: values must be > 0 (unit: V, or '
                             '--voltage-unit mV)')
    if 'current_a' in columns:
        columns['current_a'], _, note = to_paper_sign(path, current_sign, columns['current_a']
                                                      * current_scale, columns['voltage_v'])
        if note:
            notes.append(note)
    time_s = t_s[window]
    periods = np.diff(time_s)
    notes.append(f'{time_s.size} samples over {time_s[-1] - time_s[0]:.1f} s, sample period '
                 f'{periods.min():.3g}-{periods.max():.3g} s (median {np.median(periods):.3g} s)')
    return Measured(path, time_s, columns, notes)


def _motor_columns(path: Path, raw: dict[str, np.ndarray]) -> None:
    """DtwinError unless the voltages come as v_d_v, v_q_v or as phase voltages with an angle."""
    dq, abc = MOTOR_VOLTAGES
    if all(c in raw for c in dq):
        return
    if all(c in raw for c in abc) and any(c in raw for c in MOTOR_ANGLES):
        return
    if all(c in raw for c in abc):
        raise DtwinError(f'{path}: phase voltages need the rotor angle: a theta_e_rad '
                         '(electrical) or theta_m_rad (shaft) column')
    raise DtwinError(f'{path}: missing the voltages: v_d_v and v_q_v, or v_a_v, v_b_v, v_c_v '
                     'with theta_e_rad (rename with --map THEIRS=v_d_v)')


def _finite(path: Path, name: str, values: np.ndarray, t_s: np.ndarray | None = None) -> None:
    bad = ~np.isfinite(values)
    if np.any(bad):
        first = int(np.flatnonzero(bad)[0])
        at = (f', first at t={t_s[first]:.3f} s' if t_s is not None
              else f', first at row {first + 2}')
        raise DtwinError(f'{path}: column {name}: {int(bad.sum())} blank, NaN or non-numeric '
                         f'value(s){at}')


def score(predicted: np.ndarray, measured: np.ndarray, unit_scale: float, unit: str
          ) -> dict[str, float]:
    """Table 11's columns in `unit` (predicted and measured on the same samples):
    mae, rmse, max (largest |error|), range (measured max - min), nrmse, r."""
    s = metrics.score(predicted, measured)
    err = np.abs(np.asarray(predicted) - np.asarray(measured))
    out = {f'mae_{unit}': s['mae'] * unit_scale, f'rmse_{unit}': s['rmse'] * unit_scale,
           f'max_{unit}': float(err.max()) * unit_scale, f'range_{unit}': s['range'] * unit_scale,
           'nrmse': s['nrmse'], 'r': s['r']}
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in out.items()}


def temperature_score(predicted_c: np.ndarray, measured_c: np.ndarray, current_a: np.ndarray,
                      rest_current_a: float) -> dict[str, float]:
    """Pack temperature scores, K: RMSE and largest |error| over every sample; the peak error
    (predicted peak - measured peak) over the samples from the first one that carries current
    (|I| > rest_current_a), so a log that starts warm from its charge is judged on its ride."""
    err = np.asarray(predicted_c) - np.asarray(measured_c)
    moving = np.flatnonzero(np.abs(current_a) > rest_current_a)
    first = int(moving[0]) if moving.size else 0
    return {'temperature_rmse_c': float(np.sqrt(np.mean(err ** 2))),
            'temperature_max_error_c': float(np.max(np.abs(err))),
            'temperature_peak_error_c': float(np.max(predicted_c[first:])
                                              - np.max(measured_c[first:])),
            'temperature_peak_measured_c': float(np.max(measured_c[first:])),
            'temperature_start_c': float(measured_c[0])}

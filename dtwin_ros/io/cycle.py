"""Speed-time drive cycles (WMTC, FASTSim CSVs): `read_cycle` and the rider-rate inputs
`cycle_drive` that `dtwin cycle` and the design studies ride.

CSV: a header row, then one sample a row at ~1 Hz; columns cycSecs,cycMps[,cycGrade] (FASTSim)
or time_s,speed_kmh|speed_mps[,grade]; grade as rise/run; '#' lines are comments.
Trace timing: cycle speed v[i] is the speed due at time t[i]. During rider period [t_j, t_j+1)
the rider aims at v[j+1], the speed due at the end of the period (a driver reads the trace ahead,
as on a chassis dynamometer), and the bike's speed at t_j+1 is scored against v[j+1].
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from dtwin_ros.csvfile import read_table
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.run import DriveInputs

TIME_COLUMNS = ('cycSecs', 'time_s')
SPEED_COLUMNS = {'cycMps': 1.0, 'speed_mps': 1.0, 'speed_kmh': 1.0 / 3.6}  # -> m/s
GRADE_COLUMNS = ('cycGrade', 'grade')  # rise/run


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise DtwinError(f'{where}: not a number: {text!r}') from None
    if not math.isfinite(value):
        raise DtwinError(f'{where}: NaN or infinite value')
    return value


def _rows(path: Path) -> list[list[str]]:
    table = read_table(path, header=False, what='cycle', delimiters=',')
    return table.rows


def is_cycle_csv(path: Path) -> bool:
    """True when the CSV's header names a cycle time and speed column (else: a route CSV)."""
    rows = _rows(path)
    header = {h.strip() for h in rows[0]} if rows else set()
    return bool(header & set(TIME_COLUMNS)) and bool(header & set(SPEED_COLUMNS))


def read_cycle(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time s, speed m/s, grade rise/run) of a cycle CSV; DtwinError names the column at fault."""
    rows = _rows(path)
    if len(rows) < 3:
        raise DtwinError(f'{path}: needs a header row and at least two samples')
    header = [h.strip() for h in rows[0]]

    def find(names: tuple[str, ...] | dict[str, float], what: str, required: bool) -> str | None:
        for name in names:
            if name in header:
                return name
        if required:
            raise DtwinError(f'{path}: missing {what} column (expected one of '
                             f'{", ".join(names)}; found {", ".join(header)})')
        return None

    time_col = find(TIME_COLUMNS, 'time', True)
    speed_col = find(SPEED_COLUMNS, 'speed', True)
    grade_col = find(GRADE_COLUMNS, 'grade', False)
    columns: dict[str, list[float]] = {c: [] for c in (time_col, speed_col, grade_col) if c}
    for number, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise DtwinError(f'{path}: line {number}: {len(row)} values for {len(header)} columns')
        for name in columns:
            columns[name].append(_number(row[header.index(name)].strip(),
                                         f'{path}: line {number}: column {name}'))
    time_s = np.array(columns[time_col])
    speed_mps = np.array(columns[speed_col]) * SPEED_COLUMNS[speed_col]
    grade = np.array(columns[grade_col]) if grade_col else np.zeros(time_s.size)
    if np.any(np.diff(time_s) <= 0):
        raise DtwinError(f'{path}: column {time_col}: time must increase strictly')
    if np.any(speed_mps < 0):
        raise DtwinError(f'{path}: column {speed_col}: negative speed')
    if grade_col and np.any(np.abs(grade) > math.tan(0.5)):
        raise DtwinError(f'{path}: column {grade_col}: grade beyond +-{math.tan(0.5):.2f} '
                         '(rise/run; percent? divide by 100)')
    return time_s, speed_mps, grade


def cycle_drive(time_s: np.ndarray, speed_mps: np.ndarray, grade: np.ndarray, rider_dt_s: float,
                initial_soc: float, name: str) -> tuple[DriveInputs, np.ndarray]:
    """(rider-rate inputs with the target speed, the trace on the rider grid, m/s): the rider
    aims at trace[j+1] during period j; grade (rise/run -> rad) in force at t_j; no wind."""
    grid_s = np.arange(time_s[0], time_s[-1] + 1e-9, rider_dt_s)
    if grid_s.size < 2:
        raise DtwinError(f'{name}: cycle shorter than one rider period ({rider_dt_s:g} s)')
    trace_mps = np.interp(grid_s, time_s, speed_mps)
    grade_rad = np.arctan(np.interp(grid_s, time_s, grade))
    n = grid_s.size - 1
    drive = DriveInputs(np.zeros(n), np.zeros(n), grade_rad[:-1], np.zeros(n), initial_soc,
                        name=name, target_speed_mps=trace_mps[1:])
    return drive, trace_mps

"""Read one battery-cycler export (CSV or .csv.gz) into time, current and voltage arrays.

Input: a delimited text file with a header row (vendor names, renamed through `column_map`
THEIRS -> OURS and the known vendor layouts below) or without one (then `columns` or a known
layout by column count). Output: `CyclerLog` with time_s (s, increasing, repeated stamps merged),
current_a (A, paper sign: positive while discharging), voltage_v (V), and the cycler's step
number and Ah counter where present. Units: --current-unit A|mA, --voltage-unit V|mV,
--time-unit s|ms|min|h; the current sign is taken from the voltage response unless given
(io/battery_columns.py, shared with `dtwin component battery`).
Why no PyProBE/cellpy/galvani here: see README "HPPC from real cyclers" (none reads Bitrode).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dtwin_ros.csvfile import check_map_targets, is_number, read_table
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.battery_columns import SIGNS, VENDOR_NAMES, to_paper_sign

OURS = ('time_s', 'current_a', 'voltage_v', 'step', 'capacity_ah')
REQUIRED = ('time_s', 'current_a', 'voltage_v')
# Headerless exports: the column layout a known cycler writes, by number of cells per row.
KNOWN_LAYOUTS = {
    16: ('Bitrode', ('Exclude', 'Time(s)', 'Cycle', 'Loop', 'Loop', 'Loop', 'Step',
                     'StepTime(s)', 'Current(A)', 'Voltage(V)', 'Power(W)', 'Capacity(Ah)',
                     'Energy(Wh)', 'Mode', 'Data', '')),
}
TIME_UNITS = {'s': 1.0, 'ms': 1e-3, 'min': 60.0, 'h': 3600.0}
CURRENT_UNITS = {'A': 1.0, 'mA': 1e-3}
VOLTAGE_UNITS = {'V': 1.0, 'mV': 1e-3}


@dataclass
class CyclerLog:
    source: str
    time_s: np.ndarray
    current_a: np.ndarray  # positive = discharge (paper sign)
    voltage_v: np.ndarray
    step: np.ndarray | None = None
    capacity_ah: np.ndarray | None = None  # the cycler's Ah counter, paper sign, as logged
    notes: list[str] = field(default_factory=list)


def _looks_like_header(cells: Sequence[str]) -> bool:
    filled = [c.strip() for c in cells if c.strip()]
    return sum(is_number(c) for c in filled) < len(filled) / 2


def _floats(path: Path, rows: list[list[str]], index: int, name: str, first_line: int
            ) -> np.ndarray:
    out = np.empty(len(rows))
    for n, row in enumerate(rows):
        cell = row[index].strip() if index < len(row) else ''
        try:
            out[n] = float(cell)
        except ValueError:
            raise DtwinError(f'{path}: line {first_line + n}: {name} {cell!r} is not a number'
                             ) from None
    if not np.all(np.isfinite(out)):
        n = int(np.flatnonzero(~np.isfinite(out))[0])
        raise DtwinError(f'{path}: line {first_line + n}: {name} is NaN or infinite')
    return out


def read_cycler_csv(path: str | Path, column_map: Mapping[str, str] | None = None,
                    columns: Sequence[str] | None = None, current_sign: str = 'auto',
                    time_unit: str = 's', current_unit: str = 'A', voltage_unit: str = 'V'
                    ) -> CyclerLog:
    """One cycler export as a CyclerLog; DtwinError (one line, naming file and column) else."""
    path = Path(path)
    column_map = dict(column_map or {})
    check_map_targets(column_map, OURS)
    for value, table, flag in ((time_unit, TIME_UNITS, '--time-unit'),
                               (current_unit, CURRENT_UNITS, '--current-unit'),
                               (voltage_unit, VOLTAGE_UNITS, '--voltage-unit'),
                               (current_sign, SIGNS, '--current-sign')):
        if value not in table:
            raise DtwinError(f'{flag} {value}: expected one of {", ".join(table)}')
    rows = read_table(path, header=False).rows
    notes: list[str] = []
    if columns:
        header, data, first_line = list(columns), rows, 1
        if _looks_like_header(rows[0]):
            data, first_line = rows[1:], 2
        notes.append(f'columns from --columns: {",".join(header)}')
    elif _looks_like_header(rows[0]):
        header, data, first_line = [c.strip() for c in rows[0]], rows[1:], 2
    else:
        layout = KNOWN_LAYOUTS.get(len(rows[0]))
        if layout is None:
            raise DtwinError(f'{path}: no header row and {len(rows[0])} columns match no known '
                             'layout; name them with --columns NAME,NAME,...')
        vendor, names = layout
        header, data, first_line = list(names), rows, 1
        notes.append(f'no header row: applied the {vendor} layout '
                     f'({",".join(n for n in names if n)}); --columns overrides')
    mapping = {**VENDOR_NAMES, **column_map}
    index: dict[str, int] = {}
    for i, name in enumerate(header):
        ours = mapping.get(name, name)
        if ours in OURS and ours not in index:
            index[ours] = i
    for name in REQUIRED:
        if name not in index:
            raise DtwinError(f'{path}: missing column {name!r} (header: {",".join(header)}); '
                             f'rename with --map THEIRS={name}')
    if len(data) < 2:
        raise DtwinError(f'{path}: needs at least 2 data rows, got {len(data)}')
    arrays = {name: _floats(path, data, i, name, first_line) for name, i in index.items()}
    t = arrays['time_s'] * TIME_UNITS[time_unit]
    i_a = arrays['current_a'] * CURRENT_UNITS[current_unit]
    v = arrays['voltage_v'] * VOLTAGE_UNITS[voltage_unit]
    step = arrays.get('step')
    cap = arrays.get('capacity_ah')
    if cap is not None:
        cap = cap * CURRENT_UNITS[current_unit]
    order = np.argsort(t, kind='stable')
    n_back = int(np.sum(np.diff(t) < 0))
    if n_back:
        notes.append(f'{n_back} out-of-order time stamps: rows sorted by time')
    keep = np.ones(len(t), bool)
    ts = t[order]
    keep[:-1] = np.diff(ts) > 0  # of a repeated stamp keep the last row
    if not np.all(keep):
        notes.append(f'{int(np.sum(~keep))} repeated time stamps: kept the last row of each')
    sel = order[keep]
    t, i_a, v = t[sel], i_a[sel], v[sel]
    step = step[sel] if step is not None else None
    cap = cap[sel] if cap is not None else None
    if len(t) < 2:
        raise DtwinError(f'{path}: fewer than 2 distinct time stamps')
    dt = np.diff(t)
    if np.ptp(dt) > 0.01 * np.median(dt):
        notes.append(f'uneven sampling: {dt.min():.3g}-{dt.max():.3g} s between samples '
                     '(fitted sample by sample, no resampling)')
    i_a, factor, note = to_paper_sign(path, current_sign, i_a, v)
    if note:
        notes.append(note)
    cap = cap * factor if cap is not None else None
    return CyclerLog(str(path), t, i_a, v, step, cap, notes)


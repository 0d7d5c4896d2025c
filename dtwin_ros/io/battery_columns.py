"""What a battery log's columns mean, for every reader of one (`dtwin component battery`,
`dtwin characterise hppc`): the known cycler header names and the current-sign detector.

- `VENDOR_NAMES`: known vendor header names -> ours (time_s s, current_a A, voltage_v V, step,
  capacity_ah A h), applied under any --map the user gives (`with_vendor_names`).
- `current_sign(where, current_a, voltage_v)`: 'discharge-positive' or 'discharge-negative'.
  Discharging lowers the terminal voltage (eq. 1), so the sign of dV/dI across the large current
  steps (|dI| > 0.3 max |I|) tells how the file counts current. `to_paper_sign` applies a sign
  given as one of SIGNS ('auto' detects it) and says what it did.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from dtwin_ros.errors import DtwinError

VENDOR_NAMES = {
    'Time(s)': 'time_s', 'Current(A)': 'current_a', 'Voltage(V)': 'voltage_v',
    'Step': 'step', 'Capacity(Ah)': 'capacity_ah',  # Bitrode
    'Test Time (s)': 'time_s', 'Current (A)': 'current_a', 'Voltage (V)': 'voltage_v',
    'Step Index': 'step',  # Arbin csv
}
SIGNS = ('auto', 'discharge-positive', 'discharge-negative')


def with_vendor_names(column_map: Mapping[str, str] | None, known: Sequence[str]
                      ) -> dict[str, str]:
    """The known vendor names whose column we read, then the user's map over them."""
    return {**{k: v for k, v in VENDOR_NAMES.items() if v in known}, **(column_map or {})}


def current_sign(where: object, current_a: np.ndarray, voltage_v: np.ndarray) -> str:
    """How the log counts current, from the voltage response at its current steps (module doc)."""
    di, dv = np.diff(current_a), np.diff(voltage_v)
    peak = float(np.max(np.abs(current_a)))
    big = np.abs(di) > 0.3 * peak
    if peak == 0.0 or not np.any(big):
        raise DtwinError(f'{where}: no current step to tell the current sign from; '
                         'pass --current-sign')
    slope = float(np.median(dv[big] / di[big]))
    return 'discharge-positive' if slope < 0 else 'discharge-negative'


def to_paper_sign(where: object, sign: str, current_a: np.ndarray, voltage_v: np.ndarray
                  ) -> tuple[np.ndarray, float, str | None]:
    """(current in the paper's sign, + = discharge; the factor applied, +-1; a note or None)."""
    if sign not in SIGNS:
        raise DtwinError(f'--current-sign {sign}: expected one of {", ".join(SIGNS)}')
    note = None
    if sign == 'auto':
        sign = current_sign(where, current_a, voltage_v)
        note = f'current sign from the voltage response: {sign}'
    factor = -1.0 if sign == 'discharge-negative' else 1.0
    return current_a * factor, factor, note

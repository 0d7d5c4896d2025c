"""Plausibility limits for trip data, shared by the bag reader/writer and the CSV importer.

Limits are keyed by the TripRecord field name (units in the name). They are wide on purpose:
they catch unit mix-ups (percent for a fraction, mV for V), sign errors and corrupt values, not
unusual riding.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dtwin_ros.errors import DtwinError

MOTOR_SPEED_NOISE_RAD_S = 2.0  # estimate: ~20 rpm of encoder noise around standstill

LIMITS: dict[str, tuple[float, float]] = {
    't_s': (-math.inf, math.inf),
    'lat_deg': (-90.0, 90.0),
    'lon_deg': (-180.0, 180.0),
    'alt_m': (-500.0, 9000.0),
    'throttle': (0.0, 1.0),  # fraction of full rotation
    'voltage_v': (0.0, 200.0),  # the 20S pack works at 63-84 V; beyond 200 V is a unit error
    'current_a': (-1000.0, 1000.0),
    'soc': (0.0, 1.0),  # fraction, NaN = not logged
    'speed_rad_s': (-MOTOR_SPEED_NOISE_RAD_S, 2000.0),  # the motorcycle does not reverse
    'speed_mps': (0.0, 75.0),  # wind speed; the wheel log's vehicle speed
    'distance_m': (-1.0, 1e7),  # trip distance from the ride's start, NaN = not logged
    'from_deg': (0.0, 360.0),  # wind direction, clockwise from north
}
NAN_ALLOWED = frozenset({'soc', 'distance_m'})

METADATA_NUMBERS: dict[str, tuple[float, float]] = {
    'gross_mass_kg': (1.0, 2000.0),
    'frontal_area_m2': (0.01, 10.0),
    'drag_coefficient': (0.01, 5.0),
    'rolling_resistance_coefficient': (0.0, 1.0),
    'air_density_kgpm3': (0.1, 5.0),
    'initial_soc': (0.0, 1.0),
}
METADATA_STRINGS = ('name', 'description')


def problems(
    name: str, values: np.ndarray, t_s: np.ndarray, limits: tuple[float, float] | None = None
) -> list[str]:
    """Human descriptions of the NaN and out-of-range values of one field (count, first time).

    `limits` overrides LIMITS[name] (the importer checks columns in their own units).
    """
    values = np.asarray(values, dtype=np.float64)
    t_s = np.asarray(t_s, dtype=np.float64)
    found: list[str] = []
    nan = ~np.isfinite(values)
    if name in NAN_ALLOWED:
        nan &= ~np.isnan(values)  # NaN means "not logged"; ±inf is still bad
    if np.any(nan):
        first = int(np.flatnonzero(nan)[0])
        found.append(f'{int(nan.sum())} NaN/missing value(s) (first at t={t_s[first]:.3f} s)')
    low, high = limits if limits is not None else LIMITS.get(name, (-math.inf, math.inf))
    with np.errstate(invalid='ignore'):
        out = np.isfinite(values) & ((values < low) | (values > high))
    if np.any(out):
        first = int(np.flatnonzero(out)[0])
        found.append(f'{int(out.sum())} value(s) outside [{low:g}, {high:g}] '
                     f'(first {values[first]:g} at t={t_s[first]:.3f} s)')
    return found


def check_values(where: str, name: str, values: np.ndarray, t_s: np.ndarray) -> None:
    """Raise DtwinError('<where> <name>: ...') if the field has NaN or out-of-range values."""
    found = problems(name, values, t_s)
    if found:
        raise DtwinError(f'{where} {name}: ' + '; '.join(found))


def check_metadata(metadata: Any, where: str) -> None:
    """Validate the trip metadata JSON object (keys of docs/ARCHITECTURE.md) where present."""
    if not isinstance(metadata, dict):
        raise DtwinError(f'{where}: expected a JSON object, got {type(metadata).__name__}')
    for key, (low, high) in METADATA_NUMBERS.items():
        if key not in metadata:
            continue
        value = metadata[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise DtwinError(f'{where}: {key} must be a number, got {value!r}')
        if not (math.isfinite(value) and low <= value <= high):
            raise DtwinError(f'{where}: {key} = {value!r} outside [{low:g}, {high:g}]')
    for key in METADATA_STRINGS:
        if key in metadata and not isinstance(metadata[key], str):
            raise DtwinError(f'{where}: {key} must be a string, got {metadata[key]!r}')
    if 'synthetic' in metadata and not isinstance(metadata['synthetic'], bool):
        raise DtwinError(f'{where}: synthetic must be true or false, got {metadata["synthetic"]!r}')

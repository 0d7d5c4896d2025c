"""Telemetry CSV -> trip bag (docs/ARCHITECTURE.md TRIP BAG FORMAT).

The CSV a telemetry logger exports, one row per sample (~50 Hz), header row first:

| column | unit | |
|---|---|---|
| time_s | s | strictly increasing (relative or Unix time) |
| lat_deg, lon_deg | deg | WGS84 |
| alt_m | m | GPS altitude |
| throttle | fraction 0-1 | |
| brake | 0 / 1 | 1 = electrical brake pressed (other levels: `brake_levels`) |
| battery_voltage_v | V | terminal voltage |
| battery_current_a | A | paper sign: positive while discharging |
| motor_rpm | rpm | mechanical motor speed |
| soc (optional) | fraction 0-1 | blank cells = not logged (kept as NaN, never filled) |
| wind_speed_mps, wind_from_deg (optional) | m/s, deg | a new wind report at each change |

Other loggers: `column_map` renames their columns ({'Vbat': 'battery_voltage_v'}), `scale`
multiplies ours after renaming ({'throttle': 0.01} for percent, {'battery_current_a': -1.0} for
the ROS sign). Missing (blank, non-numeric), out-of-range values and time gaps are reported per
column (count and first time) and rejected, unless `fill`: then NaN and gaps are interpolated
linearly in time, out-of-range throttle/SoC/speeds are clipped and other out-of-range values are
treated as missing. A non-increasing time column is always rejected. A column whose values look
like another unit (throttle or SoC in percent, voltage in mV, motor speed or current with the
other sign) is rejected even with `fill` (clipping would keep a wrong answer), and the message
names the --scale that converts it. An existing output bag is kept unless `overwrite` (--force).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.csvfile import check_map_targets, closest, looks_like_header, read_table
from dtwin_ros.errors import DtwinError
from dtwin_ros.io import checks
from dtwin_ros.io.bag import write_trip_bag
from dtwin_ros.io.map_hints import map_hint
from dtwin_ros.io.record import BatteryLog, GpsTrack, MotorLog, RiderLog, TripRecord, WindReports

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
REQUIRED_COLUMNS = ('time_s', 'lat_deg', 'lon_deg', 'alt_m', 'throttle', 'brake',
                    'battery_voltage_v', 'battery_current_a', 'motor_rpm')
OPTIONAL_COLUMNS = ('soc', 'wind_speed_mps', 'wind_from_deg')
COLUMNS = REQUIRED_COLUMNS + OPTIONAL_COLUMNS

# Column -> TripRecord field whose limits apply (checks.LIMITS), and unit factor to that field.
_FIELD = {'time_s': ('t_s', 1.0), 'lat_deg': ('lat_deg', 1.0), 'lon_deg': ('lon_deg', 1.0),
          'alt_m': ('alt_m', 1.0), 'throttle': ('throttle', 1.0),
          'battery_voltage_v': ('voltage_v', 1.0), 'battery_current_a': ('current_a', 1.0),
          'motor_rpm': ('speed_rad_s', RPM_PER_RAD_S), 'soc': ('soc', 1.0),
          'wind_speed_mps': ('speed_mps', 1.0), 'wind_from_deg': ('from_deg', 1.0)}
_CLIPPED = frozenset({'throttle', 'soc', 'motor_rpm', 'wind_speed_mps'})
_UNIT_HINTS = frozenset({'throttle', 'soc', 'battery_voltage_v', 'motor_rpm'})


def _limits(column: str) -> tuple[float, float]:
    field, factor = _FIELD[column]
    low, high = checks.LIMITS[field]
    return low * factor, high * factor


def unit_hint(name: str, values: np.ndarray) -> str | None:
    """'looks like percent: rerun with --scale NAME=0.01' (or milli-units, 0.001; the other
    sign, -1) when an out-of-range column fits its range after that factor, else None. A unit
    factor needs every finite value to fit and the largest beyond twice the range (a throttle
    glitch to 1.2 is no percent); the sign needs most values out of range and 99 % fitting."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return None
    low, high = _limits(name)

    def fits(scaled: np.ndarray) -> float:
        return float(np.mean((scaled >= low) & (scaled <= high)))

    for factor, what in ((0.01, 'percent'), (0.001, 'milli-units')):
        if fits(finite * factor) == 1.0 and fits(finite) <= 0.9 and \
                float(np.max(finite)) > 2.0 * high > 0.0:
            return f'looks like {what}: rerun with --scale {name}={factor:g}'
    if fits(-finite) > 0.99 and fits(finite) < 0.5:
        return f'looks like the other sign: rerun with --scale {name}=-1'
    return None


def _closest(name: str, known: Sequence[str] = COLUMNS) -> str:
    return closest(name, known)


def read_csv_columns(
    path: str | Path, column_map: Mapping[str, str] | None = None, *,
    required: Sequence[str] = REQUIRED_COLUMNS, known: Sequence[str] = COLUMNS,
) -> dict[str, np.ndarray]:
    """Our columns of a CSV (or .csv.gz) as float arrays (NaN for blank/non-numeric cells).

    `column_map` maps their header names to ours; `required` and `known` are our column names
    (default: the trip CSV's). Raises DtwinError naming the file, the first missing required
    column and the --map that would supply it. Unknown and repeated header names are ignored.
    """
    path = Path(path)
    column_map = dict(column_map or {})
    check_map_targets(column_map, known)
    table = read_table(path, header=True)
    assert table.header is not None
    header = [column_map.get(name, name) for name in table.header]
    missing = [name for name in required if name not in header]
    if missing:
        if not looks_like_header(table.header):
            raise DtwinError(f'{path}: no header row (the first row is numbers: '
                             f'{",".join(table.header[:4])}...); add a header row naming the '
                             f'columns, then --map THEIRS={missing[0]}')
        unmapped = [h for h in table.header if h not in column_map]
        raise DtwinError(f'{path}: missing required column {missing[0]!r}'
                         + (f' (and {", ".join(repr(m) for m in missing[1:])})'
                            if missing[1:] else '')
                         + f' (header: {", ".join(table.header)}); '
                         + map_hint(unmapped, missing))
    if len(table.rows) < 2:
        raise DtwinError(f'{path}: needs at least 2 data rows, got {len(table.rows)}')
    columns: dict[str, np.ndarray] = {}
    for index, name in enumerate(header):
        if name in known and name not in columns:
            columns[name] = table.column(index)
    return columns


def _nearest_fill(values: np.ndarray, bad: np.ndarray) -> np.ndarray:
    good = np.flatnonzero(~bad)
    index = np.arange(values.size)
    nearest = good[np.clip(np.searchsorted(good, index), 0, good.size - 1)]
    before = good[np.clip(np.searchsorted(good, index) - 1, 0, good.size - 1)]
    nearest = np.where(np.abs(before - index) <= np.abs(nearest - index), before, nearest)
    return np.where(bad, values[nearest], values)


def _check_time(path: Path, t_s: np.ndarray, fill: bool, notes: list[str]) -> np.ndarray:
    bad = ~np.isfinite(t_s)
    if np.all(bad):
        raise DtwinError(f'{path}: column time_s has no numeric values')
    if np.any(bad):
        if not fill:
            first = int(np.flatnonzero(bad)[0])
            raise DtwinError(f'{path}: column time_s: {int(bad.sum())} NaN/missing value(s) '
                             f'(first at row {first + 2}); rerun with --fill to interpolate')
        index = np.arange(t_s.size)
        t_s = np.interp(index, index[~bad], t_s[~bad])
        notes.append(f'time_s: interpolated {int(bad.sum())} missing value(s)')
    steps = np.diff(t_s)
    if np.any(steps <= 0):
        first = int(np.flatnonzero(steps <= 0)[0])
        raise DtwinError(f'{path}: column time_s: {int((steps <= 0).sum())} non-increasing '
                         f'step(s) (first at row {first + 3}, t={t_s[first + 1]:.3f} s)')
    return t_s


def _fill_gaps(t_s: np.ndarray, columns: dict[str, np.ndarray], max_gap_s: float
               ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Insert samples at the median period into gaps longer than max_gap_s (interpolated)."""
    period_s = float(np.median(np.diff(t_s)))
    pieces = [t_s]
    for k in np.flatnonzero(np.diff(t_s) > max_gap_s):
        pieces.append(np.arange(t_s[k] + period_s, t_s[k + 1] - 0.5 * period_s, period_s))
    new_t = np.unique(np.concatenate(pieces))
    filled = {}
    for name, values in columns.items():
        if name == 'brake':  # a level, not a quantity: hold the previous sample
            filled[name] = values[np.clip(np.searchsorted(t_s, new_t, 'right') - 1, 0, None)]
        else:
            filled[name] = np.interp(new_t, t_s, values)
    return new_t, filled


def trip_from_columns(
    path: str | Path,
    columns: dict[str, np.ndarray],
    *,
    fill: bool = False,
    scale: Mapping[str, float] | None = None,
    max_gap_s: float = 1.0,
    brake_levels: tuple[float, float] = (0.0, 1.0),
    wind: tuple[float, float] | None = None,
    metadata: Mapping[str, Any] | None = None,
    start_unix_s: float = 0.0,
    notes: list[str] | None = None,
) -> TripRecord:
    """Check (and with `fill`, repair) CSV columns and build a TripRecord; see module doc.

    `wind` = (speed m/s, from deg) gives one report at t = 0 (overrides wind columns).
    What was filled is appended to `notes`.
    """
    path = Path(path)
    notes = notes if notes is not None else []
    columns = {k: np.array(v, dtype=np.float64) for k, v in columns.items()}
    for name, factor in (scale or {}).items():
        if name not in columns or name == 'time_s':
            raise DtwinError(f'--scale {name}: not a data column of {path}{_closest(name)}')
        columns[name] = columns[name] * factor
    if ('wind_speed_mps' in columns) != ('wind_from_deg' in columns):
        missing = 'wind_from_deg' if 'wind_speed_mps' in columns else 'wind_speed_mps'
        raise DtwinError(f'{path}: wind columns come in pairs: missing column {missing!r}')
    if 'soc' in columns and np.all(np.isnan(columns['soc'])):
        del columns['soc']  # not logged
    if wind is not None:
        columns.pop('wind_speed_mps', None)
        columns.pop('wind_from_deg', None)
    t_s = _check_time(path, columns.pop('time_s'), fill, notes)
    released, pressed = brake_levels
    n_rows = t_s.size
    report: list[str] = []
    units: list[str] = []  # columns in another unit: --scale, never --fill
    for name, values in columns.items():
        if name == 'brake':
            bad = ~(np.isclose(values, released) | np.isclose(values, pressed))
            found = []
            if np.any(bad):
                first_s = t_s[np.flatnonzero(bad)[0]] - t_s[0]
                found = [f'{int(bad.sum())} value(s) not {released:g} or {pressed:g} '
                         f'(first at t={first_s:.3f} s)']
        else:
            low, high = _limits(name)
            found = checks.problems(name, values, t_s - t_s[0], (low, high))
            with np.errstate(invalid='ignore'):
                bad = ~np.isfinite(values) | (values < low) | (values > high)
            if name == 'soc':
                bad &= ~np.isnan(values)  # a blank SoC cell = not logged: kept as NaN
        if not found:
            continue
        hint = unit_hint(name, values) if name in _UNIT_HINTS else None
        if hint is not None:
            units.append(f'{name}: ' + '; '.join(found) + f' ({hint})')
            continue
        report.append(f'{name}: ' + '; '.join(found))
        if fill:
            if np.all(bad):
                raise DtwinError(f'{path}: column {name}: no valid value to fill from')
            if name in _CLIPPED:
                values = np.clip(values, *_limits(name))
                bad = np.isnan(values) if name != 'soc' else np.zeros(n_rows, dtype=bool)
            if name == 'brake':
                values = _nearest_fill(values, bad)
            elif np.any(bad):
                values = np.interp(t_s, t_s[~bad], values[~bad])
            columns[name] = values
    gaps = np.flatnonzero(np.diff(t_s) > max_gap_s)
    if gaps.size:
        report.append(f'time_s: {gaps.size} gap(s) > {max_gap_s:g} s '
                      f'(first at t={t_s[gaps[0]] - t_s[0]:.3f} s)')
        if fill:
            t_s, columns = _fill_gaps(t_s, columns, max_gap_s)
    if units:
        raise DtwinError(f'{path}: values in another unit (--fill would clip them): '
                         + ' | '.join(units + report))
    if report and not fill:
        raise DtwinError(f'{path}: bad values, rerun with --fill to interpolate/clip: '
                         + ' | '.join(report))
    notes.extend(f'filled {item}' for item in report)

    t_rel_s = t_s - t_s[0]
    n = t_rel_s.size
    soc = columns.get('soc', np.full(n, np.nan))
    if wind is not None:
        wind_reports = WindReports([0.0], [wind[0]], [wind[1]])
    elif 'wind_speed_mps' in columns:
        pairs = np.column_stack([columns['wind_speed_mps'], columns['wind_from_deg']])
        change = np.ones(n, dtype=bool)
        change[1:] = np.any(pairs[1:] != pairs[:-1], axis=1)
        wind_reports = WindReports(t_rel_s[change], pairs[change, 0], pairs[change, 1])
    else:
        wind_reports = WindReports()
    meta: dict[str, Any] = {'name': path.stem, 'synthetic': False}
    if np.isfinite(soc[0]):
        meta['initial_soc'] = float(soc[0])
    meta.update(metadata or {})
    checks.check_metadata(meta, f'{path}: metadata')
    return TripRecord(
        gps=GpsTrack(t_rel_s, columns['lat_deg'], columns['lon_deg'], columns['alt_m']),
        rider=RiderLog(t_rel_s, columns['throttle'], np.isclose(columns['brake'], pressed)),
        battery=BatteryLog(t_rel_s, columns['battery_voltage_v'], columns['battery_current_a'],
                           soc),
        motor=MotorLog(t_rel_s, columns['motor_rpm'] / RPM_PER_RAD_S),
        wind=wind_reports,
        metadata=meta,
        start_time_ns=int(round((start_unix_s + float(t_s[0])) * 1e9)),
    )


def import_csv(
    csv_path: str | Path,
    out_path: str | Path,
    column_map: Mapping[str, str] | None = None,
    overwrite: bool = False,
    compress: bool = True,
    **options: Any,
) -> TripRecord:
    """Read a telemetry CSV, check/fill it (options of `trip_from_columns`), write a trip bag."""
    if Path(out_path).exists() and not overwrite:
        raise DtwinError(f'{out_path}: exists already; rerun with --force to replace it')
    columns = read_csv_columns(csv_path, column_map)
    trip = trip_from_columns(csv_path, columns, **options)
    write_trip_bag(out_path, trip, compress=compress, overwrite=overwrite)
    return trip

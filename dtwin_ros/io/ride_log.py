"""Any light electric vehicle's ride log -> `RideLog` (speed, pack voltage and current, ...).

`read_ride_log(path, column_map=None, ride=None, all_rides=False, topic_map=None, scale=None)`
reads one log and returns the ride it holds as a `RideLog` (or a list of all rides with
`all_rides=True`). Formats (`RideLog.format`):

- 'wheellog': WheelLog / EUC World CSV (`date,time` or `datetime`, `speed` km/h, `voltage` V,
  `current` A (+ = discharging), `power` W, `battery_level` %, `distance` m (trip),
  `system_temp` degC, `latitude,longitude,gps_alt` where logged).
- 'vesc': VESC Tool realtime CSV (`;`-separated: `ms_today` ms since local midnight,
  `input_voltage` V, `current_in` A battery side (+ = discharging; `current_in_setup` = all
  VESCs when `num_vescs` > 1), `speed_meters_per_sec`, `tacho_abs_meters` m, `battery_level`
  (fraction or %), `temp_mos_max` degC, `gnss_lat,gnss_lon,gnss_alt` (0 = no fix)).
- 'mapped': any other CSV, with `column_map` THEIRS -> OURS, OURS one of `MAPPABLE`
  (time_s in s, or an ISO date-time text column; speed_mps or speed_kmh; pack_voltage_v;
  pack_current_a (+ = discharging; `scale={'pack_current_a': -1}` flips a logger's sign);
  optional power_w, soc (fraction; % detected), distance_m, temperature_c, lat_deg, lon_deg,
  alt_m). `scale` multiplies OUR columns after renaming (any format).
- 'rosbag2': a rosbag2 directory, .mcap or .db3 of the vehicle's own topics, with
  `topic_map` THEIR_TOPIC -> 'battery' (sensor_msgs/BatteryState, ROS sign: current < 0
  discharging, converted here), 'speed' (nav_msgs/Odometry or geometry_msgs/TwistStamped:
  speed = |linear x, y|), 'gps' (sensor_msgs/NavSatFix). Samples at the battery stamps (header
  stamp, log time where it is zero); speed and GPS are interpolated onto them (see ride_bag.py).

Cleaning, in this order, each counted in `RideLog.dropped` (reason -> rows; a reason appears only
when it dropped rows): 'junk' (rows whose time, speed, voltage or current is blank or not a
number, e.g. trailing garbage), 'repeated' (a row identical to the row before), 'clock_back'
(a stamp not later than the latest kept one), 'zero_voltage' (pack voltage <= 0: the logger had
no data), then the log is split into rides at every gap longer than `max_gap_s` (60 s) and
'idle_edges' (speed < 0.1 m/s and |current| < 0.5 A at a ride's start and end) are trimmed;
rides shorter than 10 s are 'short_ride'; rows of the rides not returned are 'other_rides'.
The ride returned is the longest (by duration), or the `ride`-th (1-based, in time order).
Nothing here raises for a quirk; `DtwinError` (one line, naming the file and the column or
topic) is raised only when no ride is left, a required column/topic is missing, `ride` is out
of range, or the file cannot be read.

RideLog arrays are float64 of one length n, in time order, strictly increasing `t_s` (s since
the ride's first kept sample; `start_unix_s` = that sample's absolute time, seconds since the
Unix epoch in the log's own clock; for VESC logs: since that day's local midnight). Optional
signals are None when the log has none; inside an array NaN = not logged at that sample.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dtwin_ros.csvfile import CsvTable, check_map_targets, read_table, to_float
from dtwin_ros.errors import DtwinError

MAPPABLE = ('time_s', 'speed_mps', 'speed_kmh', 'pack_voltage_v', 'pack_current_a', 'power_w',
            'soc', 'distance_m', 'temperature_c', 'lat_deg', 'lon_deg', 'alt_m')
REQUIRED = ('time_s', 'speed_mps', 'pack_voltage_v', 'pack_current_a')
OPTIONAL = ('power_w', 'soc', 'distance_m', 'temperature_c', 'lat_deg', 'lon_deg', 'alt_m')
MAX_GAP_S = 60.0
MIN_RIDE_S = 10.0
IDLE_SPEED_MPS = 0.1
IDLE_CURRENT_A = 0.5
BAG_SUFFIXES = ('.mcap', '.db3')

# format -> (their column -> (ours, factor to our unit)); the first of several theirs wins.
WHEELLOG = {'speed': ('speed_mps', 1 / 3.6), 'voltage': ('pack_voltage_v', 1.0),
            'current': ('pack_current_a', 1.0), 'power': ('power_w', 1.0),
            'battery_level': ('soc', 0.01), 'distance': ('distance_m', 1.0),
            'system_temp': ('temperature_c', 1.0), 'latitude': ('lat_deg', 1.0),
            'longitude': ('lon_deg', 1.0), 'gps_alt': ('alt_m', 1.0)}
VESC = {'ms_today': ('time_s', 1e-3), 'input_voltage': ('pack_voltage_v', 1.0),
        'current_in': ('pack_current_a', 1.0), 'speed_meters_per_sec': ('speed_mps', 1.0),
        'tacho_abs_meters': ('distance_m', 1.0), 'battery_level': ('soc', 1.0),
        'temp_mos_max': ('temperature_c', 1.0), 'gnss_lat': ('lat_deg', 1.0),
        'gnss_lon': ('lon_deg', 1.0), 'gnss_alt': ('alt_m', 1.0)}


@dataclass
class RideLog:
    """One ride: what the log had, in SI units and the paper's current sign (module doc)."""

    source: str
    format: str  # 'wheellog' | 'vesc' | 'mapped' | 'rosbag2'
    t_s: np.ndarray
    speed_mps: np.ndarray
    pack_voltage_v: np.ndarray
    pack_current_a: np.ndarray  # + = discharging
    power_w: np.ndarray | None = None  # as logged (+ = discharging)
    soc: np.ndarray | None = None  # fraction 0-1
    distance_m: np.ndarray | None = None  # trip distance since the ride's first sample
    temperature_c: np.ndarray | None = None
    lat_deg: np.ndarray | None = None
    lon_deg: np.ndarray | None = None
    alt_m: np.ndarray | None = None
    start_unix_s: float = 0.0
    ride: int = 1  # 1-based index among `n_rides`
    n_rides: int = 1
    rows_read: int = 0  # data rows (or battery messages) in the file
    dropped: dict[str, int] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) if self.t_s.size else 0.0

    @property
    def period_s(self) -> float:
        """Median sample period."""
        return float(np.median(np.diff(self.t_s))) if self.t_s.size > 1 else 0.0

    def summary(self) -> str:
        """One line: format, ride k/n, samples, duration, dropped rows and why."""
        dropped = ', '.join(f'{n} {why}' for why, n in self.dropped.items()) or 'none'
        return (f'{self.source}: {self.format} log, ride {self.ride}/{self.n_rides}, '
                f'{self.t_s.size} samples over {self.duration_s:.0f} s '
                f'({self.rows_read} rows read; dropped: {dropped})')


def _parse_times(path: Path, text: list[str]) -> np.ndarray:
    """ISO date-time strings -> Unix seconds (NaN where a cell is no date-time)."""
    try:
        stamps = np.array(text, dtype='datetime64[us]')
        return stamps.astype(np.int64) / 1e6
    except ValueError:
        out = np.full(len(text), np.nan)
        for i, cell in enumerate(text):
            try:
                out[i] = np.datetime64(cell, 'us').astype(np.int64) / 1e6
            except ValueError:
                pass
        return out


def _wheellog_time(table: CsvTable) -> np.ndarray:
    stamp = table.index('datetime')
    if stamp is not None:
        text = [c.replace(' ', 'T', 1) for c in table.cells(stamp)]
    else:
        date, time = table.cells(table.index('date') or 0), table.cells(table.index('time') or 0)
        text = [f'{d}T{t}' for d, t in zip(date, time, strict=True)]
    return _parse_times(table.path, text)


def detect_format(table: CsvTable) -> str:
    """'wheellog', 'vesc' or 'mapped' from the header."""
    names = set(table.header or ())
    if {'ms_today', 'input_voltage', 'current_in'} <= names:
        return 'vesc'
    if {'speed', 'voltage', 'current'} <= names and (
            {'date', 'time'} <= names or 'datetime' in names):
        return 'wheellog'
    return 'mapped'


def _columns(table: CsvTable, fmt: str, column_map: Mapping[str, str]
             ) -> dict[str, np.ndarray]:
    """Our columns (MAPPABLE names, our units) of a CSV of format `fmt`."""
    known = {'wheellog': WHEELLOG, 'vesc': VESC}.get(fmt, {})
    plan: dict[str, tuple[str, float]] = {name: spec for name, spec in known.items()}
    for theirs, ours in column_map.items():
        plan[theirs] = ('speed_mps', 1 / 3.6) if ours == 'speed_kmh' else (ours, 1.0)
    if fmt == 'vesc' and 'current_in_setup' in (table.header or ()):
        n_vesc = table.index('num_vescs')
        if n_vesc is not None and np.nanmax(table.column(n_vesc), initial=1.0) > 1:
            plan.pop('current_in', None)
            plan['current_in_setup'] = ('pack_current_a', 1.0)
    out: dict[str, np.ndarray] = {}
    for theirs, (ours, factor) in plan.items():
        position = table.index(theirs)
        if position is None or ours in out:
            continue
        if ours == 'time_s':
            values = table.column(position)
            if np.all(np.isnan(values)):  # an ISO date-time column
                values = _parse_times(table.path, table.cells(position))
            out[ours] = values * factor
        else:
            out[ours] = table.column(position) * factor
    if fmt == 'wheellog':
        out['time_s'] = _wheellog_time(table)
    if fmt == 'vesc' and 'time_s' in out:  # ms_today wraps at midnight
        t = out['time_s']
        wraps = np.concatenate([[0.0], np.cumsum(np.diff(t) < -43200.0)])
        out['time_s'] = t + 86400.0 * wraps
        for name in ('lat_deg', 'lon_deg'):  # 0 = no fix
            if name in out:
                out[name] = np.where(out[name] == 0.0, np.nan, out[name])
    return out


def _missing_message(path: Path, fmt: str, header: list[str] | None, missing: list[str]) -> str:
    from dtwin_ros.io.map_hints import map_hint  # noqa: PLC0415 (only on failure)
    cols = ', '.join(header or ()) or '(no header row)'
    if fmt == 'mapped':
        return (f'{path}: not a WheelLog/EUC World or VESC Tool log and no --map for '
                f'{", ".join(missing)}; {map_hint(header or [], missing)}')
    return f'{path}: {fmt} log without column(s) for {", ".join(missing)} (columns: {cols})'


def _drop(keep: np.ndarray, bad: np.ndarray, reason: str, dropped: dict[str, int]) -> None:
    hit = keep & bad
    if np.any(hit):
        dropped[reason] = dropped.get(reason, 0) + int(hit.sum())
        keep &= ~bad


def clean_and_split(source: str, fmt: str, cols: dict[str, np.ndarray], *,
                    max_gap_s: float = MAX_GAP_S) -> tuple[list[RideLog], dict[str, int]]:
    """The rides of a log's columns (MAPPABLE names, our units), cleaned as the module doc
    says; returns (rides, rows dropped before splitting by reason)."""
    n = cols['time_s'].size
    dropped: dict[str, int] = {}
    keep = np.ones(n, dtype=bool)
    required = np.column_stack([cols[name] for name in REQUIRED])
    _drop(keep, ~np.all(np.isfinite(required), axis=1), 'junk', dropped)
    every = np.column_stack([cols[name] for name in cols])
    same = np.zeros(n, dtype=bool)
    same[1:] = np.all((every[1:] == every[:-1]) | (np.isnan(every[1:]) & np.isnan(every[:-1])),
                      axis=1)
    _drop(keep, same, 'repeated', dropped)
    t = cols['time_s']
    latest = np.maximum.accumulate(np.where(keep, t, -np.inf))
    back = np.zeros(n, dtype=bool)
    back[1:] = keep[1:] & (t[1:] <= latest[:-1])
    _drop(keep, back, 'clock_back', dropped)
    _drop(keep, cols['pack_voltage_v'] <= 0.0, 'zero_voltage', dropped)
    index = np.flatnonzero(keep)
    if index.size == 0:
        return [], dropped
    breaks = np.flatnonzero(np.diff(t[index]) > max_gap_s) + 1
    rides: list[RideLog] = []
    idle = (np.abs(cols['speed_mps']) < IDLE_SPEED_MPS) & \
        (np.abs(cols['pack_current_a']) < IDLE_CURRENT_A)
    for piece in np.split(index, breaks):
        busy = np.flatnonzero(~idle[piece])
        trimmed = piece[busy[0]:busy[-1] + 1] if busy.size else piece[:0]
        edge = piece.size - trimmed.size
        ride_dropped = {'idle_edges': edge} if edge else {}
        if trimmed.size < 2 or t[trimmed[-1]] - t[trimmed[0]] < MIN_RIDE_S:
            dropped['short_ride'] = dropped.get('short_ride', 0) + trimmed.size
            if edge:
                dropped['idle_edges'] = dropped.get('idle_edges', 0) + edge
            continue
        rides.append(_ride(source, fmt, cols, trimmed, ride_dropped))
    return rides, dropped


def _ride(source: str, fmt: str, cols: dict[str, np.ndarray], rows: np.ndarray,
          dropped: dict[str, int]) -> RideLog:
    t = cols['time_s'][rows]
    optional: dict[str, np.ndarray | None] = {}
    for name in OPTIONAL:
        values = cols.get(name)
        if values is None or np.all(np.isnan(values[rows])):
            optional[name] = None
            continue
        values = values[rows].astype(np.float64)
        if name == 'soc' and np.nanmax(values) > 1.5:
            values = values * 0.01  # percent
        if name == 'distance_m':
            values = values - values[np.flatnonzero(np.isfinite(values))[0]]
        optional[name] = values
    return RideLog(source=source, format=fmt, t_s=t - t[0],
                   speed_mps=np.abs(cols['speed_mps'][rows]).astype(np.float64),
                   pack_voltage_v=cols['pack_voltage_v'][rows].astype(np.float64),
                   pack_current_a=cols['pack_current_a'][rows].astype(np.float64),
                   start_unix_s=float(t[0]), dropped=dict(dropped), **optional)


def pick_rides(source: str, rides: list[RideLog], dropped: dict[str, int], rows_read: int,
               ride: int | None, all_rides: bool) -> RideLog | list[RideLog]:
    """The ride(s) asked for, numbered, with the file's drop counts merged into each."""
    if not rides:
        why = ', '.join(f'{n} {r}' for r, n in dropped.items()) or 'no rows'
        raise DtwinError(f'{source}: no ride left after cleaning ({rows_read} rows; dropped: '
                         f'{why})')
    for k, item in enumerate(rides, start=1):
        item.ride, item.n_rides, item.rows_read = k, len(rides), rows_read
        for reason, count in dropped.items():
            item.dropped[reason] = item.dropped.get(reason, 0) + count
    if all_rides:
        return rides
    if ride is None:
        chosen = max(rides, key=lambda r: r.duration_s)
    elif 1 <= ride <= len(rides):
        chosen = rides[ride - 1]
    else:
        raise DtwinError(f'{source}: --ride {ride}: the log holds {len(rides)} ride(s) '
                         f'(1..{len(rides)})')
    others = sum(r.t_s.size + r.dropped.get('idle_edges', 0) for r in rides if r is not chosen)
    if others:
        chosen.dropped['other_rides'] = others
    return chosen


def read_ride_log(
    path: str | Path,
    column_map: Mapping[str, str] | None = None,
    ride: int | None = None,
    all_rides: bool = False,
    *,
    topic_map: Mapping[str, str] | None = None,
    scale: Mapping[str, float] | None = None,
    max_gap_s: float = MAX_GAP_S,
) -> RideLog | list[RideLog]:
    """Read a ride log (format, cleaning and units: module doc).

    Returns the longest ride, the `ride`-th (1-based) with `ride=K`, or every ride in time
    order (a list) with `all_rides=True`. DtwinError (one line) when nothing usable is left.
    """
    path = Path(path)
    if path.is_dir() or path.suffix in BAG_SUFFIXES:
        from dtwin_ros.io.ride_bag import read_bag_columns  # noqa: PLC0415 (rosbags: bags only)
        cols, rows_read = read_bag_columns(path, dict(topic_map or {}))
        fmt = 'rosbag2'
    else:
        column_map = dict(column_map or {})
        check_map_targets(column_map, MAPPABLE)
        table = read_table(path)
        fmt = detect_format(table)
        cols = _columns(table, fmt, column_map)
        missing = [name for name in REQUIRED if name not in cols]
        if missing:
            raise DtwinError(_missing_message(path, fmt, table.header, missing))
        rows_read = len(table.rows)
    for name, factor in (scale or {}).items():
        if name not in cols or name == 'time_s':
            raise DtwinError(f'--scale {name}: not a column of {path} '
                             f'(has: {", ".join(sorted(cols))})')
        cols[name] = cols[name] * float(factor)
    rides, dropped = clean_and_split(str(path), fmt, cols, max_gap_s=max_gap_s)
    return pick_rides(str(path), rides, dropped, rows_read, ride, all_rides)


__all__ = ['MAPPABLE', 'RideLog', 'detect_format', 'read_ride_log', 'to_float']

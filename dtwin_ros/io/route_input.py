"""Read a ride's route: a GPX 1.1 track (gpxpy) or a CSV of GPS fixes -> `RouteFixes`.

CSV columns (ours; `--map THEIRS=OURS` renames theirs, and the common names below are recognised):

| ours | unit | recognised without --map |
|---|---|---|
| time | ISO 8601, or seconds (Unix or relative) | time, time_s, timestamp, datetime |
| lat_deg, lon_deg | deg WGS84 | lat, latitude, position_lat / lon, lng, longitude, position_long |
| alt_m | m | alt, altitude, elevation, ele |
| speed_kmh or speed_mps (optional) | km/h, m/s | speed (km/h, as bike computers export it) |
| wind_speed_kmh or wind_speed_mps (optional) | km/h, m/s | none: the unit must be said |
| wind_from (optional) | compass letters (N, WSW, ...) or deg | wind_direction, wind_dir |
| weather (optional, text) | | weather |
| odometer_m, soc_pct (optional, reported only) | m, % | distance (m) / soc (%) |

Blank or non-numeric cells: a fix without lat/lon (or at 0,0) or time is a dropout and is left
out; a missing altitude, speed or wind (or a negative speed: iOS logs -1 m/s for "none"; an
altitude of exactly 0 on a route well above sea level) is interpolated in time. Every such
repair is counted in `notes`. The recorded speed of every row with a time (with or without a
fix) is kept apart (`speed_time_s`, `speed_all_mps`): the distance comes from it
(replay/route.py). Separators ',', ';' or tab (decimal commas with ';'). Time must not run
backwards; repeated stamps are kept (the 1 Hz down-sampling averages them).
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.csvfile import check_map_targets, read_table
from dtwin_ros.errors import DtwinError

REQUIRED = ('time', 'lat_deg', 'lon_deg', 'alt_m')
OPTIONAL = ('speed_kmh', 'speed_mps', 'wind_speed_kmh', 'wind_speed_mps', 'wind_from',
            'weather', 'odometer_m', 'soc_pct')
OURS = REQUIRED + OPTIONAL
TO_SI = {'speed_kmh': 1 / 3.6, 'speed_mps': 1.0, 'wind_speed_kmh': 1 / 3.6,
         'wind_speed_mps': 1.0}
# Their header (lower case, runs of space/_/-/. as one '_') -> ours.
ALIASES = {
    'time': 'time', 'time_s': 'time', 'timestamp': 'time', 'datetime': 'time',
    'date_time': 'time',
    'lat': 'lat_deg', 'latitude': 'lat_deg', 'position_lat': 'lat_deg', 'lat_deg': 'lat_deg',
    'lon': 'lon_deg', 'lng': 'lon_deg', 'long': 'lon_deg', 'longitude': 'lon_deg',
    'position_long': 'lon_deg', 'lon_deg': 'lon_deg',
    'alt': 'alt_m', 'altitude': 'alt_m', 'elevation': 'alt_m', 'ele': 'alt_m', 'alt_m': 'alt_m',
    'speed': 'speed_kmh', 'speed_kmh': 'speed_kmh', 'speed_mps': 'speed_mps',
    'wind_direction': 'wind_from', 'wind_dir': 'wind_from', 'wind_from': 'wind_from',
    'wind_from_deg': 'wind_from',
    'wind_speed_kmh': 'wind_speed_kmh', 'wind_speed_mps': 'wind_speed_mps',
    'weather': 'weather', 'distance': 'odometer_m', 'odometer_m': 'odometer_m',
    'soc': 'soc_pct', 'soc_pct': 'soc_pct',
}
UNITLESS_WIND = ('wind_speed', 'windspeed', 'wind')
ZERO_ALT_M = 20.0  # an altitude of exactly 0 on a route this far from sea level is a dropout
COMPASS = ('N', 'NNE', 'NE', 'ENE', 'E', 'ESE', 'SE', 'SSE',
           'S', 'SSW', 'SW', 'WSW', 'W', 'WNW', 'NW', 'NNW')
COMPASS_DEG = {name: 22.5 * i for i, name in enumerate(COMPASS)}


@dataclass
class RouteFixes:
    """GPS fixes in file order (dropouts removed); SI units; NaN-free arrays of equal length."""

    source: Path
    time_s: np.ndarray | None  # s from the first fix; None: the file has no timestamps
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_m: np.ndarray
    speed_mps: np.ndarray | None = None  # recorded speed
    wind_speed_mps: np.ndarray | None = None
    wind_from_deg: np.ndarray | None = None  # direction the wind blows FROM, deg from north
    odometer_m: np.ndarray | None = None
    soc_pct: np.ndarray | None = None
    weather: list[str] = field(default_factory=list)  # distinct values, in order of appearance
    notes: list[str] = field(default_factory=list)
    speed_column: str = ''  # e.g. "speed (as speed_kmh)", for messages
    # the recorded speed of every row with a time and a speed, fixes or not (s, as time_s; m/s)
    speed_time_s: np.ndarray | None = None
    speed_all_mps: np.ndarray | None = None


def normalise(name: str) -> str:
    return re.sub(r'[\s_.\-]+', '_', name.strip().lower()).strip('_')


def parse_map(pairs: list[str]) -> dict[str, str]:
    """['THEIRS=OURS', ...] -> {theirs: ours}; DtwinError on a malformed pair or unknown OURS."""
    out: dict[str, str] = {}
    for pair in pairs:
        theirs, sep, ours = pair.rpartition('=')
        if not sep or not theirs.strip() or not ours.strip():
            raise DtwinError(f'--map {pair!r}: expected THEIRS=OURS')
        out[theirs.strip()] = ours.strip()
    check_map_targets(out, OURS)
    return out


def read_route(path: Path, column_map: dict[str, str] | None = None) -> RouteFixes:
    """A GPX (by extension or content) or CSV route file; DtwinError names the file and field."""
    path = Path(path)
    try:
        head = path.read_bytes()[:512].lstrip()
    except FileNotFoundError:
        raise DtwinError(f'{path}: route file not found') from None
    except OSError as exc:
        raise DtwinError(f'{path}: cannot read ({exc.strerror or exc})') from None
    if path.suffix.lower() == '.gpx' or head.startswith(b'<?xml') or head.startswith(b'<gpx'):
        if column_map:
            raise DtwinError(f'{path}: --map applies to CSV files, not GPX')
        return read_gpx(path)
    return read_csv(path, column_map or {})


# ---------------------------------------------------------------------------------------- GPX

def read_gpx(path: Path) -> RouteFixes:
    """Track points (all tracks and segments, in order), else route points, of a GPX file."""
    import gpxpy
    import gpxpy.gpx

    try:
        with open(path, encoding='utf-8-sig') as stream:
            gpx = gpxpy.parse(stream)
    except (gpxpy.gpx.GPXException, ValueError, UnicodeDecodeError) as exc:
        text = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        raise DtwinError(f'{path}: not a readable GPX file ({text})') from None
    points: list[Any] = [p for trk in gpx.tracks for seg in trk.segments for p in seg.points]
    kind = 'track point'
    if not points:
        points = [p for rte in gpx.routes for p in rte.points]
        kind = 'route point'
    if len(points) < 2:
        raise DtwinError(f'{path}: {len(points)} track/route point(s); a route needs at least '
                         'two fixes')
    notes: list[str] = []
    lat = np.array([p.latitude for p in points], dtype=float)
    lon = np.array([p.longitude for p in points], dtype=float)
    alt = np.array([np.nan if p.elevation is None else p.elevation for p in points], dtype=float)
    stamps = [p.time for p in points]
    have_time = np.array([s is not None for s in stamps])
    if not np.any(np.isfinite(alt)):
        raise DtwinError(f'{path}: no <ele> in any {kind}: the road grade needs the elevation')
    time_s: np.ndarray | None = None
    if np.all(have_time):
        time_s = np.array([_utc(s).timestamp() for s in stamps])
    elif np.any(have_time):
        notes.append(f'GPX: {int((~have_time).sum())} {kind}(s) without <time> left out')
    keep = have_time if time_s is None and np.any(have_time) else np.ones(lat.size, bool)
    if time_s is None and np.any(have_time):
        time_s = np.array([_utc(s).timestamp() for s in stamps if s is not None])
    fixes = {'lat_deg': lat[keep], 'lon_deg': lon[keep], 'alt_m': alt[keep]}
    return _finish(path, time_s, fixes, {}, [], notes, lambda i: f'{kind} {i + 1}')


def _utc(stamp: datetime) -> datetime:
    return stamp if stamp.tzinfo is not None else stamp.replace(tzinfo=UTC)


# ---------------------------------------------------------------------------------------- CSV

def read_csv(path: Path, column_map: dict[str, str]) -> RouteFixes:
    table = read_table(path, header=False)
    rows, delimiter = table.rows, table.delimiter
    theirs = [h.strip() for h in rows[0]]
    for name in column_map:
        if name not in theirs:
            raise DtwinError(f'--map {name}={column_map[name]}: {path} has no column {name!r} '
                             f'(header: {", ".join(theirs)})')
    ours: dict[str, int] = {}
    for index, name in enumerate(theirs):  # explicit --map first, then the recognised names
        if name in column_map and column_map[name] not in ours:
            ours[column_map[name]] = index
    for index, name in enumerate(theirs):
        alias = ALIASES.get(normalise(name))
        if name not in column_map and alias and alias not in ours:
            ours[alias] = index
    for name in REQUIRED:
        if name not in ours:
            raise DtwinError(f'{path}: no column for {name} (header: {", ".join(theirs)}); '
                             f'name yours with --map {_guess(theirs, ours, name)}={name}')
    for a, b in (('speed_kmh', 'speed_mps'), ('wind_speed_kmh', 'wind_speed_mps')):
        if a in ours and b in ours:
            raise DtwinError(f'{path}: both {theirs[ours[a]]!r} ({a}) and {theirs[ours[b]]!r} '
                             f'({b}) given; map only one')
    notes: list[str] = []
    mapped = {theirs[i] for i in ours.values()}
    for name in theirs:
        if name not in mapped and normalise(name) in UNITLESS_WIND:
            notes.append(f'column {name!r} left out: a wind speed without a unit; add '
                         f"--map '{name}=wind_speed_kmh' (or wind_speed_mps) to use it")
    decimal_comma = delimiter == ';'
    data = rows[1:]

    def cells(name: str) -> list[str]:
        i = ours[name]
        return [row[i].strip() if i < len(row) else '' for row in data]

    time_s = _parse_time(path, theirs[ours['time']], cells('time'))
    columns = {name: _numbers(cells(name), decimal_comma) for name in ours
               if name not in ('time', 'weather', 'wind_from')}
    if 'wind_from' in ours:
        columns['wind_from'] = _directions(cells('wind_from'), theirs[ours['wind_from']], notes,
                                           decimal_comma)
    weather = list(dict.fromkeys(c for c in cells('weather') if c)) if 'weather' in ours else []
    return _finish(path, time_s, columns, {n: theirs[i] for n, i in ours.items()}, weather,
                   notes, lambda i: f'line {i + 2}')


def _guess(theirs: list[str], ours: dict[str, int], name: str) -> str:
    """Their unmapped column most like `name` (or THEIRS), for the --map hint."""
    free = {normalise(h): h for i, h in enumerate(theirs) if i not in ours.values()}
    wanted = [a for a, o in ALIASES.items() if o == name] + [name]
    for alias in wanted:
        close = difflib.get_close_matches(alias, list(free), n=1, cutoff=0.6)
        if close:
            text = free[close[0]]
            return f"'{text}'" if re.search(r'\s', text) else text
    return 'THEIRS'


def _numbers(cells: list[str], decimal_comma: bool) -> np.ndarray:
    out = np.full(len(cells), np.nan)
    for i, cell in enumerate(cells):
        try:
            out[i] = float(cell.replace(',', '.') if decimal_comma else cell)
        except ValueError:
            pass  # blank or text: missing
    out[~np.isfinite(out)] = np.nan
    return out


def _parse_time(path: Path, column: str, cells: list[str]) -> np.ndarray:
    out = np.full(len(cells), np.nan)
    for i, cell in enumerate(cells):
        if not cell:
            continue
        try:
            out[i] = float(cell)
            continue
        except ValueError:
            pass
        try:
            out[i] = _utc(datetime.fromisoformat(cell.replace('Z', '+00:00'))).timestamp()
        except ValueError:
            raise DtwinError(f'{path}: line {i + 2}: column {column}: {cell!r} is neither ISO '
                             '8601 nor seconds') from None
    return out


def _directions(cells: list[str], column: str, notes: list[str],
                decimal_comma: bool) -> np.ndarray:
    """Compass letters or degrees -> degrees; unknown letters are missing (counted in notes)."""
    out = _numbers(cells, decimal_comma)
    unknown: dict[str, int] = {}
    for i, cell in enumerate(cells):
        if math.isnan(out[i]) and cell:
            deg = COMPASS_DEG.get(cell.upper())
            if deg is None:
                unknown[cell] = unknown.get(cell, 0) + 1
            else:
                out[i] = deg
    for text, count in unknown.items():
        notes.append(f'column {column}: {text!r} is not a compass point ({count} row(s)); '
                     'wind there left out')
    return out


# ------------------------------------------------------------------------------------- common

def _finish(path: Path, time_s: np.ndarray | None, columns: dict[str, np.ndarray],
            names: dict[str, str], weather: list[str], notes: list[str],
            where: Any) -> RouteFixes:
    """Drop dropouts, fill what can be filled, check time order; the RouteFixes."""
    lat, lon = columns['lat_deg'], columns['lon_deg']
    fix = (np.isfinite(lat) & np.isfinite(lon) & (np.abs(lat) <= 90) & (np.abs(lon) <= 180)
           & ~((lat == 0) & (lon == 0)))
    if np.sum(~fix):
        notes.append(f'{int(np.sum(~fix))} fix(es) without a valid position left out')
    if time_s is not None:
        no_time = ~np.isfinite(time_s) & fix
        if np.any(no_time):
            notes.append(f'{int(no_time.sum())} fix(es) without a time left out')
        fix &= np.isfinite(time_s)
    index = np.flatnonzero(fix)
    if index.size < 2:
        raise DtwinError(f'{path}: {index.size} usable fix(es); a route needs at least two')
    speed_rows = _speed_rows(time_s, columns, float(time_s[index[0]]) if time_s is not None
                             else 0.0)
    t = None
    if time_s is not None:
        t = time_s[index]
        back = np.flatnonzero(np.diff(t) < 0)
        if back.size:
            raise DtwinError(f'{path}: {where(index[back[0] + 1])}: time runs backwards '
                             f'({back.size} time(s))')
        repeated = int(np.sum(np.diff(t) == 0))
        if repeated:
            notes.append(f'{repeated} repeated time stamp(s) averaged')
        t = t - t[0]
        if t[-1] < 2.0:
            raise DtwinError(f'{path}: the fixes span {t[-1]:g} s; a route needs at least 2 s')
    out: dict[str, np.ndarray | None] = {}
    axis = t if t is not None else np.arange(index.size, dtype=float)
    for name, values in columns.items():
        v = values[index]
        label = names.get(name, name)
        if name == 'alt_m' and np.any(v == 0.0):  # 0.0 for "no altitude" (phone apps)
            zero = v == 0.0
            if np.any(~zero & np.isfinite(v)) and abs(np.nanmedian(v[~zero])) > ZERO_ALT_M:
                notes.append(f'column {label}: {int(zero.sum())} altitude(s) of exactly 0 on a '
                             f'route at {np.nanmedian(v[~zero]):.0f} m taken as missing')
                v = np.where(zero, np.nan, v)
        if name in TO_SI and np.any(v < 0):  # iOS logs -1 m/s for "no speed"
            notes.append(f'column {label}: {int(np.sum(v < 0))} negative value(s) taken as '
                         'missing')
            v = np.where(v < 0, np.nan, v)
        good = np.isfinite(v)
        if not np.any(good):
            if name == 'alt_m':
                raise DtwinError(f'{path}: column {label}: no altitude values')
            notes.append(f'column {label}: no values; left out')
            out[name] = None
            continue
        if not np.all(good):
            notes.append(f'column {label}: {int((~good).sum())} blank/non-numeric cell(s) '
                         'interpolated')
            v = np.interp(axis, axis[good], v[good])
        out[name] = v
    speed = _si(out, 'speed_kmh', 'speed_mps')
    wind = _si(out, 'wind_speed_kmh', 'wind_speed_mps')
    wind_from = out.get('wind_from')
    if (wind is None) != (wind_from is None) and (wind is not None or wind_from is not None):
        missing = 'wind_from' if wind is not None else 'wind_speed_kmh'
        notes.append(f'wind left out: no {missing} column')
        wind, wind_from = None, None
    ours_speed = next((n for n in ('speed_kmh', 'speed_mps') if out.get(n) is not None), '')
    speed_column = f'{names.get(ours_speed, ours_speed)} (as {ours_speed})' if ours_speed else ''
    if speed is None:
        speed_rows = None
    return RouteFixes(path, t, out['lat_deg'], out['lon_deg'], out['alt_m'], speed, wind,
                      wind_from, out.get('odometer_m'), out.get('soc_pct'), weather, notes,
                      speed_column, *(speed_rows or (None, None)))


def _speed_rows(time_s: np.ndarray | None, columns: dict[str, np.ndarray], t0_s: float
                ) -> tuple[np.ndarray, np.ndarray] | None:
    """(time from the first fix, speed m/s) of every row with both, in time order (rows
    without a GPS fix included: the speed sensor logs on), or None."""
    if time_s is None:
        return None
    for name in ('speed_kmh', 'speed_mps'):
        if name in columns:
            v = columns[name] * TO_SI[name]
            good = np.isfinite(time_s) & np.isfinite(v) & (v >= 0)
            t, v = time_s[good] - t0_s, v[good]
            order = np.argsort(t, kind='stable')
            return (t[order], v[order]) if t.size >= 2 else None
    return None


def _si(out: dict[str, np.ndarray | None], *names: str) -> np.ndarray | None:
    for name in names:
        values = out.get(name)
        if values is not None:
            return values * TO_SI[name]
    return None

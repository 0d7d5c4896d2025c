"""What a study rides: `RideSpec` (a ride file and how to ride it) and `ride_spec` (one `rides:`
entry of a spec, checked). The kinds of ride and the options: studies/rides.py, docs/STUDIES.md.
A relative path resolves under the spec's folder, else the bundled bags/ and cycles/.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dtwin_ros.errors import DtwinError
from dtwin_ros.io.cycle import is_cycle_csv

MODES = ('follow', 'replay')
OPTIONS = ('path', 'mode', 'grade_scale', 'wind_scale', 'trip_metadata')
SCALE_RANGE = (0.0, 10.0)  # grade_scale, wind_scale: a study's +-50 % and well beyond
PACKAGE_ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class RideSpec:
    path: Path  # trip bag (.mcap or bag dir), drive-cycle CSV or route (GPX or ride CSV)
    mode: str = 'follow'  # 'follow': rider model on the ride's speed; 'replay': bags only
    grade_scale: float = 1.0  # multiplies the ride's grade (Figure 18 study)
    wind_scale: float = 1.0  # multiplies the ride's headwind (Figure 18 study)
    # trips: the bag's metadata (mass, C_d, A, C_rr, air density) over the config, as `dtwin
    # replay` does; False keeps the config's values (a sweep over /**.gross_mass_kg on a trip)
    trip_metadata: bool = True

    @property
    def name(self) -> str:
        """File stem plus the options that differ from the defaults, e.g. 'trip6@replay,g1.5'."""
        extra = [] if self.mode == 'follow' else [self.mode]
        if not self.trip_metadata:
            extra.append('config')
        if self.grade_scale != 1.0:
            extra.append(f'g{self.grade_scale:g}')
        if self.wind_scale != 1.0:
            extra.append(f'w{self.wind_scale:g}')
        stem = Path(self.path).stem
        return f'{stem}@{",".join(extra)}' if extra else stem

    @property
    def kind(self) -> str:
        """'trip' | 'cycle' | 'route' (by extension; a CSV by its header)."""
        return ride_kind(Path(self.path))


def ride_kind(path: Path) -> str:
    suffix = path.suffix.lower()
    if path.is_dir() or suffix == '.mcap':
        return 'trip'
    if suffix == '.gpx':
        return 'route'
    if suffix == '.csv':
        return 'cycle' if is_cycle_csv(path) else 'route'
    raise DtwinError(f'{path}: unknown kind of ride (expected a trip bag .mcap or bag '
                     'directory, a drive-cycle .csv or a route .gpx/.csv)')


def _resolve(path: Path, base_dir: Path) -> Path:
    """`path` as given when absolute, else under base_dir, else under the bundled folders
    (the source tree, then the installed share/dtwin_ros: bags/, cycles/)."""
    if path.is_absolute():
        candidates = [path]
    else:
        candidates = [Path(base_dir) / path, PACKAGE_ROOT / path,
                      Path(sys.prefix) / 'share' / 'dtwin_ros' / path]
    for candidate in candidates:
        if candidate.exists():
            return candidate
    raise DtwinError(f'rides: {candidates[0]}: ride file not found')


def _scale(value: Any, key: str, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise DtwinError(f'rides: {where}: {key} must be a number, got {value!r}')
    low, high = SCALE_RANGE
    if not low <= value <= high:
        raise DtwinError(f'rides: {where}: {key} {value:g} outside {low:g}-{high:g}')
    return float(value)


def ride_spec(entry: str | Path | dict | RideSpec, base_dir: Path) -> RideSpec:
    """Parse one `rides:` entry (a path relative to base_dir, or a mapping with path, mode,
    grade_scale, wind_scale, trip_metadata); DtwinError (one line) for a missing file or a bad
    option."""
    if isinstance(entry, RideSpec):  # checked again, as any other entry
        entry = {'path': entry.path, 'mode': entry.mode, 'grade_scale': entry.grade_scale,
                 'wind_scale': entry.wind_scale, 'trip_metadata': entry.trip_metadata}
    if isinstance(entry, (str, Path)):
        entry = {'path': entry}
    if not isinstance(entry, dict):
        raise DtwinError(f'rides: {entry!r}: expected a path or a mapping with path, mode, '
                         'grade_scale, wind_scale')
    if 'path' not in entry or not isinstance(entry['path'], (str, Path)) or not entry['path']:
        raise DtwinError(f'rides: {entry!r}: needs a path')
    where = str(entry['path'])
    unknown = [k for k in entry if k not in OPTIONS]
    if unknown:
        raise DtwinError(f'rides: {where}: unknown option {unknown[0]!r} (expected one of '
                         f'{", ".join(OPTIONS)})')
    path = _resolve(Path(entry['path']), base_dir)
    mode = entry.get('mode', 'follow')
    if mode not in MODES:
        raise DtwinError(f'rides: {where}: mode {mode!r} unknown (expected follow or replay)')
    kind = ride_kind(path)
    if mode == 'replay' and kind != 'trip':
        raise DtwinError(f'rides: {where}: mode replay needs a trip bag (a {kind} has no '
                         'recorded throttle); use mode follow')
    trip_metadata = entry.get('trip_metadata', True)
    if not isinstance(trip_metadata, bool):
        raise DtwinError(f'rides: {where}: trip_metadata must be true or false, got '
                         f'{trip_metadata!r}')
    if not trip_metadata and kind != 'trip':
        raise DtwinError(f'rides: {where}: trip_metadata applies to trip bags only')
    return RideSpec(path, mode, _scale(entry.get('grade_scale', 1.0), 'grade_scale', where),
                    _scale(entry.get('wind_scale', 1.0), 'wind_scale', where), trip_metadata)

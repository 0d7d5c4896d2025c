"""The rides of a design study: `RideSpec` (what to ride, how), `ride_spec` (one `rides:` entry of
a spec) and `load_ride` (the engine inputs of a ride on a given configuration).

Three kinds, by file:
- trip bag (.mcap or a bag directory; trips/replay.py prepare_trip, the trip's metadata and
  initial state applied to the config). mode 'follow': the rider model (models/rider.py) follows
  the bag's measured speed (motor speed through the recording bike's r_wheel / N_sprocket, the
  bundled config/roam_air.yaml, Table 5), so a design change (sprocket, mass) changes the ride as
  it would for a real rider; 'replay': the recorded throttle and brake, open loop;
- drive cycle CSV (trips/cycle.py read_cycle, the format of `dtwin cycle`): follow only;
- route (GPX, or a ride CSV: trips/route_input.py, trips/route.py profile_route): follow only.
Cycles and routes start at the config's battery.initial_soc.

grade_scale multiplies the grade's rise/run (tan theta), wind_scale the headwind (eq. 43): the
Figure 18 study. The trace (`LoadedRide.trace_mps`) is the target on the rider grid t_0..t_n; the
bike's speed at t_j+1 is scored against trace[j+1] (the rider aims at it during period j).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.engines.request import RunRequest, engine
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.run import DriveInputs, RunResult
from dtwin_ros.params import DEFAULT_CONFIG, TwinConfig, TwinModels, load_config, rates
from dtwin_ros.trips.cycle import cycle_drive, is_cycle_csv, read_cycle
from dtwin_ros.trips.replay import RPM_PER_RAD_S, prepare_trip
from dtwin_ros.trips.route import CRUISE_KMH, drive_inputs, profile_route
from dtwin_ros.trips.route_input import read_route

MODES = ('follow', 'replay')
OPTIONS = ('path', 'mode', 'grade_scale', 'wind_scale')
SCALE_RANGE = (0.0, 10.0)  # grade_scale, wind_scale: a study's +-50 % and well beyond
PACKAGE_ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class RideSpec:
    path: Path  # trip bag (.mcap or bag dir), drive-cycle CSV or route (GPX or ride CSV)
    mode: str = 'follow'  # 'follow': rider model on the ride's speed; 'replay': bags only
    grade_scale: float = 1.0  # multiplies the ride's grade (Figure 18 study)
    wind_scale: float = 1.0  # multiplies the ride's headwind (Figure 18 study)

    @property
    def name(self) -> str:
        """File stem plus the options that differ from the defaults, e.g. 'trip6@replay,g1.5'."""
        extra = [] if self.mode == 'follow' else [self.mode]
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


def ride_spec(entry: str | Path | dict, base_dir: Path) -> RideSpec:
    """Parse one `rides:` entry (a path relative to base_dir, or a mapping with path, mode,
    grade_scale, wind_scale); DtwinError (one line) for a missing file or a bad option."""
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
    return RideSpec(path, mode, _scale(entry.get('grade_scale', 1.0), 'grade_scale', where),
                    _scale(entry.get('wind_scale', 1.0), 'wind_scale', where))


@dataclass
class LoadedRide:
    """A ride ready for an engine: the config it runs on (a trip's metadata applied), the
    rider-rate inputs and the target speed trace on the rider grid (n + 1 values, m/s)."""

    name: str
    kind: str
    config: TwinConfig
    drive: DriveInputs
    trace_mps: np.ndarray


@lru_cache(maxsize=1)
def _recording_bike_m() -> float:
    """r_wheel / N_sprocket of the bike that recorded the bundled trips (Table 5), m."""
    vehicle = load_config(DEFAULT_CONFIG).node('vehicle')
    return float(vehicle['wheel_radius_m'] / vehicle['sprocket_ratio'])


def _scaled(drive: DriveInputs, ride: RideSpec) -> DriveInputs:
    if ride.grade_scale == 1.0 and ride.wind_scale == 1.0:
        return drive
    grade_rad = np.arctan(ride.grade_scale * np.tan(drive.grade_rad))
    return replace(drive, grade_rad=grade_rad, headwind_mps=ride.wind_scale * drive.headwind_mps,
                   throttle=drive.throttle.copy())


def _trip(config: TwinConfig, ride: RideSpec) -> LoadedRide:
    trip = prepare_trip(ride.path, config)
    drive = trip.drive
    period_s = trip.rider_period_s
    m = trip.measured
    grid_s = period_s * np.arange(drive.rider_steps + 1)
    trace_mps = np.clip(np.interp(grid_s, m.motor_time_s, m.motor_speed_rpm / RPM_PER_RAD_S)
                        * _recording_bike_m(), 0.0, None)
    if ride.mode == 'follow':
        n = drive.rider_steps
        drive = replace(drive, throttle=np.zeros(n), brake=np.zeros(n),
                        initial_speed_mps=float(trace_mps[0]), target_speed_mps=trace_mps[1:])
    return LoadedRide(ride.name, 'trip', trip.config, _scaled(drive, ride), trace_mps)


def load_ride(config: TwinConfig, ride: RideSpec) -> LoadedRide:
    """The engine inputs of `ride` on `config` (see the module docstring)."""
    kind = ride.kind
    if kind == 'trip':
        return _trip(config, ride)
    if ride.mode != 'follow':
        raise DtwinError(f'{ride.path}: mode {ride.mode} needs a trip bag; use mode follow')
    dt_s, spr = rates(config)
    soc0 = float(config.node('battery')['initial_soc'])
    if kind == 'cycle':
        drive, trace_mps = cycle_drive(*read_cycle(ride.path), spr * dt_s, soc0, ride.name)
    else:
        profile = profile_route(read_route(ride.path), CRUISE_KMH)
        drive = drive_inputs(profile, spr * dt_s, soc0, ride.name)
        trace_mps = np.concatenate([[drive.initial_speed_mps], drive.target_speed_mps])
    return LoadedRide(ride.name, kind, config, _scaled(drive, ride), trace_mps)


def fused_run(models: TwinModels, config: TwinConfig, drive: DriveInputs,
              every: int) -> RunResult:
    """`drive` on the fused engine at the config's rates, a record every `every` fast steps."""
    dt_s, spr = rates(config)
    return engine('fused').run(RunRequest(models, drive, dt_s, spr, record_every=every))

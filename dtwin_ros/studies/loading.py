"""The engine inputs of a ride on a configuration (`load_ride` -> `LoadedRide`) and the fused run
of them (`fused_run`); the kinds of ride and the follow/replay modes: studies/rides.py.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from dtwin_ros.engines.request import RunRequest, engine
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.bag import read_trip_bag
from dtwin_ros.io.cycle import cycle_drive, read_cycle
from dtwin_ros.io.record import TripRecord
from dtwin_ros.io.route_input import read_route
from dtwin_ros.models.run import DriveInputs, RunResult
from dtwin_ros.params import (
    DEFAULT_CONFIG,
    TwinConfig,
    TwinModels,
    build_models,
    load_config,
    rates,
)
from dtwin_ros.replay.prepare import METADATA_OVERRIDES, RPM_PER_RAD_S, prepare_trip
from dtwin_ros.replay.route import CRUISE_KMH, drive_inputs, profile_route
from dtwin_ros.studies.ridespec import RideSpec


@dataclass
class LoadedRide:
    """A ride ready for an engine: the config it runs on (a trip's metadata applied), the
    rider-rate inputs and the target speed trace on the rider grid (n + 1 values, m/s)."""

    name: str
    kind: str
    config: TwinConfig
    drive: DriveInputs
    trace_mps: np.ndarray
    models: TwinModels | None = None  # built once where the ride was loaded (a trip's)

    def built_models(self) -> TwinModels:
        return self.models if self.models is not None else build_models(self.config)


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


@lru_cache(maxsize=8)
def _trip_record(path: str, mtime_ns: int) -> TripRecord:
    """A bag read once per process (a sweep rides it on many variants); keyed on its mtime."""
    return read_trip_bag(path)


def _trip(config: TwinConfig, ride: RideSpec) -> LoadedRide:
    path = Path(ride.path)
    try:
        mtime_ns = path.stat().st_mtime_ns
    except OSError as exc:
        raise DtwinError(f'{path}: cannot read ({exc.strerror or exc})') from None
    record = _trip_record(str(path), mtime_ns)
    if not ride.trip_metadata:
        record = replace(record, metadata={k: v for k, v in record.metadata.items()
                                           if k not in METADATA_OVERRIDES})
    trip = prepare_trip(record, config)
    drive = trip.drive
    period_s = trip.rider_period_s
    m = trip.measured
    grid_s = period_s * np.arange(drive.rider_steps + 1)
    trace_mps = np.clip(np.interp(grid_s, m.motor_time_s, m.motor_speed_rpm / RPM_PER_RAD_S)
                        * _recording_bike_m(), 0.0, None)
    if ride.mode == 'follow':
        n = drive.rider_steps
        drive = replace(drive, throttle=np.zeros(n), brake=np.zeros(n),
                        initial_speed_mps=float(trace_mps[0]), target_speed_mps=trace_mps[1:],
                        name=ride.name)
    else:
        drive = replace(drive, throttle=drive.throttle.copy(), name=ride.name)
    return LoadedRide(ride.name, 'trip', trip.config, _scaled(drive, ride), trace_mps,
                      trip.models)


def load_ride(config: TwinConfig, ride: RideSpec) -> LoadedRide:
    """The engine inputs of `ride` on `config` (kinds and modes: studies/rides.py)."""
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

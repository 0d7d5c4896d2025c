"""The run types every layer shares: the exogenous inputs of a ride at the rider rate
(`DriveInputs`) and a run's result (`RunResult`: the recorded channels `CHANNELS`, `CH` and the
energy terms `ENERGY_KEYS` in J, both defined with the recording kernel in models/recording.py).
Units are in the names; rpm = rad/s * RPM_PER_RAD_S."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.recording import CH, CHANNELS, ENERGY_KEYS

__all__ = ['CH', 'CHANNELS', 'ENERGY_KEYS', 'RPM_PER_RAD_S', 'DriveInputs', 'RunResult']

RPM_PER_RAD_S = 30.0 / math.pi


@dataclass
class DriveInputs:
    """Exogenous inputs sampled at the rider rate (index j covers [j, j+1) rider periods).

    throttle is quantised to float32 (sensor_msgs/Joy axes), so every engine sees the same value.
    """

    throttle: np.ndarray  # 0-1
    brake: np.ndarray  # brake demand 0-1 (a logical brake: 0 or 1; > 0 presses the lever)
    grade_rad: np.ndarray
    headwind_mps: np.ndarray  # + opposes motion
    initial_soc: float
    initial_speed_mps: float = 0.0
    initial_v_p_v: float = 0.0
    name: str = 'ride'
    # When given, a rider model follows this speed (m/s, per rider step) and produces throttle
    # and brake in the loop; `throttle` and `brake` are then ignored (pass zeros).
    target_speed_mps: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.throttle = np.asarray(self.throttle, dtype=np.float32).astype(np.float64)
        self.brake = (np.asarray(self.brake, dtype=np.float64) > 0.5).astype(np.float64)
        self.grade_rad = np.asarray(self.grade_rad, dtype=np.float64)
        self.headwind_mps = np.asarray(self.headwind_mps, dtype=np.float64)
        n = self.throttle.size
        for name in ('throttle', 'brake', 'grade_rad', 'headwind_mps'):
            arr = getattr(self, name)
            if arr.ndim != 1 or arr.size != n or n == 0:
                raise DtwinError(f'{self.name}: input {name} must be a 1-D series of length {n}')
            if not np.all(np.isfinite(arr)):
                raise DtwinError(f'{self.name}: input {name} has NaN or infinite values')
        if np.any((self.throttle < 0) | (self.throttle > 1)):
            raise DtwinError(f'{self.name}: input throttle must be within 0-1')
        if np.any(np.abs(self.grade_rad) > 0.5):
            raise DtwinError(f'{self.name}: input grade_rad beyond +-0.5 rad (28 deg)')
        if self.target_speed_mps is not None:
            self.target_speed_mps = np.asarray(self.target_speed_mps, dtype=np.float64)
            if self.target_speed_mps.shape != (n,) or not np.all(
                    np.isfinite(self.target_speed_mps) & (self.target_speed_mps >= 0)):
                raise DtwinError(f'{self.name}: target_speed_mps must be {n} finite values >= 0')
        if not 0.0 <= self.initial_soc <= 1.0:
            raise DtwinError(f'{self.name}: initial_soc must be within 0-1')
        if self.initial_speed_mps < 0.0:
            raise DtwinError(f'{self.name}: initial_speed_mps must be >= 0')

    @property
    def rider_steps(self) -> int:
        return int(self.throttle.size)


@dataclass
class RunResult:
    """Recorded channels (one row per recorded step, the initial state first) and totals.

    Battery voltage, current and SoC are the float32 values that sensor_msgs/BatteryState carries,
    in every engine, so that engines compare bit for bit.
    """

    channels: np.ndarray  # shape (len(CHANNELS), n_records)
    energy_j: dict[str, float]
    steps: int
    wall_s: float  # the run itself, without compile_s
    engine: str
    compile_s: float = 0.0  # numba compile or cache load before the run (not in wall_s)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.channels[CH[name]]

    @property
    def realtime_factor(self) -> float:
        sim_s = float(self['time_s'][-1] - self['time_s'][0])
        return sim_s / self.wall_s if self.wall_s > 0 else float('inf')

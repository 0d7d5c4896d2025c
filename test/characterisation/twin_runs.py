"""Telemetry bags of braking, coasting and coast-down runs made with the twin (fused engine).

The twin's recorded channels at RECORD_HZ become trip-bag telemetry (docs/ARCHITECTURE.md) with
sensor noise, so the characterisation tools can be checked against a known truth: the twin's own
parameters (config/roam_air.yaml, or overrides of it).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.io.bag import write_trip_bag
from dtwin_ros.io.record import BatteryLog, GpsTrack, MotorLog, RiderLog, TripRecord
from dtwin_ros.models.run import DriveInputs, RunResult
from dtwin_ros.params import TwinConfig, build_models, rates

RECORD_HZ = 50.0
NOISE = {'omega_radps': 0.5, 'voltage_v': 0.05, 'current_a': 0.2}  # 1 sigma, estimates
START_NS = 1_700_000_000_000_000_000
Segment = tuple[float, float, int]  # (throttle 0-1, brake 0/1, seconds)


def drive(config: TwinConfig, segments: Sequence[Segment], initial_soc: float,
          initial_speed_kmh: float, name: str = 'run', headwind_mps: float = 0.0) -> RunResult:
    """Run the fused twin through rider-rate segments on a flat road, recording at RECORD_HZ.
    The brake is the electrical brake alone (no friction brake), as a regeneration test is
    ridden: the brake lever's switch with the friction brake left unused."""
    config = config.with_overrides({'vehicle': {'brake_full_decel_mps2': 0.0}})
    dt_s, steps_per_rider = rates(config)
    rider_hz = config.node('vehicle')['rider_rate_hz']
    throttle = np.concatenate([np.full(int(s * rider_hz), th) for th, _, s in segments])
    brake = np.concatenate([np.full(int(s * rider_hz), br) for _, br, s in segments])
    zeros = np.zeros_like(throttle)
    inputs = DriveInputs(throttle, brake, zeros, zeros + headwind_mps, initial_soc,
                         initial_speed_mps=initial_speed_kmh / 3.6, name=name)
    return run_fused(build_models(config), inputs, dt_s, steps_per_rider,
                     record_every=int(round(1.0 / (RECORD_HZ * dt_s))))


def to_trip(run: RunResult, rng: np.random.Generator, mass_kg: float, initial_soc: float,
            soc_logged: bool = True) -> TripRecord:
    """Telemetry of a twin run: noisy V, I and motor speed; SoC to 0.1 % (or not logged)."""
    t_s = run['time_s']
    n = t_s.size

    def noisy(values: np.ndarray, key: str) -> np.ndarray:
        return values + rng.normal(0.0, NOISE[key], n)

    soc = np.round(run['soc'], 3) if soc_logged else np.full(n, np.nan)
    gps_t = t_s[::int(RECORD_HZ)]
    return TripRecord(
        gps=GpsTrack(gps_t, np.full(gps_t.size, -33.93), np.full(gps_t.size, 18.86),
                     np.full(gps_t.size, 110.0)),
        rider=RiderLog(t_s, run['throttle'], run['brake'] > 0.5),
        battery=BatteryLog(t_s, noisy(run['battery_voltage_v'], 'voltage_v'),
                           noisy(run['battery_current_a'], 'current_a'), soc),
        motor=MotorLog(t_s, np.maximum(noisy(run['motor_speed_rad_s'], 'omega_radps'), 0.0)),
        metadata={'name': 'twin run', 'description': 'synthetic characterisation run',
                  'gross_mass_kg': mass_kg, 'initial_soc': initial_soc, 'synthetic': True},
        start_time_ns=START_NS,
    )


def write_bag(path: Path, config: TwinConfig, segments: Sequence[Segment], initial_soc: float,
              initial_speed_kmh: float, rng: np.random.Generator,
              soc_logged: bool = True) -> Path:
    run = drive(config, segments, initial_soc, initial_speed_kmh, path.name)
    trip = to_trip(run, rng, config.node('vehicle')['gross_mass_kg'], initial_soc, soc_logged)
    return write_trip_bag(path, trip)


# Four braking events from different speeds, each after a short coast, one long coast (8 s).
BRAKING_RIDE: tuple[Segment, ...] = (
    (0, 0, 2), (0, 1, 13),
    (1, 0, 5), (0, 0, 8), (0, 1, 13),
    (1, 0, 3), (0, 0, 2), (0, 1, 11),
    (1, 0, 2), (0, 0, 2), (0, 1, 8),
)
BRAKING_START_KMH = 58.0

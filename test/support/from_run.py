"""Test helper: a trip record made from a twin run, the twin's outputs as "measured" telemetry.

For tests and demos of the replay/validation path: the run's battery, motor and distance channels
become 50 Hz logs; the GPS track runs along a straight line at `heading_deg` with the altitude
integrated from the ride's grade; the rider log holds each rider-rate input over its period; the
wind is one report whose projection on the heading equals the ride's first headwind. Optional
Gaussian noise (seeded) on voltage, current and speed makes the logs look measured.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.io.record import BatteryLog, GpsTrack, MotorLog, RiderLog, TripRecord, WindReports
from dtwin_ros.models.road import EARTH_RADIUS_M
from dtwin_ros.models.run import DriveInputs, RunResult
from dtwin_ros.params import TwinConfig, build_models, load_config, rates
from dtwin_ros.synthetic.demo_ride import synthetic_ride

START_LAT_DEG = -33.9321  # Stellenbosch, where the paper's trips were ridden
START_LON_DEG = 18.8602
START_ALT_M = 110.0


def trip_record_from_run(result: RunResult, drive: DriveInputs, metadata: dict[str, Any],
                         rate_hz: float = 50.0, heading_deg: float = 90.0,
                         rider_period_s: float = 1.0, noise: float = 0.0, seed: int = 0,
                         wind_report_period_s: float = 10.0,
                         start_time_ns: int = 1_700_000_000_000_000_000) -> TripRecord:
    """Sample `result` at `rate_hz` into a TripRecord (`noise` scales 0.1 V, 0.5 A, 2 rad/s)."""
    t_rec = result['time_s']
    t_s = np.arange(0.0, t_rec[-1] + 1e-9, 1.0 / rate_hz)

    def at(name: str) -> np.ndarray:
        return np.interp(t_s, t_rec, result[name])

    rng = np.random.default_rng(seed)
    voltage_v = at('battery_voltage_v') + noise * 0.1 * rng.standard_normal(t_s.size)
    current_a = at('battery_current_a') + noise * 0.5 * rng.standard_normal(t_s.size)
    speed_rad_s = np.maximum(at('motor_speed_rad_s') + noise * 2.0 * rng.standard_normal(t_s.size),
                             0.0)
    distance_m = at('distance_m')
    step = np.minimum((t_s / rider_period_s).astype(np.int64), drive.rider_steps - 1)
    # altitude: integrate sin(grade) over the distance travelled in each rider step
    edges_m = np.interp(np.arange(drive.rider_steps + 1) * rider_period_s, t_rec,
                        result['distance_m'])
    alt_edges_m = START_ALT_M + np.concatenate(
        ([0.0], np.cumsum(np.diff(edges_m) * np.sin(drive.grade_rad))))
    alt_m = np.interp(distance_m, edges_m, alt_edges_m) if np.ptp(edges_m) > 0 else \
        np.full(t_s.size, START_ALT_M)
    heading_rad = math.radians(heading_deg)
    lat_deg = START_LAT_DEG + np.degrees(distance_m * math.cos(heading_rad) / EARTH_RADIUS_M)
    lon_deg = START_LON_DEG + np.degrees(
        distance_m * math.sin(heading_rad) / (EARTH_RADIUS_M * math.cos(math.radians(
            START_LAT_DEG))))
    report_s = np.arange(0.0, t_s[-1] + 1e-9, wind_report_period_s)
    wind_mps = drive.headwind_mps[np.minimum((report_s / rider_period_s).astype(np.int64),
                                             drive.rider_steps - 1)]
    return TripRecord(
        gps=GpsTrack(t_s, lat_deg, lon_deg, alt_m),
        rider=RiderLog(t_s, drive.throttle[step], drive.brake[step] > 0.5),
        battery=BatteryLog(t_s, voltage_v, current_a, np.full(t_s.size, np.nan)),
        motor=MotorLog(t_s, speed_rad_s),
        wind=WindReports(report_s, np.abs(wind_mps),
                         np.where(wind_mps >= 0, heading_deg, heading_deg + 180.0) % 360.0),
        metadata=dict(metadata),
        start_time_ns=start_time_ns,
    )


def synthetic_trip_record(duration_s: float = 60.0, initial_soc: float = 0.7, noise: float = 0.5,
                          seed: int = 0, metadata: dict[str, Any] | None = None,
                          config: TwinConfig | None = None) -> TripRecord:
    """The fused twin on `synthetic_ride(duration_s)`, logged as a 50 Hz trip (metadata: name,
    the config's mass, synthetic: true; no initial_soc, so a replay starts from the voltage)."""
    config = config or load_config()
    dt_s, steps_per_rider = rates(config)
    vehicle = config.node('vehicle')
    drive = synthetic_ride(duration_s, vehicle['rider_rate_hz'], initial_soc)
    result = run_fused(build_models(config), drive, dt_s, steps_per_rider, record_every=10)
    meta = {'name': 'synthetic twin trip', 'description': 'fused twin on the synthetic ride',
            'gross_mass_kg': vehicle['gross_mass_kg'], 'synthetic': True, **(metadata or {})}
    return trip_record_from_run(result, drive, meta, rider_period_s=1.0 / vehicle['rider_rate_hz'],
                                noise=noise, seed=seed)

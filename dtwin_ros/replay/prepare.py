"""Turn a trip bag into what an engine runs (paper Sections 3 and 5.3): `prepare_trip`.

Time base. Trip times (TripRecord) count from the earliest stamp of the bag. The simulation starts
at `sim_start_s`, the first whole rider period (1 s) at which GPS, rider, battery and motor logs
have all begun, and runs for the whole rider periods until the first of those logs ends. Sim time
t = 0 is trip time `sim_start_s`; the measured series are kept on the sim time base.

Inputs at the rider rate (index j covers sim time [j, j+1) periods):
- throttle and brake: over the samples inside each period [t_j, t_j + 1 s), the mean throttle and
  the brake pressed if it is pressed in at least half of them (brake stays logical); a period
  without samples takes the sample in force (latest stamp <= t_j). Not the single sample in
  force at t_j: loggers stamp a 1 Hz command a few ms AFTER the second at which it changed (the
  bundled trips: 1-23 ms), so the sample in force at t_j is still the previous command and the
  whole ride would lag by one rider period. The mean is also the down-sample of a throttle that
  moves within the second (Section 3's "down-sampling ... from approximately 50 Hz to 1 Hz");
- grade: `road_profile_from_gps` (down-sample to 1 Hz, Table 2 smoothing, eq. 25, slope rules),
  the 1 Hz value in force at each period;
- headwind: the wind report in force (zero-order hold) projected on the GPS heading (eq. 43).

Initial state (Section 5.3: "initialising the terminal voltage and motor speed with their
measured values"):
- SoC from the metadata `initial_soc`, else the logged SoC at the start, else the first measured
  voltage inverted through the OCV map (`soc_from_rest_voltage`), after adding back the series
  drop I*R_s when the pack is under load at that moment (identical to the plain inversion at rest);
- speed from the measured motor speed at the start, converted to m/s with r_wheel / N_sprocket.

The trip's metadata (mass, C_d, A, C_rr, air density) and the initial state are applied to the
configuration with `TwinConfig.with_overrides`.

A ride without throttle (a bag with /telemetry/wheel and no /telemetry/rider, `dtwin import` of
a ride log): the rider model (models/rider.py) follows the logged wheel speed, at the log's own
rate where it is faster than the configured rider rate (`ride_period_s`; rider_rate_hz is
overridden); during period j the rider aims at the speed logged at its end. Grade and heading
come from GPS where the ride has fixes with altitude (flat otherwise); distance from the
wheel (`wheel_distance_m`). The measured motor speed is the wheel speed x N / r_wheel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.io.bag import read_trip_bag
from dtwin_ros.io.record import MotorLog, TripRecord, WheelLog
from dtwin_ros.models.battery import BatteryParams
from dtwin_ros.models.battery_alone import soc_matching_voltage, steady_polarisation_v
from dtwin_ros.models.road import RoadProfile, headwind_mps, road_profile_from_gps, wind_at_times
from dtwin_ros.models.run import DriveInputs
from dtwin_ros.params import TwinConfig, TwinModels, build_models

# Trip metadata key -> configuration node (the '*' node reaches the shared '/**' block).
METADATA_OVERRIDES = {
    'gross_mass_kg': '*',
    'frontal_area_m2': 'vehicle',
    'drag_coefficient': 'vehicle',
    'rolling_resistance_coefficient': 'vehicle',
    'air_density_kgpm3': 'vehicle',
}
RPM_PER_RAD_S = 30.0 / math.pi


@dataclass
class MeasuredSeries:
    """The measured signals on the sim time base (s), restricted to [0, duration_s]."""

    battery_time_s: np.ndarray
    terminal_voltage_v: np.ndarray
    battery_current_a: np.ndarray  # paper sign: > 0 discharging
    battery_power_w: np.ndarray  # V * I, paper sign
    soc: np.ndarray  # fraction 0-1, NaN where not logged
    motor_time_s: np.ndarray
    motor_speed_rpm: np.ndarray

    @property
    def soc_logged(self) -> bool:
        return bool(np.any(np.isfinite(self.soc)))


@dataclass
class PreparedTrip:
    """Everything a replay needs: engine inputs, the configuration for this trip, measurements."""

    name: str
    source: str  # the bag path (or '<record>')
    config: TwinConfig  # with the trip's metadata and initial state applied
    drive: DriveInputs
    road: RoadProfile  # on the trip time base
    sim_start_s: float  # trip time of sim t = 0
    duration_s: float  # whole rider periods covered by every log
    measured: MeasuredSeries
    measured_distance_m: float  # GPS path length (smoothed, Table 2) over the sim span
    initial_soc_source: str  # 'metadata' | 'logged' | 'voltage'
    models: TwinModels  # built once from `config`, for everything that scores or steps the trip
    metadata: dict[str, Any] = field(default_factory=dict)
    trip: TripRecord | None = None
    ride_mode: bool = False  # no throttle: the rider model follows the logged wheel speed

    @property
    def rider_period_s(self) -> float:
        return 1.0 / self.config.node('vehicle')['rider_rate_hz']


def _in_force(sample_time_s: np.ndarray, values: np.ndarray, at_s: np.ndarray) -> np.ndarray:
    """The latest sample with stamp <= t (the first sample before the log begins)."""
    index = np.clip(np.searchsorted(sample_time_s, at_s + 1e-9, side='right') - 1, 0,
                    sample_time_s.size - 1)
    return values[index]


def _period_mean(sample_time_s: np.ndarray, values: np.ndarray, start_s: np.ndarray,
                 period_s: float) -> np.ndarray:
    """Mean of the samples with start <= t < start + period; the sample in force if none."""
    lo = np.searchsorted(sample_time_s, start_s - 1e-9, side='left')
    hi = np.searchsorted(sample_time_s, start_s + period_s - 1e-9, side='left')
    held = _in_force(sample_time_s, values, start_s)
    return np.array([values[a:b].mean() if b > a else h for a, b, h in zip(lo, hi, held,
                                                                           strict=True)])


def _span(logs: dict[str, np.ndarray], period_s: float, source: str) -> tuple[float, int]:
    begin_s = max(float(t[0]) for t in logs.values())
    end_s = min(float(t[-1]) for t in logs.values())
    start_s = math.ceil(begin_s / period_s - 1e-9) * period_s
    steps = int(math.floor((end_s - start_s) / period_s + 1e-9))
    if steps < 2:
        raise DtwinError(f'{source}: the logs overlap for {max(end_s - begin_s, 0.0):.2f} s only; '
                         f'need at least {2 * period_s:g} s of {", ".join(logs)} data')
    return start_s, steps


def _initial_soc(trip: TripRecord, battery: BatteryParams, start_s: float) -> tuple[float, str]:
    if 'initial_soc' in trip.metadata:
        return float(trip.metadata['initial_soc']), 'metadata'
    b = trip.battery
    logged = np.isfinite(b.soc)
    if np.any(logged):
        return float(np.interp(start_s, b.t_s[logged], b.soc[logged])), 'logged'
    voltage_v = float(np.interp(start_s, b.t_s, b.voltage_v))
    current_a = float(np.interp(start_s, b.t_s, b.current_a))
    return soc_matching_voltage(battery, voltage_v, current_a), 'voltage'


def _measured(trip: TripRecord, start_s: float, duration_s: float,
              motor: MotorLog | None = None) -> MeasuredSeries:
    b, m = trip.battery, motor if motor is not None else trip.motor
    assert m is not None
    keep_b = (b.t_s >= start_s - 1e-9) & (b.t_s <= start_s + duration_s + 1e-9)
    keep_m = (m.t_s >= start_s - 1e-9) & (m.t_s <= start_s + duration_s + 1e-9)
    voltage_v = b.voltage_v[keep_b]
    current_a = b.current_a[keep_b]
    return MeasuredSeries(
        battery_time_s=b.t_s[keep_b] - start_s,
        terminal_voltage_v=voltage_v,
        battery_current_a=current_a,
        battery_power_w=voltage_v * current_a,
        soc=b.soc[keep_b],
        motor_time_s=m.t_s[keep_m] - start_s,
        motor_speed_rpm=m.speed_rad_s[keep_m] * RPM_PER_RAD_S,
    )


def wheel_distance_m(wheel: WheelLog) -> np.ndarray:
    """The vehicle's own trip distance at each wheel sample: the logged odometer where every
    sample has one, else the trapezoidal integral of the logged wheel speed."""
    if np.all(np.isfinite(wheel.distance_m)):
        return wheel.distance_m - wheel.distance_m[0]
    steps = 0.5 * (wheel.speed_mps[1:] + wheel.speed_mps[:-1]) * np.diff(wheel.t_s)
    return np.concatenate([[0.0], np.cumsum(steps)])


def motor_log(trip: TripRecord, config: TwinConfig) -> MotorLog:
    """The trip's motor log, or (no motor log) the logged wheel speed x N / r_wheel."""
    vehicle = config.node('vehicle')
    return trip.motor_or_wheel(vehicle['wheel_radius_m'], vehicle['sprocket_ratio'])


def ride_period_s(trip: TripRecord, config: TwinConfig) -> float:
    """The rider period of a ride without throttle: the log's median wheel period where it is
    shorter than the configured one, rounded to a whole number of fast steps."""
    configured_s = 1.0 / config.node('vehicle')['rider_rate_hz']
    t = trip.wheel.t_s if trip.wheel is not None else trip.battery.t_s
    logged_s = float(np.median(np.diff(t))) if t.size > 1 else configured_s
    if logged_s >= configured_s:
        return configured_s
    fast_hz = config.node('vehicle')['fast_rate_hz']
    return max(round(logged_s * fast_hz), 1) / fast_hz


def _ride_road(trip: TripRecord, source: str, period_s: float) -> RoadProfile:
    """Grade and heading from GPS where the ride has fixes with altitude; distance always from
    the wheel (its own speed), on the rider grid."""
    wheel = trip.wheel
    assert wheel is not None
    distance = wheel_distance_m(wheel)
    g = trip.gps
    if g is not None and g.t_s.size >= 2 and trip.metadata.get('gps_altitude') != 'not logged':
        try:
            road = road_profile_from_gps(g.t_s, g.lat_deg, g.lon_deg, g.alt_m, period_s=period_s)
        except ValueError as exc:
            raise DtwinError(f'{source}: /gps/fix: {exc}') from None
        road.distance_m = np.interp(road.time_s, wheel.t_s, distance)
        return road
    grid = np.arange(math.ceil(wheel.t_s[0] / period_s - 1e-9),
                     math.floor(wheel.t_s[-1] / period_s + 1e-9) + 1) * period_s
    zeros = np.zeros(grid.size)
    return RoadProfile(grid, np.interp(grid, wheel.t_s, distance), zeros, zeros, zeros)


def _prepare_ride(trip: TripRecord, source: str, name: str, config: TwinConfig) -> PreparedTrip:
    """A ride without throttle: the rider model follows the logged wheel speed (module doc)."""
    wheel = trip.wheel
    if wheel is None:
        raise DtwinError(f'{source}: no /telemetry/rider (throttle) and no /telemetry/wheel '
                         '(speed): nothing to ride the twin with')
    period_s = ride_period_s(trip, config)
    config = config.with_overrides({'*': {'rider_rate_hz': 1.0 / period_s}})
    models = build_models(config)  # the initial-state overrides below change no model
    logs = {'/telemetry/battery': trip.battery.t_s, '/telemetry/wheel': wheel.t_s}
    start_s, steps = _span(logs, period_s, source)
    grid_s = start_s + period_s * np.arange(steps + 1)
    road = _ride_road(trip, source, period_s)
    trace_mps = np.interp(grid_s, wheel.t_s, wheel.speed_mps)
    heading_deg = _in_force(road.time_s, road.heading_deg, grid_s[:-1])
    w = trip.wind
    wind_mps = headwind_mps(wind_at_times(grid_s[:-1], w.t_s, w.speed_mps),
                            wind_at_times(grid_s[:-1], w.t_s, w.from_deg), heading_deg)
    soc0, soc_source = _initial_soc(trip, models.battery, start_s)
    vehicle = config.node('vehicle')
    speed0_rad_s = float(trace_mps[0]) * vehicle['sprocket_ratio'] / vehicle['wheel_radius_m']
    config = config.with_overrides({'battery': {'initial_soc': soc0},
                                    'motor': {'initial_speed_rpm': speed0_rad_s * RPM_PER_RAD_S}})
    current0_a = float(np.interp(start_s, trip.battery.t_s, trip.battery.current_a))
    drive = DriveInputs(
        throttle=np.zeros(steps), brake=np.zeros(steps, dtype=bool),
        grade_rad=_in_force(road.time_s, road.grade_rad, grid_s[:-1]), headwind_mps=wind_mps,
        initial_soc=soc0, initial_speed_mps=float(trace_mps[0]),
        initial_v_p_v=steady_polarisation_v(models.battery, soc0, current0_a),
        name=name, target_speed_mps=trace_mps[1:])
    duration_s = steps * period_s
    measured = _measured(trip, start_s, duration_s, motor_log(trip, config))
    distance_m = float(np.diff(np.interp([start_s, start_s + duration_s], road.time_s,
                                         road.distance_m))[0])
    return PreparedTrip(name, source, config, drive, road, start_s, duration_s, measured,
                        distance_m, soc_source, models, dict(trip.metadata), trip,
                        ride_mode=True)


def prepare_trip(path_or_record: str | Path | TripRecord,
                 config: TwinConfig) -> PreparedTrip:
    """Read a trip bag (or take a TripRecord) and build the engine inputs, the trip's
    configuration (the caller's, loaded once at its entry point, with the trip's metadata) and
    its models (built once here), and the measured series (module docstring for every choice)."""
    if isinstance(path_or_record, TripRecord):
        trip, source = path_or_record, '<record>'
    else:
        source = str(path_or_record)
        trip = read_trip_bag(path_or_record)
    name = str(trip.metadata.get('name') or Path(source).stem)
    overrides: dict[str, dict[str, Any]] = {}
    for key, node in METADATA_OVERRIDES.items():
        if key in trip.metadata:
            overrides.setdefault(node, {})[key] = trip.metadata[key]
    config = config.with_overrides(overrides)
    if trip.rider is None:
        return _prepare_ride(trip, source, name, config)
    for topic, log in (('/gps/fix', trip.gps), ('/telemetry/motor', trip.motor)):
        if log is None:
            raise DtwinError(f'{source}: {topic}: missing (a trip with throttle needs GPS and '
                             'motor logs)')
    assert trip.gps is not None and trip.motor is not None
    models = build_models(config)  # the initial-state overrides below change no model
    period_s = 1.0 / config.node('vehicle')['rider_rate_hz']
    start_s, steps = _span({'/gps/fix': trip.gps.t_s, '/telemetry/rider': trip.rider.t_s,
                            '/telemetry/battery': trip.battery.t_s,
                            '/telemetry/motor': trip.motor.t_s}, period_s, source)
    grid_s = start_s + period_s * np.arange(steps)
    g = trip.gps
    try:
        road = road_profile_from_gps(g.t_s, g.lat_deg, g.lon_deg, g.alt_m, period_s=period_s)
    except ValueError as exc:
        raise DtwinError(f'{source}: /gps/fix: {exc}') from None
    heading_deg = _in_force(road.time_s, road.heading_deg, grid_s)
    w = trip.wind
    wind_mps = headwind_mps(wind_at_times(grid_s, w.t_s, w.speed_mps),
                            wind_at_times(grid_s, w.t_s, w.from_deg), heading_deg)
    soc0, soc_source = _initial_soc(trip, models.battery, start_s)
    vehicle = config.node('vehicle')
    speed0_rad_s = max(float(np.interp(start_s, trip.motor.t_s, trip.motor.speed_rad_s)), 0.0)
    speed0_mps = speed0_rad_s * vehicle['wheel_radius_m'] / vehicle['sprocket_ratio']
    config = config.with_overrides({'battery': {'initial_soc': soc0},
                                    'motor': {'initial_speed_rpm': speed0_rad_s * RPM_PER_RAD_S}})
    drive = DriveInputs(
        throttle=np.clip(_period_mean(trip.rider.t_s, trip.rider.throttle, grid_s, period_s),
                         0.0, 1.0),
        brake=_period_mean(trip.rider.t_s, trip.rider.brake.astype(np.float64), grid_s,
                           period_s) >= 0.5,
        grade_rad=_in_force(road.time_s, road.grade_rad, grid_s),
        headwind_mps=wind_mps,
        initial_soc=soc0,
        initial_speed_mps=speed0_mps,
        initial_v_p_v=steady_polarisation_v(
            models.battery, soc0, float(np.interp(start_s, trip.battery.t_s,
                                                          trip.battery.current_a))),
        name=name,
    )
    duration_s = steps * period_s
    distance_m = float(np.diff(np.interp([start_s, start_s + duration_s], road.time_s,
                                         road.distance_m))[0])
    return PreparedTrip(name, source, config, drive, road, start_s, duration_s,
                        _measured(trip, start_s, duration_s), distance_m, soc_source, models,
                        dict(trip.metadata), trip)

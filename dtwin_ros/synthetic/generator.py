"""Synthetic trips: a perturbed "real bike" ridden along a target speed, logged like telemetry.

The six bundled trips (`dtwin_ros/synthetic/table10.py`, written by `tools/make_bundled_trips.py`)
are shaped after the paper's Table 10. They are NOT measured data. Each one is made like this:

1. **Plant = the twin, perturbed the way a real bike differs from its twin.** The fused engine
   (`engines/fused.py`) with the in-loop rider (`models/rider.py`, `DriveInputs.target_speed_mps`)
   runs with parameters drawn from a seeded RNG within the paper's spreads: C_d, C_rr and tau_f from
   Table 9 (normal, truncated at one standard deviation), frontal area nominal +- 0.04 m^2 inside
   Table 5's 0.78-0.93 m^2, mass nominal +- 4 kg, air density inside Table 5's 1.182-1.191 kg/m^3,
   aged capacity 96-100 % of nominal (eq. 30's C_aged, unknown in the paper), a BMS SoC error.
2. **A second RC pair in the battery** (the dual-polarisation model of the paper's Section 2.1
   that its twin leaves out, Section 5.4.2): R_p2 10-20 mOhm, tau_p2 200-400 s, applied as a
   post-process on the plant's terminal voltage, V_meas = V_t - V_p2 with V_p2 the eq. 47
   zero-order-hold response to the plant's current. APPROXIMATION: the controller's power is kept,
   I_meas = P / V_meas; the extra charge this current would draw (< 2 %) is not fed back into SoC.
3. **Road and wind.** The grade is a function of distance (smooth waves, mean and max |slope| per
   Table 10) and the wind a gusting AR(1) process; both reach the plant at the rider rate from the
   plant's own distance and heading (a fixed-point iteration over a few runs). Target speeds are
   scaled in the same iteration so the trip covers Table 10's distance in Table 10's time. The
   road is flat where the bike stops (see `Road`). GPS lat/lon follow the distance travelled
   along the route's headings; the altitude integrates the grade.
4. **Sensors.** ~50 Hz logs with +-3 ms sampling jitter per topic; voltage noise then 0.1 V steps,
   current 0.1 A steps, motor speed in whole rpm, SoC in 1 % steps (BMS coulomb count from its
   own, slightly wrong, start), GPS fixes at 10 Hz held by the logger with horizontal error ~1 m
   and altitude error ~1.5 m (AR(1), time-correlated as GPS errors are), one or two GPS dropouts
   of a few samples; throttle and brake are the rider's 1 Hz commands held at 50 Hz (command j
   holds over trip time [j, j+1) s), throttle with small noise through an 8-bit ADC; wind as the
   rider notes it from a weather app (one or two reports, whole km/h, 16 compass points, and off
   from the true wind the plant felt: 60-90 % of the reported speed, direction +- 15 deg).
5. **Trips that start in motion** (Table 10's trips 1, 3, 4; paper Section 5.1) are cut from a
   longer ride: the plant accelerates from rest during a pre-roll that the logs leave out, so the
   battery's polarisation and the rider's state are those of a bike already under way.

The metadata carries the NOMINAL values the twin should use (Tables 5 and 9), never the truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.signal import lfilter

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.io.record import BatteryLog, GpsTrack, MotorLog, RiderLog, TripRecord, WindReports
from dtwin_ros.models.rider import DEFAULT_RIDER, RiderParams
from dtwin_ros.models.road import EARTH_RADIUS_M
from dtwin_ros.models.run import DriveInputs, RunResult
from dtwin_ros.params import TwinConfig, build_models, load_config, rates

# Table 9: (mean, standard deviation) of the coast-down results.
DRAG_COEFFICIENT = {'upright': (0.68, 0.14), 'low_drag': (0.61, 0.054), 'upright_two': (0.64, 0.15)}
ROLLING_RESISTANCE = {1: (0.01, 0.0045), 2: (0.013, 0.0047)}
COULOMB_FRICTION_NM = (2.17, 0.049)
FRONTAL_AREA_RANGE_M2 = (0.78, 0.93)  # Table 5
AIR_DENSITY_RANGE_KGPM3 = (1.182, 1.191)  # Table 5

LOG_RATE_HZ = 50.0  # paper Section 3: inputs logged at ~50 Hz
JITTER_S = 0.003
VOLTAGE_STEP_V, VOLTAGE_NOISE_V = 0.1, 0.05
CURRENT_STEP_A, CURRENT_NOISE_A = 0.1, 0.15
SPEED_NOISE_RPM = 1.5
THROTTLE_NOISE = 0.004
THROTTLE_STEP = 1.0 / 255.0  # 8-bit throttle ADC
GPS_FIX_RATE_HZ = 10.0  # receiver update rate; the logger holds the latest fix at ~50 Hz
GPS_HORIZONTAL_SIGMA_M, GPS_HORIZONTAL_TAU_S = 1.0, 10.0
GPS_ALTITUDE_SIGMA_M, GPS_ALTITUDE_TAU_S, GPS_WHITE_SIGMA_M = 1.5, 30.0, 0.3
PREROLL_ACCEL_MPS2, PREROLL_HOLD_S = 0.9, 30.0
MAX_TARGET_KMH = 88.0  # the twin's flat-road top speed is ~85 km/h
ITERATIONS = 5
STOP_FLAT_SIGMA_M = 60.0


@dataclass(frozen=True)
class TripSpec:
    """One synthetic trip: Table 10's row plus the choices that make it a ride."""

    name: str  # bag file stem, e.g. 'trip1_flat_high_speed'
    description: str
    seed: int
    distance_km: float  # Table 10 total distance
    avg_speed_kmh: float  # Table 10 average speed
    max_slope_deg: float  # Table 10 maximum absolute slope
    mean_slope_deg: float  # 0 for flat trips; the sign of a constant up/downhill
    wind_report_kmh: float  # Table 10 maximum wind speed: what the weather app said
    wind_from_deg: float  # reported direction the wind blows from
    mass_kg: float  # Table 5: 229.2 (one rider) or 313.2 (with a passenger)
    riders: int  # 1 or 2 (selects Table 9's C_rr row)
    posture: str  # key of DRAG_COEFFICIENT (Table 9)
    frontal_area_m2: float  # nominal, within Table 5's range
    air_density_kgpm3: float  # nominal, within Table 5's range
    initial_soc: float  # BMS reading at the start of the pre-roll
    starts_in_motion: bool  # Table 10 trips 1, 3, 4 (Section 5.1)
    speed_points: tuple[tuple[float, float], ...]  # (t_s, km/h), linear in between
    heading_points: tuple[tuple[float, float], ...]  # (distance m, heading deg from north)
    start_lat_deg: float = -33.93  # Stellenbosch
    start_lon_deg: float = 18.86
    start_alt_m: float = 120.0
    start_unix_s: int = 1_741_600_000  # 2025-03-10, any fixed epoch keeps bags reproducible
    wobble_kmh: float = 0.0  # throttle modulation: target wobble amplitude (trip 4)
    rider: RiderParams = DEFAULT_RIDER

    @property
    def duration_s(self) -> int:
        return int(round(self.distance_km / self.avg_speed_kmh * 3600.0))


@dataclass
class PlantTruth:
    """What the "real bike" was: the values the twin does not know."""

    mass_kg: float
    drag_coefficient: float
    rolling_resistance_coefficient: float
    frontal_area_m2: float
    air_density_kgpm3: float
    coulomb_friction_nm: float
    capacity_ah: float
    soc_offset: float  # true SoC - BMS SoC
    r_p2_ohm: float
    tau_p2_s: float
    wind_mean_mps: float
    wind_from_deg: float

    def overrides(self) -> dict[str, dict[str, Any]]:
        return {'*': {'gross_mass_kg': self.mass_kg},
                'vehicle': {'drag_coefficient': self.drag_coefficient,
                            'rolling_resistance_coefficient': self.rolling_resistance_coefficient,
                            'frontal_area_m2': self.frontal_area_m2,
                            'air_density_kgpm3': self.air_density_kgpm3},
                'motor': {'coulomb_friction_nm': self.coulomb_friction_nm},
                'battery': {'capacity_ah': self.capacity_ah}}


@dataclass
class GeneratedTrip:
    """The trip as logged, plus the truth behind it (for tests and bags/README.md)."""

    record: TripRecord
    truth: PlantTruth
    plant: RunResult  # the whole plant run, pre-roll included, every fast step
    preroll_s: int
    grade_rad: np.ndarray  # true grade at each rider step of the plant run
    headwind_mps: np.ndarray  # true headwind at each rider step
    distance_m: float  # true distance of the logged part
    duration_s: float  # length of the logged part
    summary: dict[str, float] = field(default_factory=dict)


def _truncated_normal(rng: np.random.Generator, mean: float, std: float) -> float:
    """Normal draw truncated at one standard deviation (rejection, so reproducible)."""
    while True:
        z = rng.standard_normal()
        if abs(z) <= 1.0:
            return mean + std * z


def draw_truth(spec: TripSpec, rng: np.random.Generator, capacity_ah: float) -> PlantTruth:
    """The plant's parameters, drawn within the paper's spreads (module docstring, item 1)."""
    nominal_rr = ROLLING_RESISTANCE[spec.riders]
    area = spec.frontal_area_m2 + rng.uniform(-0.04, 0.04)
    wind_mean = (spec.wind_report_kmh / 3.6 * rng.uniform(0.6, 0.9) if spec.wind_report_kmh > 0
                 else rng.uniform(0.3, 0.8))
    wind_from = (spec.wind_from_deg + rng.normal(0.0, 15.0) if spec.wind_report_kmh > 0
                 else rng.uniform(0.0, 360.0))
    return PlantTruth(
        mass_kg=spec.mass_kg + float(np.clip(rng.normal(0.0, 2.0), -4.0, 4.0)),
        drag_coefficient=_truncated_normal(rng, *DRAG_COEFFICIENT[spec.posture]),
        rolling_resistance_coefficient=_truncated_normal(rng, *nominal_rr),
        frontal_area_m2=float(np.clip(area, *FRONTAL_AREA_RANGE_M2)),
        air_density_kgpm3=rng.uniform(*AIR_DENSITY_RANGE_KGPM3),
        coulomb_friction_nm=_truncated_normal(rng, *COULOMB_FRICTION_NM),
        capacity_ah=capacity_ah * rng.uniform(0.96, 1.0),
        soc_offset=float(np.clip(rng.normal(0.0, 0.01), -0.02, 0.02)),
        r_p2_ohm=rng.uniform(0.010, 0.020),
        tau_p2_s=rng.uniform(200.0, 400.0),
        wind_mean_mps=wind_mean,
        wind_from_deg=float(wind_from % 360.0),
    )


def ar1(rng: np.random.Generator, n: int, sigma: float, tau_s: float, dt_s: float) -> np.ndarray:
    """Stationary AR(1) noise with standard deviation sigma and correlation time tau_s."""
    phi = math.exp(-dt_s / tau_s)
    e = rng.normal(0.0, sigma * math.sqrt(1.0 - phi * phi), n)
    e[0] = rng.normal(0.0, sigma)
    return lfilter([1.0], [1.0, -phi], e)


class Road:
    """Grade, altitude, heading and position as functions of distance along the route.

    The grade is three smooth waves (wavelengths 250-1600 m) scaled to Table 10's maximum absolute
    slope around the trip's mean slope. Where the bike stops, the road is flattened (a Gaussian
    window of STOP_FLAT_SIGMA_M): the plant has electrical braking only (paper Section 5.1) and
    regeneration ends below 10 km/h (Section 4.3), so on a slope it would never come to rest.
    """

    def __init__(self, spec: TripSpec, rng: np.random.Generator, start_m: float) -> None:
        self.s_m = np.arange(math.floor(start_m) - 10.0, spec.distance_km * 1500.0 + 500.0)
        lam = rng.uniform([250.0, 500.0, 900.0], [450.0, 850.0, 1600.0])
        phase = rng.uniform(0.0, 2 * math.pi, 3)
        w = sum(a * np.sin(2 * math.pi * self.s_m / lk + p)
                for a, lk, p in zip((0.5, 0.8, 1.0), lam, phase, strict=True))
        inside = (self.s_m >= 0) & (self.s_m <= spec.distance_km * 1000.0)
        peak = w[inside][np.argmax(np.abs(w[inside]))]
        if spec.mean_slope_deg != 0 and np.sign(peak) != np.sign(spec.mean_slope_deg):
            w, peak = -w, -peak
        amp = spec.max_slope_deg - abs(spec.mean_slope_deg)
        self.base_grade_rad = np.radians(spec.mean_slope_deg + amp * w / abs(peak))
        headings = np.unwrap(np.radians([h for _, h in spec.heading_points]))
        self.heading_rad = np.interp(self.s_m, [s for s, _ in spec.heading_points], headings)
        self.lat0_rad = math.radians(spec.start_lat_deg)
        self.spec = spec
        self.inside = inside
        self.set_stops(np.zeros(0))

    def set_stops(self, stops_m: np.ndarray) -> None:
        """Flatten the road around the stops (then rescale to Table 10's maximum slope) and
        integrate position and altitude again."""
        flat = np.ones_like(self.s_m)
        for stop_m in stops_m:
            flat *= 1.0 - np.exp(-0.5 * ((self.s_m - stop_m) / STOP_FLAT_SIGMA_M) ** 2)
        grade = self.base_grade_rad * flat
        self.grade_rad = grade * (math.radians(self.spec.max_slope_deg)
                                  / np.max(np.abs(grade[self.inside])))
        ds = np.diff(self.s_m, prepend=self.s_m[0])
        horizontal = ds * np.cos(self.grade_rad)
        self.north_m = np.cumsum(horizontal * np.cos(self.heading_rad))
        self.east_m = np.cumsum(horizontal * np.sin(self.heading_rad))
        self.alt_m = np.cumsum(ds * np.sin(self.grade_rad))
        zero = int(np.searchsorted(self.s_m, 0.0))
        self.north_m -= self.north_m[zero]
        self.east_m -= self.east_m[zero]
        self.alt_m += self.spec.start_alt_m - self.alt_m[zero]

    def at(self, s_m: np.ndarray, name: str) -> np.ndarray:
        return np.interp(s_m, self.s_m, getattr(self, name))

    def lat_lon_deg(self, north_m: np.ndarray, east_m: np.ndarray) -> tuple[np.ndarray, ...]:
        lat = self.spec.start_lat_deg + np.degrees(north_m / EARTH_RADIUS_M)
        lon = self.spec.start_lon_deg + np.degrees(east_m / (EARTH_RADIUS_M
                                                             * math.cos(self.lat0_rad)))
        return lat, lon


def stop_positions_m(target_mps: np.ndarray, distance_m: np.ndarray) -> np.ndarray:
    """Mean distance over each block of zero target speed that follows motion."""
    stopped = target_mps <= 0.0
    starts = np.flatnonzero(stopped[1:] & ~stopped[:-1]) + 1
    stops = []
    for start in starts:
        end = start + int(np.argmax(~stopped[start:])) if np.any(~stopped[start:]) \
            else stopped.size
        stops.append(float(np.mean(distance_m[start:end])))
    return np.array(stops)


def target_speed_mps(spec: TripSpec, rng: np.random.Generator) -> np.ndarray:
    """Target speed at each rider step (1 Hz) of the logged part, with the trip's wobble."""
    t = np.arange(spec.duration_s + 1, dtype=float)
    points = np.array(spec.speed_points)
    v_kmh = np.interp(t, points[:, 0], points[:, 1])
    if spec.wobble_kmh > 0:
        period_s = rng.uniform(5.0, 8.0, 2)
        phase = rng.uniform(0.0, 2 * math.pi, 2)
        wobble = (np.sin(2 * math.pi * t / period_s[0] + phase[0])
                  + 0.5 * np.sin(2 * math.pi * t / period_s[1] + phase[1]))
        v_kmh = np.where(v_kmh > 0, v_kmh + spec.wobble_kmh / 1.5 * wobble, 0.0)
    return np.maximum(v_kmh, 0.0) / 3.6


def _preroll(v0_mps: float) -> np.ndarray:
    if v0_mps <= 0:
        return np.zeros(0)
    ramp = np.arange(0.0, v0_mps, PREROLL_ACCEL_MPS2)
    return np.concatenate([ramp, np.full(int(PREROLL_HOLD_S), v0_mps)])


def run_plant(spec: TripSpec, truth: PlantTruth, road: Road, gust: np.ndarray,
              gust_deg: np.ndarray, target: np.ndarray, config: TwinConfig
              ) -> tuple[RunResult, int, np.ndarray, np.ndarray, float]:
    """Iterate: plant run -> distance per rider step -> grade and headwind there; target speeds
    scaled until the logged part covers Table 10's distance. Returns the last run (every fast step),
    the pre-roll length in rider steps, the grade and headwind it ran with, the speed scale used."""
    plant_config = config.with_overrides(truth.overrides())
    models = build_models(plant_config)
    dt_s, spr = rates(plant_config)
    scale = 1.0
    previous: tuple[np.ndarray, np.ndarray] | None = None  # (rider step - cut, distance m)
    want_m = spec.distance_km * 1000.0
    for iteration in range(ITERATIONS):
        used_scale = scale
        logged = np.minimum(target * scale, MAX_TARGET_KMH / 3.6)
        pre = _preroll(logged[0] if spec.starts_in_motion else 0.0)
        speeds = np.concatenate([pre, logged])
        n = speeds.size
        steps = np.arange(n) - pre.size  # rider steps relative to the cut
        if previous is None:  # first guess: the target's distance
            distance_m = np.concatenate([[0.0], np.cumsum(speeds)[:-1]]) - np.sum(pre)
        else:  # the last run's distance (its pre-roll may have had another length)
            distance_m = np.interp(steps, *previous)
        road.set_stops(stop_positions_m(speeds, distance_m))
        grade = road.at(distance_m, 'grade_rad')
        heading = road.at(distance_m, 'heading_rad')
        wind_from = np.radians(truth.wind_from_deg + gust_deg[:n])
        headwind = truth.wind_mean_mps * gust[:n] * np.cos(wind_from - heading)
        drive = DriveInputs(np.zeros(n), np.zeros(n), grade, headwind, truth.soc_offset
                            + spec.initial_soc, name=spec.name, target_speed_mps=speeds)
        last = iteration == ITERATIONS - 1
        result = run_fused(models, drive, dt_s, spr, record_every=1 if last else spr,
                           rider=spec.rider)
        per_step = result['distance_m'][::spr] if last else result['distance_m']
        previous = (steps, per_step[:n] - per_step[pre.size])
        scale *= want_m / max(float(previous[1][pre.size + spec.duration_s]), 1.0)
    return result, int(pre.size), grade, headwind, used_scale


def _sample_times(rng: np.random.Generator, duration_s: float) -> np.ndarray:
    """~50 Hz sampling instants with +-3 ms jitter, stamped to the microsecond; every logger
    starts at t = 0."""
    t = np.arange(int(duration_s * LOG_RATE_HZ)) / LOG_RATE_HZ
    t += rng.uniform(-JITTER_S, JITTER_S, t.size)
    t[0] = 0.0
    return np.round(t, 6)


def _quantise(values: np.ndarray, step: float) -> np.ndarray:
    return np.round(np.rint(values / step) * step, 6)


def _wind_reports(spec: TripSpec, rng: np.random.Generator) -> WindReports:
    """What the rider noted from a weather app: whole km/h and one of 16 compass points."""
    if spec.wind_report_kmh <= 0:
        return WindReports([0.0], [0.0], [0.0])
    second_kmh = round(spec.wind_report_kmh * rng.uniform(0.8, 1.0))
    second_from = (spec.wind_from_deg + 22.5 * rng.integers(-1, 2)) % 360.0
    return WindReports([0.0, float(round(spec.duration_s / 2))],
                       [spec.wind_report_kmh / 3.6, second_kmh / 3.6],
                       [spec.wind_from_deg % 360.0, second_from])


def _gps(road: Road, rng: np.random.Generator, t_s: np.ndarray, fix_s_m: np.ndarray) -> GpsTrack:
    """Fixes at GPS_FIX_RATE_HZ (fix_s_m: true distance at each fix epoch), each logged sample
    holding the latest fix; AR(1) errors per fix; one or two dropouts of a few samples."""
    dt_s = 1.0 / GPS_FIX_RATE_HZ
    n = fix_s_m.size
    north = road.at(fix_s_m, 'north_m') + ar1(rng, n, GPS_HORIZONTAL_SIGMA_M,
                                               GPS_HORIZONTAL_TAU_S, dt_s)
    east = road.at(fix_s_m, 'east_m') + ar1(rng, n, GPS_HORIZONTAL_SIGMA_M,
                                             GPS_HORIZONTAL_TAU_S, dt_s)
    alt = (road.at(fix_s_m, 'alt_m') + ar1(rng, n, GPS_ALTITUDE_SIGMA_M, GPS_ALTITUDE_TAU_S, dt_s)
           + rng.normal(0.0, GPS_WHITE_SIGMA_M, n))
    lat, lon = road.lat_lon_deg(north, east)
    epoch = np.minimum(np.floor(t_s * GPS_FIX_RATE_HZ).astype(np.int64), n - 1)
    keep = np.ones(t_s.size, dtype=bool)
    for _ in range(1 if t_s[-1] < 300 else 2):  # dropouts: a gap of a few samples
        start = int(rng.integers(int(0.1 * t_s.size), int(0.9 * t_s.size)))
        keep[start:start + int(rng.integers(5, 30))] = False
    epoch = epoch[keep]
    return GpsTrack(t_s[keep], np.round(lat[epoch], 8), np.round(lon[epoch], 8),
                    np.round(alt[epoch], 2))


def _metadata(spec: TripSpec, initial_soc: float) -> dict[str, Any]:
    return {
        'name': spec.name,
        'description': f'{spec.description} SYNTHETIC: made by dtwin_ros/synthetic/generator.py '
                       f'(seed {spec.seed}), shaped after Table 10 of the paper; not measured.',
        'gross_mass_kg': spec.mass_kg,
        'frontal_area_m2': spec.frontal_area_m2,
        'drag_coefficient': DRAG_COEFFICIENT[spec.posture][0],
        'rolling_resistance_coefficient': ROLLING_RESISTANCE[spec.riders][0],
        'air_density_kgpm3': spec.air_density_kgpm3,
        'initial_soc': initial_soc,
        'synthetic': True,
    }


def generate_trip(spec: TripSpec, config: TwinConfig | None = None) -> GeneratedTrip:
    """Ride the perturbed plant along the spec's target speed and log it (module docstring)."""
    config = load_config() if config is None else config
    seeds = np.random.SeedSequence(spec.seed).spawn(5)
    rng_truth, rng_road, rng_target, rng_wind, rng_sensor = (np.random.default_rng(s)
                                                             for s in seeds)
    nominal_ah = config.node('battery')['capacity_ah']
    truth = draw_truth(spec, rng_truth, nominal_ah)
    road = Road(spec, rng_road, start_m=-2000.0)
    target = target_speed_mps(spec, rng_target)
    n_wind = spec.duration_s + 400
    gust = np.maximum(1.0 + ar1(rng_wind, n_wind, 0.2, 15.0, 1.0), 0.0)
    gust_deg = ar1(rng_wind, n_wind, 10.0, 30.0, 1.0)
    plant, pre_s, grade, headwind, scale = run_plant(spec, truth, road, gust, gust_deg, target,
                                                     config)
    dt_s, spr = rates(config)
    cut = pre_s * spr
    duration_s = float(spec.duration_s)

    def at(t_s: np.ndarray, channel: str) -> np.ndarray:
        return plant[channel][np.rint(t_s / dt_s).astype(np.int64) + cut]

    # battery: second RC pair as a post-process, power kept (module docstring, item 2)
    decay = math.exp(-dt_s / truth.tau_p2_s)
    current = plant['battery_current_a']
    v_p2 = lfilter([1.0 - decay], [1.0, -decay], truth.r_p2_ohm * current)
    v_meas = plant['battery_voltage_v'] - v_p2
    i_meas = plant['battery_voltage_v'] * current / v_meas
    soc0 = spec.initial_soc + truth.soc_offset
    bms = spec.initial_soc - (soc0 - plant['soc']) * truth.capacity_ah / nominal_ah
    tb = _sample_times(rng_sensor, duration_s)
    idx = np.rint(tb / dt_s).astype(np.int64) + cut
    battery = BatteryLog(
        tb, _quantise(v_meas[idx] + rng_sensor.normal(0, VOLTAGE_NOISE_V, tb.size), VOLTAGE_STEP_V),
        _quantise(i_meas[idx] + rng_sensor.normal(0, CURRENT_NOISE_A, tb.size), CURRENT_STEP_A),
        np.clip(np.round(bms[idx], 2), 0.0, 1.0))
    tm = _sample_times(rng_sensor, duration_s)
    rpm = at(tm, 'motor_speed_rad_s') * 30.0 / math.pi
    rpm = np.maximum(np.rint(rpm + rng_sensor.normal(0, SPEED_NOISE_RPM, tm.size)), 0.0)
    motor = MotorLog(tm, rpm * math.pi / 30.0)
    tr = _sample_times(rng_sensor, duration_s)
    throttle = at(tr, 'throttle')
    noisy = np.clip(_quantise(throttle + rng_sensor.normal(0, THROTTLE_NOISE, tr.size),
                              THROTTLE_STEP), 0.0, 1.0)
    rider = RiderLog(tr, np.where(throttle > 0.02, noisy, throttle).astype(np.float32),
                     at(tr, 'brake') > 0.0)  # the lever is pressed at any demand
    tg = _sample_times(rng_sensor, duration_s)
    s0_m = plant['distance_m'][cut]
    fix_t_s = np.arange(int(duration_s * GPS_FIX_RATE_HZ) + 1) / GPS_FIX_RATE_HZ
    gps = _gps(road, rng_sensor, tg, at(fix_t_s, 'distance_m') - s0_m)
    record = TripRecord(gps, rider, battery, motor, _wind_reports(spec, rng_wind),
                        _metadata(spec, float(battery.soc[0])), spec.start_unix_s * 10**9)
    distance_m = float(plant['distance_m'][cut + int(duration_s / dt_s)] - s0_m)
    trip = GeneratedTrip(record, truth, plant, pre_s, grade, headwind, distance_m, duration_s)
    trip.summary = {**summarise(trip), 'target_scale': scale}
    return trip


def summarise(trip: GeneratedTrip) -> dict[str, float]:
    """Table 10's columns (true distance/speed/slope) and Table 12's measured energy."""
    b = trip.record.battery
    power_w = b.voltage_v * b.current_a
    energy_wh = float(np.sum(0.5 * (power_w[1:] + power_w[:-1]) * np.diff(b.t_s))) / 3600.0
    logged = slice(trip.preroll_s, trip.preroll_s + int(round(trip.duration_s)))
    cut_s = float(trip.preroll_s)
    t_s = trip.plant['time_s']
    speed_mps = trip.plant['vehicle_speed_mps'][(t_s >= cut_s) & (t_s <= cut_s + trip.duration_s)]
    return {
        'duration_s': trip.duration_s,
        'distance_km': trip.distance_m / 1000.0,
        'avg_speed_kmh': trip.distance_m / trip.duration_s * 3.6,
        'max_speed_kmh': float(np.max(speed_mps) * 3.6),
        'max_slope_deg': float(np.degrees(np.max(np.abs(trip.grade_rad[logged])))),
        'energy_wh': energy_wh,
        'wh_per_km': energy_wh / (trip.distance_m / 1000.0),
    }

"""A recorded or planned route -> the 1 Hz road and speed the twin rides (`RouteProfile`), and
the ride itself (`predict_route`).

Input: `RouteFixes` (io/route_input.py). Output per 1 Hz sample: path length, smoothed altitude,
grade (rad, + uphill), heading (deg from north), the speed to follow (m/s) and the headwind (m/s,
+ opposes motion). The paper's GPS preprocessing (Section 3, Table 2, eq. 25; `models/road.py`)
runs on real GPS faults first:

1. jumps: a fix implying more than MAX_FIX_SPEED_MPS from the last kept fix is left out;
2. 1 Hz down-sampling (mean per second; seconds without fixes interpolated in a straight line);
3. distance: with a recorded speed (the vehicle's own wheel speed, or a logger's Doppler
   speed), the path steps are the recorded speed's (trapezoid, every row with a speed, fixes or
   not); GPS gives position, heading and grade, and distance only across a logging gap (> GAP_S
   without a speed) with the rider moving at one end; a gap with the rider stopped at both ends
   adds none. Without a recorded speed, GPS steps, where the net motion over STOP_WINDOW_S
   decides "stopped" (wander is not distance);
4. Table 2 smoothing of Δx and h; eq. 25 grade over a baseline of at least 5 m (the 5 m rule,
   made to work for slow riders) and the maximum-slope rule.

The speed followed is the recorded speed, else the GPS speed; a file without timestamps is ridden
at the rider's cruise speed (CRUISE_KMH) and `speed_source` says so. docs/ROUTE.md: why.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.route_input import RouteFixes
from dtwin_ros.models import road
from dtwin_ros.models.run import DriveInputs, RunResult
from dtwin_ros.params import TwinModels

PERIOD_S = 1.0  # Section 3: inputs down-sampled to 1 Hz
MAX_FIX_SPEED_MPS = 50.0  # estimate: 180 km/h, beyond any ride this twin is for -> a GPS jump
GAP_S = 5.0  # estimate: > 2x the slowest regular logger here (phone GPS, ~2 s)
STOP_SPEED_MPS = 0.5  # estimate: below 1.8 km/h a consumer GPS step (2-5 m error) is wander
STOP_WINDOW_S = 10  # without a recorded speed: net motion over 10 s decides "stopped"
SPEED_DISAGREE = 1.5  # estimate: recorded vs GPS path over a ride beyond 1.5x: noted
SPEED_UNIT_FACTOR = 1.25  # ... within 3.6 / 1.25 to 3.6 x 1.25: a km/h-m/s mistake, an error
CRUISE_KMH = 40.0  # Table 10: the flat low-speed trips 2, 5, 6 average 36-40 km/h


@dataclass(frozen=True)
class RouteProfile:
    """The road and the speed to follow at 1 Hz; arrays of equal length."""

    time_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    distance_m: np.ndarray  # cumulative path length x[n] after smoothing
    altitude_raw_m: np.ndarray  # 1 Hz altitude before smoothing
    altitude_m: np.ndarray  # Table 2 smoothed h[n]
    grade_rad: np.ndarray
    heading_deg: np.ndarray
    speed_mps: np.ndarray  # the speed the rider follows
    recorded_speed_mps: np.ndarray | None
    headwind_mps: np.ndarray
    gps_distance_m: float  # path length of the GPS fixes alone (jumps left out, no fusion)
    speed_source: str
    notes: list[str] = field(default_factory=list)
    timed: bool = True  # False: the file had no timestamps (ridden at the cruise speed)

    @property
    def ascent_m(self) -> float:
        return float(np.sum(np.clip(np.diff(self.altitude_m), 0.0, None)))

    @property
    def descent_m(self) -> float:
        return float(-np.sum(np.clip(np.diff(self.altitude_m), None, 0.0)))


def drop_jumps(t_s: np.ndarray, lat: np.ndarray, lon: np.ndarray,
               max_speed_mps: float = MAX_FIX_SPEED_MPS) -> np.ndarray:
    """Mask of fixes kept: each within max_speed_mps x elapsed time of the last kept fix."""
    step = road.step_distance_m(lat, lon)
    dt = np.diff(t_s, prepend=t_s[0])
    keep = np.ones(t_s.size, dtype=bool)
    if not np.any(step[1:] > max_speed_mps * dt[1:] + 1e-9):
        return keep
    last = 0
    for i in range(1, t_s.size):
        d = float(road.haversine_m(lat[last], lon[last], lat[i], lon[i]))
        if d > max_speed_mps * (t_s[i] - t_s[last]) + 1e-9:
            keep[i] = False
        else:
            last = i
    return keep


def net_speed_mps(lat1: np.ndarray, lon1: np.ndarray, window: int = STOP_WINDOW_S) -> np.ndarray:
    """Net speed at 1 Hz: distance between the mean positions of the `window` s before and
    after each sample, over `window` s. GPS wander averages out; a path-length sum would not."""
    kernel = np.ones(window)

    def mean_before(x: np.ndarray) -> np.ndarray:  # mean of x[n-window+1 .. n], shrinking at 0
        return np.convolve(x, kernel)[:x.size] / np.minimum(np.arange(1, x.size + 1), window)

    lat_b, lon_b = mean_before(lat1), mean_before(lon1)
    lat_a, lon_a = mean_before(lat1[::-1])[::-1], mean_before(lon1[::-1])[::-1]
    return road.haversine_m(lat_b, lon_b, lat_a, lon_a) / (window * PERIOD_S)


def grade_over_baseline(distance_m: np.ndarray, altitude_m: np.ndarray,
                        min_step_m: float = road.MIN_STEP_FOR_GRADE_M,
                        max_abs_grade_rad: float = road.MAX_ABS_GRADE_RAD) -> np.ndarray:
    """Eq. 25 over a baseline of at least `min_step_m`: θ[n] = arctan((h[n] − h[m]) /
    (x[n] − x[m])), m the latest sample at least min_step_m behind n. Where every 1 Hz step is
    5 m or more (the paper's motorcycle) m = n − 1 and this is eq. 25 with its 5 m rule; a bike at
    15 km/h (4 m/s) gets a 2-sample baseline instead of a slope copied from a few long steps.
    Samples without a baseline, then slopes beyond max_abs_grade_rad, take the nearest valid."""
    x, h = distance_m, altitude_m
    m = np.searchsorted(x, x - min_step_m, side='right') - 1
    has_base = m >= 0
    theta = np.zeros(x.size)
    n = np.flatnonzero(has_base)
    theta[n] = np.arctan((h[n] - h[m[n]]) / (x[n] - x[m[n]]))
    valid = has_base & (np.abs(theta) <= max_abs_grade_rad)
    if not np.any(valid):
        return np.zeros(x.size)
    index = np.flatnonzero(valid)
    nearest = index[np.clip(np.searchsorted(index, np.arange(x.size)), 0, index.size - 1)]
    before = index[np.clip(np.searchsorted(index, np.arange(x.size)) - 1, 0, index.size - 1)]
    pick = np.where(np.abs(before - np.arange(x.size)) <= np.abs(nearest - np.arange(x.size)),
                    before, nearest)
    return np.where(valid, theta, theta[pick])


def check_speed_unit(fixes: RouteFixes, recorded_mps: np.ndarray, dx_m: np.ndarray,
                     in_gap: np.ndarray, notes: list[str]) -> None:
    """DtwinError when the recorded speed's path is 3.6x off the GPS path (within a factor
    SPEED_UNIT_FACTOR) over the whole ride: m/s read as km/h, or the reverse. Other
    disagreements beyond SPEED_DISAGREE are a note."""
    gps_m = float(np.sum(dx_m[~in_gap]))
    rec_m = float(np.sum(recorded_mps[~in_gap])) * PERIOD_S
    if gps_m < 100.0 or rec_m <= 0.0:
        return
    ratio = rec_m / gps_m
    if 1.0 / SPEED_DISAGREE <= ratio <= SPEED_DISAGREE:
        return
    if not 3.6 / SPEED_UNIT_FACTOR <= max(ratio, 1.0 / ratio) <= 3.6 * SPEED_UNIT_FACTOR:
        notes.append(f'column {fixes.speed_column}: the recorded speed covers {ratio:.2f}x the '
                     'GPS path; one of them is unreliable')
        return
    hint = 'speed_mps' if ratio < 1 else 'speed_kmh'
    column = fixes.speed_column.split(' (as ')[0]
    raise DtwinError(f'{fixes.source}: column {fixes.speed_column}: the recorded speed '
                     f'covers {ratio:.2f}x the GPS path, a km/h-m/s factor; try '
                     f"--map '{column}={hint}'")


def _gap_mask(t_raw: np.ndarray, grid_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(grid samples strictly inside a > GAP_S logging gap, index of the fix before each)."""
    before = np.clip(np.searchsorted(t_raw, grid_s, side='right') - 1, 0, t_raw.size - 1)
    after = np.clip(before + 1, 0, t_raw.size - 1)
    inside = (t_raw[after] - t_raw[before] > GAP_S) & (grid_s > t_raw[before]) & \
        (grid_s < t_raw[after])
    return inside, before


def _fused_steps(fixes: RouteFixes, t_raw: np.ndarray, t_k: np.ndarray, grid_s: np.ndarray,
                 lat1: np.ndarray, lon1: np.ndarray, dx: np.ndarray, in_gap: np.ndarray,
                 before: np.ndarray, notes: list[str]) -> tuple[np.ndarray, np.ndarray | None]:
    """Rule 3: the 1 Hz path steps, from the recorded speed where there is one, else GPS with
    stops and wander taken out; (steps m, recorded speed on the grid or None)."""
    recorded = None
    if fixes.speed_mps is not None:
        speed_t = fixes.speed_time_s if fixes.speed_time_s is not None else t_raw
        speed_v = fixes.speed_all_mps if fixes.speed_all_mps is not None else fixes.speed_mps
        speed_grid_s, recorded = road.downsample_mean(speed_t, speed_v, PERIOD_S)
        recorded = np.interp(grid_s, speed_grid_s, recorded)
        check_speed_unit(fixes, recorded, dx, in_gap, notes)
        speed_gap, speed_before = _gap_mask(speed_t, grid_s)
        after = np.clip(speed_before + 1, 0, speed_t.size - 1)
        stopped_gap = speed_gap & (speed_v[speed_before] < STOP_SPEED_MPS) & \
            (speed_v[after] < STOP_SPEED_MPS)
        wheel = np.zeros(dx.size)
        wheel[1:] = 0.5 * (recorded[1:] + recorded[:-1]) * PERIOD_S
        dx = np.where(speed_gap, dx, wheel)
    else:
        stopped_gap = in_gap & (dx < STOP_SPEED_MPS * PERIOD_S)  # straight line: constant speed
        if fixes.time_s is not None:
            still = ~in_gap & (net_speed_mps(lat1, lon1) < STOP_SPEED_MPS)
            if np.any(still & (dx > 0)):
                notes.append(f'{int(np.sum(still & (dx > 0)))} s of GPS wander while stopped '
                             'not counted as distance')
                dx = np.where(still, 0.0, dx)
    if np.any(stopped_gap):
        notes.append(f'{int(stopped_gap.sum())} s of logging gaps with the rider stopped')
        dx = np.where(stopped_gap, 0.0, dx)
    return dx, recorded


def profile_route(fixes: RouteFixes, cruise_kmh: float = CRUISE_KMH,
                  max_grade_rad: float = road.MAX_ABS_GRADE_RAD) -> RouteProfile:
    """The RouteProfile of a route file's fixes; DtwinError when there is nothing to ride."""
    notes: list[str] = []
    src = fixes.source
    lat, lon, alt = fixes.lat_deg, fixes.lon_deg, fixes.alt_m
    if fixes.time_s is None:
        cruise_mps = cruise_kmh / 3.6
        path_m = np.cumsum(road.step_distance_m(lat, lon))
        if path_m[-1] <= 0.0:
            raise DtwinError(f'{src}: every fix at the same place: no route to ride')
        t_raw = path_m / cruise_mps
        if t_raw[-1] < 2.0 * PERIOD_S:
            raise DtwinError(f'{src}: route of {path_m[-1]:.1f} m: too short to ride')
        source = f'rider cruise speed {cruise_kmh:g} km/h (the file has no timestamps)'
        notes.append(f'no timestamps: ridden at the rider\'s cruise speed, {cruise_kmh:g} km/h '
                     '(--cruise-kmh)')
    else:
        t_raw = fixes.time_s
        source = 'recorded speed' if fixes.speed_mps is not None else 'GPS speed'
    keep = drop_jumps(t_raw, lat, lon) if fixes.time_s is not None else np.ones(lat.size, bool)
    if not np.all(keep):
        notes.append(f'{int((~keep).sum())} GPS jump(s) left out (> {MAX_FIX_SPEED_MPS:g} m/s '
                     'from the last good fix)')
    t_k = t_raw[keep]
    # Section 3 down-sampling: the mean per second of a logger's fixes; a planned route's points
    # (any spacing, pseudo-times) are interpolated at each second instead.
    downsample = road.downsample_mean if fixes.time_s is not None else road.downsample_sample
    try:
        grid_s, lat1 = downsample(t_k, lat[keep], PERIOD_S)
        _, lon1 = downsample(t_k, lon[keep], PERIOD_S)
        _, alt1 = downsample(t_k, alt[keep], PERIOD_S)
    except ValueError as exc:
        raise DtwinError(f'{src}: {exc}') from None
    if grid_s.size < 3:
        raise DtwinError(f'{src}: the fixes span {grid_s.size} whole second(s); too short')
    dx = road.step_distance_m(lat1, lon1)
    gps_distance_m = float(dx.sum())
    in_gap, before = _gap_mask(t_k, grid_s)
    dx, recorded = _fused_steps(fixes, t_raw, t_k, grid_s, lat1, lon1, dx, in_gap, before, notes)
    dx[1:] = road.gaussian_smooth(dx[1:], road.PATH_SIGMA_SAMPLES, road.PATH_KERNEL_SAMPLES)
    h = road.gaussian_smooth(alt1, road.ALTITUDE_SIGMA_SAMPLES, road.ALTITUDE_KERNEL_SAMPLES)
    distance_m = np.cumsum(dx)
    if distance_m[-1] <= 0.0:
        raise DtwinError(f'{src}: the rider never moves: no route to ride')
    grade = grade_over_baseline(distance_m, h, road.MIN_STEP_FOR_GRADE_M, max_grade_rad)
    heading = road.heading_deg(lat1, lon1)
    if fixes.time_s is None:
        speed = np.full(grid_s.size, cruise_kmh / 3.6)
    elif recorded is not None:
        speed = np.where(in_gap, dx / PERIOD_S, recorded)
    else:
        speed = dx / PERIOD_S
    headwind = np.zeros(grid_s.size)
    if fixes.wind_speed_mps is not None and fixes.wind_from_deg is not None:
        wind_mps = road.wind_at_times(grid_s, t_raw, fixes.wind_speed_mps)
        from_deg = road.wind_at_times(grid_s, t_raw, fixes.wind_from_deg)
        headwind = road.headwind_mps(wind_mps, from_deg, heading)
    return RouteProfile(grid_s - grid_s[0], lat1, lon1, distance_m, alt1, h, grade, heading,
                        np.clip(speed, 0.0, None), recorded, headwind, gps_distance_m, source,
                        notes, fixes.time_s is not None)


def drive_inputs(profile: RouteProfile, rider_dt_s: float, initial_soc: float,
                 name: str) -> DriveInputs:
    """The rider-rate inputs: during period [t_j, t_j+1) the rider aims at the speed due at
    t_j+1 (as `dtwin cycle` does); grade and headwind at t_j."""
    t = profile.time_s
    grid_s = np.arange(0.0, t[-1] + 1e-9, rider_dt_s)
    if grid_s.size < 2:
        raise DtwinError(f'{name}: route shorter than one rider period ({rider_dt_s:g} s)')
    target = np.interp(grid_s, t, profile.speed_mps)
    grade = np.interp(grid_s, t, profile.grade_rad)
    wind = np.interp(grid_s, t, profile.headwind_mps)
    n = grid_s.size - 1
    return DriveInputs(np.zeros(n), np.zeros(n), grade[:-1], wind[:-1], initial_soc, name=name,
                       initial_speed_mps=float(target[0]) if profile.timed else 0.0,
                       target_speed_mps=target[1:])


def predict_route(models: TwinModels, profile: RouteProfile, dt_s: float, spr: int,
                  initial_soc: float, name: str) -> RunResult:
    """Ride the profile with the fused engine and its rider model; one record per rider step."""
    drive = drive_inputs(profile, dt_s * spr, initial_soc, name)
    return run_fused(models, drive, dt_s, spr, record_every=spr)

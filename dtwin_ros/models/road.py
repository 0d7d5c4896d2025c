"""Road preprocessing: GPS track -> 1 Hz road gradient and heading (paper Section 3, Table 2).

Pipeline (paper Section 3, Figure 4b):

1. down-sample the ~50 Hz GPS fixes to 1 Hz (`downsample_mean`, `downsample_sample`);
2. path-length increments Δx[n] from consecutive fixes (`step_distance_m`, haversine);
3. Gaussian smoothing (Table 2): Δx with σ = 0.75 samples, kernel 5; altitude h with σ = 1.80
   samples, kernel 11 (`gaussian_smooth`);
4. gradient θ[n] = arctan(Δh/Δx), Δh = h[n] − h[n−1], Δx = x[n] − x[n−1] (eq. 25);
5. slopes with Δx < 5 m are replaced by the nearest slope with Δx ≥ 5 m, then slopes whose
   magnitude exceeds the drive cycle's maximum slope are replaced by the nearest valid one
   (`grade_rad`).

`road_profile_from_gps` runs the whole pipeline. Heading and headwind (for the wind input of the
vehicle model, v_wind of eq. 43) come from the same 1 Hz track.

Pure numpy; no ROS imports.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EARTH_RADIUS_M = 6_371_008.8  # mean Earth radius (IUGG), m

# Table 2: Gaussian smoothing parameters (samples at 1 Hz).
PATH_SIGMA_SAMPLES = 0.75
PATH_KERNEL_SAMPLES = 5
ALTITUDE_SIGMA_SAMPLES = 1.80
ALTITUDE_KERNEL_SAMPLES = 11

MIN_STEP_FOR_GRADE_M = 5.0  # Section 3: slopes with Δx < 5 m are replaced
MAX_ABS_GRADE_RAD = float(np.deg2rad(10.0))  # estimate: Table 10 trips stay within 5°
MIN_STEP_FOR_HEADING_M = 1.0  # estimate: below this the GPS bearing is noise


@dataclass(frozen=True)
class RoadProfile:
    """The processed road at 1 Hz: one entry per sample, all arrays of equal length."""

    time_s: np.ndarray  # trip time of each sample, s
    distance_m: np.ndarray  # cumulative smoothed path length x[n], m
    altitude_m: np.ndarray  # smoothed altitude h[n], m
    grade_rad: np.ndarray  # road gradient θ[n], rad (eq. 25), positive uphill
    heading_deg: np.ndarray  # direction of travel, degrees clockwise from north, [0, 360)


def _as_1d(name: str, values: np.ndarray) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 1:
        raise ValueError(f'{name}: expected a 1-D array, got shape {array.shape}')
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{name}: contains NaN or infinite values')
    return array


def _whole_seconds_s(time_s: np.ndarray, period_s: float) -> np.ndarray:
    if time_s.size == 0:
        raise ValueError('time_s: empty')
    if np.any(np.diff(time_s) < 0):
        raise ValueError('time_s: not sorted in increasing order')
    first = np.ceil(time_s[0] / period_s)
    last = np.floor(time_s[-1] / period_s)
    if last < first:
        raise ValueError(f'time_s: spans no whole multiple of {period_s} s')
    return np.arange(first, last + 1) * period_s


def downsample_sample(
    time_s: np.ndarray, values: np.ndarray, period_s: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Down-sample by linear interpolation at each whole multiple of `period_s` (Section 3).

    Returns (grid time s, values on the grid); the grid spans the whole seconds inside the data.
    """
    t = _as_1d('time_s', time_s)
    v = _as_1d('values', values)
    grid_s = _whole_seconds_s(t, period_s)
    return grid_s, np.interp(grid_s, t, v)


def downsample_mean(
    time_s: np.ndarray, values: np.ndarray, period_s: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Down-sample by averaging the samples within ±period/2 of each whole second (Section 3).

    A bin without samples takes the value interpolated from its neighbours.
    """
    t = _as_1d('time_s', time_s)
    v = _as_1d('values', values)
    if t.shape != v.shape:
        raise ValueError(f'time_s and values differ in length: {t.size} != {v.size}')
    grid_s = _whole_seconds_s(t, period_s)
    bin_index = np.floor(t / period_s + 0.5).astype(np.int64) - int(round(grid_s[0] / period_s))
    inside = (bin_index >= 0) & (bin_index < grid_s.size)
    sums = np.bincount(bin_index[inside], weights=v[inside], minlength=grid_s.size)
    counts = np.bincount(bin_index[inside], minlength=grid_s.size)
    filled = counts > 0
    out = np.empty(grid_s.size)
    out[filled] = sums[filled] / counts[filled]
    if not np.all(filled):
        out[~filled] = np.interp(grid_s[~filled], t, v)
    return grid_s, out


def haversine_m(
    lat1_deg: np.ndarray, lon1_deg: np.ndarray, lat2_deg: np.ndarray, lon2_deg: np.ndarray
) -> np.ndarray:
    """Great-circle distance between two points (haversine formula), m."""
    phi1, phi2 = np.radians(lat1_deg), np.radians(lat2_deg)
    dphi = phi2 - phi1
    dlambda = np.radians(np.asarray(lon2_deg) - np.asarray(lon1_deg))
    a = np.sin(dphi / 2.0) ** 2 + np.cos(phi1) * np.cos(phi2) * np.sin(dlambda / 2.0) ** 2
    return 2.0 * EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))


def step_distance_m(lat_deg: np.ndarray, lon_deg: np.ndarray) -> np.ndarray:
    """Path-length increments Δx[n] = x[n] − x[n−1] between consecutive fixes, m; Δx[0] = 0."""
    lat = _as_1d('lat_deg', lat_deg)
    lon = _as_1d('lon_deg', lon_deg)
    dx_m = np.zeros(lat.size)
    dx_m[1:] = haversine_m(lat[:-1], lon[:-1], lat[1:], lon[1:])
    return dx_m


def gaussian_kernel(sigma_samples: float, size_samples: int) -> np.ndarray:
    """Normalised Gaussian kernel of odd length `size_samples` (Table 2)."""
    if size_samples < 1 or size_samples % 2 == 0:
        raise ValueError(f'kernel size must be a positive odd number, got {size_samples}')
    if sigma_samples <= 0:
        raise ValueError(f'sigma must be positive, got {sigma_samples}')
    offsets = np.arange(size_samples) - size_samples // 2
    kernel = np.exp(-0.5 * (offsets / sigma_samples) ** 2)
    return kernel / kernel.sum()


def gaussian_smooth(values: np.ndarray, sigma_samples: float, size_samples: int) -> np.ndarray:
    """Gaussian smoothing with the kernel of Table 2; at the ends the kernel is truncated and
    renormalised (the window shrinks), so a constant series is left unchanged."""
    v = _as_1d('values', values)
    kernel = gaussian_kernel(sigma_samples, size_samples)
    if v.size == 0:
        return v.copy()
    weighted = np.convolve(v, kernel, mode='full')
    weight = np.convolve(np.ones_like(v), kernel, mode='full')
    start = size_samples // 2
    return weighted[start:start + v.size] / weight[start:start + v.size]


def _nearest_valid(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Replace values[~valid] by the value at the nearest valid index (ties take the earlier)."""
    valid_index = np.flatnonzero(valid)
    if valid_index.size == 0:
        raise ValueError('no valid sample to copy from')
    index = np.arange(values.size)
    right = np.clip(np.searchsorted(valid_index, index), 0, valid_index.size - 1)
    left = np.clip(right - 1, 0, valid_index.size - 1)
    use_left = np.abs(index - valid_index[left]) <= np.abs(valid_index[right] - index)
    nearest = np.where(use_left, valid_index[left], valid_index[right])
    return np.where(valid, values, values[nearest])


def grade_rad(
    dx_m: np.ndarray,
    altitude_m: np.ndarray,
    min_step_m: float = MIN_STEP_FOR_GRADE_M,
    max_abs_grade_rad: float = MAX_ABS_GRADE_RAD,
) -> np.ndarray:
    """Road gradient θ[n] = arctan(Δh/Δx) (eq. 25) with the slope rules of Section 3.

    dx_m[n] is the (smoothed) path-length increment x[n] − x[n−1] (dx_m[0] unused) and
    altitude_m[n] the (smoothed) altitude h[n]. Slopes with Δx < `min_step_m` are replaced by the
    nearest slope with Δx ≥ `min_step_m`; then slopes with |θ| > `max_abs_grade_rad` (the drive
    cycle's maximum slope) are replaced by the nearest remaining one. θ[0] has no Δ and is
    treated like a short step. A track that never moves `min_step_m` in one step is flat (θ = 0).
    """
    dx = _as_1d('dx_m', dx_m)
    h = _as_1d('altitude_m', altitude_m)
    if dx.shape != h.shape:
        raise ValueError(f'dx_m and altitude_m differ in length: {dx.size} != {h.size}')
    if max_abs_grade_rad <= 0:
        raise ValueError(f'max_abs_grade_rad must be positive, got {max_abs_grade_rad}')
    theta = np.zeros(dx.size)
    long_step = np.zeros(dx.size, dtype=bool)
    long_step[1:] = dx[1:] >= min_step_m
    if not np.any(long_step):
        return theta
    dh = np.diff(h)
    theta[1:][long_step[1:]] = np.arctan(dh[long_step[1:]] / dx[1:][long_step[1:]])  # eq. 25
    theta = _nearest_valid(theta, long_step)
    in_range = np.abs(theta) <= max_abs_grade_rad
    if not np.any(in_range):
        raise ValueError(
            f'every slope exceeds max_abs_grade_rad = {max_abs_grade_rad:.4g} rad; '
            'check the altitude data or raise the limit'
        )
    return _nearest_valid(theta, in_range)


def bearing_deg(
    lat1_deg: np.ndarray, lon1_deg: np.ndarray, lat2_deg: np.ndarray, lon2_deg: np.ndarray
) -> np.ndarray:
    """Initial great-circle bearing from point 1 to point 2, degrees clockwise from north."""
    phi1, phi2 = np.radians(lat1_deg), np.radians(lat2_deg)
    dlambda = np.radians(np.asarray(lon2_deg) - np.asarray(lon1_deg))
    y = np.sin(dlambda) * np.cos(phi2)
    x = np.cos(phi1) * np.sin(phi2) - np.sin(phi1) * np.cos(phi2) * np.cos(dlambda)
    return np.mod(np.degrees(np.arctan2(y, x)), 360.0)


def heading_deg(
    lat_deg: np.ndarray, lon_deg: np.ndarray, min_step_m: float = MIN_STEP_FOR_HEADING_M
) -> np.ndarray:
    """Direction of travel per sample: bearing from fix n−1 to fix n, degrees from north.

    Steps shorter than `min_step_m` (standing still, GPS jitter) take the nearest valid heading;
    sample 0 takes the heading of the first valid step. A track that never moves gives 0.
    """
    lat = _as_1d('lat_deg', lat_deg)
    lon = _as_1d('lon_deg', lon_deg)
    heading = np.zeros(lat.size)
    moved = np.zeros(lat.size, dtype=bool)
    moved[1:] = step_distance_m(lat, lon)[1:] >= min_step_m
    if not np.any(moved):
        return heading
    heading[1:] = bearing_deg(lat[:-1], lon[:-1], lat[1:], lon[1:])
    return _nearest_valid(heading, moved)


def headwind_mps(
    wind_speed_mps: np.ndarray | float,
    wind_from_deg: np.ndarray | float,
    heading_deg: np.ndarray | float,
) -> np.ndarray:
    """Wind component opposing motion, m/s: v_wind = v_w·cos(from − heading) (eq. 43).

    Positive is a headwind: wind blowing FROM the direction of travel gives +speed, a tailwind
    gives −speed, a pure crosswind 0.
    """
    angle_rad = np.radians(np.asarray(wind_from_deg, dtype=np.float64) - heading_deg)
    return np.asarray(wind_speed_mps, dtype=np.float64) * np.cos(angle_rad)


def wind_at_times(
    time_s: np.ndarray, report_time_s: np.ndarray, report_values: np.ndarray
) -> np.ndarray:
    """Sparse wind reports held until the next one (zero-order hold, latest report ≤ t).

    Samples before the first report take the first report; no reports give zeros.
    """
    t = _as_1d('time_s', time_s)
    rt = _as_1d('report_time_s', report_time_s)
    rv = _as_1d('report_values', report_values)
    if rt.size == 0:
        return np.zeros(t.size)
    index = np.clip(np.searchsorted(rt, t, side='right') - 1, 0, rt.size - 1)
    return rv[index]


def road_profile_from_gps(
    time_s: np.ndarray,
    lat_deg: np.ndarray,
    lon_deg: np.ndarray,
    alt_m: np.ndarray,
    max_abs_grade_rad: float = MAX_ABS_GRADE_RAD,
    min_step_m: float = MIN_STEP_FOR_GRADE_M,
    period_s: float = 1.0,
) -> RoadProfile:
    """GPS fixes (any rate) -> 1 Hz RoadProfile (Section 3: down-sample, Table 2, eq. 25)."""
    grid_s, lat_1hz = downsample_mean(time_s, lat_deg, period_s)
    _, lon_1hz = downsample_mean(time_s, lon_deg, period_s)
    _, alt_1hz = downsample_mean(time_s, alt_m, period_s)
    dx_m = step_distance_m(lat_1hz, lon_1hz)  # dx_m[0] = 0 is not a step: keep it out
    dx_m[1:] = gaussian_smooth(dx_m[1:], PATH_SIGMA_SAMPLES, PATH_KERNEL_SAMPLES)
    h_m = gaussian_smooth(alt_1hz, ALTITUDE_SIGMA_SAMPLES, ALTITUDE_KERNEL_SAMPLES)
    return RoadProfile(
        time_s=grid_s,
        distance_m=np.cumsum(dx_m),
        altitude_m=h_m,
        grade_rad=grade_rad(dx_m, h_m, min_step_m, max_abs_grade_rad),
        heading_deg=heading_deg(lat_1hz, lon_1hz),
    )

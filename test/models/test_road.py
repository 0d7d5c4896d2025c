"""Road preprocessing (paper Section 3, Table 2, eq. 25)."""

import numpy as np
import pytest

from dtwin_ros.models import road

LAT0_DEG = -33.93  # Stellenbosch
LON0_DEG = 18.86


def _north_track(duration_s: float, speed_mps: float, climb_mps: float, rate_hz: float = 50.0):
    """Straight track due north at constant speed and climb rate, sampled at `rate_hz`."""
    t_s = np.arange(0.0, duration_s, 1.0 / rate_hz)
    north_m = speed_mps * t_s
    lat_deg = LAT0_DEG + np.degrees(north_m / road.EARTH_RADIUS_M)
    lon_deg = np.full_like(t_s, LON0_DEG)
    alt_m = 100.0 + climb_mps * t_s
    return t_s, lat_deg, lon_deg, alt_m


def test_constant_three_percent_slope_gives_arctan_003_in_the_interior():
    # 10 m/s with 0.3 m/s climb: Δh/Δx = 0.03 everywhere; smoothing a ramp is exact away from
    # the ends. The first and last 1 Hz bins are half full (bins are centred on whole seconds),
    # and the altitude kernel (11) spreads that over 5 samples, so θ[n] = f(h[n] - h[n-1]) is
    # exact from n = 7.
    t_s, lat, lon, alt = _north_track(120.0, 10.0, 0.3)
    profile = road.road_profile_from_gps(t_s, lat, lon, alt)
    interior = slice(7, -7)
    np.testing.assert_allclose(profile.grade_rad[interior], np.arctan(0.03), atol=1e-6)
    assert profile.time_s[0] == 0.0 and np.all(np.diff(profile.time_s) == 1.0)
    np.testing.assert_allclose(np.diff(profile.distance_m)[5:-5], 10.0, rtol=1e-6)
    np.testing.assert_allclose(profile.heading_deg, 0.0, atol=1e-6)
    assert len({a.size for a in (profile.time_s, profile.distance_m, profile.altitude_m,
                                 profile.grade_rad, profile.heading_deg)}) == 1


def test_downhill_is_negative():
    t_s, lat, lon, alt = _north_track(60.0, 15.0, -0.75)  # -5 %
    profile = road.road_profile_from_gps(t_s, lat, lon, alt)
    np.testing.assert_allclose(profile.grade_rad[7:-7], np.arctan(-0.05), atol=1e-6)


def test_short_steps_take_the_nearest_long_step_slope():
    # n:      0    1     2     3(short) 4(short) 5     6
    dx_m = [0.0, 10.0, 10.0, 2.0, 2.0, 10.0, 10.0]
    h_m = [0.0, 0.1, 0.3, 10.0, 10.1, 10.6, 11.0]
    # long-step slopes: θ1 = atan(0.01), θ2 = atan(0.02), θ5 = atan(0.05), θ6 = atan(0.04);
    # n=3 is nearest to n=2, n=4 nearest to n=5, n=0 (no Δ) nearest to n=1.
    expected = np.arctan([0.01, 0.01, 0.02, 0.02, 0.05, 0.05, 0.04])
    np.testing.assert_allclose(road.grade_rad(dx_m, h_m), expected, rtol=1e-12)


def test_short_step_tie_takes_the_earlier_slope():
    dx_m = [0.0, 10.0, 1.0, 10.0]
    h_m = [0.0, 0.1, 5.0, 5.3]  # θ1 = atan(0.01), θ3 = atan(0.03); n=2 equidistant
    np.testing.assert_allclose(road.grade_rad(dx_m, h_m), np.arctan([0.01, 0.01, 0.01, 0.03]))


def test_slope_outliers_replaced_by_nearest_valid():
    dx_m = np.array([0.0, 10.0, 10.0, 10.0, 10.0, 10.0])
    h_m = np.array([0.0, 0.1, 0.3, 3.3, 0.6, 1.0])
    # slopes: .01, .02, .30 (16.7°, spike up), -.27 (-15.1°, back down), .04
    expected = np.arctan([0.01, 0.01, 0.02, 0.02, 0.04, 0.04])
    np.testing.assert_allclose(road.grade_rad(dx_m, h_m), expected, rtol=1e-12)
    # a looser limit keeps them
    loose = road.grade_rad(dx_m, h_m, max_abs_grade_rad=np.deg2rad(20.0))
    np.testing.assert_allclose(loose[3:5], np.arctan([0.30, -0.27]), rtol=1e-12)


def test_stationary_track_is_flat_and_all_outliers_raise():
    assert np.all(road.grade_rad([0.0, 1.0, 0.5], [0.0, 3.0, 1.0]) == 0.0)
    with pytest.raises(ValueError, match='every slope exceeds'):
        road.grade_rad([0.0, 10.0, 10.0], [0.0, 5.0, 10.0])


def test_gaussian_kernel_and_smoothing():
    kernel = road.gaussian_kernel(0.75, 5)
    assert kernel.size == 5 and kernel.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(kernel, kernel[::-1])
    # σ = 0.75: weights ∝ exp(-k²/1.125) -> centre/neighbour = exp(1/1.125) = 2.4324
    assert kernel[2] / kernel[1] == pytest.approx(np.exp(1 / 1.125))
    np.testing.assert_allclose(road.gaussian_smooth(np.full(20, 7.5), 1.8, 11), 7.5)
    with pytest.raises(ValueError):
        road.gaussian_kernel(1.0, 4)


def test_downsample_mean_and_sample():
    t_s = np.arange(0.0, 10.0, 0.02)
    grid_s, mean = road.downsample_mean(t_s, 2.0 * t_s)
    np.testing.assert_array_equal(grid_s, np.arange(0.0, 10.0))
    # bin n holds t = n-0.5 ... n+0.48 (mean n-0.01); bin 0 holds 0 ... 0.48 (mean 0.24)
    np.testing.assert_allclose(mean[1:], 2.0 * (grid_s[1:] - 0.01), atol=1e-9)
    assert mean[0] == pytest.approx(0.48)
    _, sampled = road.downsample_sample(t_s, 2.0 * t_s)
    np.testing.assert_allclose(sampled, 2.0 * grid_s, atol=1e-12)
    # a gap leaves empty bins: they are interpolated
    keep = (t_s < 3.0) | (t_s > 6.0)
    grid_s, mean = road.downsample_mean(t_s[keep], np.ones(keep.sum()))
    assert grid_s.size == 10 and np.all(mean == 1.0)


def test_haversine_one_degree_of_latitude():
    assert road.haversine_m(0.0, 0.0, 1.0, 0.0) == pytest.approx(111_195.08, rel=1e-6)


def test_heading_east_and_hold_when_stopped():
    lat = np.full(5, LAT0_DEG)
    lon = LON0_DEG + np.array([0.0, 1e-4, 2e-4, 2e-4, 3e-4])  # ≈9.2 m steps east, one stop
    np.testing.assert_allclose(road.heading_deg(lat, lon), 90.0, atol=0.01)


@pytest.mark.parametrize(
    ('from_deg', 'heading', 'expected'),
    [(0.0, 0.0, 5.0), (180.0, 0.0, -5.0), (90.0, 0.0, 0.0), (270.0, 270.0, 5.0),
     (45.0, 0.0, 5.0 * np.cos(np.pi / 4))],
)
def test_headwind_positive_when_wind_comes_from_ahead(from_deg, heading, expected):
    assert road.headwind_mps(5.0, from_deg, heading) == pytest.approx(expected, abs=1e-12)


def test_wind_reports_held_until_next():
    held = road.wind_at_times([0.0, 5.0, 10.0, 15.0, 20.0], [5.0, 15.0], [2.0, 4.0])
    np.testing.assert_array_equal(held, [2.0, 2.0, 2.0, 4.0, 4.0])
    assert np.all(road.wind_at_times([0.0, 1.0], [], []) == 0.0)


def test_nan_input_raises():
    with pytest.raises(ValueError, match='altitude_m'):
        road.grade_rad([0.0, 10.0], [0.0, np.nan])

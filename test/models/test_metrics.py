"""Validation metrics (paper Tables 11-14) against hand-computed values."""

import math

import numpy as np
import pytest
from scipy import stats

from dtwin_ros.models import metrics

# predicted p = [1, 2, 3, 4], measured m = [1, 3, 2, 6]
#   errors p - m = [0, -1, 1, -2]
#   MAE   = (0 + 1 + 1 + 2) / 4              = 1.0
#   RMSE  = sqrt((0 + 1 + 1 + 4) / 4)        = sqrt(1.5) = 1.2247448714
#   range = 6 - 1                            = 5
#   NRMSE = 1.2247448714 / 5                 = 0.2449489743
#   r: dp = [-1.5, -0.5, 0.5, 1.5], dm = [-2, 0, -1, 3]
#      Σdp·dm = 3 + 0 - 0.5 + 4.5 = 7, Σdp² = 5, Σdm² = 14 -> r = 7 / sqrt(70) = 0.8366600265
P = np.array([1.0, 2.0, 3.0, 4.0])
M = np.array([1.0, 3.0, 2.0, 6.0])


def test_score_hand_computed():
    result = metrics.score(P, M)
    assert result == pytest.approx(
        {'mae': 1.0, 'rmse': math.sqrt(1.5), 'range': 5.0, 'nrmse': math.sqrt(1.5) / 5.0,
         'r': 7.0 / math.sqrt(70.0)}, rel=1e-12)
    assert result['r'] == pytest.approx(stats.pearsonr(P, M).statistic, rel=1e-12)


def test_single_metrics_agree_with_score():
    assert metrics.mae(P, M) == 1.0
    assert metrics.rmse(P, M) == pytest.approx(1.2247448714)
    assert metrics.measured_range(M) == 5.0
    assert metrics.nrmse(P, M) == pytest.approx(0.2449489743)
    assert metrics.pearson_r(P, M) == pytest.approx(0.8366600265)


def test_perfect_and_anticorrelated():
    assert metrics.score(M, M) == pytest.approx({'mae': 0.0, 'rmse': 0.0, 'range': 5.0,
                                                  'nrmse': 0.0, 'r': 1.0})
    assert metrics.pearson_r(-M, M) == pytest.approx(-1.0)


def test_constant_measured_gives_nan_nrmse_and_r():
    result = metrics.score([1.0, 2.0, 3.0], [0.0, 0.0, 0.0])
    assert math.isnan(result['nrmse']) and math.isnan(result['r'])
    assert result['mae'] == 2.0


@pytest.mark.parametrize('func', [metrics.mae, metrics.rmse, metrics.nrmse, metrics.pearson_r,
                                  metrics.score])
def test_nan_input_raises_naming_the_argument(func):
    with pytest.raises(ValueError, match=r'measured: 1 NaN .* index 2'):
        func(P, [1.0, 3.0, np.nan, 6.0])
    with pytest.raises(ValueError, match='predicted'):
        func([np.inf, 2.0, 3.0, 4.0], M)


def test_length_mismatch_raises():
    with pytest.raises(ValueError, match='differ in length'):
        metrics.score(P, M[:3])


def test_energy_trapezoid_and_wh_per_km():
    # (100 + 200)/2 · 1800 s + (200 + 300)/2 · 1800 s = 720 000 J = 200 Wh; over 2 km: 100 Wh/km
    energy = metrics.energy_wh([100.0, 200.0, 300.0], [0.0, 1800.0, 3600.0])
    assert energy == pytest.approx(200.0)
    assert metrics.wh_per_km(energy, 2000.0) == pytest.approx(100.0)
    with pytest.raises(ValueError):
        metrics.wh_per_km(200.0, 0.0)


def test_error_and_percent_like_table_12_trip_3():
    # Table 12, trip 3: 86.87 predicted, 85.77 measured -> 1.10 Wh/km, 1.28 %
    error, pct = metrics.error_and_percent(86.87, 85.77)
    assert error == pytest.approx(1.10)
    assert round(pct, 2) == 1.28


def test_energy_score_row():
    t_s = np.array([0.0, 1800.0, 3600.0])
    row = metrics.energy_score([110.0, 220.0, 330.0], [100.0, 200.0, 300.0], t_s, 2000.0)
    assert row['energy_measured_wh'] == pytest.approx(200.0)
    assert row['energy_predicted_wh'] == pytest.approx(220.0)
    assert row['wh_per_km_error'] == pytest.approx(10.0)
    assert row['wh_per_km_error_pct'] == pytest.approx(10.0)


def test_align_on_measured_stamps_and_on_a_grid():
    # predicted at 0, 1, 2, 3 s (value = 10 t); measured at 0.5 ... 4.5 s
    tp = np.arange(4.0)
    tm = np.arange(0.5, 5.0)
    t, p, m = metrics.align(tp, 10.0 * tp, tm, 2.0 * tm)
    np.testing.assert_array_equal(t, [0.5, 1.5, 2.5])
    np.testing.assert_allclose(p, [5.0, 15.0, 25.0])
    np.testing.assert_allclose(m, [1.0, 3.0, 5.0])
    t, p, _ = metrics.align(tp, 10.0 * tp, tm, 2.0 * tm, period_s=0.25)
    assert t[0] == 0.5 and t[-1] == 3.0 and t.size == 11
    with pytest.raises(ValueError, match='do not overlap'):
        metrics.align(tp, tp, tm + 10.0, tm)

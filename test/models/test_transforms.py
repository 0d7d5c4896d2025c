"""Clarke/Park transforms (eq. 6-14)."""

import math

import numpy as np
import pytest

from dtwin_ros.models.transforms import abc_to_dq, dq_to_abc


def test_round_trip_dq_abc_dq():
    rng = np.random.default_rng(1)
    for d, q, theta in rng.uniform(-400, 400, size=(50, 3)):
        a, b, c = dq_to_abc(d, q, theta)
        assert a + b + c == pytest.approx(0.0, abs=1e-9)
        assert abc_to_dq(a, b, c, theta) == pytest.approx((d, q), abs=1e-9)


def test_balanced_three_phase_set_is_a_d_axis_vector():
    amplitude, theta = 100.0, 0.7
    a = amplitude * math.cos(theta)
    b = amplitude * math.cos(theta - 2 * math.pi / 3)
    c = amplitude * math.cos(theta + 2 * math.pi / 3)
    assert abc_to_dq(a, b, c, theta) == pytest.approx((amplitude, 0.0), abs=1e-9)


def test_inverse_clarke_matches_eq_8_to_10():
    # v_alpha = 1, v_beta = 0 at theta = 0 -> (1, -1/2, -1/2)
    assert dq_to_abc(1.0, 0.0, 0.0) == pytest.approx((1.0, -0.5, -0.5))
    # v_beta = 1 -> (0, sqrt3/2, -sqrt3/2)
    assert dq_to_abc(0.0, 1.0, 0.0) == pytest.approx((0.0, math.sqrt(3) / 2, -math.sqrt(3) / 2))

"""The closed forms of models/lagged_shaft.py against direct integration of the same torque."""

import math

import numpy as np
import pytest

from dtwin_ros.models.lagged_shaft import (
    angle_gain,
    brake_breaks,
    lag_integral,
    net_torque,
    piece_torque,
    quadratic_in_lag,
    shaft_motion,
    speed_gain,
)
from dtwin_ros.models.motor import friction_brake_nm

LAG_S = 0.5
INV_J = 1.0 / 1.25


def net(k, c1, c2, t):
    e = np.exp(-t / LAG_S)
    return k + c1 * e + c2 * e * e


def test_quadratic_in_lag_recovers_the_coefficients():
    c0, c1, c2 = 3.0, -2.0, 0.5

    def f(e):
        return c0 + c1 * e + c2 * e * e

    assert quadratic_in_lag(f(0.0), f(0.5), f(1.0)) == pytest.approx((c0, c1, c2), abs=1e-12)


def test_integrals_match_the_trapezoidal_rule_on_a_fine_grid():
    k, c1, c2 = -1.5, 20.0, -3.0
    t = np.linspace(0.0, 1.0, 200_001)
    torque = net(k, c1, c2, t)
    assert lag_integral(k, c1, c2, LAG_S, 1.0) == pytest.approx(np.trapezoid(torque, t),
                                                                rel=1e-9)
    speed = 2.0 + INV_J * np.concatenate([[0.0], np.cumsum(
        0.5 * (torque[1:] + torque[:-1]) * np.diff(t))])
    assert 2.0 + speed_gain(k, c1, c2, LAG_S, 0.0, 1.0, INV_J) == pytest.approx(speed[-1],
                                                                              rel=1e-9)
    assert angle_gain(2.0, k, c1, c2, LAG_S, 0.0, 1.0, INV_J) == pytest.approx(
        np.trapezoid(speed, t), rel=1e-8)


def test_a_decelerating_shaft_stops_and_restarts_when_the_torque_rises():
    # constant deceleration: stops at w0 / (|k| / J) and stays (no rising torque)
    t_stop, t_go = shaft_motion(-2.0, 0.0, 0.0, LAG_S, 0.5, 1.0, INV_J)
    assert t_stop == pytest.approx(0.5 / (2.0 * INV_J), rel=1e-9) and t_go == 1.0
    # a torque rising through the resistance: the shaft stops, then goes where the net torque
    # turns positive, k + c1 e = 0
    k, c1 = 1.0, -3.0
    t_stop, t_go = shaft_motion(k, c1, 0.0, LAG_S, 0.05, 1.0, INV_J)
    assert 0.0 < t_stop < t_go < 1.0
    assert t_go == pytest.approx(-LAG_S * math.log(-k / c1), rel=1e-9)
    assert 0.05 + speed_gain(k, c1, 0.0, LAG_S, 0.0, t_stop, INV_J) == pytest.approx(0.0,
                                                                                   abs=1e-9)
    # a shaft that keeps moving never stops
    assert shaft_motion(1.0, 0.0, 0.0, LAG_S, 3.0, 1.0, INV_J) == (1.0, 1.0)


@pytest.mark.parametrize('brake_nm', [0.0, 5.0, 12.0, 40.0])
def test_brake_pieces_reproduce_the_blended_net_torque(brake_nm):
    """Regeneration building up through the lag (tau_e = -17 (1 - e) + 4 e: driving, then
    braking) against a brake demand: on each piece of brake_breaks, piece_torque is
    tau_e - resistance - motor.friction_brake_nm (regeneration first, friction the rest)."""
    c0, c1, c2 = -17.0, 21.0, 0.0
    resist_nm = 1.5
    breaks = brake_breaks(c0, c1, c2, LAG_S, brake_nm, 1.0)
    assert list(breaks) == sorted(breaks) and all(0.0 < b <= 1.0 for b in breaks)
    edges = [0.0, *breaks, 1.0]
    pieces = 0
    for t_a, t_b in zip(edges[:-1], edges[1:], strict=True):
        if t_b <= t_a:
            continue
        pieces += 1
        k, d1, d2 = piece_torque(c0, c1, c2, LAG_S, resist_nm, brake_nm, t_a, t_b)
        for t in np.linspace(t_a, t_b, 11)[1:-1]:
            tau_e = net_torque(c0, c1, c2, LAG_S, t)
            expected = tau_e - resist_nm - friction_brake_nm(brake_nm, 1.0, tau_e)
            assert net_torque(k, d1, d2, LAG_S, t - t_a) == pytest.approx(expected, abs=1e-9)
    # no demand: one piece; a demand between 0 and the final regeneration: three
    assert pieces == {0.0: 1, 5.0: 3, 12.0: 3, 40.0: 2}[brake_nm]

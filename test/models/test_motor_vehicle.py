"""IPMSM (eq. 34-40) and vehicle dynamics (eq. 41-46)."""

import math

import pytest

from dtwin_ros.models.motor import (
    copper_loss_w,
    electromagnetic_torque,
    mechanical_loss_w,
    motor_step,
)
from dtwin_ros.models.transforms import dq_to_abc
from dtwin_ros.models.vehicle import road_load


def test_torque_equation_37(roam_air):
    mp = roam_air.motor
    expected = 1.5 * 5 * (0.02 * 300.0 + (0.0787e-3 - 0.0790e-3) * (-50.0) * 300.0)
    assert electromagnetic_torque(mp, -50.0, 300.0) == pytest.approx(expected)


def test_losses_39_40(roam_air):
    mp = roam_air.motor
    assert copper_loss_w(mp, 3.0, 4.0) == pytest.approx(1.5 * 0.0039 * 25.0)
    assert mechanical_loss_w(mp, -100.0) == pytest.approx(100.0 * 2.17)


def test_steady_state_dq_voltages_hold_currents(roam_air):
    """With v_d, v_q from eq. 4-5 at di/dt = 0, the currents stay put (eq. 34-35)."""
    mp = roam_air.motor._replace(inertia_kgm2=1e15)
    omega_m, i_d, i_q = 200.0, -5.0, 150.0
    omega_e = 5 * omega_m
    v_d = 0.0039 * i_d - omega_e * 0.0790e-3 * i_q
    v_q = 0.0039 * i_q + omega_e * (0.02 + 0.0787e-3 * i_d)
    theta = 0.3
    v_abc = dq_to_abc(v_d, v_q, 5 * theta)
    new = motor_step(mp, i_d, i_q, omega_m, theta, *v_abc, 0.0, 1e-3)
    assert new[0] == pytest.approx(i_d, abs=1e-9)
    assert new[1] == pytest.approx(i_q, abs=1e-9)


def test_coulomb_friction_decelerates_and_stops_without_reversing(roam_air):
    mp = roam_air.motor._replace(lambda_pm_wb=0.0)  # no back-EMF: zero volts is not a short
    omega, theta, steps = 10.0, 0.0, 0
    while omega > 0.0 and steps < 100000:
        _, _, omega, theta, _ = motor_step(mp, 0.0, 0.0, omega, theta, 0.0, 0.0, 0.0, 0.0, 1e-3)
        steps += 1
    # eq. 38 with tau_e = tau_l = B = 0: omega falls at tau_f / J.
    assert steps * 1e-3 == pytest.approx(10.0 * mp.inertia_kgm2 / 2.17, rel=1e-3)
    _, _, omega, _, _ = motor_step(mp, 0.0, 0.0, 0.0, theta, 0.0, 0.0, 0.0, 0.0, 1e-3)
    assert omega == 0.0


def test_cruise_at_50_kmh_needs_rolling_plus_drag(roam_air):
    vp = roam_air.vehicle
    v_mps = 50.0 / 3.6
    omega = v_mps * vp.sprocket_ratio / vp.wheel_radius_m  # eq. 45
    tau_l, f_l, v, f_slope = road_load(vp, omega, 0.0, 0.0)
    expected_f = 0.01 * 229.2 * 9.81 + 0.5 * 1.186 * 0.68 * 0.85 * v_mps**2
    assert v == pytest.approx(v_mps)
    assert f_l == pytest.approx(expected_f)
    assert tau_l == pytest.approx(expected_f * 0.2953 / 4)  # eq. 46
    assert f_slope == 0.0


def test_grade_headwind_and_standstill(roam_air):
    vp = roam_air.vehicle
    omega = 100.0
    grade = math.atan(0.05)
    tau_flat = road_load(vp, omega, 0.0, 0.0)[0]
    tau_up, _, v, f_slope = road_load(vp, omega, grade, 0.0)
    assert f_slope == pytest.approx(229.2 * 9.81 * math.sin(grade))  # eq. 42
    assert tau_up > tau_flat
    assert road_load(vp, omega, 0.0, 5.0)[0] > tau_flat  # headwind adds drag
    assert road_load(vp, omega, 0.0, -v - 2.0)[1] < road_load(vp, omega, 0.0, -v)[1]
    assert road_load(vp, 0.0, grade, 0.0)[0] == 0.0  # eq. 46: no load at rest

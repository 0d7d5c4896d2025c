"""IPMSM (eq. 34-40) and vehicle dynamics (eq. 41-46), through each component's step function."""

import math

import pytest

from dtwin_ros.models import vehicle
from dtwin_ros.models.motor import (
    MotorInputs,
    MotorState,
    copper_loss_w,
    electromagnetic_torque,
    initial_state,
    mechanical_loss_w,
    output,
    step,
    with_load,
)
from dtwin_ros.models.transforms import dq_to_abc
from dtwin_ros.models.vehicle import VehicleInputs, road_load


def coast(mp, omega, theta=0.0):
    """One step with no voltage, at the present angle."""
    state = MotorState(0.0, 0.0, omega, theta, 0.0, 0.0)
    return step(mp, state, MotorInputs(0.0, 0.0, 0.0, theta), 1e-3)[0]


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
    new, out = step(mp, MotorState(i_d, i_q, omega_m, theta, 0.0, 0.0), MotorInputs(*v_abc, theta),
                    1e-3)
    assert new.i_d_a == pytest.approx(i_d, abs=1e-9)
    assert new.i_q_a == pytest.approx(i_q, abs=1e-9)
    assert out.torque_e_nm == electromagnetic_torque(mp, new.i_d_a, new.i_q_a)  # eq. 37
    assert out.i_a_a == pytest.approx(dq_to_abc(i_d, i_q, 5 * new.theta_m_rad)[0], abs=1e-9)


def test_a_late_command_is_held_in_the_rotor_frame(roam_air):
    """A command computed for an older angle acts as the same dq voltage at the present angle."""
    mp = roam_air.motor._replace(inertia_kgm2=1e15)
    state = MotorState(-5.0, 150.0, 200.0, 0.9, 0.0, 0.0)
    v_d, v_q = -2.0, 30.0
    then = 0.9 - 2 * 1e-3 * 200.0  # two steps ago
    late, _ = step(mp, state, MotorInputs(*dq_to_abc(v_d, v_q, 5 * then), then), 1e-3)
    on_time, _ = step(mp, state, MotorInputs(*dq_to_abc(v_d, v_q, 5 * 0.9), 0.9), 1e-3)
    assert late.i_d_a == pytest.approx(on_time.i_d_a, abs=1e-9)
    assert late.i_q_a == pytest.approx(on_time.i_q_a, abs=1e-9)
    # held as abc voltages instead, the vector would point 2 rad (electrical) off
    wrong, _ = step(mp, state, MotorInputs(*dq_to_abc(v_d, v_q, 5 * then), 0.9), 1e-3)
    assert abs(wrong.i_q_a - on_time.i_q_a) > 100.0


def test_initial_state_and_its_output(roam_air):
    mp = roam_air.motor
    state = initial_state(mp, 12.0)
    assert state == MotorState(0.0, 0.0, 12.0, 0.0, 0.0, 0.0)
    assert tuple(output(mp, state)) == (0.0, 0.0, 0.0, 0.0)  # no current, no torque


def test_load_torque_decelerates_the_shaft_by_eq_38(roam_air):
    mp = roam_air.motor._replace(lambda_pm_wb=0.0)  # no back-EMF: zero volts is not a short
    omega = 100.0
    state = with_load(initial_state(mp, omega), 20.0, 0.0)
    loaded, _ = step(mp, state, MotorInputs(0.0, 0.0, 0.0, 0.0), 1e-3)
    assert loaded.omega_m_rad_s == pytest.approx(
        omega - 1e-3 * (20.0 + mp.coulomb_friction_nm) / mp.inertia_kgm2, rel=1e-12)
    assert loaded.load_torque_nm == 20.0  # held until the vehicle sends a new one


def test_coulomb_friction_decelerates_and_stops_without_reversing(roam_air):
    mp = roam_air.motor._replace(lambda_pm_wb=0.0)  # no back-EMF: zero volts is not a short
    state, steps = initial_state(mp, 10.0), 0
    while state.omega_m_rad_s > 0.0 and steps < 100000:
        state = coast(mp, state.omega_m_rad_s, state.theta_m_rad)
        steps += 1
    # eq. 38 with tau_e = tau_l = B = 0: omega falls at tau_f / J.
    assert steps * 1e-3 == pytest.approx(10.0 * mp.inertia_kgm2 / 2.17, rel=1e-3)
    assert coast(mp, 0.0, state.theta_m_rad).omega_m_rad_s == 0.0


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


def test_vehicle_step_holds_the_road_and_returns_the_loads(roam_air):
    vp = roam_air.vehicle
    state = vehicle.initial_state(vp)
    grade = math.atan(0.03)
    state, out = vehicle.step(vp, state, VehicleInputs(150.0, grade, 2.0, 0.0), 1.0)
    assert (state.grade_rad, state.headwind_mps) == (grade, 2.0)
    assert tuple(out) == (*road_load(vp, 150.0, grade, 2.0), 0.0)
    assert out.speed_mps == pytest.approx(150.0 * 0.2953 / 4)  # eq. 45
    assert vehicle.distance_m(vp, 4.0 / 0.2953) == pytest.approx(1.0)  # odometer from theta_m

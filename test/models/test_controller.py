"""Controller: MTPA (eq. 31-32), PI gains (eq. 15-17), closed current loop (eq. 18, 23-24),
Algorithm 1 and the limiting loops (Algorithms 3-4)."""

import math

import numpy as np
import pytest

from dtwin_ros.models import motor
from dtwin_ros.models.controller import (
    ControllerInputs,
    current_references,
    initial_state,
    inverter_efficiency,
    limit_torque,
    pi_gains_eq15_17,
    reference,
    step,
    torque_reference,
)
from dtwin_ros.models.current_loop import current_loop_step
from dtwin_ros.models.recording import ENERGY_KEYS
from dtwin_ros.models.transforms import abc_to_dq, dq_to_abc


def feedback(i_abc, theta, omega, age=0, new=True, v_bus=80.0, i_bus=0.0, soc=0.5):
    return ControllerInputs(v_bus, i_bus, soc, *i_abc, theta, omega, age, new, 25.0)


def with_reference(cp, torque_nm):
    return initial_state(cp)._replace(torque_ref_nm=torque_nm)


def test_mtpa_at_54_nm_by_hand(roam_air):
    # Table 8 and P = 5: a = lambda / (4 (L_q - L_d)) = 0.02 / 1.2e-6 = 16666.7 A.
    # Reluctance torque is ~1e-3 N m, so i_q = 54 / (1.5 * 5 * 0.02) = 360 A and
    # i_d = a - sqrt(a^2 + i_s^2 / 2) = 16666.67 - sqrt(16666.67^2 + 360^2 / 2) = -1.944 A.
    i_d, i_q = current_references(roam_air.controller, 54.0, 0.0, 40.0)
    assert i_q == pytest.approx(360.0, abs=0.05)
    assert i_d == pytest.approx(-1.944, abs=0.005)
    i_d_neg, i_q_neg = current_references(roam_air.controller, -54.0, 0.0, 40.0)
    assert (i_d_neg, i_q_neg) == pytest.approx((i_d, -i_q))


def test_pi_gains_eq_15_to_17_by_hand():
    k_pd, k_pq, k_i = pi_gains_eq15_17(0.0039, 0.0787e-3, 0.0790e-3, 0.5)
    assert k_pd == pytest.approx(0.0787e-3 * 2 * math.pi / 0.5)  # 9.889e-4 V/A
    assert k_pd == pytest.approx(9.889e-4, rel=1e-3)
    assert k_pq == pytest.approx(9.927e-4, rel=1e-3)
    assert k_i == pytest.approx(0.04901, rel=1e-3)


@pytest.mark.parametrize(('omega_m_rad_s', 'sub_steps', 'tolerance'), [
    (0.0, 1, 0.003), (150.0, 1, 0.003), (320.0, 1, 0.015),
    (0.0, 20, 0.003), (150.0, 20, 0.003), (320.0, 20, 0.003)])
def test_closed_current_loop_is_first_order_lag_with_ti(roam_air, omega_m_rad_s, sub_steps,
                                                         tolerance):
    """Around the exact plant the loop is eq. 18's lag; at the paper's 1 kHz within 0.3 % up to
    omega_e dt = 0.75 and 1.5 % at top speed (1.6 rad a step: the decoupling is a step late),
    at a 20 kHz current loop within 0.3 % at every speed (docs/MOTOR.md)."""
    cp = roam_air.controller._replace(current_loop_steps=sub_steps)
    mp = roam_air.motor._replace(inertia_kgm2=1e15)  # hold the speed
    dt_s, state = 1e-3, with_reference(roam_air.controller, 30.0)
    ms = motor.initial_state(mp, omega_m_rad_s)
    mo = motor.output(mp, ms)
    energy = np.zeros(len(ENERGY_KEYS))
    for k in range(1, 1501):
        state, out, ms, mo, _ = current_loop_step(cp, mp, roam_air.vehicle, state, ms, mo, 80.0,
                                                  0.0, 0.5, 25.0, 0.0, dt_s, energy)
        ms = ms._replace(omega_m_rad_s=omega_m_rad_s)
        i_q_ref = out.i_q_ref_a
        if k % 250 == 0:
            expected = i_q_ref * (1.0 - math.exp(-k * dt_s / 0.5))  # eq. 18, K_i = 1, T_i = 0.5
            assert ms.i_q_a == pytest.approx(expected, abs=tolerance * i_q_ref)


def test_reference_sets_algorithm_1_torque_and_nothing_else(roam_air):
    cp = roam_air.controller
    state = initial_state(cp)._replace(integ_d_as=1.0, integ_ilim_nm=-2.0)
    new = reference(cp, state, 0.5, 0.0, 10.0, 0.5)
    assert new == state._replace(torque_ref_nm=torque_reference(cp, 0.5, 0.0, 10.0, 0.5))


def test_stale_feedback_sets_the_voltage_at_the_extrapolated_angle(roam_air):
    """Feedback `age` steps old: the dq currents are those measured, the voltage vector is placed
    at theta + age omega dt, where the rotor is now (real time across processes)."""
    cp = roam_air.controller
    state = with_reference(cp, 20.0)
    theta, omega, dt_s = 0.4, 250.0, 1e-3
    i_abc = dq_to_abc(-3.0, 120.0, 5 * theta)
    _, fresh = step(cp, state, feedback(i_abc, theta, omega), dt_s)
    _, stale = step(cp, state, feedback(i_abc, theta, omega, age=3), dt_s)
    assert (stale.v_d_v, stale.v_q_v) == (fresh.v_d_v, fresh.v_q_v)
    v_d, v_q = abc_to_dq(stale.v_a_v, stale.v_b_v, stale.v_c_v, 5 * (theta + 3 * omega * dt_s))
    assert (v_d, v_q) == pytest.approx((fresh.v_d_v, fresh.v_q_v), abs=1e-12)
    assert stale.v_a_v != pytest.approx(fresh.v_a_v, abs=1e-3)  # 3.75 rad (electrical) apart


def test_integrators_hold_without_new_feedback(roam_air):
    cp = roam_air.controller
    state = with_reference(cp, 20.0)._replace(integ_d_as=-0.01, integ_q_as=0.2)
    i_abc = dq_to_abc(0.0, 50.0, 0.0)
    integrated, out_new = step(cp, state, feedback(i_abc, 0.0, 100.0), 1e-3)
    held, out_held = step(cp, state, feedback(i_abc, 0.0, 100.0, age=1, new=False), 1e-3)
    assert integrated.integ_q_as != state.integ_q_as  # the error is integrated once ...
    assert (held.integ_d_as, held.integ_q_as) == (state.integ_d_as, state.integ_q_as)  # not twice
    # eq. 24: the held step's q voltage lacks exactly the integral increment R_s / (T_i K_i) e dt
    e_q = out_new.i_q_ref_a - out_new.i_q_a
    assert out_new.v_q_v - out_held.v_q_v == pytest.approx(cp.r_s_ohm / 0.5 * e_q * 1e-3,
                                                         rel=1e-9)


def test_controller_copper_estimate_is_eq_39_with_its_own_resistance(roam_air):
    cp = roam_air.controller._replace(r_s_ohm=0.01)
    _, out = step(cp, with_reference(cp, 20.0), feedback(dq_to_abc(3.0, 4.0, 0.0), 0.0, 0.0),
                  1e-3)
    assert out.copper_loss_w == pytest.approx(1.5 * 0.01 * 25.0)


def test_algorithm_1_braking_propulsion_and_thresholds(roam_air):
    cp = roam_air.controller
    fast = 300.0  # rad/s at the motor, ~80 km/h
    assert torque_reference(cp, 0.0, 1.0, fast, 0.5) == pytest.approx(-17.0)
    assert torque_reference(cp, 0.0, 1.0, fast, 0.96) == 0.0  # no regen above SoC_th
    slow = 5.0 / 3.6 * 4 / 0.2953  # 5 km/h < omega_th
    assert torque_reference(cp, 0.0, 1.0, slow, 0.5) == 0.0
    assert torque_reference(cp, 0.5, 0.0, 10.0, 0.5) == pytest.approx(27.0)  # 54 N m x 50 %
    assert torque_reference(cp, 1.0, 0.0, fast, 0.5) == pytest.approx(8600.0 / fast, rel=2e-3)
    assert torque_reference(cp, 0.0, 0.0, fast, 0.5) == 0.0


def test_limiting_loops_only_reduce_torque(roam_air):
    cp = roam_air.controller
    # Under the limits: the reference passes unchanged.
    assert limit_torque(cp, 40.0, 50.0, 75.0, 0.5, 0.0, 0.0, 1e-3)[0] == 40.0
    # Over the discharge limit: torque is reduced, never increased, never reversed.
    tau, integ_i, _ = limit_torque(cp, 40.0, 120.0, 70.0, 0.5, 0.0, 0.0, 1e-3)
    assert 0.0 <= tau < 40.0 and integ_i < 0.0
    assert limit_torque(cp, 40.0, 120.0, 70.0, 0.5, -500.0, 0.0, 1e-3)[0] == 0.0
    # Over the charge limit while regenerating: the braking torque magnitude shrinks.
    tau = limit_torque(cp, -17.0, -70.0, 80.0, 0.5, 0.0, 0.0, 1e-3)[0]
    assert -17.0 < tau <= 0.0
    # Over the voltage limit while charging below SoC_th.
    tau = limit_torque(cp, -17.0, -20.0, 85.0, 0.9, 0.0, 0.0, 1e-3)[0]
    assert -17.0 < tau <= 0.0


def test_inverter_efficiency_map_interpolates_the_grid(roam_air):
    cp = roam_air.controller
    i, j = 4, 8  # 20 N m, 2000 rpm
    assert inverter_efficiency(cp, 20.0, 2000.0) == pytest.approx(cp.eff_map[i, j])
    mid = inverter_efficiency(cp, 22.5, 2125.0)
    corners = cp.eff_map[i:i + 2, j:j + 2]
    assert mid == pytest.approx(np.mean(corners))
    assert inverter_efficiency(cp, -20.0, -2000.0) == inverter_efficiency(cp, 20.0, 2000.0)

"""Controller: MTPA (eq. 31-32), PI gains (eq. 15-17), closed current loop (eq. 18, 23-24),
Algorithm 1 and the limiting loops (Algorithms 3-4)."""

import math

import numpy as np
import pytest

from dtwin_ros.models.controller import (
    INITIAL_STATE,
    current_references,
    inverter_efficiency,
    limit_torque,
    pi_gains_eq15_17,
    torque_reference,
)
from dtwin_ros.models.controller import controller_step as ctl_step
from dtwin_ros.models.motor import motor_step, phase_currents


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


@pytest.mark.parametrize('omega_m_rad_s', [0.0, 150.0, 320.0])
def test_closed_current_loop_is_first_order_lag_with_ti(roam_air, omega_m_rad_s):
    cp, mp = roam_air.controller, roam_air.motor._replace(inertia_kgm2=1e15)  # hold the speed
    dt_s, state = 1e-3, INITIAL_STATE
    i_d = i_q = theta = 0.0
    i_abc = (0.0, 0.0, 0.0)
    i_q_ref = None
    for k in range(1, 1501):
        state, out = ctl_step(cp, state, 30.0, 80.0, 0.0, 0.5, *i_abc, theta, omega_m_rad_s, dt_s)
        i_q_ref = out.i_q_ref_a
        i_d, i_q, omega, theta, _ = motor_step(mp, i_d, i_q, omega_m_rad_s, theta, out.v_a_v,
                                               out.v_b_v, out.v_c_v, 0.0, dt_s)
        i_abc = phase_currents(mp, i_d, i_q, theta)
        if k % 250 == 0:
            expected = i_q_ref * (1.0 - math.exp(-k * dt_s / 0.5))  # eq. 18, K_i = 1, T_i = 0.5
            assert i_q == pytest.approx(expected, abs=0.003 * i_q_ref)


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

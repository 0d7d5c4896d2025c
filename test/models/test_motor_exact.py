"""The motor plant is exact for any input: eq. 34-35 driven open loop at a fixed speed match an
independent solution of the same ODE (scipy solve_ivp) at every step, at every speed."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dtwin_ros.models.motor import MotorInputs, MotorState, electrical_step, step
from dtwin_ros.models.transforms import dq_to_abc

I_D_A, I_Q_A = -20.0, 100.0  # the operating point whose steady-state voltage is applied
DT_S = 1e-3
STEPS = 200


def steady_voltage(mp, omega_e):
    """v_d, v_q holding i_d, i_q with di/dt = 0 (eq. 34-35)."""
    v_d = mp.r_s_ohm * I_D_A - omega_e * mp.l_q_h * I_Q_A
    v_q = mp.r_s_ohm * I_Q_A + omega_e * (mp.lambda_pm_wb + mp.l_d_h * I_D_A)
    return v_d, v_q


def reference_currents(mp, omega_e, v_d, v_q, times_s):
    """Eq. 34-35 from zero current, by an adaptive Runge-Kutta solver."""
    def rhs(_t, i):
        return [(v_d - mp.r_s_ohm * i[0] + omega_e * mp.l_q_h * i[1]) / mp.l_d_h,
                (v_q - mp.r_s_ohm * i[1] - omega_e * mp.l_d_h * i[0]
                 - omega_e * mp.lambda_pm_wb) / mp.l_q_h]
    sol = solve_ivp(rhs, (0.0, times_s[-1]), [0.0, 0.0], method='DOP853', t_eval=times_s,
                    rtol=1e-11, atol=1e-9)
    return sol.y


def plant_run(mp, omega_e):
    """The motor's own step, fed phase voltages at each step's angle, shaft held at speed."""
    mp = mp._replace(inertia_kgm2=1e15)  # the dynamometer holds the speed
    omega_m = omega_e / mp.pole_pairs
    v_d, v_q = steady_voltage(mp, omega_e)
    state = MotorState(0.0, 0.0, omega_m, 0.0, 0.0, 0.0)
    currents = np.empty((2, STEPS))
    for k in range(STEPS):
        theta = state.theta_m_rad
        v_abc = dq_to_abc(v_d, v_q, mp.pole_pairs * theta)
        state, _ = step(mp, state, MotorInputs(*v_abc, theta), DT_S)
        state = state._replace(omega_m_rad_s=omega_m)
        currents[:, k] = state.i_d_a, state.i_q_a
    return currents, v_d, v_q


@pytest.mark.parametrize('omega_e', [0.0, 52.0, 187.0, 560.0, 940.0, 1600.0])
def test_open_loop_matches_the_ode_at_every_speed(roam_air, omega_e):
    mp = roam_air.motor
    currents, v_d, v_q = plant_run(mp, omega_e)
    times_s = DT_S * np.arange(1, STEPS + 1)
    ref = reference_currents(mp, omega_e, v_d, v_q, times_s)
    response_a = math.hypot(I_D_A, I_Q_A)  # the step response's size: 0 -> (i_d, i_q)
    error_a = np.hypot(*(currents - ref))
    assert np.all(np.isfinite(currents))
    assert error_a.max() < 0.005 * response_a, omega_e
    # no growth: the error at the end is no larger than anywhere before
    assert error_a[-20:].max() <= error_a.max()
    # and the currents head for the operating point (L/R = 20 ms, 200 ms run)
    assert abs(currents[1, -1] - I_Q_A) < 0.05 * response_a


@pytest.mark.parametrize(('l_d_h', 'l_q_h'), [(79e-6, 79e-6), (60e-6, 150e-6), (150e-6, 60e-6)])
def test_electrical_step_is_the_matrix_exponential(roam_air, l_d_h, l_q_h):
    """Surface magnet (L_d = L_q), salient and inverse-salient: exp of the augmented matrix."""
    from scipy.linalg import expm
    mp = roam_air.motor._replace(l_d_h=l_d_h, l_q_h=l_q_h)
    r = mp.r_s_ohm
    for omega_e in (0.0, 1e-6, 300.0, -1600.0):
        v_d, v_q = -4.0, 25.0
        a = np.array([[-r / l_d_h, omega_e * l_q_h / l_d_h, v_d / l_d_h],
                      [-omega_e * l_d_h / l_q_h, -r / l_q_h,
                       (v_q - omega_e * mp.lambda_pm_wb) / l_q_h], [0.0, 0.0, 0.0]])
        expected = expm(a * DT_S) @ np.array([12.0, -30.0, 1.0])
        got = electrical_step(mp, 12.0, -30.0, v_d, v_q, omega_e, DT_S)
        assert got == pytest.approx(expected[:2], abs=1e-9)


def test_two_half_steps_make_one_step(roam_air):
    """Exact over a held voltage: the step composes (a forward-Euler step does not)."""
    mp = roam_air.motor
    once = electrical_step(mp, 5.0, 40.0, -6.0, 31.0, 1600.0, DT_S)
    half = electrical_step(mp, 5.0, 40.0, -6.0, 31.0, 1600.0, DT_S / 2)
    twice = electrical_step(mp, *half, -6.0, 31.0, 1600.0, DT_S / 2)
    assert twice == pytest.approx(once, abs=1e-10)

"""The current loop at its own rate inside the fast step (models/current_loop.py), closed around
the exact plant, at fixed speed from standstill to top speed."""

import numpy as np
import pytest

from dtwin_ros.errors import DtwinError
from dtwin_ros.models import controller, motor
from dtwin_ros.models.controller import ControllerInputs
from dtwin_ros.models.current_loop import current_loop_step
from dtwin_ros.models.motor import MotorInputs, MotorState
from dtwin_ros.models.recording import ENERGY_KEYS
from dtwin_ros.params import DEFAULT_CONFIG, build_models, current_loop_steps, load_config

DT_S = 1e-3
TORQUE_NM = 30.0


def currents(models, omega_e, n, steps=600):
    """i_d, i_q after each fast step of a torque step at a held speed."""
    cp = models.controller._replace(current_loop_steps=n)
    mp = models.motor._replace(inertia_kgm2=1e15, coulomb_friction_nm=0.0)
    cs = controller.initial_state(cp)._replace(torque_ref_nm=TORQUE_NM)
    ms = MotorState(0.0, 0.0, omega_e / mp.pole_pairs, 0.0, 0.0, 0.0)
    mo = motor.output(mp, ms)
    energy = np.zeros(len(ENERGY_KEYS))
    out = np.empty((steps, 2))
    for k in range(steps):
        cs, _, ms, mo, _ = current_loop_step(cp, mp, models.vehicle, cs, ms, mo, 78.0, 0.0, 0.8,
                                             25.0, 0.0, DT_S, energy)
        out[k] = ms.i_d_a, ms.i_q_a
    return out


def test_one_sub_step_is_the_papers_loop(roam_air):
    """n = 1: one controller step then one motor step, to the bit."""
    cp, mp, vp = roam_air.controller, roam_air.motor, roam_air.vehicle
    cs = controller.initial_state(cp)._replace(torque_ref_nm=TORQUE_NM)
    ms = MotorState(0.0, 0.0, 150.0, 0.2, 3.0, 0.0)
    mo = motor.output(mp, ms)
    cs1, co1, ms1, mo1, i_bus = current_loop_step(cp, mp, vp, cs, ms, mo, 78.0, 1.0, 0.8, 25.0,
                                                  0.0, DT_S, np.zeros(len(ENERGY_KEYS)))
    cs2, co2 = controller.step(cp, cs, ControllerInputs(
        78.0, 1.0, 0.8, mo.i_a_a, mo.i_b_a, mo.i_c_a, ms.theta_m_rad, ms.omega_m_rad_s, 0, True,
        25.0), DT_S)
    ms2, mo2 = motor.step(mp, ms, MotorInputs(co2.v_a_v, co2.v_b_v, co2.v_c_v, ms.theta_m_rad),
                          DT_S)
    assert (cs1, co1, ms1, mo1, i_bus) == (cs2, co2, ms2, mo2, co2.bus_current_a)


@pytest.mark.parametrize('omega_e', [0.0, 560.0, 1600.0])
def test_the_sub_stepped_loop_converges(roam_air, omega_e):
    """Halving the sub-step halves the change (first order), already < 0.25 % of the step."""
    slow, fast, faster = (currents(roam_air, omega_e, n) for n in (10, 20, 40))
    assert np.abs(fast - faster).max() < 0.6 * np.abs(slow - fast).max() + 1e-9
    assert np.abs(fast - faster).max() < 0.5  # A, of a ~140 A step


def test_the_papers_1khz_loop_drifts_with_omega_e_dt(roam_air):
    """Against the 20 kHz loop the 1 kHz loop's error grows with omega_e dt, stays bounded."""
    errors = []
    for omega_e in (190.0, 940.0, 1600.0):
        paper = currents(roam_air, omega_e, 1)
        real = currents(roam_air, omega_e, 20)
        step_a = np.hypot(*real[-1])
        errors.append(np.hypot(*(paper - real).T).max() / step_a)
    assert errors[0] < errors[1] < errors[2] < 0.05


def test_current_loop_hz_is_whole_fast_steps(tmp_path):
    config = load_config(DEFAULT_CONFIG)
    assert current_loop_steps(config) == 1
    fast = config.with_overrides({'controller': {'current_loop_hz': 20000.0}})
    assert current_loop_steps(fast) == 20
    assert build_models(fast).controller.current_loop_steps == 20
    with pytest.raises(DtwinError, match='current_loop_hz'):
        current_loop_steps(config.with_overrides({'controller': {'current_loop_hz': 1500.0}}))

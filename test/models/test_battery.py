"""Thevenin battery (eq. 1, 30, 47) against its analytic step response, through the component's
step function and typed state."""

import math

import numpy as np
import pytest

from dtwin_ros.models.battery import (
    BatteryState,
    battery_step,
    initial_state,
    soc_from_rest_voltage,
    step,
    terminal_voltage,
)


def ocv(soc: float) -> float:
    return 63.0 + 21.0 * soc  # the flat_battery fixture's linear OCV


@pytest.mark.parametrize('current_a', [40.0, -30.0])
def test_constant_current_step_matches_analytic_thevenin(flat_battery, current_a):
    dt_s = 1e-3
    state = initial_state(flat_battery, 0.6)
    assert terminal_voltage(flat_battery, state.soc, state.v_p_v, 0.0) == pytest.approx(ocv(0.6))
    r_s, r_p, tau = (0.06, 0.03, 15.0) if current_a > 0 else (0.05, 0.02, 10.0)
    for k in range(1, 20001):
        state, v_t = step(flat_battery, state, current_a, dt_s)
        if k % 5000 == 0:
            t_s = k * dt_s
            soc = 0.6 - current_a * t_s / (45.0 * 3600.0)  # eq. 30
            expected = ocv(soc) - current_a * r_s - current_a * r_p * (1 - math.exp(-t_s / tau))
            assert v_t == pytest.approx(expected, abs=1e-9)
            assert state.soc == pytest.approx(soc, abs=1e-12)
    assert isinstance(state, BatteryState)


def test_soc_falls_by_charge_over_capacity(flat_battery):
    state = initial_state(flat_battery, 0.9)
    for _ in range(3600):
        state, _ = step(flat_battery, state, 45.0, 1.0)  # 45 A for 1 h
    assert state.soc == pytest.approx(0.9 - 1.0, abs=1e-9)  # one full capacity


def test_step_is_the_thevenin_kernel_bit_for_bit(roam_air):
    """The typed step and the scalar kernel (the battery-only validation's) are one model."""
    p = roam_air.battery
    state, soc, v_p = initial_state(p, 0.7, 0.1), 0.7, 0.1
    for current_a in (60.0, -20.0, 0.0, 75.0):
        state, v_t = step(p, state, current_a, 1e-3)
        expected_v, soc, v_p = battery_step(p, soc, v_p, current_a, 1e-3)
        assert (v_t, state.soc, state.v_p_v) == (expected_v, soc, v_p)


def test_rest_recovers_relaxation_with_tau_p(flat_battery):
    state = initial_state(flat_battery, 0.5)
    for _ in range(30000):
        state, _ = step(flat_battery, state, 40.0, 1e-3)
    v_p0 = state.v_p_v
    for _ in range(15000):  # one tau_p at rest (I = 0 uses the discharge-side maps)
        state, v_t = step(flat_battery, state, 0.0, 1e-3)
    assert state.v_p_v == pytest.approx(v_p0 * math.exp(-1.0), rel=1e-9)
    assert v_t == pytest.approx(ocv(state.soc) - state.v_p_v, abs=1e-12)  # eq. 1 at I = 0


def test_ocv_inversion_round_trip(roam_air):
    for soc in (0.15, 0.42, 0.77, 0.95):
        v = float(np.interp(soc, roam_air.battery.soc_axis, roam_air.battery.ocv_v))
        assert soc_from_rest_voltage(roam_air.battery, v) == pytest.approx(soc, abs=1e-9)


def test_fitted_maps_span_the_pack_operating_range(roam_air):
    b = roam_air.battery
    assert 63.0 <= b.ocv_v[0] < 70.0 and b.ocv_v[-1] == pytest.approx(84.0, abs=0.5)  # Table 6
    for r in (b.r_s_discharge_ohm, b.r_s_charge_ohm):
        assert np.all((r > 0.03) & (r < 0.12))


@pytest.mark.parametrize('rest_current_a, tau_s', [(0.0, 10.0), (0.05, 15.0)])
def test_a_rest_relaxes_with_the_direction_that_polarised_it(flat_battery, rest_current_a, tau_s):
    """A cycler's +10 mA "rest" after a discharge: by the sign of I (eq. 27-29 as printed) V_p
    relaxes with the charge tau_p (10 s); with rest_current_a above it, with the discharge
    tau_p (15 s) of the pulse that polarised it, toward the same I R_p."""
    p = flat_battery._replace(rest_current_a=rest_current_a)
    state = initial_state(p, 0.6, v_p_v=0.9)  # after a discharge: V_p > 0
    for _ in range(5000):  # 5 s at -0.01 A (charging)
        state, _ = step(p, state, -0.01, 1e-3)
    r_p = 0.02 if tau_s == 10.0 else 0.03  # charge / discharge R_p of flat_battery
    target = -0.01 * r_p
    assert state.v_p_v == pytest.approx(target + (0.9 - target) * math.exp(-5.0 / tau_s),
                                        rel=1e-9)


def test_a_real_pulse_uses_its_own_maps_whatever_rest_current_a(flat_battery):
    p = flat_battery._replace(rest_current_a=0.05)
    state, v_t = step(p, initial_state(p, 0.6, v_p_v=0.9), -30.0, 1e-3)
    assert v_t == pytest.approx(ocv(state.soc) + 30.0 * 0.05 - state.v_p_v, abs=1e-12)  # charge R_s

"""The pack's lumped thermal model (models/battery.py): off it is the isothermal step bit for bit;
on, its step response is the analytic first-order one, the heat balances (in = stored + out), the
temperature moves the maps (two-way coupling), the entropic term and the airflow act."""

import math

import numpy as np
import pytest

from dtwin_ros.models.battery import (
    BatteryParams,
    battery_step,
    heat_out_w,
    heat_w,
    initial_state,
    open_circuit_voltage,
    step,
    step_moving,
)

C_J_PER_K = 2000.0
HA_W_PER_K = 2.0
AMBIENT_C = 20.0


def thermal(p: BatteryParams, **kw: object) -> BatteryParams:
    values = dict(heat_capacity_j_per_k=C_J_PER_K, heat_transfer_w_per_k=HA_W_PER_K,
                  ambient_c=AMBIENT_C, temperature_c=AMBIENT_C)
    values.update(kw)
    return p._replace(**values)


def two_temperature(p: BatteryParams) -> BatteryParams:
    """R_s and R_p twice as high at 0 C as at 40 C; OCV the same."""
    cold = np.array([p.r_s_discharge_ohm, p.r_p_discharge_ohm, p.tau_p_discharge_s,
                     p.r_s_charge_ohm, p.r_p_charge_ohm, p.tau_p_charge_s])
    warm = cold.copy()
    warm[[0, 1, 3, 4]] *= 0.5
    return p._replace(temperature_axis_c=np.array([0.0, 40.0]),
                      ocv_table_v=np.array([p.ocv_v, p.ocv_v]),
                      ecm_table=np.ascontiguousarray(np.array([cold, warm])))


def test_off_is_the_isothermal_step_bit_for_bit(flat_battery):
    state = initial_state(flat_battery, 0.7)
    soc, v_p = 0.7, 0.0
    for k in range(2000):
        current_a = 40.0 * math.sin(0.01 * k)
        state, v_t = step_moving(flat_battery, state, current_a, 1e-3, 12.0)
        expected_v, soc, v_p = battery_step(flat_battery, soc, v_p, current_a, 1e-3)
        assert (v_t, state.soc, state.v_p_v) == (expected_v, soc, v_p)
        assert state.temperature_c == flat_battery.temperature_c


def test_constant_heat_gives_the_first_order_response(flat_battery):
    """R_p = 0 region: I constant -> Q = I^2 R_s + I V_p; with tau_p << C/hA V_p settles, and
    T(t) = T_amb + Q/hA (1 - exp(-t hA/C)) with Q evaluated by the model itself each step."""
    p = thermal(flat_battery)
    state = initial_state(p, 0.8)
    current_a, dt_s = 30.0, 0.05
    for _ in range(int(round(200.0 / dt_s))):  # V_p settles (tau_p 15 s)
        state, v_t = step(p, state, current_a, dt_s)
    t0_c = state.temperature_c
    q_w = current_a ** 2 * (0.06 + 0.03)  # I^2 (R_s + R_p) at steady V_p = I R_p
    assert heat_w(p, state.soc, state.temperature_c, current_a, v_t) == pytest.approx(q_w,
                                                                                     rel=1e-6)
    tau_s = C_J_PER_K / HA_W_PER_K
    n = int(round(1000.0 / dt_s))
    for _ in range(n):
        state, _ = step(p, state, current_a, dt_s)
    t_inf = AMBIENT_C + q_w / HA_W_PER_K
    expected = t_inf + (t0_c - t_inf) * math.exp(-n * dt_s / tau_s)
    assert state.temperature_c == pytest.approx(expected, abs=1e-6)
    assert state.temperature_c > t0_c + 10.0  # it does heat


def test_heat_in_equals_stored_plus_out(flat_battery):
    """Sum of Q dt = C (T_end - T_0) + integral of hA(v) (T - T_amb) dt (trapezoid, independent
    of the exact step), on a varying current and speed."""
    p = thermal(flat_battery, heat_transfer_w_per_k_per_mps=0.3)
    state = initial_state(p, 0.9)
    dt_s = 0.01
    heat_in_j = heat_out_j = 0.0
    for k in range(60000):
        current_a = 60.0 * math.sin(0.002 * k) + 20.0
        speed_mps = 10.0 * (1.0 + math.cos(0.001 * k))
        before = state
        state, v_t = step_moving(p, state, current_a, dt_s, speed_mps)
        heat_in_j += heat_w(p, state.soc, before.temperature_c, current_a, v_t) * dt_s
        heat_out_j += 0.5 * dt_s * (heat_out_w(p, before.temperature_c, speed_mps)
                                    + heat_out_w(p, state.temperature_c, speed_mps))
    stored_j = C_J_PER_K * (state.temperature_c - AMBIENT_C)
    assert heat_in_j > 5e4 and stored_j > 1e3
    assert stored_j + heat_out_j == pytest.approx(heat_in_j, rel=1e-5)


def test_temperature_moves_the_maps_both_ways(flat_battery):
    """A heating pack's resistance falls (map at its temperature), so its V_t under the same
    current rises above the isothermal pack's; and the heat falls with it."""
    cold = two_temperature(flat_battery)._replace(temperature_c=0.0)
    hot = thermal(cold, temperature_c=0.0, ambient_c=0.0, heat_capacity_j_per_k=200.0)
    s_iso, s_th = initial_state(cold, 0.8), initial_state(hot, 0.8)
    for _ in range(3000):
        s_iso, v_iso = step(cold, s_iso, 40.0, 0.1)
        s_th, v_th = step(hot, s_th, 40.0, 0.1)
    assert s_th.temperature_c > 20.0 and s_iso.temperature_c == 0.0
    assert v_th > v_iso + 0.5  # R_s 0.06 -> < 0.045 ohm at 40 A
    r_s_at = (v_th - open_circuit_voltage(hot, s_th.soc) + s_th.v_p_v) / -40.0
    w = min(s_th.temperature_c / 40.0, 1.0)
    assert r_s_at == pytest.approx(0.06 * (1.0 - 0.5 * w), rel=0.02)


def test_entropic_term_cools_a_discharge_with_positive_dudt(flat_battery):
    base = thermal(flat_battery)
    entropic = base._replace(dudt_v_per_k=np.full(2, 1e-3))
    s_a, s_b = initial_state(base, 0.8), initial_state(entropic, 0.8)
    for _ in range(1000):
        s_a, v_a = step(base, s_a, 30.0, 0.1)
        s_b, _ = step(entropic, s_b, 30.0, 0.1)
    assert s_b.temperature_c < s_a.temperature_c
    q_a = heat_w(base, s_a.soc, 25.0, 30.0, v_a)
    q_b = heat_w(entropic, s_a.soc, 25.0, 30.0, v_a)
    assert q_a - q_b == pytest.approx(30.0 * (25.0 + 273.15) * 1e-3, rel=1e-12)


def test_airflow_cools(flat_battery):
    p = thermal(flat_battery, heat_transfer_w_per_k_per_mps=0.5)
    still, moving = initial_state(p, 0.8), initial_state(p, 0.8)
    for _ in range(5000):
        still, _ = step_moving(p, still, 40.0, 0.2, 0.0)
        moving, _ = step_moving(p, moving, 40.0, 0.2, 15.0)
    assert AMBIENT_C < moving.temperature_c < still.temperature_c

"""Thevenin equivalent-circuit battery (paper eq. 1, 3, 26-30, 47).

Discretisation: the RC branch uses the exact zero-order-hold solution of eq. 47 with the bus
current I[n] held over the step (t[n-1], t[n]], rather than the backward-Euler form of eq. 2.
Reason: eq. 47 is the form the HPPC fit uses (Section 4.1), so a fitted tau_p means the same thing
in the fit and in the twin; at dt = 1 ms and tau_p = 10-27 s both forms differ by < 1e-7 relative.
Parameter lookups (eq. 26-29) use the SoC and the pack temperature at the start of the step
and the sign of I[n]. Current sign: paper convention, I > 0 while discharging.

Thermal model (on when heat_capacity_j_per_k > 0; docs/THERMAL.md): one lumped temperature T
(deg C) per pack, or per cell for a cell config, C dT/dt = Q - hA(v) (T - T_amb), with
Q = I (V_oc - V_t) - I (T + 273.15) dU/dT(SoC) (Bernardi; the second term only when the OCV map has
a dudt_v_per_k column) and hA(v) = hA_0 + hA_v |v| (airflow at bike speed v), Q and v held over the
step and solved exactly (zero-order hold, as the RC branch). Off: T stays at temperature_c and the
step is the isothermal one, bit for bit.

Interface: `initial_state(p, soc, v_p)`; `step(p, state, I[n], dt_s) -> (BatteryState, V_t[n])`,
`step_moving(..., speed_mps)` with the airflow speed; `terminal_voltage` for a state without
advancing time (step 0); `heat_w`, `heat_out_w` the thermal terms, W.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from dtwin_ros.models.jit import njit
from dtwin_ros.models.lookup import interp

NO_TEMPERATURE_AXIS = np.zeros(0)
NO_OCV_TABLE = np.zeros((0, 0))
NO_ECM_TABLE = np.zeros((0, 6, 0))
NO_DUDT = np.zeros(0)
KELVIN_OFFSET_C = 273.15


class BatteryParams(NamedTuple):
    """Pack-level parameters; maps are tabulated over `soc_axis` (fraction 0-1, ascending).

    With one temperature (the default) the 1-D maps are the model. With maps at several
    temperatures, `temperature_axis_c` (ascending, >= 2 entries) and the tables hold them and the
    lookups interpolate linearly in temperature at `temperature_c` (clamped at the axis ends);
    the 1-D maps then hold the maps at `temperature_c`, for readers of the tables.
    """

    capacity_ah: float  # aged capacity C_aged (eq. 30), A h
    soc_axis: np.ndarray  # SoC breakpoints, fraction 0-1
    ocv_v: np.ndarray  # V_oc(SoC), V (eq. 26)
    r_s_discharge_ohm: np.ndarray  # R_s(SoC, discharge), ohm (eq. 27)
    r_p_discharge_ohm: np.ndarray  # R_p(SoC, discharge), ohm (eq. 28)
    tau_p_discharge_s: np.ndarray  # tau_p(SoC, discharge), s (eq. 29)
    r_s_charge_ohm: np.ndarray
    r_p_charge_ohm: np.ndarray
    tau_p_charge_s: np.ndarray
    temperature_c: float = 25.0  # pack temperature, deg C (thermal model: the initial one)
    temperature_axis_c: np.ndarray = NO_TEMPERATURE_AXIS  # empty: one temperature
    ocv_table_v: np.ndarray = NO_OCV_TABLE  # (n_T, n_SoC)
    ecm_table: np.ndarray = NO_ECM_TABLE  # (n_T, 6, n_SoC): R_s, R_p, tau_p discharge, charge
    # |I| below this is rest: the maps of the direction that polarised the RC branch (the sign
    # of V_p) apply, so a rest relaxes with its own tau_p whatever a cycler's offset current
    # (+-10 mA) says. 0: the direction is always the current's sign (eq. 27-29 as printed).
    rest_current_a: float = 0.0
    # Lumped thermal model (module doc); heat capacity 0 = off (T held at temperature_c).
    heat_capacity_j_per_k: float = 0.0  # C = m c_p of the pack (or cell), J/K
    heat_transfer_w_per_k: float = 0.0  # hA_0, to the ambient at rest, W/K
    heat_transfer_w_per_k_per_mps: float = 0.0  # hA_v, rise of hA with bike speed, W/K per m/s
    ambient_c: float = 25.0  # T_amb, deg C
    dudt_v_per_k: np.ndarray = NO_DUDT  # entropic coefficient dU/dT(SoC) on soc_axis; empty: none


@njit
def _temperature_weight(p: BatteryParams, temperature_c: float) -> tuple[int, float]:
    """Lower bracket index and weight of the upper one for temperature_c (clamped)."""
    axis = p.temperature_axis_c
    n = axis.shape[0]
    if temperature_c <= axis[0]:
        return 0, 0.0
    if temperature_c >= axis[n - 1]:
        return n - 2, 1.0
    j = 0
    while axis[j + 1] < temperature_c:
        j += 1
    return j, (temperature_c - axis[j]) / (axis[j + 1] - axis[j])


@njit
def _table_interp(p: BatteryParams, soc: float, table: np.ndarray,
                  temperature_c: float) -> float:
    """table (n_T, n_SoC) at (temperature_c, soc): linear in SoC, then in temperature."""
    j, w = _temperature_weight(p, temperature_c)
    lo = interp(soc, p.soc_axis, table[j])
    hi = interp(soc, p.soc_axis, table[j + 1])
    return (1.0 - w) * lo + w * hi


class BatteryState(NamedTuple):
    soc: float  # state of charge, fraction 0-1 (eq. 30)
    v_p_v: float  # RC-branch voltage V_p, V (eq. 47)
    temperature_c: float  # lumped pack (or cell) temperature T, deg C (module doc)


def initial_state(p: BatteryParams, soc: float, v_p_v: float = 0.0,
                  temperature_c: float | None = None) -> BatteryState:
    """A pack at `soc` with `v_p_v` across the RC branch (0: rested), at `temperature_c`
    (default: the parameter temperature_c)."""
    t_c = p.temperature_c if temperature_c is None else temperature_c
    return BatteryState(float(soc), float(v_p_v), float(t_c))


@njit
def open_circuit_voltage_at(p: BatteryParams, soc: float, temperature_c: float) -> float:
    """V_oc(SoC, T) by linear interpolation, clamped at the table ends (eq. 26)."""
    if p.temperature_axis_c.shape[0] > 1:
        return _table_interp(p, soc, p.ocv_table_v, temperature_c)
    return interp(soc, p.soc_axis, p.ocv_v)


@njit
def open_circuit_voltage(p: BatteryParams, soc: float) -> float:
    """V_oc(SoC) at the parameter temperature_c (eq. 26)."""
    return open_circuit_voltage_at(p, soc, p.temperature_c)


@njit
def ecm_parameters(p: BatteryParams, soc: float, current_a: float) -> tuple[float, float, float]:
    """(R_s, R_p, tau_p) for this SoC and current direction (eq. 27-29) at temperature_c."""
    return ecm_parameters_at(p, soc, current_a, p.temperature_c)


@njit
def ecm_parameters_at(p: BatteryParams, soc: float, current_a: float,
                      temperature_c: float) -> tuple[float, float, float]:
    """(R_s, R_p, tau_p) for this SoC, current direction and temperature (eq. 27-29)."""
    if p.temperature_axis_c.shape[0] > 1:
        k = 0 if current_a >= 0.0 else 3
        return (
            _table_interp(p, soc, p.ecm_table[:, k], temperature_c),
            _table_interp(p, soc, p.ecm_table[:, k + 1], temperature_c),
            _table_interp(p, soc, p.ecm_table[:, k + 2], temperature_c),
        )
    if current_a >= 0.0:
        return (
            interp(soc, p.soc_axis, p.r_s_discharge_ohm),
            interp(soc, p.soc_axis, p.r_p_discharge_ohm),
            interp(soc, p.soc_axis, p.tau_p_discharge_s),
        )
    return (
        interp(soc, p.soc_axis, p.r_s_charge_ohm),
        interp(soc, p.soc_axis, p.r_p_charge_ohm),
        interp(soc, p.soc_axis, p.tau_p_charge_s),
    )


@njit
def direction_current(p: BatteryParams, current_a: float, v_p_v: float) -> float:
    """What picks the charge or discharge maps (eq. 27-29): the current, or V_p during a rest
    (|I| < rest_current_a; V_p > 0 after a discharge)."""
    return current_a if abs(current_a) >= p.rest_current_a else v_p_v


@njit
def polarisation_after(v_p_v: float, current_a: float, r_p_ohm: float, tau_p_s: float,
                       t_s: float) -> float:
    """V_p after t_s with current_a held: the exact solution of the RC branch (eq. 47)."""
    decay = math.exp(-t_s / tau_p_s)
    return decay * v_p_v + (1.0 - decay) * r_p_ohm * current_a


@njit
def current_for_power(ocv_v: float, r_s_ohm: float, v_p_v: float, power_w: float) -> float:
    """The current (+ = discharge) at which the pack's terminals give power_w (eq. 1 times I:
    P = I (V_oc - V_p - R_s I)), the root on the pack's side of its power maximum; a power
    beyond the maximum gets the current of the maximum."""
    emf_v = ocv_v - v_p_v
    disc = emf_v * emf_v - 4.0 * r_s_ohm * power_w
    if disc <= 0.0:
        return emf_v / (2.0 * r_s_ohm)
    return 2.0 * power_w / (emf_v + math.sqrt(disc))


@njit
def battery_step_at(
    p: BatteryParams, soc: float, v_p_v: float, temperature_c: float, current_a: float,
    dt_s: float
) -> tuple[float, float, float]:
    """Advance one step with bus current I[n] at pack temperature T[n-1] (the maps' lookup);
    returns (V_t[n], SoC[n], V_p[n])."""
    r_s_ohm, r_p_ohm, tau_p_s = ecm_parameters_at(
        p, soc, direction_current(p, current_a, v_p_v), temperature_c)
    v_p_new = polarisation_after(v_p_v, current_a, r_p_ohm, tau_p_s, dt_s)  # eq. 47
    soc_new = soc - current_a * dt_s / (p.capacity_ah * 3600.0)  # eq. 30
    v_oc = open_circuit_voltage_at(p, soc_new, temperature_c)
    v_t = v_oc - current_a * r_s_ohm - v_p_new  # eq. 1
    return v_t, soc_new, v_p_new


@njit
def battery_step(
    p: BatteryParams, soc: float, v_p_v: float, current_a: float, dt_s: float
) -> tuple[float, float, float]:
    """battery_step_at at the parameter temperature_c (the isothermal pack)."""
    return battery_step_at(p, soc, v_p_v, p.temperature_c, current_a, dt_s)


@njit
def heat_w(p: BatteryParams, soc: float, temperature_c: float, current_a: float,
           v_t: float) -> float:
    """Q = I (V_oc - V_t) - I T dU/dT(SoC): irreversible plus entropic heat, W (module doc)."""
    q_w = current_a * (open_circuit_voltage_at(p, soc, temperature_c) - v_t)
    if p.dudt_v_per_k.shape[0] > 0:
        q_w -= current_a * (temperature_c + KELVIN_OFFSET_C) * interp(soc, p.soc_axis,
                                                                      p.dudt_v_per_k)
    return q_w


@njit
def heat_transfer_w_per_k(p: BatteryParams, speed_mps: float) -> float:
    """hA(v) = hA_0 + hA_v |v|, W/K."""
    return p.heat_transfer_w_per_k + p.heat_transfer_w_per_k_per_mps * abs(speed_mps)


@njit
def heat_out_w(p: BatteryParams, temperature_c: float, speed_mps: float) -> float:
    """Heat to the ambient hA(v) (T - T_amb), W."""
    return heat_transfer_w_per_k(p, speed_mps) * (temperature_c - p.ambient_c)


@njit
def thermal_step(p: BatteryParams, temperature_c: float, q_w: float, speed_mps: float,
                 dt_s: float) -> float:
    """T[n] from T[n-1] with heat Q and hA(v) held over the step (exact solution)."""
    h_a = heat_transfer_w_per_k(p, speed_mps)
    if h_a <= 0.0:
        return temperature_c + q_w * dt_s / p.heat_capacity_j_per_k
    t_inf_c = p.ambient_c + q_w / h_a
    return t_inf_c + (temperature_c - t_inf_c) * math.exp(-h_a * dt_s / p.heat_capacity_j_per_k)


@njit
def electro_thermal_step(
    p: BatteryParams, soc: float, v_p_v: float, temperature_c: float, current_a: float,
    dt_s: float, speed_mps: float
) -> tuple[float, float, float, float]:
    """One step of the coupled model: (V_t[n], SoC[n], V_p[n], T[n]); the maps at T[n-1], the
    heat of step n from its V_t; T held when the thermal model is off."""
    v_t, soc_new, v_p_new = battery_step_at(p, soc, v_p_v, temperature_c, current_a, dt_s)
    if p.heat_capacity_j_per_k <= 0.0:
        return v_t, soc_new, v_p_new, temperature_c
    q_w = heat_w(p, soc_new, temperature_c, current_a, v_t)
    return v_t, soc_new, v_p_new, thermal_step(p, temperature_c, q_w, speed_mps, dt_s)


@njit
def step_moving(
    p: BatteryParams, s: BatteryState, current_a: float, dt_s: float, speed_mps: float
) -> tuple[BatteryState, float]:
    """Draw `current_a` (+ = discharge) over the step with air passing at `speed_mps` (the
    thermal model's airflow); returns (state[n], V_t[n])."""
    v_t, soc, v_p, t_c = electro_thermal_step(p, s.soc, s.v_p_v, s.temperature_c, current_a,
                                              dt_s, speed_mps)
    return BatteryState(soc, v_p, t_c), v_t


@njit
def step(
    p: BatteryParams, s: BatteryState, current_a: float, dt_s: float
) -> tuple[BatteryState, float]:
    """Draw `current_a` (+ = discharge) over the step in still air; returns (state[n], V_t[n])."""
    return step_moving(p, s, current_a, dt_s, 0.0)


@njit
def terminal_voltage_at(p: BatteryParams, soc: float, v_p_v: float, temperature_c: float,
                        current_a: float) -> float:
    """V_t for a given state and current without advancing time (eq. 1)."""
    r_s_ohm, _, _ = ecm_parameters_at(p, soc, direction_current(p, current_a, v_p_v),
                                      temperature_c)
    return open_circuit_voltage_at(p, soc, temperature_c) - current_a * r_s_ohm - v_p_v


@njit
def terminal_voltage(p: BatteryParams, soc: float, v_p_v: float, current_a: float) -> float:
    """terminal_voltage_at the parameter temperature_c."""
    return terminal_voltage_at(p, soc, v_p_v, p.temperature_c, current_a)


def soc_from_rest_voltage(p: BatteryParams, voltage_v: float) -> float:
    """Invert V_oc(SoC) for a rested pack (V_p = 0, I = 0); clamps to the table's range."""
    ocv = np.asarray(p.ocv_v)
    if np.any(np.diff(ocv) <= 0):
        raise ValueError('OCV map must increase with SoC to be inverted')
    return float(np.interp(voltage_v, ocv, p.soc_axis))

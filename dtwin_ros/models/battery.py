"""Thevenin equivalent-circuit battery (paper eq. 1, 3, 26-30, 47).

Discretisation: the RC branch uses the exact zero-order-hold solution of eq. 47 with the bus
current I[n] held over the step (t[n-1], t[n]], rather than the backward-Euler form of eq. 2.
Reason: eq. 47 is the form the HPPC fit uses (Section 4.1), so a fitted tau_p means the same thing
in the fit and in the twin; at dt = 1 ms and tau_p = 10-27 s both forms differ by < 1e-7 relative.
Parameter lookups (eq. 26-29) use the SoC at the start of the step and the sign of I[n].
Current sign: paper convention, I > 0 while discharging.

Interface: `initial_state(p, soc, v_p)`; `step(p, state, I[n], dt_s) -> (BatteryState, V_t[n])`;
`terminal_voltage` for a state without advancing time (step 0).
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
    temperature_c: float = 25.0  # pack temperature, deg C (a parameter; no thermal model)
    temperature_axis_c: np.ndarray = NO_TEMPERATURE_AXIS  # empty: one temperature
    ocv_table_v: np.ndarray = NO_OCV_TABLE  # (n_T, n_SoC)
    ecm_table: np.ndarray = NO_ECM_TABLE  # (n_T, 6, n_SoC): R_s, R_p, tau_p discharge, charge
    # |I| below this is rest: the maps of the direction that polarised the RC branch (the sign
    # of V_p) apply, so a rest relaxes with its own tau_p whatever a cycler's offset current
    # (+-10 mA) says. 0: the direction is always the current's sign (eq. 27-29 as printed).
    rest_current_a: float = 0.0


@njit
def _temperature_weight(p: BatteryParams) -> tuple[int, float]:
    """Lower bracket index and weight of the upper one for p.temperature_c (clamped)."""
    axis = p.temperature_axis_c
    n = axis.shape[0]
    if p.temperature_c <= axis[0]:
        return 0, 0.0
    if p.temperature_c >= axis[n - 1]:
        return n - 2, 1.0
    j = 0
    while axis[j + 1] < p.temperature_c:
        j += 1
    return j, (p.temperature_c - axis[j]) / (axis[j + 1] - axis[j])


@njit
def _table_interp(p: BatteryParams, soc: float, table: np.ndarray) -> float:
    """table (n_T, n_SoC) at (p.temperature_c, soc): linear in SoC, then in temperature."""
    j, w = _temperature_weight(p)
    lo = interp(soc, p.soc_axis, table[j])
    hi = interp(soc, p.soc_axis, table[j + 1])
    return (1.0 - w) * lo + w * hi


class BatteryState(NamedTuple):
    soc: float  # state of charge, fraction 0-1 (eq. 30)
    v_p_v: float  # RC-branch voltage V_p, V (eq. 47)


def initial_state(p: BatteryParams, soc: float, v_p_v: float = 0.0) -> BatteryState:
    """A pack at `soc` with `v_p_v` across the RC branch (0: rested)."""
    return BatteryState(float(soc), float(v_p_v))


@njit
def open_circuit_voltage(p: BatteryParams, soc: float) -> float:
    """V_oc(SoC) by linear interpolation, clamped at the table ends (eq. 26)."""
    if p.temperature_axis_c.shape[0] > 1:
        return _table_interp(p, soc, p.ocv_table_v)
    return interp(soc, p.soc_axis, p.ocv_v)


@njit
def ecm_parameters(p: BatteryParams, soc: float, current_a: float) -> tuple[float, float, float]:
    """(R_s, R_p, tau_p) for this SoC and current direction (eq. 27-29)."""
    if p.temperature_axis_c.shape[0] > 1:
        k = 0 if current_a >= 0.0 else 3
        return (
            _table_interp(p, soc, p.ecm_table[:, k]),
            _table_interp(p, soc, p.ecm_table[:, k + 1]),
            _table_interp(p, soc, p.ecm_table[:, k + 2]),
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
def battery_step(
    p: BatteryParams, soc: float, v_p_v: float, current_a: float, dt_s: float
) -> tuple[float, float, float]:
    """Advance one step with bus current I[n]; returns (V_t[n], SoC[n], V_p[n])."""
    r_s_ohm, r_p_ohm, tau_p_s = ecm_parameters(p, soc, direction_current(p, current_a, v_p_v))
    v_p_new = polarisation_after(v_p_v, current_a, r_p_ohm, tau_p_s, dt_s)
    soc_new = soc - current_a * dt_s / (p.capacity_ah * 3600.0)  # eq. 30
    v_t = open_circuit_voltage(p, soc_new) - current_a * r_s_ohm - v_p_new  # eq. 1
    return v_t, soc_new, v_p_new


@njit
def step(
    p: BatteryParams, s: BatteryState, current_a: float, dt_s: float
) -> tuple[BatteryState, float]:
    """Draw `current_a` (+ = discharge) over the step; returns (state[n], V_t[n])."""
    v_t, soc, v_p = battery_step(p, s.soc, s.v_p_v, current_a, dt_s)
    return BatteryState(soc, v_p), v_t


@njit
def terminal_voltage(p: BatteryParams, soc: float, v_p_v: float, current_a: float) -> float:
    """V_t for a given state and current without advancing time (eq. 1)."""
    r_s_ohm, _, _ = ecm_parameters(p, soc, direction_current(p, current_a, v_p_v))
    return open_circuit_voltage(p, soc) - current_a * r_s_ohm - v_p_v


def soc_from_rest_voltage(p: BatteryParams, voltage_v: float) -> float:
    """Invert V_oc(SoC) for a rested pack (V_p = 0, I = 0); clamps to the table's range."""
    ocv = np.asarray(p.ocv_v)
    if np.any(np.diff(ocv) <= 0):
        raise ValueError('OCV map must increase with SoC to be inverted')
    return float(np.interp(voltage_v, ocv, p.soc_axis))

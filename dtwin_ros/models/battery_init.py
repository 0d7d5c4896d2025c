"""Battery initial state from a measured terminal voltage (Section 5.2): the SoC whose voltage at a
current matches a measurement, and the RC branch's steady polarisation V_p (V) at that current (A,
paper sign: > 0 discharging). Pure functions of BatteryParams."""

from __future__ import annotations

from dtwin_ros.models.battery import BatteryParams, ecm_parameters, soc_from_rest_voltage


def soc_matching_voltage(params: BatteryParams, voltage_v: float, current_a: float) -> float:
    """SoC whose terminal voltage at current I, with the RC branch at its steady state for that
    current (V_p = I R_p), equals `voltage_v`: V_oc = V_t + I (R_s + R_p) (eq. 1), inverted twice
    (fixed point). At rest this is the plain OCV inversion, the paper's initialisation (Section
    5.2); a trip that starts under load (cut from a longer ride) is taken to have carried that
    current for several tau_p."""
    soc = soc_from_rest_voltage(params, voltage_v)
    for _ in range(2):
        r_s_ohm, r_p_ohm, _ = ecm_parameters(params, soc, current_a)
        soc = soc_from_rest_voltage(params, voltage_v + current_a * float(r_s_ohm + r_p_ohm))
    return soc


def steady_polarisation_v(params: BatteryParams, soc: float, current_a: float) -> float:
    """V_p = I R_p: the RC branch after carrying I for several tau_p (fixed point of eq. 47)."""
    _, r_p_ohm, _ = ecm_parameters(params, soc, current_a)
    return current_a * float(r_p_ohm)

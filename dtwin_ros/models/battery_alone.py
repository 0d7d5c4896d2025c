"""The battery model alone, fed a measured current (Section 5.2, Table 11): `BatteryAlone` steps
it over measured stamps (s) and currents (A, paper sign: > 0 discharging) from the first measured
terminal voltage (V), in batches; `soc_matching_voltage` and `steady_polarisation_v` give that
initial state. Pure functions of BatteryParams, no ROS."""

from __future__ import annotations

import numpy as np

from dtwin_ros.models.battery import (
    BatteryParams,
    battery_step,
    ecm_parameters,
    soc_from_rest_voltage,
    terminal_voltage,
)
from dtwin_ros.models.jit import njit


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


@njit
def run_battery_alone(bp, t0_s, soc, v_p, time_s, current_a, out_v, out_soc):
    for n in range(time_s.size):
        # I[n] held over (t[n-1], t[n]]; the RC step of eq. 47 is exact for any step length.
        v_t, soc, v_p = battery_step(bp, soc, v_p, current_a[n], time_s[n] - t0_s)
        t0_s = time_s[n]
        out_v[n] = v_t
        out_soc[n] = soc
    return soc, v_p


class BatteryAlone:
    """The battery model fed measured currents in time order, initialised at the first sample
    with its measured voltage (soc_matching_voltage, V_p at its steady state for that current)."""

    def __init__(self, params: BatteryParams) -> None:
        self.params = params
        self.state: tuple[float, float, float] | None = None  # (t_s, SoC, V_p) after the last

    def step(self, time_s: np.ndarray, current_a: np.ndarray,
             voltage_v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Model terminal voltage (V) and SoC at each stamp; `voltage_v` (measured) is read only
        at the very first sample."""
        time_s = np.ascontiguousarray(time_s, dtype=np.float64)
        current_a = np.ascontiguousarray(current_a, dtype=np.float64)
        out_v = np.empty(time_s.size)
        out_soc = np.empty(time_s.size)
        if time_s.size == 0:
            return out_v, out_soc
        bp = self.params
        first = 0
        if self.state is None:
            i0 = float(current_a[0])
            soc = soc_matching_voltage(bp, float(voltage_v[0]), i0)
            v_p = steady_polarisation_v(bp, soc, i0)
            out_v[0] = terminal_voltage(bp, soc, v_p, i0)
            out_soc[0] = soc
            self.state = (float(time_s[0]), soc, v_p)
            first = 1
        t0_s, soc, v_p = self.state
        soc, v_p = run_battery_alone(bp, t0_s, soc, v_p, time_s[first:], current_a[first:],
                                     out_v[first:], out_soc[first:])
        self.state = (float(time_s[-1]), float(soc), float(v_p))
        return out_v, out_soc

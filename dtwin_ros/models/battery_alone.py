"""The battery model alone on a measured current (Section 5.2, Table 11): the one loop of
`battery_step` (eq. 1, 30, 47) that every battery-only run steps. Pure, no ROS.

    run_on_current(params, time_s, current_a, soc0, v_p0_v, dt_s=..., hold=...) -> BatteryRun
    BatteryAlone(params).step(time_s, current_a, voltage_v)  # incremental, from the 1st voltage

Inputs: stamps time_s (s, ascending), currents current_a (A, paper sign: > 0 discharging).
Step grid: `dt_s=None` steps at the measured stamps (step i covers (t[i-1], t[i]]; the RC step of
eq. 47 is exact for any length); `dt_s > 0` steps on t_k = t_0 + k dt, k = 1..n, n dt <= the span.
Current-hold rule, explicit (`hold`):
- HOLD_BACKWARD: sample i is the current over (t[i-1], t[i]], as cyclers and BMS loggers log it;
  a step draws the first sample at or after its end;
- HOLD_FORWARD: sample i holds from t[i] until the next stamp; a step draws the latest sample at
  or before its start.
`wire_float32` rounds the currents to float32 as /controller/dc_bus carries them (so a fused run
matches the battery node). Step 0 is the initial state, V_t at `initial_current_a`. V_t (V) and
SoC (0-1) are recorded at `record_steps` (default: the step each sample ends, round((t_i - t_0)
/ dt)); memory is O(records), not O(steps).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.battery import (
    BatteryParams,
    battery_step,
    ecm_parameters,
    soc_from_rest_voltage,
    terminal_voltage,
)
from dtwin_ros.models.jit import njit

HOLD_BACKWARD = 'backward'
HOLD_FORWARD = 'forward'
HOLDS = (HOLD_BACKWARD, HOLD_FORWARD)
HOLD_EPS_S = 1e-12  # a stamp within this of a step boundary counts as on it
CHUNK_STEPS = 2_000_000  # steps per compiled call between progress reports


class BatteryRun(NamedTuple):
    step: np.ndarray  # recorded step indices
    time_s: np.ndarray  # the recorded steps' times, s
    voltage_v: np.ndarray  # predicted V_t, V
    soc: np.ndarray  # predicted SoC, 0-1
    soc_end: float
    v_p_end_v: float
    steps: int  # n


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


def rest_soc(params: BatteryParams, time_s: np.ndarray, current_a: np.ndarray,
             voltage_v: np.ndarray, rest_current_a: float) -> tuple[float, float, float]:
    """(SoC, rested V, its time) from the last sample of the rest the log starts with, inverted
    through the OCV map (eq. 26, V_p = 0 at rest). DtwinError if the log does not start at rest."""
    moving = np.abs(current_a) > rest_current_a
    if moving[0]:
        raise DtwinError(f'--initial-soc is needed: the log does not start at rest (first current '
                         f'{current_a[0]:.3g} A, rest means |I| <= {rest_current_a:.3g} A)')
    last = int(np.argmax(moving)) - 1 if np.any(moving) else moving.size - 1
    ocv = np.asarray(params.ocv_v)
    v = float(voltage_v[last])
    if not ocv[0] <= v <= ocv[-1]:
        raise DtwinError(f'--initial-soc is needed: the rested voltage {v:.4g} V at '
                         f't={time_s[last]:.1f} s is outside the OCV map ({ocv[0]:.4g}-'
                         f'{ocv[-1]:.4g} V); wrong --config or a pack/cell mismatch?')
    return float(np.interp(v, ocv, params.soc_axis)), v, float(time_s[last])


@njit
def battery_loop(p: BatteryParams, soc: float, v_p: float, t0_s: float, dt_s: float,
                 backward: bool, k_first: int, k_last: int, j: int, r: int, time_s: np.ndarray,
                 current_a: np.ndarray, record: np.ndarray, v_out: np.ndarray,
                 soc_out: np.ndarray) -> tuple[float, float, int, int]:
    """Steps k_first..k_last (dt_s = 0: at the stamps); j = held sample, r = next record slot."""
    n_samples = time_s.size
    n_rec = record.size
    for k in range(k_first, k_last + 1):
        if dt_s > 0.0:
            end_s = t0_s + dt_s * k
            h_s = dt_s
        else:
            end_s = time_s[k]
            h_s = time_s[k] - time_s[k - 1]
        if backward:
            while j + 1 < n_samples and time_s[j] < end_s - HOLD_EPS_S:
                j += 1
        else:
            while j + 1 < n_samples and time_s[j + 1] <= end_s - h_s + HOLD_EPS_S:
                j += 1
        v_t, soc, v_p = battery_step(p, soc, v_p, current_a[j], h_s)
        while r < n_rec and record[r] == k:
            v_out[r] = v_t
            soc_out[r] = soc
            r += 1
    return soc, v_p, j, r


def run_on_current(params: BatteryParams, time_s: np.ndarray, current_a: np.ndarray,
                   soc0: float, v_p0_v: float = 0.0, *, dt_s: float | None = None,
                   hold: str = HOLD_BACKWARD, initial_current_a: float = 0.0,
                   wire_float32: bool = False, record_steps: np.ndarray | None = None,
                   progress: Callable[[int, int], None] | None = None) -> BatteryRun:
    """Run the battery on measured current samples (module doc); `progress(done, total)`."""
    if hold not in HOLDS:
        raise DtwinError(f'battery: hold {hold!r} is not one of ' + ', '.join(HOLDS))
    time_s = np.ascontiguousarray(time_s, dtype=np.float64)
    if time_s.ndim != 1 or time_s.size < 2 or np.any(np.diff(time_s) <= 0):
        raise DtwinError('battery: time_s must be ascending with at least 2 samples')
    held = np.asarray(current_a, dtype=np.float32 if wire_float32 else np.float64)
    held = np.ascontiguousarray(held, dtype=np.float64)
    if held.shape != time_s.shape or not np.all(np.isfinite(held)):
        raise DtwinError('battery: current_a must be finite, one per time_s sample')
    on_grid = dt_s is not None
    if on_grid and not dt_s > 0:
        raise DtwinError(f'battery: dt_s {dt_s!r} must be > 0')
    n = int(np.floor((time_s[-1] - time_s[0]) / dt_s + 1e-9)) if on_grid else time_s.size - 1
    if record_steps is None:
        record_steps = (np.minimum(np.round((time_s - time_s[0]) / dt_s), n) if on_grid
                        else np.arange(n + 1))
    record = np.ascontiguousarray(record_steps, dtype=np.int64)
    if record.size and (np.any(np.diff(record) < 0) or record[0] < 0 or record[-1] > n):
        raise DtwinError('battery: record steps must be ascending within 0..n')
    v_out = np.empty(record.size)
    soc_out = np.empty(record.size)
    soc, v_p, j, r = float(soc0), float(v_p0_v), 0, 0
    while r < record.size and record[r] == 0:
        v_out[r] = terminal_voltage(params, soc, v_p, float(initial_current_a))
        soc_out[r] = soc
        r += 1
    k = 1
    while k <= n:
        last = min(n, k + CHUNK_STEPS - 1)
        soc, v_p, j, r = battery_loop(params, soc, v_p, float(time_s[0]),
                                      float(dt_s) if on_grid else 0.0, hold == HOLD_BACKWARD,
                                      k, last, j, r, time_s, held, record, v_out, soc_out)
        k = last + 1
        if progress is not None:
            progress(last, n)
    times = time_s[0] + dt_s * record if on_grid else time_s[record]
    return BatteryRun(record, times, v_out, soc_out, float(soc), float(v_p), n)


class BatteryAlone:
    """The battery model fed measured currents in time order, batch by batch, on the measured
    stamps with the backward hold; initialised at the first sample with its measured voltage
    (soc_matching_voltage, V_p at its steady state for that current)."""

    def __init__(self, params: BatteryParams) -> None:
        self.params = params
        self.state: tuple[float, float, float] | None = None  # (t_s, SoC, V_p) after the last

    def step(self, time_s: np.ndarray, current_a: np.ndarray,
             voltage_v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Model terminal voltage (V) and SoC at each stamp; `voltage_v` (measured) is read only
        at the very first sample."""
        time_s = np.asarray(time_s, dtype=np.float64)
        current_a = np.asarray(current_a, dtype=np.float64)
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
        t_s, soc, v_p = self.state
        m = time_s.size - first
        if m:  # the same loop on the stamps [last stamp, new stamps...], backward hold
            grid = np.concatenate([[t_s], time_s[first:]])
            held = np.concatenate([[0.0], current_a[first:]])
            soc, v_p, _, _ = battery_loop(bp, soc, v_p, t_s, 0.0, True, 1, m, 0, 0, grid, held,
                                          np.arange(1, m + 1, dtype=np.int64), out_v[first:],
                                          out_soc[first:])
        self.state = (float(time_s[-1]), float(soc), float(v_p))
        return out_v, out_soc

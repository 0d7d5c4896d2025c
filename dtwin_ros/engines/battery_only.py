"""The battery alone on a measured current, fused: one compiled loop of `battery_step` (paper
eq. 1, 30, 47), the fast path of `dtwin component battery` (the node graph: run_component).

    run_battery_only(params, time_s, current_a, dt_s, soc0) -> BatteryRun

Input samples (time_s ascending, s; current_a paper sign, + = discharge, A) are held exactly as
engines/component.py holds them for the battery node: step k = 1..n (n dt = the span of time_s)
draws the first sample at or after t_k = t_0 + k dt (sample i is the current over (t[i-1], t[i]],
as cyclers log it; uneven sampling fine),
rounded to float32 as /controller/dc_bus carries it, so this loop and the node graph agree.
Step 0 is the rested pack (I = 0). V_t, SoC and the pack temperature (the thermal model, in still
air, from `temperature0_c`; constant when it is off) are recorded at `record_steps` (default: the
step of each sample, round((t_i - t_0) / dt)); memory is O(samples), not O(steps).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.battery import BatteryParams, electro_thermal_step, terminal_voltage_at
from dtwin_ros.models.jit import njit

CHUNK_STEPS = 2_000_000  # steps per compiled call between progress reports
HOLD_EPS_S = 1e-12  # as hold_until in engines/component.py


class BatteryRun(NamedTuple):
    step: np.ndarray  # recorded step indices
    time_s: np.ndarray  # t_0 + step dt, s
    voltage_v: np.ndarray  # predicted V_t, V
    soc: np.ndarray  # predicted SoC, 0-1
    temperature_c: np.ndarray  # predicted pack temperature, deg C
    soc_end: float
    v_p_end_v: float
    steps: int  # n


@njit
def _battery_loop(p: BatteryParams, soc: float, v_p: float, temp_c: float, t0_s: float,
                  dt_s: float, k_first: int, k_last: int, j: int, r: int, time_s: np.ndarray,
                  current_a: np.ndarray, record: np.ndarray, v_out: np.ndarray,
                  soc_out: np.ndarray, temp_out: np.ndarray
                  ) -> tuple[float, float, float, int, int]:
    """Steps k_first..k_last; j = held sample index, r = next record slot; returns the state."""
    n_samples = time_s.size
    n_rec = record.size
    for k in range(k_first, k_last + 1):
        t_s = t0_s + dt_s * k
        while j + 1 < n_samples and time_s[j] < t_s - HOLD_EPS_S:
            j += 1
        v_t, soc, v_p, temp_c = electro_thermal_step(p, soc, v_p, temp_c, current_a[j], dt_s,
                                                     0.0)
        while r < n_rec and record[r] == k:
            v_out[r] = v_t
            soc_out[r] = soc
            temp_out[r] = temp_c
            r += 1
    return soc, v_p, temp_c, j, r


def run_battery_only(params: BatteryParams, time_s: np.ndarray, current_a: np.ndarray,
                     dt_s: float, soc0: float, v_p0_v: float = 0.0,
                     record_steps: np.ndarray | None = None,
                     progress: Callable[[int, int], None] | None = None,
                     temperature0_c: float | None = None) -> BatteryRun:
    """Run the battery on measured current samples (module doc); `progress(done, total)`."""
    time_s = np.ascontiguousarray(time_s, dtype=np.float64)
    if time_s.ndim != 1 or time_s.size < 2 or np.any(np.diff(time_s) <= 0):
        raise DtwinError('component battery: time_s must be ascending with at least 2 samples')
    held = np.asarray(current_a, dtype=np.float32).astype(np.float64)  # the wire's float32
    if held.shape != time_s.shape or not np.all(np.isfinite(held)):
        raise DtwinError('component battery: current_a must be finite, one per time_s sample')
    n = int(np.floor((time_s[-1] - time_s[0]) / dt_s + 1e-9))
    if record_steps is None:
        record_steps = np.minimum(np.round((time_s - time_s[0]) / dt_s), n)
    record = np.ascontiguousarray(record_steps, dtype=np.int64)
    if np.any(np.diff(record) < 0) or record[0] < 0 or record[-1] > n:
        raise DtwinError('component battery: record steps must be ascending within 0..n')
    v_out = np.empty(record.size)
    soc_out = np.empty(record.size)
    temp_out = np.empty(record.size)
    soc, v_p, j, r = float(soc0), float(v_p0_v), 0, 0
    temp_c = params.temperature_c if temperature0_c is None else float(temperature0_c)
    while r < record.size and record[r] == 0:  # step 0: the rested pack
        v_out[r] = terminal_voltage_at(params, soc, v_p, temp_c, 0.0)
        soc_out[r] = soc
        temp_out[r] = temp_c
        r += 1
    k = 1
    while k <= n:
        last = min(n, k + CHUNK_STEPS - 1)
        soc, v_p, temp_c, j, r = _battery_loop(
            params, soc, v_p, temp_c, float(time_s[0]), float(dt_s), k, last, j, r, time_s,
            held, record, v_out, soc_out, temp_out)
        k = last + 1
        if progress is not None:
            progress(last, n)
    return BatteryRun(record, time_s[0] + dt_s * record, v_out, soc_out, temp_out, soc, v_p, n)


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

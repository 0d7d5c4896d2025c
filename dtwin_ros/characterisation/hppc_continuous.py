"""HPPC from one continuous cycler test: segment into SoC steps, fit every pulse (Section 4.1).

Input: a `CyclerLog` (characterisation/cycler.py; time_s, current_a positive = discharge,
voltage_v, optional Ah counter), sampled as the cycler logged it (uneven, any rate). Output:
`HppcResult` (hppc.py) with the OCV-SoC map, R_s/R_p/tau_p per SoC and direction, every pulse
fit and per SoC step the RMS voltage residual and fit time. All windows are in seconds.

Segmentation: rest = |I| <= the rest threshold; an event = a run of one current sign above it
(split where the current jumps by a quarter of the peak);
a pulse = an event no longer than `max_pulse_s`. A pulse after a rest of at least `ocv_rest_s`
starts an SoC step (that rest's last voltage is the step's OCV); later pulses before the next
long event join it. SoC = 1 at the fullest point of the Ah counter, falling with the discharged
Ah over the capacity (measured: Ah from the fullest point to the end of the test, or given).
Fit: Thevenin eq. 1 with the exact zero-order-hold eq. 47 per sample interval (current of
sample i held over (t[i-1], t[i]], as models/battery.py steps), V_p = 0 after the OCV rest and
carried from pulse to pulse; V_oc follows the OCV map with the coulomb-counted SoC. Each pulse's
window runs to the next event (at most `relax_s` of its rest enters the residual).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from dtwin_ros.characterisation.cycler import CyclerLog
from dtwin_ros.characterisation.ecm_result import (
    DIRECTIONS,
    EcmArrays,
    HppcResult,
    PulseFit,
    reject_outliers,
)
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.jit import njit

R_P_FLOOR_OHM = 1e-6  # the battery config needs R_p > 0; a pulse without RC response hits it


@dataclass(frozen=True)
class Options:
    capacity_ah: float | None = None  # None: measured in the test
    ocv_rest_s: float = 300.0  # rest that gives an SoC step its OCV
    max_pulse_s: float = 120.0  # longer events move the SoC, they are not fitted
    min_pulse_s: float = 2.0
    relax_s: float = 60.0  # rest after a pulse that enters its residual
    filter_s: float = 0.037  # moving-average window (the paper's 37 samples at 1 kHz)
    rest_current_a: float | None = None  # None: max(0.05 A, 2 % of the peak |I|)


@dataclass
class SocStep:
    soc: float
    ocv_v: float
    rest_end: int  # index of the last rest sample before the first pulse
    pulses: list[tuple[int, int]]  # [start, stop) sample ranges
    stop: int  # index where the step's last window ends
    fits: list[PulseFit] = field(default_factory=list)
    rms_v: float = math.nan
    fit_s: float = 0.0


def _events(time_s: np.ndarray, current_a: np.ndarray, threshold_a: float, min_s: float
            ) -> list[tuple[int, int]]:
    """[start, stop) runs of one sign with |I| above the threshold, split where the current
    jumps by a quarter of the peak and both parts last >= min_s (a pulse straight after another
    or after a move; a current that ramps or tapers stays one event)."""
    sign = np.where(current_a > threshold_a, 1, np.where(current_a < -threshold_a, -1, 0))
    edges = np.flatnonzero(np.diff(np.concatenate(([0], sign, [0]))) != 0)
    jumps = set((np.flatnonzero(np.abs(np.diff(current_a))
                                > 0.25 * float(np.max(np.abs(current_a)))) + 1).tolist())
    out = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if sign[a] == 0:
            continue
        start = int(a)
        for cut in sorted(j for j in jumps if a < j < b):
            if (_duration_s(time_s, start, cut) >= min_s
                    and _duration_s(time_s, cut, int(b)) >= min_s):
                out.append((start, cut))
                start = cut
        out.append((start, int(b)))
    return out


def _duration_s(t: np.ndarray, start: int, stop: int) -> float:
    """Sample i's current covers (t[i-1], t[i]]: the event lasts t[stop-1] - t[start-1]."""
    return float(t[stop - 1] - t[start - 1]) if start > 0 else float(t[stop - 1] - t[0])


def discharged_ah(log: CyclerLog) -> tuple[np.ndarray, str]:
    """Cumulative Ah discharged at each sample: the cycler's counter where given, else I dt.

    A counter that restarts (at a step change, or anywhere without a step column) is seen as a
    jump to a value nearer zero than to the previous one; the run carries on from there."""
    dt = np.diff(log.time_s, prepend=log.time_s[0])
    integrated = np.cumsum(log.current_a * dt) / 3600.0
    if log.capacity_ah is None:
        return integrated, 'the current integrated over time'
    cap = log.capacity_ah
    inc = np.diff(cap, prepend=0.0)
    change = np.ones(len(cap), bool) if log.step is None else \
        np.concatenate(([True], log.step[1:] != log.step[:-1]))
    restart = change & (np.abs(cap) < np.abs(inc))
    inc[restart] = cap[restart]
    return np.cumsum(inc), 'the cycler Ah counter'


def segment(log: CyclerLog, opts: Options) -> tuple[list[SocStep], float, float, list[str]]:
    """SoC steps of the test, the capacity used (A h), the rest threshold (A) and notes."""
    t, i_a, v = log.time_s, log.current_a, log.voltage_v
    src = log.source
    peak = float(np.max(np.abs(i_a)))
    thr = opts.rest_current_a if opts.rest_current_a is not None else max(0.05, 0.02 * peak)
    q_ah, q_from = discharged_ah(log)
    full = int(np.argmin(q_ah))
    measured = float(np.max(q_ah[full:]) - q_ah[full])
    notes = [f'SoC from {q_from}; SoC = 1 at t = {t[full]:.1f} s (fullest point)']
    if opts.capacity_ah is not None:
        capacity = opts.capacity_ah
        notes.append(f'capacity {capacity:.3f} A h from --capacity-ah '
                     f'(discharged in the test: {measured:.3f} A h)')
    else:
        capacity = measured
        notes.append(f'capacity {capacity:.3f} A h measured in the test (discharged from the '
                     'fullest point to the end; --capacity-ah overrides)')
    if not capacity > 0:
        raise DtwinError(f'{src}: no discharge after the fullest point; pass --capacity-ah')
    soc = 1.0 - (q_ah - q_ah[full]) / capacity
    events = [e for e in _events(t, i_a, thr, opts.min_pulse_s) if e[1] > full + 1]
    steps: list[SocStep] = []
    prev_stop, prev_long, current = full + 1, True, None
    for n, (a, b) in enumerate(events):
        dur = _duration_s(t, a, b)
        if a <= full:  # the event that reaches the fullest point (the charge)
            prev_stop, prev_long = b, True
            continue
        if dur > opts.max_pulse_s:
            prev_stop, prev_long, current = b, True, None
            continue
        where = f'{src}: pulse at t = {t[a]:.1f} s'
        short = cut_short(t, i_a, v, a, b, opts)
        if short is not None:
            if current is None or prev_long:  # no step to put it in: nothing else to fit it by
                raise DtwinError(f'{where} {short}; --min-pulse-s, --filter-s')
            notes.append(f'WARNING: {where} ({float(np.mean(i_a[a:b])):+.3g} A) {short}: not '
                         f'fitted; SoC {100 * current.soc:.1f} % is fitted from its other '
                         'pulses')
            current.stop = events[n + 1][0] if n + 1 < len(events) else len(t)
            prev_stop = b
            continue
        rest_s = float(t[a - 1] - t[prev_stop - 1]) if a > prev_stop else 0.0
        if rest_s >= opts.ocv_rest_s and (prev_long or current is None):
            current = SocStep(float(soc[a - 1]), float(v[a - 1]), a - 1, [], b)
            steps.append(current)
        elif current is None or prev_long:
            raise DtwinError(f'{where} follows only {rest_s:.1f} s of rest (need >= '
                             f'{opts.ocv_rest_s:g} s for its OCV; --ocv-rest-s)')
        current.pulses.append((a, b))
        nxt = events[n + 1][0] if n + 1 < len(events) else len(t)
        current.stop = nxt
        prev_stop, prev_long = b, False
    if not steps:
        raise DtwinError(f'{src}: no pulse after a rest of >= {opts.ocv_rest_s:g} s '
                         f'(events longer than {opts.max_pulse_s:g} s are not pulses; '
                         '--max-pulse-s, --ocv-rest-s)')
    notes.append(f'{len(steps)} SoC steps, {sum(len(s.pulses) for s in steps)} pulses '
                 f'(rest threshold {thr:.3g} A)')
    return steps, capacity, thr, notes


@njit(nrt=True)
def _simulate(dt_s: np.ndarray, current_a: np.ndarray, v_p0: float, r_p_ohm: float,
              tau_p_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """V_p by eq. 47 per interval (ZOH), and its derivatives by R_p and tau_p."""
    n = len(dt_s)
    v_p, d_rp, d_tau = np.empty(n), np.empty(n), np.empty(n)
    prev, prev_rp, prev_tau = v_p0, 0.0, 0.0
    for i in range(n):
        a = math.exp(-dt_s[i] / tau_p_s)
        prev_tau = a * prev_tau + a * dt_s[i] / tau_p_s ** 2 * (prev - r_p_ohm * current_a[i])
        prev = a * prev + (1.0 - a) * r_p_ohm * current_a[i]
        prev_rp = a * prev_rp + (1.0 - a) * current_a[i]
        v_p[i], d_rp[i], d_tau[i] = prev, prev_rp, prev_tau
    return v_p, d_rp, d_tau


def ocv_extrapolated(soc: np.ndarray, ocv_soc: np.ndarray, ocv_v: np.ndarray) -> np.ndarray:
    """V_oc(SoC) from the rest points, extended linearly past the lowest and highest one (the
    pulses of the lowest step reach below its SoC)."""
    if len(ocv_soc) < 2:
        return np.full(len(soc), float(ocv_v[0]))
    out = np.interp(soc, ocv_soc, ocv_v)
    lo, hi = soc < ocv_soc[0], soc > ocv_soc[-1]
    out[lo] = ocv_v[0] + (soc[lo] - ocv_soc[0]) * (ocv_v[1] - ocv_v[0]) / (ocv_soc[1] - ocv_soc[0])
    out[hi] = ocv_v[-1] + (soc[hi] - ocv_soc[-1]) * (ocv_v[-1] - ocv_v[-2]) / (
        ocv_soc[-1] - ocv_soc[-2])
    return out


def window_mean(time_s: np.ndarray, window_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Index bounds of a centred moving average `window_s` wide in time (uneven samples)."""
    lo = np.searchsorted(time_s, time_s - window_s / 2, side='left')
    hi = np.searchsorted(time_s, time_s + window_s / 2, side='right')
    return lo, hi


def _smooth(x: np.ndarray, bounds: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    lo, hi = bounds
    c = np.concatenate(([0.0], np.cumsum(x, axis=0))) if x.ndim == 1 else \
        np.vstack([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)])
    out = (c[hi] - c[lo])
    return out / (hi - lo) if x.ndim == 1 else out / (hi - lo)[:, None]


@dataclass
class _Window:
    """One pulse's fit window: the model runs over all of it, the residual over [:n_fit]."""

    dt_s: np.ndarray  # sample intervals, dt_s[i] = t[i] - t[i-1]
    current_a: np.ndarray
    v_oc_v: np.ndarray
    v_p0_v: float
    n_fit: int
    bounds: tuple[np.ndarray, np.ndarray]
    v_f: np.ndarray  # filtered measured voltage over [:n_fit]

    def model(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        v_p, d_rp, d_tau = _simulate(self.dt_s, self.current_a, self.v_p0_v, x[1], x[2])
        return self.v_oc_v - self.current_a * x[0] - v_p, v_p, d_rp, d_tau  # eq. 1

    def residual(self, x: np.ndarray) -> np.ndarray:
        return _smooth(self.model(x)[0][:self.n_fit], self.bounds) - self.v_f

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """Exact: the filter is linear, V_p's derivatives come from _simulate."""
        _, _, d_rp, d_tau = self.model(x)
        n = self.n_fit
        return _smooth(-np.column_stack([self.current_a[:n], d_rp[:n], d_tau[:n]]), self.bounds)


def _solve(w: _Window, r_s0: float, r_p0: float, duration_s: float):  # noqa: ANN202
    """Best of a few tau_p starts (the cost surface in tau_p has local minima)."""
    best = None
    min_tau = max(float(np.min(w.dt_s)) / 2, 1e-3)
    r_s0, r_p0 = min(r_s0, 5.0), min(r_p0, 5.0)  # starts inside the bounds, whatever the data
    for tau0 in (duration_s / 10, duration_s / 3, duration_s, 3 * duration_s):
        tau0 = min(max(tau0, 2 * min_tau), 5e4)
        sol = least_squares(w.residual, [r_s0, r_p0, tau0], jac=w.jacobian,
                            bounds=([0.0, R_P_FLOOR_OHM, min_tau], [10.0, 10.0, 1e5]),
                            x_scale=[r_s0, r_p0, tau0], method='trf',
                            ftol=1e-12, xtol=1e-12, gtol=1e-12)
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    return best


def cut_short(t: np.ndarray, i_a: np.ndarray, v: np.ndarray, a: int, b: int, opts: Options
              ) -> str | None:
    """Why pulse [a, b) is too short to fit (its duration and end voltage, to name a pulse
    that a cycler's voltage limit ended), or None when it can be fitted."""
    dur = _duration_s(t, a, b)
    if dur >= max(opts.min_pulse_s, 3 * opts.filter_s) and b - a >= 3:
        return None
    return (f'lasts {dur:.2f} s in {b - a} samples and ends at {float(v[b - 1]):.3f} V, too '
            f'short to fit (need >= {opts.min_pulse_s:g} s, 3 x the {opts.filter_s:g} s '
            'filter and 3 samples; cut short by a voltage limit?)')


def fit_step(log: CyclerLog, step: SocStep, soc: np.ndarray, ocv_soc: np.ndarray,
             ocv_v: np.ndarray, opts: Options) -> None:
    """Fit each pulse of one SoC step in turn, V_p carried over; fills step.fits and rms."""
    t, i_all, v_all = log.time_s, log.current_a, log.voltage_v
    started = time.perf_counter()
    v_p0 = 0.0
    residuals = []
    ocv_ref = float(ocv_extrapolated(np.array([step.soc]), ocv_soc, ocv_v)[0])
    for k, (a, b) in enumerate(step.pulses):
        end = step.pulses[k + 1][0] if k + 1 < len(step.pulses) else step.stop
        i_w, v_w = i_all[a:end], v_all[a:end]
        v_oc = step.ocv_v + ocv_extrapolated(soc[a:end], ocv_soc, ocv_v) - ocv_ref
        n_fit = int(np.searchsorted(t[a:end], t[b - 1] + opts.relax_s, side='right'))
        n_fit = max(n_fit, b - a)
        bounds = window_mean(t[a:a + n_fit], opts.filter_s)
        w = _Window(np.diff(t[a - 1:end]), i_w, v_oc, v_p0, n_fit, bounds,
                    _smooth(v_w[:n_fit], bounds))
        i_mean = float(np.mean(i_w[:b - a]))
        # initial guess: the voltage step at the pulse edge for R_s, its end for R_s + R_p
        r_s0 = max(abs((v_all[a - 1] - v_w[0]) / (i_w[0] - i_all[a - 1])) * 0.8, 1e-5)
        r_tot0 = abs((v_oc[b - a - 1] - v_w[b - a - 1]) / i_mean)
        r_p0 = max(r_tot0 - r_s0, 0.2 * r_s0, 2 * R_P_FLOOR_OHM)
        best = _solve(w, r_s0, r_p0, float(t[b - 1] - t[a - 1]))
        r_s, r_p, tau = (float(x) for x in best.x)
        v_model, v_p, _, _ = w.model(best.x)
        residuals.append(best.fun)
        direction = 'discharge' if i_mean > 0 else 'charge'
        step.fits.append(PulseFit(log.source, step.soc, direction, i_mean, r_s, r_p, tau,
                                  float(np.sqrt(np.mean(best.fun ** 2))), t[a:a + n_fit],
                                  w.v_f, _smooth(v_model[:n_fit], bounds)))
        v_p0 = float(v_p[-1])
    step.rms_v = float(np.sqrt(np.mean(np.concatenate(residuals) ** 2)))
    step.fit_s = time.perf_counter() - started


@dataclass
class ContinuousResult:
    result: HppcResult
    steps: list[SocStep]
    capacity_ah: float
    notes: list[str]
    charge_from_discharge: bool
    rest_current_a: float = 0.0  # |I| at or below this was rest in the test, A


def fit_continuous(log: CyclerLog, opts: Options | None = None) -> ContinuousResult:
    """Segment and fit one continuous HPPC test."""
    opts = opts or Options()
    steps, capacity, rest_current_a, notes = segment(log, opts)
    q_ah, _ = discharged_ah(log)
    full = int(np.argmin(q_ah))
    soc = 1.0 - (q_ah - q_ah[full]) / capacity
    order = np.argsort([s.soc for s in steps])
    steps = [steps[i] for i in order]
    ocv_soc = np.array([s.soc for s in steps])
    ocv_v = np.array([s.ocv_v for s in steps])
    if np.any(np.diff(ocv_soc) < 0.005):
        raise DtwinError(f'{log.source}: two SoC steps within 0.5 % SoC '
                         f'({", ".join(f"{s:.3f}" for s in ocv_soc)})')
    if len(steps) < 2:
        raise DtwinError(f'{log.source}: one SoC step only ({100 * steps[0].soc:.0f} %): an OCV '
                         'map needs >= 2 SoC points (check --ocv-rest-s, --max-pulse-s)')
    falling = np.flatnonzero(np.diff(ocv_v) <= 0)
    if falling.size:
        k = int(falling[0])
        notes.append(f'OCV does not rise from SoC {ocv_soc[k]:.3f} to {ocv_soc[k + 1]:.3f} '
                     f'({ocv_v[k]:.4f} -> {ocv_v[k + 1]:.4f} V): the battery config needs a '
                     'rising OCV map (longer rests, or drop that step)')
    for s in steps:
        fit_step(log, s, soc, ocv_soc, ocv_v, opts)
    have = {d: any(f.direction == d for s in steps for f in s.fits) for d in DIRECTIONS}
    charge_from_discharge = not have['charge']
    if not have['discharge']:
        raise DtwinError(f'{log.source}: no discharge pulse in the test')
    table: dict[str, list[list[float]]] = {d: [] for d in DIRECTIONS}
    for s in steps:
        for d in DIRECTIONS:
            src_d = 'discharge' if (d == 'charge' and charge_from_discharge) else d
            kept = reject_outliers([f for f in s.fits if f.direction == src_d])
            if not kept:
                raise DtwinError(f'{log.source}: no {d} pulse in the SoC step at '
                                 f'{100 * s.soc:.1f} % (t = {log.time_s[s.rest_end]:.1f} s)')
            table[d].append([float(np.mean([getattr(f, p) for f in kept]))
                             for p in ('r_s_ohm', 'r_p_ohm', 'tau_p_s')])
    if charge_from_discharge:
        notes.append('DISCHARGE-ONLY test: the charge map is a copy of the discharge fit')
    ecm = {d: EcmArrays(*np.array(rows).T) for d, rows in table.items()}
    pulses = [f for s in steps for f in s.fits]
    return ContinuousResult(HppcResult(ocv_soc, ocv_v, ecm, pulses), steps, capacity, notes,
                            charge_from_discharge, rest_current_a)


def fit_single_file(path: str | Path, soc: float, notes: list[str],
                    opts: Options | None = None) -> tuple[float, list[PulseFit]]:
    """One per-SoC file (time_s,current_a,voltage_v, current + = discharge) logged unevenly or
    with repeated stamps: OCV = mean voltage before the first pulse, every pulse fitted as in a
    continuous test (V_p carried), durations in seconds. Returns (OCV, fits)."""
    from dtwin_ros.characterisation.cycler import read_cycler_csv
    from dtwin_ros.characterisation.ecm_result import MIN_PULSE_S, PRE_PULSE_REST_S
    opts = opts or Options(min_pulse_s=MIN_PULSE_S)
    log = read_cycler_csv(path, current_sign='discharge-positive')
    notes += [f'{Path(path).name}: {n}' for n in log.notes]
    t, i_a = log.time_s, log.current_a
    peak = float(np.max(np.abs(i_a)))
    events = _events(t, i_a, max(0.5, 0.1 * peak), opts.min_pulse_s)
    if not events:
        raise DtwinError(f'{path}: no current pulse found (peak |I| {peak:.3g} A)')
    fitted = []
    for a, b in events:
        short = cut_short(t, i_a, log.voltage_v, a, b, opts)
        if short is None:
            fitted.append((a, b))
            continue
        where = f'{path}: pulse at t = {t[a]:.3f} s ({float(np.mean(i_a[a:b])):+.3g} A)'
        if len(events) == 1:
            raise DtwinError(f'{where} {short}; --min-pulse-s, --filter-s')
        notes.append(f'WARNING: {where} {short}: not fitted; SoC {100 * soc:.0f} % is fitted '
                     'from its other pulses')
    if not fitted:
        raise DtwinError(f'{path}: every pulse is too short to fit (need >= '
                         f'{opts.min_pulse_s:g} s, 3 x the {opts.filter_s:g} s filter and 3 '
                         'samples; --min-pulse-s, --filter-s)')
    events = fitted
    a0 = events[0][0]
    if a0 == 0 or t[a0 - 1] - t[0] < PRE_PULSE_REST_S:
        raise DtwinError(f'{path}: less than {PRE_PULSE_REST_S:g} s of rest before the first '
                         'pulse, no OCV')
    ocv_v = float(np.mean(log.voltage_v[:a0]))
    step = SocStep(soc, ocv_v, a0 - 1, events, len(t))
    fit_step(log, step, np.full(len(t), soc), np.array([soc]), np.array([ocv_v]), opts)
    return ocv_v, step.fits

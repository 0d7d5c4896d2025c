"""Validation metrics of the paper's Section 5 (Tables 11-14) and energy use (Table 12).

- MAE, RMSE, measured range (max − min of the measured series), NRMSE = RMSE / measured range,
  Pearson's r (Tables 11, 13, 14);
- energy from a power series (trapezoidal rule), Wh/km, error and % error (Table 12):
  error = predicted − measured, % error = 100 · error / measured.

NaN policy: every function raises ValueError on NaN or infinite input, naming the argument.
Undefined outputs are NaN, never an exception: NRMSE when the measured series is constant, r when
either series is constant. Pure numpy; no ROS imports.
"""

from __future__ import annotations

import math

import numpy as np


def _clean(name: str, values: np.ndarray) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 1:
        raise ValueError(f'{name}: expected a 1-D array, got shape {array.shape}')
    if array.size == 0:
        raise ValueError(f'{name}: empty')
    bad = ~np.isfinite(array)
    if np.any(bad):
        raise ValueError(
            f'{name}: {int(bad.sum())} NaN or infinite value(s), first at index '
            f'{int(np.flatnonzero(bad)[0])}; align or clean the series first'
        )
    return array


def _pair(predicted: np.ndarray, measured: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = _clean('predicted', predicted)
    m = _clean('measured', measured)
    if p.shape != m.shape:
        raise ValueError(
            f'predicted and measured differ in length ({p.size} != {m.size}); '
            'use align() to put them on one time base'
        )
    return p, m


def mae(predicted: np.ndarray, measured: np.ndarray) -> float:
    """Mean absolute error, in the unit of the series (Tables 11, 13, 14)."""
    p, m = _pair(predicted, measured)
    return float(np.mean(np.abs(p - m)))


def rmse(predicted: np.ndarray, measured: np.ndarray) -> float:
    """Root mean square error, in the unit of the series (Tables 11, 13, 14)."""
    p, m = _pair(predicted, measured)
    return float(np.sqrt(np.mean((p - m) ** 2)))


def measured_range(measured: np.ndarray) -> float:
    """Measured range = max − min of the measured series (Tables 11, 13, 14)."""
    m = _clean('measured', measured)
    return float(m.max() - m.min())


def nrmse(predicted: np.ndarray, measured: np.ndarray) -> float:
    """Normalised RMSE = RMSE / measured range (Tables 11, 13, 14); NaN if measured is constant."""
    span = measured_range(measured)
    error = rmse(predicted, measured)
    return error / span if span > 0.0 else math.nan


def pearson_r(predicted: np.ndarray, measured: np.ndarray) -> float:
    """Pearson's correlation coefficient r (Tables 11, 13, 14); NaN if either is constant.

    No p-value: consecutive samples are autocorrelated (the paper's Section 5.2 note).
    """
    p, m = _pair(predicted, measured)
    dp = p - p.mean()
    dm = m - m.mean()
    denominator = math.sqrt(float(np.dot(dp, dp)) * float(np.dot(dm, dm)))
    if denominator == 0.0:
        return math.nan
    return float(np.clip(np.dot(dp, dm) / denominator, -1.0, 1.0))


def score(predicted: np.ndarray, measured: np.ndarray) -> dict[str, float]:
    """All of Tables 11/13/14's columns: {'mae', 'rmse', 'range', 'nrmse', 'r'}."""
    p, m = _pair(predicted, measured)
    error = rmse(p, m)
    span = measured_range(m)
    return {
        'mae': mae(p, m),
        'rmse': error,
        'range': span,
        'nrmse': error / span if span > 0.0 else math.nan,
        'r': pearson_r(p, m),
    }


def energy_wh(power_w: np.ndarray, time_s: np.ndarray) -> float:
    """Energy of a power series by the trapezoidal rule, Wh (Table 12's total energy).

    With battery power P = V·I and the paper's sign (I > 0 discharging) this is the net energy
    drawn from the battery; regeneration counts negative.
    """
    p = _clean('power_w', power_w)
    t = _clean('time_s', time_s)
    if p.shape != t.shape:
        raise ValueError(f'power_w and time_s differ in length ({p.size} != {t.size})')
    if np.any(np.diff(t) < 0):
        raise ValueError('time_s: not sorted in increasing order')
    return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t))) / 3600.0


def wh_per_km(energy_wh_value: float, distance_m: float) -> float:
    """Energy consumption per distance, Wh/km (Table 12)."""
    if not (math.isfinite(energy_wh_value) and math.isfinite(distance_m)):
        raise ValueError('energy and distance must be finite')
    if distance_m <= 0.0:
        raise ValueError(f'distance_m must be positive, got {distance_m}')
    return energy_wh_value / (distance_m / 1000.0)


def error_and_percent(predicted: float, measured: float) -> tuple[float, float]:
    """(predicted − measured, 100·(predicted − measured)/measured) as in Table 12.

    The percentage is NaN when measured is 0.
    """
    if not (math.isfinite(predicted) and math.isfinite(measured)):
        raise ValueError('predicted and measured must be finite')
    error = predicted - measured
    return error, (100.0 * error / measured if measured != 0.0 else math.nan)


def energy_score(
    predicted_power_w: np.ndarray,
    measured_power_w: np.ndarray,
    time_s: np.ndarray,
    distance_m: float,
) -> dict[str, float]:
    """Table 12's row for one trip, from aligned power series and the trip's distance."""
    predicted_wh = energy_wh(predicted_power_w, time_s)
    measured_wh = energy_wh(measured_power_w, time_s)
    predicted_per_km = wh_per_km(predicted_wh, distance_m)
    measured_per_km = wh_per_km(measured_wh, distance_m)
    error, error_pct = error_and_percent(predicted_per_km, measured_per_km)
    return {
        'wh_per_km_predicted': predicted_per_km,
        'wh_per_km_measured': measured_per_km,
        'wh_per_km_error': error,
        'wh_per_km_error_pct': error_pct,
        'energy_predicted_wh': predicted_wh,
        'energy_measured_wh': measured_wh,
    }


def resample(target_time_s: np.ndarray, time_s: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation of (time_s, values) at target_time_s (np.interp; ends held)."""
    target = _clean('target_time_s', target_time_s)
    t = _clean('time_s', time_s)
    v = _clean('values', values)
    if t.shape != v.shape:
        raise ValueError(f'time_s and values differ in length ({t.size} != {v.size})')
    if np.any(np.diff(t) <= 0):
        raise ValueError('time_s: not strictly increasing')
    return np.interp(target, t, v)


def align(
    predicted_time_s: np.ndarray,
    predicted: np.ndarray,
    measured_time_s: np.ndarray,
    measured: np.ndarray,
    period_s: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Put predicted and measured on one time base within the span both cover.

    The base is the measured stamps in that span, or a grid of `period_s` from its start.
    Returns (time_s, predicted, measured).
    """
    tp = _clean('predicted_time_s', predicted_time_s)
    tm = _clean('measured_time_s', measured_time_s)
    start_s = max(tp[0], tm[0])
    stop_s = min(tp[-1], tm[-1])
    if stop_s < start_s:
        raise ValueError(
            f'predicted ({tp[0]:.3f}..{tp[-1]:.3f} s) and measured ({tm[0]:.3f}..{tm[-1]:.3f} s) '
            'do not overlap in time'
        )
    if period_s is None:
        base_s = tm[(tm >= start_s) & (tm <= stop_s)]
    else:
        if period_s <= 0.0:
            raise ValueError(f'period_s must be positive, got {period_s}')
        base_s = start_s + period_s * np.arange(int(np.floor((stop_s - start_s) / period_s)) + 1)
    return base_s, resample(base_s, tp, predicted), resample(base_s, tm, measured)

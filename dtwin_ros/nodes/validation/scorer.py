"""Running validation metrics for a live validator: MAE, RMSE, range, NRMSE, r and Wh so far.

`RunningScore.update(t_s, predicted, measured)` takes one sample or a batch (arrays) of aligned
pairs, in time order. Means and co-moments are merged with Chan et al.'s pairwise update, so r
stays accurate on series with a large offset (a pack voltage of 75 V that moves by 0.1 V).
`as_dict()` has the keys of `metrics.score`; for power series in W, `predicted_wh` and
`measured_wh` are the trapezoidal energies of everything seen so far (as `metrics.energy_wh`).
"""

from __future__ import annotations

import math

import numpy as np


class RunningScore:
    """Incremental MAE/RMSE/range/NRMSE/r and trapezoidal energy of aligned sample pairs."""

    def __init__(self) -> None:
        self.count = 0
        self._abs_sum = 0.0
        self._sq_sum = 0.0
        self._mean_p = 0.0
        self._mean_m = 0.0
        self._m2_p = 0.0
        self._m2_m = 0.0
        self._c_pm = 0.0
        self._min_m = math.inf
        self._max_m = -math.inf
        self._last: tuple[float, float, float] | None = None
        self._wh_p = 0.0
        self._wh_m = 0.0

    def update(self, t_s: float | np.ndarray, predicted: float | np.ndarray,
               measured: float | np.ndarray) -> None:
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        p = np.atleast_1d(np.asarray(predicted, dtype=np.float64))
        m = np.atleast_1d(np.asarray(measured, dtype=np.float64))
        if not t.shape == p.shape == m.shape or t.ndim != 1:
            raise ValueError(f'update: t_s, predicted, measured differ in shape '
                             f'({t.shape}, {p.shape}, {m.shape})')
        if t.size == 0:
            return
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p)) and np.all(np.isfinite(m))):
            raise ValueError('update: NaN or infinite value; align or clean the series first')
        if np.any(np.diff(t) < 0) or (self._last is not None and t[0] < self._last[0]):
            raise ValueError('update: t_s must not go backwards')
        error = p - m
        self._abs_sum += float(np.sum(np.abs(error)))
        self._sq_sum += float(np.dot(error, error))
        self._min_m = min(self._min_m, float(m.min()))
        self._max_m = max(self._max_m, float(m.max()))
        n_a, n_b = self.count, t.size
        mean_p_b, mean_m_b = float(p.mean()), float(m.mean())
        dp_b, dm_b = p - mean_p_b, m - mean_m_b
        n = n_a + n_b
        delta_p, delta_m = mean_p_b - self._mean_p, mean_m_b - self._mean_m
        weight = n_a * n_b / n
        self._m2_p += float(np.dot(dp_b, dp_b)) + delta_p * delta_p * weight
        self._m2_m += float(np.dot(dm_b, dm_b)) + delta_m * delta_m * weight
        self._c_pm += float(np.dot(dp_b, dm_b)) + delta_p * delta_m * weight
        self._mean_p += delta_p * n_b / n
        self._mean_m += delta_m * n_b / n
        self.count = n
        if self._last is not None:
            t, p, m = (np.concatenate(([a], b)) for a, b in zip(self._last, (t, p, m), strict=True))
        if t.size >= 2:
            dt_s = np.diff(t)
            self._wh_p += float(np.sum(0.5 * (p[1:] + p[:-1]) * dt_s)) / 3600.0
            self._wh_m += float(np.sum(0.5 * (m[1:] + m[:-1]) * dt_s)) / 3600.0
        self._last = (float(t[-1]), float(p[-1]), float(m[-1]))

    @property
    def mae(self) -> float:
        return self._abs_sum / self.count if self.count else math.nan

    @property
    def rmse(self) -> float:
        return math.sqrt(self._sq_sum / self.count) if self.count else math.nan

    @property
    def range(self) -> float:
        return self._max_m - self._min_m if self.count else math.nan

    @property
    def nrmse(self) -> float:
        span = self.range
        return self.rmse / span if self.count and span > 0.0 else math.nan

    @property
    def r(self) -> float:
        denominator = math.sqrt(self._m2_p * self._m2_m)
        if not self.count or denominator == 0.0:
            return math.nan
        return max(-1.0, min(1.0, self._c_pm / denominator))

    @property
    def predicted_wh(self) -> float:
        return self._wh_p

    @property
    def measured_wh(self) -> float:
        return self._wh_m

    def as_dict(self) -> dict[str, float]:
        return {'mae': self.mae, 'rmse': self.rmse, 'range': self.range, 'nrmse': self.nrmse,
                'r': self.r}

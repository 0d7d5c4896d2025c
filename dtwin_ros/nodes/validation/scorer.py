"""The one validation scorer (no ROS): a run's predicted records against the measured telemetry,
fed in time order, in batches of any size. The validator node feeds it message by message, the
live dashboard column by column, the offline report (`replay.scoring.score_run`) whole series.

`Scorer(battery)`: `predicted_battery(t_s, power_w, voltage_v)`, `predicted_motor(t_s,
speed_rpm)`, `measured_battery(t_s, voltage_v, current_a)`, `measured_motor(t_s, speed_rpm)`
(s, W, V, A paper sign: > 0 discharging, rpm). Comparison on the MEASURED stamps: a measured
sample is paired with the predicted records interpolated linearly at its stamp once they have
passed it (samples before the first record, or older than one already paired, are dropped and
counted). `scores()`: {signal: {mae, rmse, range, nrmse, r, n}} for SIGNALS; `energy(distance_m)`:
predicted Wh (trapezoid over the predicted records), measured Wh (over the paired measured
samples), both per km of `distance_m`, the error and the error %.
- battery_power, W (V_t * I), motor_speed, rpm, terminal_voltage_twin, V: the twin's records;
- terminal_voltage, V: the battery model alone fed the measured current from the first measured
  voltage (models/battery_alone.py, Table 11, Section 5.2), when battery parameters are given.

`RunningScore.update(t_s, predicted, measured)` takes one sample or a batch (arrays) of aligned
pairs, in time order. Means and co-moments are merged with Chan et al.'s pairwise update, so r
stays accurate on series with a large offset (a pack voltage of 75 V that moves by 0.1 V).
`as_dict()` has the keys of `metrics.score`; for power series in W, `predicted_wh` and
`measured_wh` are the trapezoidal energies of everything seen so far (as `metrics.energy_wh`).
"""

from __future__ import annotations

import math

import numpy as np

from dtwin_ros.models.battery import BatteryParams
from dtwin_ros.models.battery_alone import BatteryAlone

SIGNALS = ('battery_power', 'motor_speed', 'terminal_voltage', 'terminal_voltage_twin')
UNITS = {'battery_power': 'W', 'motor_speed': 'rpm', 'terminal_voltage': 'V',
         'terminal_voltage_twin': 'V'}
MAX_PENDING = 100_000  # predicted records or measured samples waiting for their partner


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


def _block(*columns: float | np.ndarray) -> np.ndarray:
    return np.vstack([np.atleast_1d(np.asarray(c, dtype=np.float64)) for c in columns])


def _in_order(block: np.ndarray, after_s: float) -> tuple[np.ndarray, int]:
    """The samples of `block` (row 0: time) not older than `after_s` or an earlier sample."""
    t = block[0]
    keep = np.isfinite(block).all(axis=0)
    keep &= t >= np.maximum.accumulate(np.concatenate(([after_s], t[:-1])))
    return block[:, keep], int(keep.size - np.count_nonzero(keep))


class _Pairing:
    """Measured samples (t, values...) paired with predicted records (t, values...) interpolated
    at the measured stamps, once the records have passed them."""

    def __init__(self) -> None:
        self._pred: list[np.ndarray] = []
        self._meas: list[np.ndarray] = []
        self._last_pred_s = -math.inf
        self._last_paired_s = -math.inf
        self.dropped = 0  # measured samples before the first record or out of order

    def predicted(self, block: np.ndarray) -> None:
        block, _ = _in_order(block, self._last_pred_s)
        if block.shape[1]:
            self._pred.append(block)
            self._last_pred_s = float(block[0, -1])

    def measured(self, block: np.ndarray) -> None:
        self._meas.append(block)

    def pair(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, predicted rows, measured rows) of the samples paired now."""
        pred = np.hstack(self._pred) if self._pred else np.empty((0, 0))
        meas = np.hstack(self._meas) if self._meas else np.empty((0, 0))
        self._pred, self._meas = [pred[:, -MAX_PENDING:]] if pred.size else [], []
        none = np.empty(0), np.empty((0, 0)), np.empty((0, 0))
        if not meas.size:
            return none
        meas, dropped = _in_order(meas, self._last_paired_s)
        self.dropped += dropped
        if not pred.size:
            self._meas = [meas[:, -MAX_PENDING:]]
            return none
        t_p, t_m = pred[0], meas[0]
        early = t_m < t_p[0]
        self.dropped += int(np.count_nonzero(early))
        ready = ~early & (t_m <= t_p[-1])
        self._meas = [meas[:, ~early & ~ready][:, -MAX_PENDING:]]
        if not ready.any():
            return none
        t = t_m[ready]
        values = np.vstack([np.interp(t, t_p, row) for row in pred[1:]])
        self._last_paired_s = float(t[-1])
        first = max(int(np.searchsorted(t_p, t[-1], side='right')) - 1, 0)
        self._pred = [pred[:, first:]]
        return t, values, meas[1:, ready]


class Scorer:
    """Running scores and energy of a run against its measurements (module docstring)."""

    def __init__(self, battery: BatteryParams | None = None) -> None:
        self.scores_by_signal = {name: RunningScore() for name in SIGNALS}
        self._battery = _Pairing()  # (t, power W, voltage V)
        self._motor = _Pairing()  # (t, speed rpm)
        self._alone = BatteryAlone(battery) if battery is not None else None
        self._alone_last_s = -math.inf
        self._pending_alone: list[np.ndarray] = []
        self.predicted_wh = 0.0
        self._last_power: tuple[float, float] | None = None
        self.predicted_t_s = math.nan  # newest predicted battery record

    # ---- inputs -----------------------------------------------------------------------------

    def predicted_battery(self, t_s: float | np.ndarray, power_w: float | np.ndarray,
                          voltage_v: float | np.ndarray) -> None:
        block, _ = _in_order(_block(t_s, power_w, voltage_v), self._battery._last_pred_s)
        if not block.shape[1]:
            return
        t, p = block[0], block[1]
        if self._last_power is not None and t[0] > self._last_power[0]:
            t = np.concatenate(([self._last_power[0]], t))
            p = np.concatenate(([self._last_power[1]], p))
        if t.size >= 2:
            self.predicted_wh += float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t))) / 3600.0
        self._last_power = (float(t[-1]), float(p[-1]))
        self.predicted_t_s = float(t[-1])
        self._battery.predicted(block)

    def predicted_motor(self, t_s: float | np.ndarray, speed_rpm: float | np.ndarray) -> None:
        self._motor.predicted(_block(t_s, speed_rpm))

    def measured_battery(self, t_s: float | np.ndarray, voltage_v: float | np.ndarray,
                         current_a: float | np.ndarray) -> None:
        block = _block(t_s, voltage_v, current_a)
        self._battery.measured(np.vstack((block[0], block[1] * block[2], block[1])))
        if self._alone is not None:
            self._pending_alone.append(block)

    def measured_motor(self, t_s: float | np.ndarray, speed_rpm: float | np.ndarray) -> None:
        self._motor.measured(_block(t_s, speed_rpm))

    # ---- output -----------------------------------------------------------------------------

    def flush(self) -> None:
        """Fold the samples paired since the last flush into the running scores."""
        s = self.scores_by_signal
        t, p, m = self._battery.pair()
        if t.size:
            s['battery_power'].update(t, p[0], m[0])
            s['terminal_voltage_twin'].update(t, p[1], m[1])
        t, p, m = self._motor.pair()
        if t.size:
            s['motor_speed'].update(t, p[0], m[0])
        if self._alone is not None and self._pending_alone:
            block, _ = _in_order(np.hstack(self._pending_alone), self._alone_last_s)
            self._pending_alone = []
            if block.shape[1]:
                model_v, _ = self._alone.step(block[0], block[2], block[1])
                s['terminal_voltage'].update(block[0], model_v, block[1])
                self._alone_last_s = float(block[0, -1])

    @property
    def dropped(self) -> int:
        return self._battery.dropped + self._motor.dropped

    def scores(self) -> dict[str, dict[str, float]]:
        """{signal: {mae, rmse, range, nrmse, r, n}} of everything paired so far."""
        self.flush()
        return {name: {**score.as_dict(), 'n': score.count}
                for name, score in self.scores_by_signal.items()}

    def energy(self, distance_m: float) -> dict[str, float]:
        """Wh and Wh/km over `distance_m` (the measured distance so far), predicted vs measured."""
        self.flush()
        measured_wh = self.scores_by_signal['battery_power'].measured_wh
        km = distance_m / 1000.0
        predicted = self.predicted_wh / km if km > 0 else math.nan
        measured = measured_wh / km if km > 0 else math.nan
        error = predicted - measured
        return {'predicted_wh': self.predicted_wh, 'measured_wh': measured_wh,
                'distance_m': 1000.0 * km, 'predicted_wh_per_km': predicted,
                'measured_wh_per_km': measured, 'error_wh_per_km': error,
                'error_pct': 100.0 * error / measured if measured else math.nan}

"""Validator: running scores of the twin against the measured telemetry, on /validation/metrics.

Subscribes to the predicted /battery/state and /motor/joint_state (1 kHz, raw bytes: only the
stamp is read, and the values of every `record_every`-th step, the records the offline score
uses) and the measured /telemetry/battery and /telemetry/motor. As in trips/validation.py, the
comparison is on the MEASURED stamps: each measured sample is paired with the predicted records
interpolated linearly at its stamp, once the graph has passed it, so the final values agree with
the offline report (report.json) of the same run. Signals (RunningScore: mae, rmse, range, nrmse,
r, n):
- battery_power, W (V_t * I, paper sign), motor_speed, rpm, terminal_voltage_twin, V;
- terminal_voltage, V: the battery model alone fed the measured current from the first measured
  voltage (Table 11, Section 5.2), when battery parameters are given;
- energy: predicted Wh (trapezoid over the predicted records), measured Wh (over the paired
  measured samples), both per km of the measured distance so far (the trip's smoothed GPS path
  when `distance_m_at` is given, else the raw /gps/fix path), error %.

Published every `publish_period_s` of sim time (the predicted stamps), stamped with that time:
a DiagnosticArray of one DiagnosticStatus per signal, named 'validation: <signal>', with the
numbers as KeyValue strings ('nan' while undefined). The final report is still trips/report.py's.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.context import Context
from rclpy.node import Node
from sensor_msgs.msg import BatteryState, JointState, NavSatFix

from dtwin_ros.models.battery import BatteryParams, battery_step, terminal_voltage
from dtwin_ros.models.battery_init import soc_matching_voltage, steady_polarisation_v
from dtwin_ros.models.road import haversine_m
from dtwin_ros.models.run import RPM_PER_RAD_S
from dtwin_ros.nodes.contract import (
    GPS_FIX,
    LATCHED_QOS,
    NS_PER_S,
    STREAM_QOS,
    TELEMETRY_BATTERY,
    TELEMETRY_MOTOR,
    Topic,
    parse_battery_state,
    parse_joint_state,
    raw_stamp_ns,
    stamp_ns,
    step_ns,
)
from dtwin_ros.nodes.validation.scorer import RunningScore

METRICS_TOPIC = '/validation/metrics'
SIGNALS = ('battery_power', 'motor_speed', 'terminal_voltage', 'terminal_voltage_twin')
UNITS = {'battery_power': 'W', 'motor_speed': 'rpm', 'terminal_voltage': 'V',
         'terminal_voltage_twin': 'V'}
MAX_PENDING = 100_000  # predicted records or measured samples waiting for their partner


class _Pairing:
    """Measured samples (t, values...) paired with predicted records interpolated at t."""

    def __init__(self, names: tuple[str, ...], batch: dict[str, list[list[float]]]) -> None:
        self.names = names  # one signal per value column
        self.batch = batch  # signal -> [t, predicted, measured] lists, flushed by the validator
        self.predicted: deque[tuple[float, ...]] = deque(maxlen=MAX_PENDING)
        self.measured: deque[tuple[float, ...]] = deque(maxlen=MAX_PENDING)
        self.dropped = 0  # measured samples before the first predicted record

    def pair(self) -> None:
        pred, meas = self.predicted, self.measured
        while meas and pred:
            t_m = meas[0][0]
            if t_m < pred[0][0]:
                meas.popleft()
                self.dropped += 1
                continue
            if pred[-1][0] < t_m:
                return  # the graph has not passed this sample yet
            while len(pred) >= 2 and pred[1][0] <= t_m:
                pred.popleft()
            a = pred[0]
            m = meas.popleft()
            if a[0] == t_m:
                values = a[1:]
            else:
                b = pred[1]
                w = (t_m - a[0]) / (b[0] - a[0])
                values = tuple(va + w * (vb - va) for va, vb in zip(a[1:], b[1:], strict=True))
            for name, p, v in zip(self.names, values, m[1:], strict=True):
                t, ps, ms = self.batch[name]
                t.append(t_m)
                ps.append(p)
                ms.append(v)


class Validator(Node):
    """Live validation metrics (module docstring)."""

    def __init__(self, dt_s: float, *, record_every: int = 10,
                 battery: BatteryParams | None = None,
                 distance_m_at: Callable[[float], float] | None = None,
                 publish_period_s: float = 1.0, context: Context | None = None,
                 node_name: str = 'validator') -> None:
        super().__init__(node_name, context=context)
        self.dt_ns = step_ns(dt_s)
        self.record_ns = self.dt_ns * max(1, int(record_every))
        self.period_ns = int(round(publish_period_s * NS_PER_S))
        self.battery = battery
        self.distance_m_at = distance_m_at
        self.scores = {name: RunningScore() for name in SIGNALS}
        self._batch: dict[str, list[list[float]]] = {name: [[], [], []] for name in SIGNALS}
        self._battery = _Pairing(('battery_power', 'terminal_voltage_twin'), self._batch)
        self._motor = _Pairing(('motor_speed',), self._batch)
        self._model: tuple[float, float, float] | None = None  # (t, SoC, V_p) battery alone
        self.predicted_wh = 0.0
        self._last_power: tuple[float, float] | None = None
        self.predicted_t_s = math.nan  # newest predicted record
        self._gps_m = 0.0
        self._gps_last: tuple[float, float] | None = None
        self._next_publish_ns = 0
        self.published = 0
        self.metrics_pub = self.create_publisher(DiagnosticArray, METRICS_TOPIC, LATCHED_QOS)
        sub = self.create_subscription
        sub(BatteryState, Topic.BATTERY, self._on_predicted_battery, STREAM_QOS, raw=True)
        sub(JointState, Topic.JOINT, self._on_predicted_motor, STREAM_QOS, raw=True)
        sub(BatteryState, TELEMETRY_BATTERY, self._on_measured_battery, STREAM_QOS, raw=True)
        sub(JointState, TELEMETRY_MOTOR, self._on_measured_motor, STREAM_QOS)
        if distance_m_at is None:
            sub(NavSatFix, GPS_FIX, self._on_fix, STREAM_QOS)

    # ---- inputs -----------------------------------------------------------------------------

    def _on_predicted_battery(self, msg: bytes) -> None:
        t_ns = raw_stamp_ns(msg)
        if t_ns % self.record_ns:
            return
        voltage_v, current_a, _ = parse_battery_state(msg)
        t_s = t_ns / NS_PER_S
        power_w = voltage_v * current_a
        if self._last_power is not None and t_s > self._last_power[0]:
            t0, p0 = self._last_power
            self.predicted_wh += 0.5 * (power_w + p0) * (t_s - t0) / 3600.0
        self._last_power = (t_s, power_w)
        self.predicted_t_s = t_s
        self._battery.predicted.append((t_s, power_w, voltage_v))
        self._battery.pair()
        if t_ns >= self._next_publish_ns:
            self._next_publish_ns = (t_ns // self.period_ns + 1) * self.period_ns
            self.publish_metrics(t_ns)

    def _on_predicted_motor(self, msg: bytes) -> None:
        t_ns = raw_stamp_ns(msg)
        if t_ns % self.record_ns:
            return
        self._motor.predicted.append((t_ns / NS_PER_S, parse_joint_state(msg)[1] * RPM_PER_RAD_S))
        self._motor.pair()

    def _on_measured_battery(self, msg: bytes) -> None:
        t_s = raw_stamp_ns(msg) / NS_PER_S
        voltage_v, current_a, _ = parse_battery_state(msg)
        self._battery.measured.append((t_s, voltage_v * current_a, voltage_v))
        self._battery.pair()
        if self.battery is not None:
            self._battery_alone(t_s, voltage_v, current_a)

    def _on_measured_motor(self, msg: JointState) -> None:
        names = list(msg.name)
        index = names.index('motor') if 'motor' in names else 0
        if len(msg.velocity) > index:
            self._motor.measured.append((stamp_ns(msg.header.stamp) / NS_PER_S,
                                         msg.velocity[index] * RPM_PER_RAD_S))
            self._motor.pair()

    def _on_fix(self, msg: NavSatFix) -> None:
        here = (msg.latitude, msg.longitude)
        if self._gps_last is not None:
            self._gps_m += float(haversine_m(*self._gps_last, *here))
        self._gps_last = here

    def _battery_alone(self, t_s: float, voltage_v: float, current_a: float) -> None:
        """Section 5.2: the battery model fed the measured current (as battery_only_voltage)."""
        bp = self.battery
        if self._model is None:
            soc = soc_matching_voltage(bp, voltage_v, current_a)
            v_p = steady_polarisation_v(bp, soc, current_a)
            model_v = float(terminal_voltage(bp, soc, v_p, current_a))
        else:
            t0, soc, v_p = self._model
            model_v, soc, v_p = battery_step(bp, soc, v_p, current_a, t_s - t0)
        self._model = (t_s, soc, v_p)
        t, ps, ms = self._batch['terminal_voltage']
        t.append(t_s)
        ps.append(float(model_v))
        ms.append(voltage_v)

    # ---- output -----------------------------------------------------------------------------

    def flush(self) -> None:
        """Fold the pairs collected since the last flush into the running scores."""
        for name, (t, p, m) in self._batch.items():
            if t:
                self.scores[name].update(np.array(t), np.array(p), np.array(m))
                t.clear()
                p.clear()
                m.clear()

    def distance_m(self) -> float:
        if self.distance_m_at is None:
            return self._gps_m
        return self.distance_m_at(self.predicted_t_s) if self.predicted_t_s >= 0 else 0.0

    def energy(self) -> dict[str, float]:
        measured_wh = self.scores['battery_power'].measured_wh
        km = self.distance_m() / 1000.0
        predicted = self.predicted_wh / km if km > 0 else math.nan
        measured = measured_wh / km if km > 0 else math.nan
        error = predicted - measured
        return {'predicted_wh': self.predicted_wh, 'measured_wh': measured_wh,
                'distance_m': 1000.0 * km, 'predicted_wh_per_km': predicted,
                'measured_wh_per_km': measured, 'error_wh_per_km': error,
                'error_pct': 100.0 * error / measured if measured else math.nan}

    def snapshot(self) -> dict[str, dict[str, float]]:
        """Every running value: {signal: {mae, rmse, range, nrmse, r, n}, 'energy': {...}}."""
        self.flush()
        out: dict[str, dict[str, float]] = {
            name: {**score.as_dict(), 'n': score.count} for name, score in self.scores.items()}
        out['energy'] = self.energy()
        return out

    def publish_metrics(self, t_ns: int | None = None) -> DiagnosticArray:
        """Publish (and return) the metrics now, stamped t_ns (default: the newest record)."""
        values = self.snapshot()
        msg = DiagnosticArray()
        if t_ns is None:
            t_ns = int(round(self.predicted_t_s * NS_PER_S)) if self.predicted_t_s >= 0 else 0
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, NS_PER_S)
        for name, numbers in values.items():
            status = DiagnosticStatus()
            status.name = f'validation: {name}'
            status.hardware_id = 'dtwin_ros'
            status.level = DiagnosticStatus.OK
            status.message = _summary(name, numbers)
            status.values = [KeyValue(key=k, value=_text(v)) for k, v in numbers.items()]
            if name in UNITS:
                status.values.append(KeyValue(key='unit', value=UNITS[name]))
            msg.status.append(status)
        self.metrics_pub.publish(msg)
        self.published += 1
        return msg

    def counters(self) -> dict[str, int]:
        return {'published': self.published,
                'dropped': self._battery.dropped + self._motor.dropped}


def _text(value: Any) -> str:
    return repr(float(value)) if isinstance(value, float) else str(value)


def _summary(name: str, numbers: dict[str, float]) -> str:
    if name == 'energy':
        return (f"{numbers['predicted_wh_per_km']:.1f} Wh/km predicted, "
                f"{numbers['measured_wh_per_km']:.1f} measured")
    if not numbers['n']:
        return 'no samples yet'
    return f"r={numbers['r']:.3f} nrmse={numbers['nrmse']:.3f} over {numbers['n']} samples"


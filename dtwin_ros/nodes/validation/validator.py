"""Validator: running scores of the twin against the measured telemetry, on /validation/metrics.

Subscribes to the predicted /battery/state and /motor/joint_state (1 kHz, raw bytes: only the
stamp is read, and the values of every `record_every`-th step, the records the offline score
uses) and the measured /telemetry/battery and /telemetry/motor, and feeds them to the one scorer
(scorer.py, as replay/scoring.py's offline report does), so the final values agree with the
report (report.json) of the same run. Signals (scorer.SIGNALS: mae, rmse, range, nrmse, r, n):
battery_power (W), motor_speed (rpm), terminal_voltage (V, the battery model alone, when battery
parameters are given), terminal_voltage_twin (V); energy: predicted and measured Wh, both per km
of the measured distance so far (the trip's smoothed GPS path when `distance_m_at` is given,
else the raw /gps/fix path), error %.

Published every `publish_period_s` of sim time (the predicted stamps), stamped with that time:
a DiagnosticArray of one DiagnosticStatus per signal, named 'validation: <signal>', with the
numbers as KeyValue strings ('nan' while undefined). The final report is replay/reports/report.py's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.context import Context
from rclpy.node import Node
from sensor_msgs.msg import BatteryState, JointState, NavSatFix

from dtwin_ros.models.battery import BatteryParams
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
from dtwin_ros.nodes.validation.scorer import SIGNALS, UNITS, Scorer

METRICS_TOPIC = '/validation/metrics'
__all__ = ['METRICS_TOPIC', 'SIGNALS', 'UNITS', 'Validator']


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
        self.scorer = Scorer(battery)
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

    @property
    def predicted_t_s(self) -> float:
        return self.scorer.predicted_t_s  # newest predicted record

    # ---- inputs -----------------------------------------------------------------------------

    def _on_predicted_battery(self, msg: bytes) -> None:
        t_ns = raw_stamp_ns(msg)
        if t_ns % self.record_ns:
            return
        voltage_v, current_a, _ = parse_battery_state(msg)
        self.scorer.predicted_battery(t_ns / NS_PER_S, voltage_v * current_a, voltage_v)
        if t_ns >= self._next_publish_ns:
            self._next_publish_ns = (t_ns // self.period_ns + 1) * self.period_ns
            self.publish_metrics(t_ns)

    def _on_predicted_motor(self, msg: bytes) -> None:
        t_ns = raw_stamp_ns(msg)
        if t_ns % self.record_ns:
            return
        self.scorer.predicted_motor(t_ns / NS_PER_S, parse_joint_state(msg)[1] * RPM_PER_RAD_S)

    def _on_measured_battery(self, msg: bytes) -> None:
        voltage_v, current_a, _ = parse_battery_state(msg)
        self.scorer.measured_battery(raw_stamp_ns(msg) / NS_PER_S, voltage_v, current_a)

    def _on_measured_motor(self, msg: JointState) -> None:
        names = list(msg.name)
        index = names.index('motor') if 'motor' in names else 0
        if len(msg.velocity) > index:
            self.scorer.measured_motor(stamp_ns(msg.header.stamp) / NS_PER_S,
                                       msg.velocity[index] * RPM_PER_RAD_S)

    def _on_fix(self, msg: NavSatFix) -> None:
        here = (msg.latitude, msg.longitude)
        if self._gps_last is not None:
            self._gps_m += float(haversine_m(*self._gps_last, *here))
        self._gps_last = here

    # ---- output -----------------------------------------------------------------------------

    def distance_m(self) -> float:
        if self.distance_m_at is None:
            return self._gps_m
        return self.distance_m_at(self.predicted_t_s) if self.predicted_t_s >= 0 else 0.0

    def snapshot(self) -> dict[str, dict[str, float]]:
        """Every running value: {signal: {mae, rmse, range, nrmse, r, n}, 'energy': {...}}."""
        out = self.scorer.scores()
        out['energy'] = self.scorer.energy(self.distance_m())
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
        return {'published': self.published, 'dropped': self.scorer.dropped}


def _text(value: Any) -> str:
    return repr(float(value)) if isinstance(value, float) else str(value)


def _summary(name: str, numbers: dict[str, float]) -> str:
    if name == 'energy':
        return (f"{numbers['predicted_wh_per_km']:.1f} Wh/km predicted, "
                f"{numbers['measured_wh_per_km']:.1f} measured")
    if not numbers['n']:
        return 'no samples yet'
    return f"r={numbers['r']:.3f} nrmse={numbers['nrmse']:.3f} over {numbers['n']} samples"


"""What the live dashboard serves: ROS topic -> Foxglove channel, message -> JSON, in sim time.

Every served topic keeps its ROS name as the Foxglove channel topic, so a Plot panel path reads
like the README's topic table: `/battery/state.voltage_v`. Twin topics become JSON messages
with unit-named fields (schema below, in FEEDS); `/gps/fix` becomes a `foxglove.LocationFix`
(protobuf) that the Map panel draws. Battery current and power use the paper's sign (+ while
discharging), as the report does; the one ROS -> paper conversion is `contract.paper_current_a`.

Time: a message's Foxglove log time is its header stamp (sim time, integer ns), and the server's
Time capability broadcasts the sim clock: the newest /clock, or, while the graph publishes no
/clock, the newest stamp of a twin output. Plots then follow the replay, not the wall clock.

Rate: each fast-loop channel (FAST_TOPICS) keeps the first message of every `1 / rate_hz` slot
of sim time (1 kHz -> 50 Hz by default), decided from the stamp alone so the rest of the message
is only decoded when it is kept. A topic whose stamps jump back by more than RESTART_NS is a
new run.
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from dtwin_ros.models.run import RPM_PER_RAD_S
from dtwin_ros.nodes.contract import NS_PER_S, paper_current_a

RESTART_NS = NS_PER_S  # a topic's stamps going back by more than this: a new run began
DEFAULT_RATE_HZ = 50.0


def _num(x: float) -> float | None:
    """JSON has no NaN: a NaN or infinite value becomes None (left out of the message)."""
    x = float(x)
    return x if math.isfinite(x) else None


def present(fields: dict[str, Any]) -> dict[str, Any]:
    """The fields that have a value: a null (NaN, not logged) is left out, so every message
    holds its channel's JSON schema (numbers are numbers) and a plot shows a gap."""
    return {k: v for k, v in fields.items() if v is not None}


def header(t_ns: int) -> dict[str, Any]:
    sec, nsec = divmod(t_ns, NS_PER_S)
    return {'header': {'stamp': {'sec': sec, 'nsec': nsec}}, 't_s': t_ns / NS_PER_S}


def battery_json(voltage_v: float, current_a: float, soc: float,
                 temperature_c: float = math.nan) -> dict[str, Any]:
    """current_a in the paper's sign (+ = discharging); soc 0-1 or NaN; temperature deg C."""
    soc_value = _num(soc)
    return {'voltage_v': _num(voltage_v), 'current_a': _num(current_a),
            'power_w': _num(voltage_v * current_a), 'soc': soc_value,
            'soc_pct': None if soc_value is None else 100.0 * soc_value,
            'temperature_c': _num(temperature_c)}


def thermal_json(winding_c: float, inverter_c: float, derate: float) -> dict[str, Any]:
    return {'winding_temperature_c': _num(winding_c), 'inverter_temperature_c': _num(inverter_c),
            'torque_derate': _num(derate)}


def motor_json(speed_rad_s: float, torque_nm: float = math.nan) -> dict[str, Any]:
    return {'speed_rad_s': _num(speed_rad_s), 'speed_rpm': _num(speed_rad_s * RPM_PER_RAD_S),
            'torque_nm': _num(torque_nm)}


def dq_json(i_d_a: float, i_q_a: float) -> dict[str, Any]:
    return {'i_d_a': _num(i_d_a), 'i_q_a': _num(i_q_a)}


def torque_json(torque_ref_nm: float, torque_cmd_nm: float) -> dict[str, Any]:
    return {'torque_ref_nm': _num(torque_ref_nm), 'torque_cmd_nm': _num(torque_cmd_nm)}


def odom_json(speed_mps: float, distance_m: float) -> dict[str, Any]:
    return {'speed_mps': _num(speed_mps), 'speed_kmh': _num(3.6 * speed_mps),
            'distance_m': _num(distance_m)}


def load_json(load_torque_nm: float, load_force_n: float = math.nan) -> dict[str, Any]:
    return {'load_torque_nm': _num(load_torque_nm), 'load_force_n': _num(load_force_n)}


def rider_json(throttle: float, brake: float) -> dict[str, Any]:
    return {'throttle': _num(throttle), 'brake': _num(brake)}


def battery_fields(msg: Any) -> dict[str, Any]:
    return battery_json(float(msg.voltage), paper_current_a(float(msg.current)),
                        float(msg.percentage), float(msg.temperature))


def joint_fields(msg: Any) -> dict[str, Any]:
    return motor_json(float(msg.velocity[0]) if len(msg.velocity) else math.nan,
                      float(msg.effort[0]) if len(msg.effort) else math.nan)


def dq_fields(msg: Any) -> dict[str, Any]:
    return dq_json(msg.vector.x, msg.vector.y)


def torque_fields(msg: Any) -> dict[str, Any]:
    return torque_json(msg.vector.x, msg.vector.y)


def thermal_fields(msg: Any) -> dict[str, Any]:
    return thermal_json(msg.vector.x, msg.vector.y, msg.vector.z)


def odom_fields(msg: Any) -> dict[str, Any]:
    return odom_json(float(msg.twist.twist.linear.x), float(msg.pose.pose.position.x))


def load_fields(msg: Any) -> dict[str, Any]:
    return load_json(msg.wrench.torque.z, msg.wrench.force.x)


def grade_json(grade_rad: float) -> dict[str, Any]:
    grade_rad = float(grade_rad)
    return {'grade_rad': _num(grade_rad), 'grade_pct': _num(100.0 * math.tan(grade_rad))}


def grade_fields(msg: Any) -> dict[str, Any]:
    return grade_json(msg.vector.x)


def rider_fields(msg: Any) -> dict[str, Any]:
    return rider_json(float(msg.axes[0]) if len(msg.axes) else math.nan,
                      float(msg.buttons[0]) if len(msg.buttons) else math.nan)


def _value(text: str) -> float | str | None:
    try:
        return _num(float(text))
    except ValueError:
        return text


def metric_key(name: str) -> str:
    """A DiagnosticStatus name as a message-path key: the validator's 'validation: battery_power'
    -> 'battery_power' (the names LiveScores uses); other non-alphanumeric runs become '_'."""
    name = name.removeprefix('validation:').strip()
    return re.sub(r'[^0-9A-Za-z]+', '_', name).strip('_') or 'status'


def diagnostics_fields(msg: Any) -> dict[str, Any]:
    """DiagnosticArray -> the statuses as sent, and `metrics.<name>.<key>` numbers to plot."""
    status = []
    metrics: dict[str, dict[str, Any]] = {}
    for s in msg.status:
        values = {kv.key: _value(kv.value) for kv in s.values}
        level = s.level[0] if isinstance(s.level, bytes | bytearray) else int(s.level)
        status.append({'name': s.name, 'level': level, 'message': s.message, 'values': values})
        metrics[metric_key(s.name)] = values
    return {'status': status, 'metrics': metrics}


JSON_TYPES = {'status': 'array', 'metrics': 'object'}  # every other field is a number


@dataclass(frozen=True)
class Feed:
    """One served topic: ROS type, JSON fields (name -> description with unit), converter."""

    topic: str
    ros_type: tuple[str, str]  # (module, class), imported by the node
    title: str  # JSON schema title
    fields: dict[str, str]
    convert: Callable[[Any], dict[str, Any]]
    drives_clock: bool = False  # a twin output: its stamps advance the sim clock

    def schema(self) -> dict[str, Any]:
        props: dict[str, Any] = {
            'header': {'type': 'object', 'description': 'sim time stamp (sec, nsec)'},
            't_s': {'type': 'number', 'description': 'sim time, s'},
        }
        for name, doc in self.fields.items():
            props[name] = {'type': JSON_TYPES.get(name, 'number'), 'description': doc}
        return {'type': 'object', 'title': self.title, 'properties': props}

    def message(self, t_ns: int, msg: Any) -> dict[str, Any]:
        return {**header(t_ns), **present(self.convert(msg))}


BATTERY_FIELDS = {'voltage_v': 'terminal voltage V_t, V',
                  'current_a': 'battery current, A (+ = discharging, paper sign)',
                  'power_w': 'battery power V_t * I, W (+ = discharging)',
                  'soc': 'state of charge, fraction 0-1 (absent when not logged)',
                  'soc_pct': 'state of charge, %',
                  'temperature_c': 'pack temperature, deg C (absent when not logged)'}
MOTOR_FIELDS = {'speed_rad_s': 'mechanical motor speed, rad/s',
                'speed_rpm': 'mechanical motor speed, rpm',
                'torque_nm': 'electromagnetic torque tau_e, N m (absent when not logged)'}
RIDER_FIELDS = {'throttle': 'throttle 0-1', 'brake': 'brake demand 0-1 (> 0: pressed)'}

FEEDS: tuple[Feed, ...] = (
    Feed('/battery/state', ('sensor_msgs.msg', 'BatteryState'), 'dtwin.Battery',
         BATTERY_FIELDS, battery_fields, drives_clock=True),
    Feed('/telemetry/battery', ('sensor_msgs.msg', 'BatteryState'), 'dtwin.Battery',
         BATTERY_FIELDS, battery_fields),
    Feed('/motor/joint_state', ('sensor_msgs.msg', 'JointState'), 'dtwin.Motor', MOTOR_FIELDS,
         joint_fields, drives_clock=True),
    Feed('/telemetry/motor', ('sensor_msgs.msg', 'JointState'), 'dtwin.Motor', MOTOR_FIELDS,
         joint_fields),
    Feed('/motor/dq_currents', ('geometry_msgs.msg', 'Vector3Stamped'), 'dtwin.DqCurrents',
         {'i_d_a': 'd-axis current i_d, A', 'i_q_a': 'q-axis current i_q, A'}, dq_fields,
         drives_clock=True),
    Feed('/controller/torque', ('geometry_msgs.msg', 'Vector3Stamped'), 'dtwin.Torque',
         {'torque_ref_nm': 'Algorithm 1 torque reference, N m',
          'torque_cmd_nm': 'torque command after battery limiting, N m'}, torque_fields,
         drives_clock=True),
    Feed('/controller/thermal', ('geometry_msgs.msg', 'Vector3Stamped'), 'dtwin.Thermal',
         {'winding_temperature_c': 'winding temperature (controller thermal observer), deg C',
          'inverter_temperature_c': 'inverter temperature, deg C',
          'torque_derate': 'thermal torque derating factor, 0-1 (1 = none)'}, thermal_fields),
    Feed('/vehicle/odom', ('nav_msgs.msg', 'Odometry'), 'dtwin.Odometry',
         {'speed_mps': 'bike speed, m/s', 'speed_kmh': 'bike speed, km/h',
          'distance_m': 'distance travelled, m'}, odom_fields, drives_clock=True),
    Feed('/vehicle/load', ('geometry_msgs.msg', 'WrenchStamped'), 'dtwin.Load',
         {'load_torque_nm': 'load torque at the motor shaft, N m',
          'load_force_n': 'road load at the wheel, N'}, load_fields, drives_clock=True),
    Feed('/road/grade', ('geometry_msgs.msg', 'Vector3Stamped'), 'dtwin.Grade',
         {'grade_rad': 'road gradient theta, rad', 'grade_pct': 'road gradient, % (100 tan)'},
         grade_fields),
    Feed('/rider/input', ('sensor_msgs.msg', 'Joy'), 'dtwin.Rider', RIDER_FIELDS, rider_fields),
    Feed('/telemetry/rider', ('sensor_msgs.msg', 'Joy'), 'dtwin.Rider', RIDER_FIELDS,
         rider_fields),
    Feed('/validation/metrics', ('diagnostic_msgs.msg', 'DiagnosticArray'), 'dtwin.Metrics',
         {'status': 'DiagnosticStatus list: name, level, message, values',
          'metrics': 'metrics.<status name>.<key>: the numeric values'}, diagnostics_fields),
)
# The fast loop's outputs (1 kHz): decimated to rate_hz. Every other topic is 50 Hz or slower
# (trip bags log at ~50 Hz with jittered stamps) and is served as it comes.
FAST_TOPICS = ('/battery/state', '/motor/joint_state', '/motor/dq_currents', '/controller/torque',
               '/controller/thermal')
GPS_TOPIC = '/gps/fix'  # sensor_msgs/NavSatFix -> foxglove.LocationFix
CLOCK_TOPIC = '/clock'  # rosgraph_msgs/Clock -> the broadcast sim time


def cdr_stamp_ns(data: bytes) -> int:
    """The header stamp (or Clock.clock) of a serialized ROS 2 message, in ns, without decoding
    the rest: after the 4-byte CDR encapsulation header come int32 sec and uint32 nanosec."""
    sec, nanosec = struct.unpack_from('<iI' if data[1] & 1 else '>iI', data, 4)
    return sec * NS_PER_S + nanosec


class Decimator:
    """Keeps the first message of every `period_ns` slot of sim time; notices a new run."""

    __slots__ = ('period_ns', 'next_ns', 'last_ns', 'kept', 'dropped')

    def __init__(self, rate_hz: float) -> None:
        """rate_hz 0: keep everything (only notice new runs)."""
        self.period_ns = int(round(NS_PER_S / rate_hz)) if rate_hz > 0 else 0
        self.reset()
        self.kept = 0
        self.dropped = 0

    def reset(self) -> None:
        self.next_ns = -(1 << 62)
        self.last_ns = -(1 << 62)

    def restarted(self, t_ns: int) -> bool:
        """True when t_ns lies more than RESTART_NS before the newest stamp seen."""
        return t_ns < self.last_ns - RESTART_NS

    def keep(self, t_ns: int) -> bool:
        if t_ns > self.last_ns:
            self.last_ns = t_ns
        if t_ns < self.next_ns:
            self.dropped += 1
            return False
        self.next_ns = (t_ns // self.period_ns + 1) * self.period_ns if self.period_ns else t_ns
        self.kept += 1
        return True


class SimClock:
    """The sim time to broadcast: /clock once seen, else the newest twin-output stamp."""

    __slots__ = ('now_ns', 'from_clock', 'sent_ns')

    def __init__(self) -> None:
        self.now_ns: int | None = None
        self.from_clock = False
        self.sent_ns: int | None = None

    def observe(self, t_ns: int, clock_topic: bool = False) -> None:
        if clock_topic:
            self.from_clock = True
            self.now_ns = t_ns if self.now_ns is None else max(self.now_ns, t_ns)
        elif not self.from_clock and (self.now_ns is None or t_ns > self.now_ns):
            self.now_ns = t_ns

    def reset(self) -> None:
        self.now_ns = None
        self.from_clock = False
        self.sent_ns = None

    def due(self) -> int | None:
        """The time to broadcast now, or None when it has not moved since the last one."""
        if self.now_ns is None or self.now_ns == self.sent_ns:
            return None
        self.sent_ns = self.now_ns
        return self.now_ns

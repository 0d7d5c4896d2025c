"""The bridge's side of the topic contract: decoded CAN fields -> message bytes, twin messages
-> the fields a write frame encodes, and the bridge's /diagnostics status. Field names and units
are hardware/can_map.py's TOPIC_FIELDS; currents in paper sign, converted in nodes/contract.py."""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from sensor_msgs.msg import BatteryState, JointState

from dtwin_ros.nodes.contract import (
    TELEMETRY_BATTERY,
    TELEMETRY_MOTOR,
    TELEMETRY_MOTOR_CURRENTS,
    Topic,
    battery_state_bytes,
    dc_bus_bytes,
    joint_state_bytes,
    parse_battery_state,
    parse_joint_state,
    parse_vector,
    vector_bytes,
)

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
MSG_TYPES = {Topic.BATTERY: BatteryState, TELEMETRY_BATTERY: BatteryState,
             TELEMETRY_MOTOR: JointState, TELEMETRY_MOTOR_CURRENTS: Vector3Stamped,
             Topic.TORQUE: Vector3Stamped, Topic.JOINT: JointState, Topic.DC_BUS: BatteryState}


def telemetry_bytes(topic: str, t_ns: int, v: dict[str, float]) -> bytes:
    """A measured /telemetry/* message from a frame's fields (NaN for fields not mapped)."""
    nan = math.nan
    if topic == TELEMETRY_MOTOR:  # JointState: position not measured, velocity rad/s, effort
        return joint_state_bytes(t_ns, nan, v.get('speed_rpm', nan) / RPM_PER_RAD_S,
                                 v.get('torque_nm', nan))
    if topic == TELEMETRY_BATTERY:
        return battery_state_bytes(t_ns, v['voltage_v'], v['current_a'], nan, nan)
    if topic == Topic.DC_BUS:  # HIL: the bench controller's draw drives the twin's battery
        return dc_bus_bytes(t_ns, v.get('voltage_v', nan), v['current_a'])
    return vector_bytes(t_ns, v.get('i_a_a', nan), v.get('i_b_a', nan), v.get('i_c_a', nan))


def twin_fields(topic: str, data: bytes) -> dict[str, float]:
    """The fields a write frame can take from one twin message (serialized bytes)."""
    if topic == Topic.BATTERY:
        v, i, soc = parse_battery_state(data)
        return {'voltage_v': v, 'current_a': i, 'soc': soc}
    if topic == Topic.TORQUE:
        ref, cmd, _ = parse_vector(data)
        return {'torque_ref_nm': ref, 'torque_cmd_nm': cmd}
    _, omega, tau = parse_joint_state(data)
    return {'speed_rpm': omega * RPM_PER_RAD_S, 'torque_nm': tau}


def status_array(name: str, state: str, counts: dict[str, int], error: str | None,
                 warning: str | None, finished: bool, failed_at_s: float) -> DiagnosticArray:
    """One DiagnosticStatus as the twin nodes report (hardware_id dtwin_ros, so an engine's
    status listener sees the bridge's error and counters)."""
    s = DiagnosticStatus(name=name, hardware_id='dtwin_ros')
    if error:
        s.level, s.message = DiagnosticStatus.ERROR, error
    elif warning:
        s.level, s.message = DiagnosticStatus.WARN, warning
    else:
        s.level, s.message = DiagnosticStatus.OK, 'finished' if finished else state
    s.values = [KeyValue(key=k, value=str(v)) for k, v in counts.items()]
    s.values += [KeyValue(key='state', value=state),
                 KeyValue(key='finished', value=str(finished))]
    if error:  # wall clock, so the first failure can be told across processes
        s.values.append(KeyValue(key='failed_at_unix_s',
                                 value=repr(time.time() - time.monotonic() + failed_at_s)))
    return DiagnosticArray(status=[s])

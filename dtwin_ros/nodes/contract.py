"""The node graph's topic contract in one place: QoS, topic names, who reads what, time stamps,
and the message builders/parsers (including the one ROS <-> paper sign conversion).

Sign convention: the models use the paper's battery current I > 0 while discharging;
sensor_msgs/BatteryState.current is < 0 while discharging (ROS convention). `ros_current_a` and
`paper_current_a` are the only places that convert. `0.0 - x` (rather than `-x`) keeps a zero
current +0.0 in both directions, as the fused engine has it.

Time: every message carries header.stamp = sim time t_k = k * dt_ns, integer nanoseconds.
"""

from __future__ import annotations

import math
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import BatteryState, Joy

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.recording import f32  # the float32 a message field carries
from dtwin_ros.nodes import wire

NS_PER_S = 1_000_000_000

# Reliable, keep-last: deep enough that the fast loop and a lagging recorder never lose a sample.
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
# One-shot metadata and end-of-run reports: late joiners get the last one.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Topic:
    CLOCK = '/clock'
    RIDER = '/rider/input'
    GRADE = '/road/grade'
    WIND = '/environment/wind'
    BATTERY = '/battery/state'
    DC_BUS = '/controller/dc_bus'
    PHASE_VOLTAGES = '/controller/phase_voltages'
    TORQUE = '/controller/torque'
    POWER = '/controller/power'
    THERMAL = '/controller/thermal'
    PHASE_CURRENTS = '/motor/phase_currents'
    JOINT = '/motor/joint_state'
    DQ = '/motor/dq_currents'
    LOAD = '/vehicle/load'
    ODOM = '/vehicle/odom'
    STATUS = '/diagnostics'  # diagnostic_msgs/DiagnosticArray: per-node counters and errors


# Measured signals of a trip (the player publishes them, the validator scores against them).
TELEMETRY_BATTERY = '/telemetry/battery'
TELEMETRY_MOTOR = '/telemetry/motor'
TELEMETRY_MOTOR_CURRENTS = '/telemetry/motor_currents'  # Vector3Stamped: i_a, i_b, i_c, A
TELEMETRY_RIDER = '/telemetry/rider'
GPS_FIX = '/gps/fix'


# Roles of a run: the four powertrain nodes, the exogenous-input source and the recorder.
NODE_ROLES = ('battery', 'controller', 'motor', 'vehicle')
ROLES = (*NODE_ROLES, 'source', 'recorder')

# Who must be listening before a writer may publish (lockstep start barrier). /clock, /vehicle/odom
# and /diagnostics have no required readers.
READERS: dict[str, tuple[str, ...]] = {
    Topic.RIDER: ('controller', 'vehicle', 'recorder'),
    Topic.GRADE: ('vehicle', 'recorder'),
    Topic.WIND: ('vehicle',),
    Topic.BATTERY: ('controller', 'source', 'recorder'),
    Topic.DC_BUS: ('battery',),
    Topic.PHASE_VOLTAGES: ('motor',),
    Topic.TORQUE: ('recorder',),
    Topic.POWER: ('recorder',),
    Topic.THERMAL: ('recorder',),
    Topic.PHASE_CURRENTS: ('controller',),
    Topic.JOINT: ('controller', 'vehicle', 'recorder'),
    Topic.DQ: ('recorder',),
    Topic.LOAD: ('motor', 'recorder'),
}

# Who publishes each topic in the twin graph (to name the cause when an input goes missing).
PRODUCER: dict[str, str] = {
    Topic.RIDER: 'source', Topic.GRADE: 'source', Topic.WIND: 'source', Topic.CLOCK: 'source',
    Topic.BATTERY: 'battery', Topic.DC_BUS: 'controller', Topic.PHASE_VOLTAGES: 'controller',
    Topic.TORQUE: 'controller', Topic.POWER: 'controller', Topic.THERMAL: 'controller',
    Topic.PHASE_CURRENTS: 'motor',
    Topic.JOINT: 'motor', Topic.DQ: 'motor', Topic.LOAD: 'vehicle', Topic.ODOM: 'vehicle',
}


# Readers only in lockstep: the source paces its samples by the battery's stamps there, by the
# wall clock in real time.
LOCKSTEP_ONLY_READERS: dict[str, tuple[str, ...]] = {Topic.BATTERY: ('source',)}


def required_readers(topic: str, present: tuple[str, ...] | frozenset[str],
                     realtime: bool = False) -> int:
    """How many of the topic's readers take part in this run (in this or another process)."""
    skip = LOCKSTEP_ONLY_READERS.get(topic, ()) if realtime else ()
    return sum(1 for role in READERS.get(topic, ()) if role in present and role not in skip)


# ---- time -------------------------------------------------------------------------------------

def step_ns(dt_s: float) -> int:
    """The fast step in integer nanoseconds; dt_s must be a whole number of them."""
    dt_ns = int(round(dt_s * NS_PER_S))
    if dt_ns <= 0 or abs(dt_ns - dt_s * NS_PER_S) > 1e-3:
        raise DtwinError(f'time step {dt_s!r} s is not a whole number of nanoseconds')
    return dt_ns


def stamp_ns(stamp: Time) -> int:
    return stamp.sec * NS_PER_S + stamp.nanosec


def set_stamp(stamp: Time, t_ns: int) -> None:
    stamp.sec, stamp.nanosec = divmod(t_ns, NS_PER_S)


# ---- sign convention (the only place it is converted) -----------------------------------------

def ros_current_a(paper_current_a: float) -> float:
    """Paper I (+ = discharge) -> BatteryState.current (- = discharge)."""
    return 0.0 - paper_current_a


def paper_current_a(ros_current: float) -> float:
    """BatteryState.current (- = discharge) -> paper I (+ = discharge)."""
    return 0.0 - ros_current


# ---- fast-loop messages: serialized bytes (dtwin_ros.nodes.wire) ------------------------------

def battery_status(current_a: float) -> int:
    """BatteryState.power_supply_status from the paper-sign current."""
    if current_a > 0.0:
        return BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
    if current_a < 0.0:
        return BatteryState.POWER_SUPPLY_STATUS_CHARGING
    return BatteryState.POWER_SUPPLY_STATUS_NOT_CHARGING


def battery_state_bytes(t_ns: int, voltage_v: float, current_a: float, soc: float,
                        capacity_ah: float, temperature_c: float = math.nan) -> bytes:
    """/battery/state: current_a in paper sign; soc 0-1 (the percentage field, as defined);
    temperature_c the pack temperature, deg C."""
    return wire.encode_battery_state(t_ns, voltage_v, ros_current_a(current_a),
                                     soc * capacity_ah, capacity_ah, soc,
                                     battery_status(current_a), temperature_c)


def parse_battery_temperature_c(data: bytes) -> float:
    """BatteryState.temperature, deg C, as carried (float32)."""
    return wire.decode_battery_temperature(data)


def parse_battery_state(data: bytes) -> tuple[float, float, float]:
    """(V_t V, I A paper sign, SoC 0-1) as carried (float32 values)."""
    voltage_v, current, soc = wire.decode_battery_state(data)
    return voltage_v, paper_current_a(current), soc


def dc_bus_bytes(t_ns: int, bus_voltage_v: float, bus_current_a: float) -> bytes:
    """/controller/dc_bus: the controller's draw on the pack (paper sign in, float32 once);
    voltage = the bus voltage it used; charge, capacity and percentage are not measured (NaN)."""
    current_a = f32(bus_current_a)
    nan = math.nan
    return wire.encode_battery_state(t_ns, bus_voltage_v, ros_current_a(current_a), nan, nan,
                                     nan, battery_status(current_a))


def parse_dc_bus(data: bytes) -> float:
    """I_bus, A, paper sign (+ = drawn from the battery)."""
    return paper_current_a(wire.decode_battery_state(data)[1])


joint_state_bytes = wire.encode_joint_state  # (t_ns, theta_m rad, omega_m rad/s, tau_e N m)
parse_joint_state = wire.decode_joint_state  # -> (theta_m rad, omega_m rad/s, tau_e N m)
vector_bytes = wire.encode_vector3_stamped  # (t_ns, x, y, z)
parse_vector = wire.decode_vector3_stamped  # -> (x, y, z)
raw_stamp_ns = wire.stamp_ns_of


# ---- rider-rate messages: ordinary message objects --------------------------------------------

def fill_vector(msg: Vector3Stamped, x: float, y: float, z: float) -> None:
    v = msg.vector
    v.x = x
    v.y = y
    v.z = z


def new_joy() -> Joy:
    msg = Joy()
    msg.axes = [0.0, 0.0]
    msg.buttons = [0]
    return msg


def fill_joy(msg: Joy, throttle: float, brake: float) -> None:
    """axes[0] throttle 0-1, axes[1] brake demand 0-1, buttons[0] the brake lever (demand > 0)."""
    msg.axes[0] = throttle
    msg.axes[1] = brake
    msg.buttons[0] = 1 if brake > 0.0 else 0


def parse_joy(msg: Joy) -> tuple[float, float]:
    """(throttle 0-1, brake demand 0-1) as the float32 values the message carries; without
    axes[1] the demand is the lever, buttons[0] (0 or 1)."""
    if len(msg.axes) < 1 or len(msg.buttons) < 1:
        raise DtwinError(f'{Topic.RIDER}: expected axes[0] throttle and buttons[0] brake')
    if len(msg.axes) >= 2:
        return msg.axes[0], msg.axes[1]
    return msg.axes[0], 1.0 if msg.buttons[0] else 0.0


def fill_load(msg: WrenchStamped, load_torque_nm: float, load_force_n: float,
              brake_demand_nm: float) -> None:
    """torque.z tau_l at the motor shaft N m, force.x F_l at the wheel N, torque.x the rider's
    brake demand at the motor shaft N m (>= 0; the motor blends it with regeneration)."""
    msg.wrench.torque.z = load_torque_nm
    msg.wrench.force.x = load_force_n
    msg.wrench.torque.x = brake_demand_nm


def parse_load(msg: WrenchStamped) -> tuple[float, float]:
    """(tau_l, brake demand) at the motor shaft, N m."""
    return msg.wrench.torque.z, msg.wrench.torque.x


def fill_odom(msg: Odometry, speed_mps: float, distance_m: float) -> None:
    msg.twist.twist.linear.x = speed_mps
    msg.pose.pose.position.x = distance_m


def new_odom() -> Odometry:
    msg = Odometry()
    msg.header.frame_id = 'odom'
    msg.child_frame_id = 'base_link'
    return msg


def status_text(values: dict[str, Any]) -> str:
    """One line `key=value ...` for logs and error messages."""
    return ' '.join(f'{k}={v}' for k, v in values.items())

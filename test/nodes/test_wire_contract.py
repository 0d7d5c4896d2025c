"""The fast-loop CDR codec against rclpy's own serialization, and the one sign conversion."""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import BatteryState, JointState

from dtwin_ros.nodes import wire
from dtwin_ros.nodes.contract import (
    battery_state_bytes,
    dc_bus_bytes,
    paper_current_a,
    parse_battery_state,
    parse_dc_bus,
    ros_current_a,
)


def test_vector3_stamped_matches_rclpy_both_ways() -> None:
    data = wire.encode_vector3_stamped(12_345_000_000 + 7, 1.5, -2.25, math.pi)
    msg = deserialize_message(data, Vector3Stamped)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 345_000_007)
    assert (msg.vector.x, msg.vector.y, msg.vector.z) == (1.5, -2.25, math.pi)
    msg.header.frame_id = 'phase_frame'  # a foreign publisher's frame_id moves the payload
    assert wire.decode_vector3_stamped(serialize_message(msg)) == (1.5, -2.25, math.pi)
    assert wire.stamp_ns_of(serialize_message(msg)) == 12_345_000_007


def test_joint_state_matches_rclpy_both_ways() -> None:
    data = wire.encode_joint_state(3_000_000, 10.5, 220.25, -17.0)
    msg = deserialize_message(data, JointState)
    assert list(msg.name) == ['motor']
    assert (msg.position[0], msg.velocity[0], msg.effort[0]) == (10.5, 220.25, -17.0)
    other = JointState(name=['rear_wheel_motor'], position=[1.0], velocity=[2.0], effort=[])
    other.header.frame_id = 'base'
    assert wire.decode_joint_state(serialize_message(other)) == (1.0, 2.0, 0.0)


def test_battery_state_matches_rclpy_both_ways() -> None:
    data = battery_state_bytes(5_000_000, 80.123456789, 12.5, 0.8, 45.0)
    msg = deserialize_message(data, BatteryState)
    assert msg.voltage == float(np.float32(80.123456789))
    assert msg.percentage == float(np.float32(0.8))
    assert msg.capacity == 45.0 and msg.present
    msg.header.frame_id = 'bms'
    msg.cell_voltage = [4.0] * 20
    msg.location = 'rear'
    v, i, soc = parse_battery_state(serialize_message(msg))
    assert (v, i, soc) == (msg.voltage, 12.5, msg.percentage)


def test_sign_convention_ros_negative_while_discharging() -> None:
    discharge = deserialize_message(battery_state_bytes(0, 80.0, 30.0, 0.5, 45.0), BatteryState)
    assert discharge.current == -30.0
    assert discharge.power_supply_status == BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
    charge = deserialize_message(battery_state_bytes(0, 80.0, -12.0, 0.5, 45.0), BatteryState)
    assert charge.current == 12.0
    assert charge.power_supply_status == BatteryState.POWER_SUPPLY_STATUS_CHARGING
    idle = deserialize_message(battery_state_bytes(0, 80.0, 0.0, 0.5, 45.0), BatteryState)
    assert idle.power_supply_status == BatteryState.POWER_SUPPLY_STATUS_NOT_CHARGING
    assert parse_battery_state(battery_state_bytes(0, 80.0, 30.0, 0.5, 45.0))[1] == 30.0
    # a zero current stays +0.0 both ways, as in the fused engine
    assert math.copysign(1.0, paper_current_a(ros_current_a(0.0))) == 1.0
    assert math.copysign(1.0, ros_current_a(0.0)) == 1.0


def test_dc_bus_rounds_current_to_float32_once() -> None:
    i_bus = 61.234567890123
    data = dc_bus_bytes(1_000_000, 79.5, i_bus)
    msg = deserialize_message(data, BatteryState)
    assert msg.current == -float(np.float32(i_bus))
    assert msg.voltage == 79.5
    assert parse_dc_bus(data) == float(np.float32(i_bus))
    assert math.isnan(msg.percentage)

"""Node behaviour through rclpy: parameter validation, duplicate and out-of-order stamps,
the missing-input timeout."""

from __future__ import annotations

import time

from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import BatteryState

from dtwin_ros.models.battery import battery_step, terminal_voltage
from dtwin_ros.nodes.contract import (
    STREAM_QOS,
    Topic,
    dc_bus_bytes,
    f32,
    parse_battery_state,
    raw_stamp_ns,
)
from dtwin_ros.nodes.twin.base import ALIVE_PRODUCER_FACTOR, RunOptions
from dtwin_ros.nodes.twin.battery import BatteryNode
from dtwin_ros.nodes.twin.controller import ControllerNode
from dtwin_ros.nodes.twin.runner import node_values
from dtwin_ros.params import load_config

DT_S = 0.001
ALONE = RunOptions(DT_S, 1000, n_steps=0, present=('battery',), input_timeout_s=5.0)


def battery_rig(spinner, ros_context, options=ALONE):
    """A battery node, a stand-in controller publishing /controller/dc_bus and a listener."""
    node = spinner.add(BatteryNode(node_values(load_config(), 'battery'), options,
                                   context=ros_context))
    helper = spinner.add(Node('test_rig', context=ros_context))
    bus = helper.create_publisher(BatteryState, Topic.DC_BUS, STREAM_QOS)
    states: dict[int, tuple[float, float, float]] = {}
    helper.create_subscription(
        BatteryState, Topic.BATTERY,
        lambda d: states.setdefault(raw_stamp_ns(d) // 1_000_000, parse_battery_state(d)),
        STREAM_QOS, raw=True)
    assert spinner.until(lambda: bus.get_subscription_count() == 1 and 0 in states)
    return node, bus, states


def test_negative_resistance_is_rejected_with_reason(spinner, ros_context) -> None:
    node = spinner.add(ControllerNode(node_values(load_config(), 'controller'), ALONE,
                                      context=ros_context))
    result = node.set_parameters([Parameter('r_s_ohm', value=-0.1)])[0]
    assert not result.successful
    assert 'r_s_ohm' in result.reason and '> 0' in result.reason
    assert node.get_parameter('r_s_ohm').value == 0.0039
    missing_map = node.set_parameters([Parameter('regen_envelope_file', value='/no/such.csv')])
    assert not missing_map[0].successful and 'not found' in missing_map[0].reason
    ok = node.set_parameters([Parameter('bus_current_upper_a', value=60.0)])[0]
    assert ok.successful and node.model.bus_current_upper_a == 60.0


def test_battery_steps_and_counts_duplicate_and_out_of_order_stamps(spinner,
                                                                    ros_context) -> None:
    node, bus, states = battery_rig(spinner, ros_context)
    for k, current_a in ((1, 20.0), (1, 99.0), (3, -5.0), (2, 10.0), (4, 0.0)):
        bus.publish(dc_bus_bytes(k * 1_000_000, 80.0, current_a))
    assert spinner.until(lambda: 4 in states)
    counts = node.counters()
    assert counts['duplicates'] == 1 and counts['out_of_order'] == 1
    assert counts['steps'] == 4
    # the duplicate was dropped and the late step 2 used in its place: the states follow
    # I = 20, 10, -5, 0 exactly as the model steps them
    p = node.model
    soc, v_p = 0.8, 0.0
    assert states[0][0] == f32(terminal_voltage(p, soc, v_p, 0.0))
    for k, current_a in ((1, 20.0), (2, 10.0), (3, -5.0), (4, 0.0)):
        v_t, soc, v_p = battery_step(p, soc, v_p, current_a, DT_S)
        assert states[k] == (f32(v_t), current_a, f32(soc))


def test_missing_input_from_a_producer_that_is_gone_times_out_naming_topic_and_step(
        spinner, ros_context) -> None:
    options = RunOptions(DT_S, 1000, present=('battery',), input_timeout_s=0.3)
    node, bus, states = battery_rig(spinner, ros_context, options)
    bus.publish(dc_bus_bytes(1_000_000, 80.0, 1.0))
    assert spinner.until(lambda: node.steps == 1)
    spinner.nodes[1].destroy_publisher(bus)  # the producer leaves the graph
    assert spinner.until(lambda: node.error is not None, timeout_s=5.0)
    assert node.error == ('battery: no /controller/dc_bus message for step 2 (t = 0.002 s) '
                          'within 0.3 s (published by controller, no longer there)')
    assert node.done.done()


def test_an_input_nobody_ever_published_names_the_role_to_start(spinner, ros_context) -> None:
    options = RunOptions(DT_S, 1000, present=('battery',), input_timeout_s=0.2,
                         startup_timeout_s=0.3)
    node = spinner.add(BatteryNode(node_values(load_config(), 'battery'), options,
                                   context=ros_context))
    assert spinner.until(lambda: node.error is not None, timeout_s=5.0)
    assert node.error == ('battery: no /controller/dc_bus message for step 1 (t = 0.001 s) '
                          'within 0.3 s (published by controller; nobody publishes '
                          '/controller/dc_bus: start the controller role)')


def test_a_silent_producer_still_there_is_waited_for_longer(spinner, ros_context) -> None:
    """A matched producer may be starved of CPU: the node waits ALIVE_PRODUCER_FACTOR times the
    input timeout before it fails (a busy machine makes a run slower, not dead)."""
    options = RunOptions(DT_S, 1000, present=('battery',), input_timeout_s=0.1)
    node, bus, states = battery_rig(spinner, ros_context, options)
    bus.publish(dc_bus_bytes(1_000_000, 80.0, 1.0))
    assert spinner.until(lambda: node.steps == 1)
    started_s = time.monotonic()
    assert spinner.until(lambda: node.error is not None, timeout_s=10.0)
    assert time.monotonic() - started_s >= ALIVE_PRODUCER_FACTOR * 0.1 - 0.05
    limit = f'{ALIVE_PRODUCER_FACTOR * 0.1:g}'
    assert node.error == ('battery: no /controller/dc_bus message for step 2 (t = 0.002 s) '
                          f'within {limit} s (published by controller)')

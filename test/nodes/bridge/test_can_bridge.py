"""The CAN bridge node in-process, on python-can's virtual bus: a simulated BMS in place of the
twin's battery, lifecycle transitions, the watchdog, bad frames and the HIL (write) direction."""

from __future__ import annotations

import itertools
import time

import can
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from sensor_msgs.msg import BatteryState, JointState

from dtwin_ros.engines.composed import run_composed
from dtwin_ros.engines.graph import RunAbortedError
from dtwin_ros.nodes.bridge.can_bridge import CanBridge
from dtwin_ros.nodes.contract import (
    LATCHED_QOS,
    STREAM_QOS,
    Topic,
    battery_state_bytes,
    parse_battery_state,
    vector_bytes,
)
from dtwin_ros.params import load_config, rates

from .can_peers import DBC, HIL_MAP, READ_MAP, bms_frames
from .conftest import RIDE_S, launch_ride

pytestmark = pytest.mark.slow  # graph runs with the bridge, real time

_channels = itertools.count()


def channel() -> str:
    return f'dtwin_test_{time.monotonic_ns()}_{next(_channels)}'


def bridge(context, chan: str, **params) -> CanBridge:
    overrides = {'dbc': str(DBC), 'signals': str(READ_MAP), 'interface': 'virtual',
                 'channel': chan, 'start_grace_s': 300.0, **params}  # MCU frames: not sent
    return CanBridge(context=context, overrides=overrides)


def test_the_twin_with_an_external_battery_and_the_bridge_matches_the_composed_run(
        recorded_run) -> None:
    ref = recorded_run
    frames = bms_frames(ref['battery_voltage_v'], ref['battery_current_a'], ref['soc'])
    chan = channel()
    bms = can.Bus(interface='virtual', channel=chan)
    made: list[CanBridge] = []

    def with_bridge(spec, context):
        node = bridge(context, chan, lockstep_frames='each', n_steps=spec.options.n_steps)
        node.trigger_configure()
        node.trigger_activate()
        for fid, data in frames:  # the simulated BMS: one frame per recorded step
            bms.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
        made.append(node)
        return node

    config = load_config()
    dt_s, spr = rates(config)
    try:
        result = run_composed(config, launch_ride(), dt_s, spr, external=('battery',),
                              extra_nodes=(with_bridge,))
    finally:
        bms.shutdown()
    assert result.steps == ref.steps == RIDE_S * 1000
    assert made[0].counts['steps'] == result.steps + 1  # steps 0..n, each answered
    # the battery channels are the BMS's frames: equal within the DBC's resolution
    assert np.max(np.abs(result['battery_voltage_v'] - ref['battery_voltage_v'])) <= 0.005 + 1e-4
    assert np.max(np.abs(result['battery_current_a'] - ref['battery_current_a'])) <= 0.05 + 1e-4
    assert np.max(np.abs(result['soc'] - ref['soc'])) <= 0.00005 + 1e-6
    assert result['battery_current_a'].max() > 20.0  # the launch drew from the pack
    # the controller saw V_t within 5 mV: the mechanics follow within a fraction of a per cent
    speed, ref_speed = result['motor_speed_rad_s'], ref['motor_speed_rad_s']
    assert np.max(np.abs(speed - ref_speed)) <= 1e-3 * np.max(np.abs(ref_speed))
    assert 'battery' not in result.nodes and 'can_bridge' in result.nodes
    assert made[0].bus is None  # destroyed with the run: the bus is released


def paced_bms_run(on_timeout: str, stop_after_steps: int):
    """A BMS sending its frame every 10 ms that goes silent after `stop_after_steps` steps."""
    chan = channel()
    bms = can.Bus(interface='virtual', channel=chan)
    data = bms_frames(np.array([71.5]), np.array([0.0]), np.array([0.8]))[0][1]
    task: list = []
    stopped_s: list[float] = []

    def with_bridge(spec, context):
        node = bridge(context, chan, on_timeout=on_timeout, watchdog_factor=20.0)
        node.trigger_configure()
        node.trigger_activate()
        task.append(bms.send_periodic(can.Message(arbitration_id=0x100, data=data,
                                                  is_extended_id=False), 0.01))
        return node

    def progress(done: int, total: int) -> None:
        if done >= stop_after_steps and not stopped_s:
            task[0].stop()
            stopped_s.append(time.monotonic())

    config = load_config()
    dt_s, spr = rates(config)
    try:
        result = run_composed(config, launch_ride(3), dt_s, spr, external=('battery',),
                              extra_nodes=(with_bridge,), progress=progress)
        return result, stopped_s
    finally:
        if task:
            task[0].stop()
        bms.shutdown()


def test_watchdog_stops_the_lockstep_graph_naming_the_frame_and_signals() -> None:
    with pytest.raises(RunAbortedError) as info:
        paced_bms_run('stop', stop_after_steps=200)
    text = str(info.value)
    assert text.startswith('can_bridge: watchdog: frame BMS_Pack (BMS_PackVoltage, '
                           'BMS_PackCurrent, BMS_SoC, BMS_PackTemperature) not received for ')
    assert text.endswith('limit 0.2 s')  # period 10 ms x factor 20
    age_s = float(text.split('not received for ')[1].split(' s')[0])
    assert age_s >= 0.2  # printed to the ms: a frame just past the limit reads 0.200
    partial = info.value.partial
    assert 200 <= partial.steps < 3000  # stopped on the frame, not at the end


def test_hold_mode_keeps_the_last_value_and_flags_it() -> None:
    result, stopped = paced_bms_run('hold', stop_after_steps=200)
    assert stopped and result.steps == 3000
    assert np.all(result['battery_voltage_v'] == np.float32(71.5))
    status = result.nodes['can_bridge']
    assert status['held_steps'] > 0


def test_lifecycle_transitions_open_and_release_the_bus(ros_context, spinner) -> None:
    chan = channel()
    node = spinner.add(bridge(ros_context, chan))
    probe = spinner.add(_probe(ros_context))
    client = probe.create_client(GetState, '/can_bridge/get_state')

    def state() -> str:
        assert client.wait_for_service(timeout_sec=5.0)
        future = client.call_async(GetState.Request())
        assert spinner.until(future.done, 5.0)
        return future.result().current_state.label

    assert state() == 'unconfigured' and node.bus is None
    manager = probe.create_client(ChangeState, '/can_bridge/change_state')  # as a manager does
    assert manager.wait_for_service(timeout_sec=5.0)
    done = manager.call_async(ChangeState.Request(
        transition=Transition(id=Transition.TRANSITION_CONFIGURE)))
    assert spinner.until(done.done, 5.0) and done.result().success
    assert state() == 'inactive' and node.bus is not None
    motor = probe.create_subscription(JointState, '/telemetry/motor', probe.got.append,
                                      STREAM_QOS)
    sim = can.Bus(interface='virtual', channel=chan)
    status = bytes.fromhex('e803' '6400' '0000' '0000')  # 1000 rpm, 10.0 N m, 0 A, 0 V
    try:
        assert spinner.until(lambda: motor.get_publisher_count() > 0, 5.0)
        sim.send(can.Message(arbitration_id=0x200, data=status, is_extended_id=False))
        spinner.until(lambda: bool(probe.got), 0.3)
        assert probe.got == []  # inactive: nothing published
        node.trigger_activate()
        assert state() == 'active'
        sim.send(can.Message(arbitration_id=0x200, data=status, is_extended_id=False))
        assert spinner.until(lambda: bool(probe.got), 5.0)
        msg = probe.got[0]
        assert msg.velocity[0] == pytest.approx(1000.0 * 2 * np.pi / 60)
        assert msg.effort[0] == pytest.approx(10.0)
        node.trigger_deactivate()
        assert state() == 'inactive'
        node.trigger_cleanup()
        assert state() == 'unconfigured' and node.bus is None
        again = bridge(ros_context, chan)  # the bus is free again: another bridge opens it
        spinner.add(again)
        again.trigger_configure()
        assert again.state_label == 'inactive'
    finally:
        sim.shutdown()


def test_a_map_naming_a_missing_signal_fails_configure_with_one_line(ros_context, spinner,
                                                                     tmp_path) -> None:
    bad = tmp_path / 'bad.yaml'
    bad.write_text(READ_MAP.read_text().replace('MCU_MotorTorque:', 'MCU_Torque:'))
    node = spinner.add(bridge(ros_context, channel(), signals=str(bad)))
    probe = spinner.add(_probe(ros_context))
    probe.create_subscription(DiagnosticArray, Topic.STATUS, probe.got.append, LATCHED_QOS)
    node.trigger_configure()
    assert node.state_label == 'unconfigured' and node.bus is None
    assert spinner.until(lambda: any(s.level == b'\x02' for m in probe.got for s in m.status))
    assert node.error == (f'can_bridge: {bad}: frames.MCU_Status.signals.MCU_Torque: signal '
                          f'MCU_Torque is not in message MCU_Status of {DBC}')


def test_bad_frames_and_out_of_range_values_are_flagged_not_passed_on(ros_context,
                                                                      spinner) -> None:
    chan = channel()
    node = spinner.add(bridge(ros_context, chan, on_timeout='hold'))  # no frames flow here
    node.trigger_configure()
    node.trigger_activate()
    sim = can.Bus(interface='virtual', channel=chan)
    try:
        sim.send(can.Message(arbitration_id=0x100, data=bytes(4), is_extended_id=False))
        sim.send(can.Message(arbitration_id=0x7FF, is_error_frame=True))
        sim.send(can.Message(arbitration_id=0x123, data=bytes(8), is_extended_id=False))
        assert spinner.until(lambda: node.counts['bad_frames'] == 1
                             and node.counts['error_frames'] == 1
                             and node.counts['unmapped'] == 1, 5.0)
        # `in`, not the last warning: under load the watchdog may add its own line (no frames flow)
        assert 'frame BMS_Pack (0x100): 4 bytes, the DBC says 8' in node.warnings
        assert node.hold.take() is None  # nothing reached the battery topic
        over = bms_frames(np.array([90.0]), np.array([5.0]), np.array([0.5]))[0][1]
        sim.send(can.Message(arbitration_id=0x100, data=over, is_extended_id=False))
        assert spinner.until(lambda: node.counts['flagged'] == 1, 5.0)
    finally:
        sim.shutdown()
    assert ('BMS_Pack.BMS_PackVoltage -> voltage_v = 90 outside the limits [50|84]'
            in node.warnings)
    held = node.hold.take()  # None while the frame's other signals are still on their way
    assert held is None or 'voltage_v' not in held  # never passed on
    assert node.error is None  # flagged, the bridge goes on


def test_a_bus_error_is_a_diagnostic_and_a_transition_not_a_traceback(ros_context,
                                                                       spinner) -> None:
    node = spinner.add(bridge(ros_context, channel()))
    node.trigger_configure()
    node.trigger_activate()
    node.bus.shutdown()  # the adapter is unplugged under the bridge
    assert spinner.until(lambda: node.state_label == 'unconfigured', 5.0)
    assert node.error.startswith('can_bridge: CAN bus error on virtual:')
    assert node.bus is None


def test_hil_emulates_the_twins_pack_and_sends_the_torque_command(ros_context,
                                                                   spinner) -> None:
    chan = channel()
    node = spinner.add(bridge(ros_context, chan, signals=str(HIL_MAP)))
    probe = spinner.add(_probe(ros_context))
    battery = probe.create_publisher(BatteryState, Topic.BATTERY, STREAM_QOS)
    torque = probe.create_publisher(Vector3Stamped, Topic.TORQUE,
                                    STREAM_QOS)
    controller = can.Bus(interface='virtual', channel=chan)  # the real motor controller
    seen: dict[int, bytes] = {}
    try:
        node.trigger_configure()
        node.trigger_activate()
        assert spinner.until(lambda: battery.get_subscription_count() > 0
                             and torque.get_subscription_count() > 0, 5.0)
        battery.publish(battery_state_bytes(5_000_000, 70.25, 42.0, 0.75, 45.0))
        torque.publish(vector_bytes(5_000_000, 30.0, 28.5, 0.0))

        def got_all() -> bool:
            while (msg := controller.recv(timeout=0.0)) is not None:
                seen[msg.arbitration_id] = bytes(msg.data)
            return {0x100, 0x101, 0x210} <= set(seen)
        assert spinner.until(got_all, 5.0)
    finally:
        controller.shutdown()
    from dtwin_ros.hardware.can_map import load_dbc

    db = load_dbc(DBC)
    pack = db.decode_message(0x100, seen[0x100])
    assert pack['BMS_PackVoltage'] == pytest.approx(70.25)
    assert pack['BMS_PackCurrent'] == pytest.approx(42.0)  # paper sign: discharging
    assert pack['BMS_SoC'] == pytest.approx(75.0)
    assert db.decode_message(0x210, seen[0x210])['VCU_TorqueRequest'] == pytest.approx(28.5)
    assert db.decode_message(0x101, seen[0x101])['BMS_MaxDischargeCurrent'] == 200.0
    assert parse_battery_state(battery_state_bytes(0, 70.25, 42.0, 0.75, 45.0))[1] == 42.0


def _probe(context):
    from rclpy.node import Node

    node = Node(f'probe_{next(_channels)}', context=context)
    node.got = []
    return node


def test_real_time_holds_100_hz_frames_through_the_1_khz_graph() -> None:
    chan = channel()
    bms = can.Bus(interface='virtual', channel=chan)
    data = bms_frames(np.array([71.5]), np.array([0.0]), np.array([0.8]))[0][1]
    task = bms.send_periodic(can.Message(arbitration_id=0x100, data=data,
                                         is_extended_id=False), 0.01)

    def with_bridge(spec, context):
        node = bridge(context, chan, realtime=True, on_timeout='hold')
        node.trigger_configure()
        node.trigger_activate()
        return node

    config = load_config()
    dt_s, spr = rates(config)
    try:
        result = run_composed(config, launch_ride(2), dt_s, spr, external=('battery',),
                              realtime=True, extra_nodes=(with_bridge,))
    finally:
        task.stop()
        bms.shutdown()
    assert np.all(result['battery_voltage_v'][result['battery_voltage_v'] > 0] == np.float32(71.5))
    counts = result.nodes['can_bridge']
    # one frame per 10 steps: most steps answer with a held frame
    assert counts['held_steps'] > 0.5 * counts['steps'] > 0
    assert result['motor_speed_rad_s'][-1] > 10.0


def test_a_motor_controllers_frames_are_scored_live_by_the_validator(tmp_path) -> None:
    """A stand-in controller on the bus reports the twin's own motor speed every 10 ms of sim
    time (as MCU_Status frames, 1 rpm resolution): the validator scores /telemetry/motor. The
    bridge stamps a frame with the graph's newest step when it arrives, and in lockstep the
    graph runs on meanwhile: the pairing depends on the machine's timing, the agreement not."""
    from rclpy.node import Node

    from dtwin_ros.nodes.contract import parse_joint_state, raw_stamp_ns
    from dtwin_ros.nodes.validation.validator import Validator

    motor_only = tmp_path / 'mcu.yaml'
    text = READ_MAP.read_text()
    motor_only.write_text('frames:\n' + text[text.index('  MCU_Status:'):])
    chan = channel()
    mcu = can.Bus(interface='virtual', channel=chan)
    made: dict[str, object] = {}

    def echo_controller(spec, context):  # frames from what the twin's motor does
        node = Node('mcu_stand_in', context=context)

        def on_joint(data: bytes) -> None:
            if raw_stamp_ns(data) % 10_000_000 == 0:
                rpm = round(parse_joint_state(data)[1] * 60.0 / (2.0 * np.pi))
                mcu.send(can.Message(arbitration_id=0x200, is_extended_id=False,
                                     data=rpm.to_bytes(2, 'little', signed=True) + bytes(6)))
        node.create_subscription(JointState, Topic.JOINT, on_joint, STREAM_QOS, raw=True)
        return node

    def with_bridge(spec, context):
        node = bridge(context, chan, signals=str(motor_only), on_timeout='hold')
        node.trigger_configure()
        node.trigger_activate()
        return node

    def with_validator(spec, context):
        made['validator'] = Validator(spec.options.dt_s, context=context)
        return made['validator']

    config = load_config()
    dt_s, spr = rates(config)
    try:
        run_composed(config, launch_ride(), dt_s, spr,
                     extra_nodes=(with_bridge, with_validator, echo_controller))
    finally:
        mcu.shutdown()
    speed = made['validator'].snapshot()['motor_speed']
    assert speed['n'] >= 20  # of 200 frames; 60-190 paired with a prediction in runs here
    assert speed['r'] > 0.99 and speed['mae'] < 0.05 * speed['range']

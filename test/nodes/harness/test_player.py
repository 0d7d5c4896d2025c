"""TripPlayer: a trip bag replayed gives prepare_trip's twin inputs and the bag's measurements in
sim time; start offset, duration, remapping, pause/step, free-running rate and loop; the CLI."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState, JointState, Joy, NavSatFix
from std_msgs.msg import String

from dtwin_ros.errors import DtwinError
from dtwin_ros.nodes.contract import STREAM_QOS, Topic, battery_state_bytes, stamp_ns
from dtwin_ros.nodes.harness.player import TripPlayer, initial_state_at, played_span
from dtwin_ros.nodes.twin.base import RunOptions
from dtwin_ros.params import rates

NS = 1_000_000_000
INPUTS = {Topic.RIDER: Joy, Topic.GRADE: Vector3Stamped, Topic.WIND: Vector3Stamped}
TELEMETRY = {'/telemetry/battery': BatteryState, '/telemetry/motor': JointState,
             '/telemetry/rider': Joy, '/gps/fix': NavSatFix}
WAIT_S = 10.0


def options_for(prepared, duration_s=None, realtime=False, present=('controller',)):
    dt_s, spr = rates(prepared.config)
    n_steps = 0 if duration_s == 0 else int(round((duration_s or prepared.duration_s) / dt_s))
    return RunOptions(dt_s, spr, n_steps, realtime, present)


class Graph(Node):
    """Stands in for the twin: reports progress on /battery/state, sends control commands."""

    def __init__(self, context) -> None:
        super().__init__('fake_graph', context=context)
        self.battery_pub = self.create_publisher(BatteryState, Topic.BATTERY, STREAM_QOS)
        self.control_pub = self.create_publisher(String, '/trip_player/control', 10)

    def progress(self, k: int) -> None:
        self.battery_pub.publish(battery_state_bytes(k * 1_000_000, 80.0, 0.0, 0.5, 45.0))

    def control(self, text: str) -> None:
        self.control_pub.publish(String(data=text))


def start(spinner, collector, player, topics):
    """Spin until the player is connected and every publisher has its subscriber."""
    spinner.add(player)
    got = collector(spinner, topics)
    graph = spinner.add(Graph(spinner.executor.context))
    pubs = {p.topic_name: p for p in (player.rider_pub, player.grade_pub, player.wind_pub,
                                      *player.telemetry_publishers())}

    def ready() -> bool:
        paced_by_graph = not player.options.realtime  # real time: paced by the wall clock
        return (player.connected
                and graph.battery_pub.get_subscription_count() >= paced_by_graph
                and graph.control_pub.get_subscription_count() >= 1
                and all(pubs[t].get_subscription_count() >= 1 for t in topics if t in pubs))

    assert spinner.until(ready, WAIT_S)
    return got, graph


def stamps_s(msgs) -> np.ndarray:
    return np.array([stamp_ns(m.header.stamp) for m in msgs]) / NS


def test_replayed_inputs_and_telemetry_equal_prepare_trip(spinner, collector, prepared_trip):
    p = prepared_trip
    options = options_for(p, present=('controller', 'vehicle'))
    player = TripPlayer(p, options, context=spinner.executor.context)
    got, graph = start(spinner, collector, player, {**INPUTS, **TELEMETRY, Topic.CLOCK: Clock})
    window = player.window
    assert spinner.until(lambda: len(got.got[Topic.RIDER]) == window + 1, WAIT_S)
    spinner.until(lambda: len(got.got[Topic.RIDER]) > window + 1, 0.3)  # nothing beyond it
    assert len(got.got[Topic.RIDER]) == window + 1 and not got.got['/telemetry/battery']

    graph.progress(options.n_steps)  # the graph's last step: everything goes out
    n = p.drive.rider_steps
    m = p.measured
    counts = {Topic.RIDER: n, '/telemetry/battery': m.battery_time_s.size,
              '/telemetry/motor': m.motor_time_s.size, '/telemetry/rider': m.battery_time_s.size,
              '/gps/fix': m.battery_time_s.size}  # the synthetic logs share the 50 Hz stamps
    assert spinner.until(lambda: all(len(got.got[t]) == c for t, c in counts.items()), WAIT_S)
    rider = got.got[Topic.RIDER]
    np.testing.assert_array_equal(stamps_s(rider), np.arange(n))
    np.testing.assert_array_equal([r.axes[0] for r in rider], p.drive.throttle.astype(np.float32))
    np.testing.assert_array_equal([r.buttons[0] for r in rider], p.drive.brake.astype(int))
    np.testing.assert_array_equal([g.vector.x for g in got.got[Topic.GRADE]], p.drive.grade_rad)
    np.testing.assert_array_equal([w.vector.x for w in got.got[Topic.WIND]], p.drive.headwind_mps)

    battery = got.got['/telemetry/battery']
    np.testing.assert_allclose(stamps_s(battery), m.battery_time_s, atol=1e-9)
    np.testing.assert_array_equal([b.voltage for b in battery], m.terminal_voltage_v)
    np.testing.assert_array_equal([-b.current for b in battery], m.battery_current_a)
    motor = got.got['/telemetry/motor']
    np.testing.assert_allclose([j.velocity[0] * 30.0 / math.pi for j in motor],
                               m.motor_speed_rpm, rtol=1e-12)
    assert all(list(j.name) == ['motor'] for j in motor[:3])
    fixes = got.got['/gps/fix']
    trip = p.trip
    first = int(np.searchsorted(trip.gps.t_s, p.sim_start_s - 1e-9))
    assert fixes[0].latitude == trip.gps.lat_deg[first] and stamps_s(fixes)[0] >= 0.0
    assert stamp_ns(got.got[Topic.CLOCK][-1].clock) == options.n_steps * 1_000_000
    assert player.finished


def test_start_offset_duration_and_remap(spinner, collector, prepared_trip):
    p = prepared_trip
    options = options_for(p, duration_s=4.0)
    player = TripPlayer(p, options, start_offset_s=3.4, duration_s=4.0,
                        remap=['/rider/input:=/bike/rider', '/telemetry/battery:=/bike/battery'],
                        context=spinner.executor.context)
    assert player.start_offset_s == 3.0  # whole rider periods
    topics = {'/bike/rider': Joy, '/bike/battery': BatteryState, '/telemetry/motor': JointState}
    got, graph = start(spinner, collector, player, topics)
    graph.progress(options.n_steps)
    m = p.measured
    keep = (m.battery_time_s >= 3.0 - 1e-9) & (m.battery_time_s <= 7.0 + 1e-9)
    counts = {'/bike/rider': 4, '/bike/battery': np.count_nonzero(keep),
              '/telemetry/motor': np.count_nonzero(keep)}
    assert spinner.until(lambda: all(len(got.got[t]) == c for t, c in counts.items()), WAIT_S)
    rider = got.got['/bike/rider']
    np.testing.assert_array_equal(stamps_s(rider), np.arange(4))
    np.testing.assert_array_equal([r.axes[0] for r in rider],
                                  p.drive.throttle[3:7].astype(np.float32))
    battery = got.got['/bike/battery']
    np.testing.assert_allclose(stamps_s(battery), m.battery_time_s[keep] - 3.0, atol=1e-9)
    np.testing.assert_array_equal([b.voltage for b in battery], m.terminal_voltage_v[keep])
    assert stamps_s(got.got['/telemetry/motor']).max() <= 4.0


def test_pause_step_and_resume_in_lockstep(spinner, collector, prepared_trip):
    player = TripPlayer(prepared_trip, options_for(prepared_trip), start_paused=True,
                        context=spinner.executor.context)
    got, graph = start(spinner, collector, player, {Topic.RIDER: Joy})
    rider = got.got[Topic.RIDER]
    spinner.until(lambda: len(rider) > 0, 0.3)
    assert rider == [] and player.get_parameter('paused').value is True
    graph.control('step')
    assert spinner.until(lambda: len(rider) == 1, WAIT_S)
    graph.control('step 2')
    assert spinner.until(lambda: len(rider) == 3, WAIT_S)
    graph.control('resume')  # up to the window ahead of the (absent) progress
    assert spinner.until(lambda: len(rider) == player.window + 1, WAIT_S)
    assert player.get_parameter('paused').value is False
    np.testing.assert_array_equal(stamps_s(rider), np.arange(player.window + 1))


def test_rate_caps_a_lockstep_replay(spinner, collector, prepared_trip):
    options = options_for(prepared_trip)
    player = TripPlayer(prepared_trip, options, rate=0.5, context=spinner.executor.context)
    got, graph = start(spinner, collector, player, {Topic.RIDER: Joy})
    graph.progress(options.n_steps)  # the graph would take every sample now
    rider = got.got[Topic.RIDER]
    spinner.until(lambda: len(rider) > player.window + 1, 0.5)
    assert len(rider) == player.window + 1  # at 0.5x, the next is due 2 s after the start
    assert spinner.until(lambda: len(rider) == player.window + 2, WAIT_S)


def test_free_running_rate_and_loop(spinner, collector, prepared_trip):
    p = prepared_trip
    player = TripPlayer(p, options_for(p, duration_s=0, realtime=True), duration_s=4.0,
                        rate=40.0, loop=True, context=spinner.executor.context)
    got, _ = start(spinner, collector, player, {Topic.RIDER: Joy, '/telemetry/motor': JointState})
    rider = got.got[Topic.RIDER]
    assert spinner.until(lambda: len(rider) >= 10, WAIT_S)  # 2.5 loops of 4 s at 40x: 0.25 s
    j = np.arange(len(rider))
    np.testing.assert_array_equal(stamps_s(rider), j)  # sim time runs on over the loops
    np.testing.assert_array_equal([r.axes[0] for r in rider],
                                  p.drive.throttle[j % 4].astype(np.float32))
    motor_s = stamps_s(got.got['/telemetry/motor'])
    assert np.all(np.diff(motor_s) > 0) and motor_s[-1] > 8.0
    per_loop = np.count_nonzero(p.measured.motor_time_s < 4.0 - 1e-9)
    np.testing.assert_allclose(motor_s[per_loop:2 * per_loop], motor_s[:per_loop] + 4.0,
                               atol=1e-9)


def test_span_initial_state_and_bad_options(prepared_trip, ros_context):
    p = prepared_trip
    assert played_span(p, 2.5, 100.0) == (2, p.duration_s - 2.0)
    with pytest.raises(DtwinError, match='start offset'):
        played_span(p, p.duration_s + 1.0)
    state = initial_state_at(p, 0.0)
    assert state['initial_soc'] == p.drive.initial_soc
    later = initial_state_at(p, 6.0)
    assert 0.0 < later['initial_soc'] < state['initial_soc']
    assert later['initial_speed_rpm'] == pytest.approx(
        np.interp(6.0, p.measured.motor_time_s, p.measured.motor_speed_rpm))
    with pytest.raises(DtwinError, match='--loop'):
        TripPlayer(p, options_for(p), loop=True, context=ros_context)
    with pytest.raises(DtwinError, match='FROM:=TO'):
        TripPlayer(p, options_for(p), remap=['/gps/fix'], context=ros_context)
    with pytest.raises(DtwinError, match='--rate'):
        TripPlayer(p, options_for(p), rate=0.0, context=ros_context)


@pytest.mark.slow
def test_cli_plays_a_bag_to_the_end_and_rejects_bad_arguments(trip_bag):
    command = [sys.executable, '-m', 'dtwin_ros.replay.player_main', str(trip_bag)]
    env = dict(os.environ)
    done = subprocess.run([*command, '--free-running', '--rate', '20', '--duration', '2',
                           '--wait-for', 'none'], capture_output=True, text=True, timeout=60,
                          env=env)
    assert done.returncode == 0, done.stderr
    assert 'initial_soc=' in done.stderr
    bad = subprocess.run([*command, '--remap', 'nonsense'], capture_output=True, text=True,
                         timeout=60, env=env)
    assert bad.returncode == 2 and "--remap 'nonsense': expected FROM:=TO" in bad.stderr
    bad = subprocess.run([*command, '--ros-args', '-p', 'window:=0'], capture_output=True,
                         text=True, timeout=60, env=env)  # a ROS parameter overrides --window
    assert bad.returncode == 2
    assert bad.stderr.strip() == 'dtwin trip_player: error: window must be >= 1, got 0'

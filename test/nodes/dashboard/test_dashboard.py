"""The live dashboard: a real WebSocket client against the Foxglove SDK server of DashboardNode,
fed by a small publisher of stamped BatteryState / NavSatFix at increasing sim time."""

from __future__ import annotations

import itertools
import json
import math
import os
import socket
import struct
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import BatteryState, NavSatFix
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.run import CH, CHANNELS
from dtwin_ros.nodes.dashboard import front as dashboard_front
from dtwin_ros.nodes.dashboard import layout as dashboard_layout
from dtwin_ros.nodes.dashboard import node as dashboard
from dtwin_ros.nodes.dashboard.feed import (
    FEEDS,
    Decimator,
    SimClock,
    cdr_stamp_ns,
    diagnostics_fields,
)
from dtwin_ros.nodes.dashboard.node import DashboardNode, spawn_dashboard, start_dashboard
from dtwin_ros.params import load_config
from dtwin_ros.rosenv import apply_ros_env_defaults

LIVE_SCORE_NAMES = ('battery_power', 'motor_speed', 'terminal_voltage_twin')
DOMAIN_ID = 30 + os.getpid() % 60  # this run's own ROS domain (0-101 is the safe range)
SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']  # what current Foxglove apps offer
TIMEOUT_S = 15.0
MS = 1_000_000


@pytest.fixture
def ros_context() -> Iterator[Context]:
    apply_ros_env_defaults()
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    try:
        yield context
    finally:
        rclpy.shutdown(context=context)


def wait_for(condition: Callable[[], bool], timeout_s: float = TIMEOUT_S) -> None:
    deadline_s = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline_s, 'condition not met in time'
        time.sleep(0.01)


class Graph:
    """A dashboard and a test publisher in one context, spun in a daemon thread."""

    def __init__(self, context: Context, rate_hz: float = 50.0, backlog: int = 1024) -> None:
        self.dash = DashboardNode(0, rate_hz=rate_hz, context=context, backlog=backlog)
        self.pub_node = Node('dashboard_test_publisher', context=context)
        self.battery = self.pub_node.create_publisher(BatteryState, '/battery/state', 1000)
        self.gps = self.pub_node.create_publisher(NavSatFix, '/gps/fix', 100)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.dash)
        self.executor.add_node(self.pub_node)
        self.stop = threading.Event()
        self.stop_feed = threading.Event()
        self.spinner = threading.Thread(target=self._spin, daemon=True)
        self.spinner.start()
        self.feeder: threading.Thread | None = None
        self.published_ns = -1

    def _spin(self) -> None:
        while not self.stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def feed(self, step_ns: int = MS, until_ns: int | None = None) -> None:
        """Publish BatteryState at t = k step_ns (and a GPS fix every 20 ms) in a thread."""
        def run() -> None:
            battery, fix, k = BatteryState(), NavSatFix(), 0
            while not (self.stop.is_set() or self.stop_feed.is_set()) and (
                    until_ns is None or k * step_ns <= until_ns):
                t_ns = k * step_ns
                battery.header.stamp.sec, battery.header.stamp.nanosec = divmod(t_ns, 10**9)
                battery.voltage, battery.current, battery.percentage = 80.0, -25.0, 0.9
                self.battery.publish(battery)
                if t_ns % (20 * MS) == 0:
                    fix.header.stamp = battery.header.stamp
                    fix.latitude, fix.longitude = -33.93 + 1e-6 * k, 18.86
                    self.gps.publish(fix)
                self.published_ns = t_ns
                k += 1
                if k % 50 == 0:
                    time.sleep(0.002)  # about 20x real time: the graph's pace, not a flood
        self.feeder = threading.Thread(target=run, daemon=True)
        self.feeder.start()

    def close(self) -> None:
        self.stop.set()
        for thread in (self.feeder, self.spinner):
            if thread is not None:
                thread.join(timeout=5.0)
                assert not thread.is_alive()
        self.executor.shutdown()
        self.dash.destroy_node()
        self.pub_node.destroy_node()


@pytest.fixture
def graph(ros_context: Context) -> Iterator[Graph]:
    g = Graph(ros_context)
    try:
        yield g
    finally:
        g.close()


class Client:
    """The Foxglove WebSocket protocol, client side, as the spec states it."""

    def __init__(self, url: str, subprotocols: list[str] = SUBPROTOCOLS,
                 receive_buffer_bytes: int | None = None) -> None:
        self._stack = ExitStack()
        sock = None
        if receive_buffer_bytes is not None:  # else the kernel grows it to megabytes
            host, port = url.removeprefix('ws://').rsplit(':', 1)
            sock = socket.socket()
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer_bytes)
            sock.connect((host, int(port)))
        self.ws: ClientConnection = self._stack.enter_context(
            connect(url, subprotocols=subprotocols, open_timeout=5, close_timeout=1, sock=sock))
        self.server_info = json.loads(self.ws.recv(timeout=5))
        self.channels: dict[str, dict[str, Any]] = {}
        while not self.channels:
            message = json.loads(self.ws.recv(timeout=5))
            if message['op'] == 'advertise':
                self.channels = {c['topic']: c for c in message['channels']}

    def subscribe(self, topic: str, subscription_id: int) -> None:
        request = {'op': 'subscribe',
                   'subscriptions': [{'id': subscription_id,
                                      'channelId': self.channels[topic]['id']}]}
        self.ws.send(json.dumps(request))

    def frames(self, deadline_s: float) -> Iterator[tuple[str, int, int, bytes]]:
        """('data', subscription id, log time ns, payload) or ('time', 0, ns, b'')."""
        while time.monotonic() < deadline_s:
            try:
                frame = self.ws.recv(timeout=max(0.01, deadline_s - time.monotonic()))
            except (TimeoutError, ConnectionClosed):  # the server may drop a stalled client
                return
            if isinstance(frame, bytes) and frame[0] == 0x01:
                sub_id, log_ns = struct.unpack_from('<IQ', frame, 1)
                yield 'data', sub_id, log_ns, frame[13:]
            elif isinstance(frame, bytes) and frame[0] == 0x02:
                yield 'time', 0, struct.unpack_from('<Q', frame, 1)[0], b''

    def close(self) -> None:
        self._stack.close()


def test_serves_battery_and_gps_in_sim_time(graph: Graph) -> None:
    client = Client(graph.dash.url)
    try:
        assert client.ws.subprotocol == 'foxglove.sdk.v1'
        assert client.server_info['op'] == 'serverInfo'
        assert 'time' in client.server_info['capabilities']
        assert set(client.channels) >= {f.topic for f in FEEDS} | {'/gps/fix'}
        battery = client.channels['/battery/state']
        assert battery['encoding'] == 'json'
        assert 'voltage_v' in json.loads(battery['schema'])['properties']
        assert client.channels['/gps/fix']['schemaName'] == 'foxglove.LocationFix'
        client.subscribe('/battery/state', 3)
        client.subscribe('/gps/fix', 4)
        graph.feed()
        data: list[tuple[int, dict[str, Any]]] = []
        times, fixes = [], 0
        for kind, sub_id, t_ns, payload in client.frames(time.monotonic() + TIMEOUT_S):
            if kind == 'time':
                times.append(t_ns)
            elif sub_id == 3:
                data.append((t_ns, json.loads(payload)))
            else:
                assert sub_id == 4 and payload
                fixes += 1
            if len(data) >= 20 and len(times) >= 3 and fixes >= 3:
                break
    finally:
        client.close()
    assert len(data) >= 20 and len(times) >= 3 and fixes >= 3
    stamps = [t for t, _ in data]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))  # sim time increases
    slots = [t // (20 * MS) for t in stamps]
    assert all(b > a for a, b in zip(slots, slots[1:], strict=False))  # <= 1 per 20 ms: 50 Hz
    for t_ns, msg in data:
        assert msg['header']['stamp'] == {'sec': t_ns // 10**9, 'nsec': t_ns % 10**9}
        assert msg['voltage_v'] == pytest.approx(80.0)
        assert msg['current_a'] == pytest.approx(25.0)  # paper sign: + while discharging
        assert msg['power_w'] == pytest.approx(2000.0)
        assert msg['soc_pct'] == pytest.approx(90.0)
    assert times == sorted(times) and times[-1] > times[0]  # the broadcast clock follows sim
    assert times[-1] <= graph.published_ns  # ... never ahead of what the graph published


@pytest.mark.slow
def test_a_stalled_client_never_blocks_the_dashboard(ros_context: Context) -> None:
    # every message kept, 64 queued per client by the SDK
    g = Graph(ros_context, rate_hz=1000.0, backlog=64)
    stalled = Client(g.dash.url, receive_buffer_bytes=16384)
    try:
        stalled.subscribe('/battery/state', 1)  # ... which reads nothing while the graph runs
        # Fed until the dashboard kept 40 k messages (13 MB: beyond what socket buffers hold),
        # however many a loaded machine's DDS queue dropped on the way.
        g.feed()
        deadline_s = time.monotonic() + 6 * TIMEOUT_S
        while g.dash.counters()['kept'] < 40_000:
            assert time.monotonic() < deadline_s, g.dash.counters()
            time.sleep(0.05)
        g.stop_feed.set()
        while g.feeder is not None and g.feeder.is_alive():
            assert time.monotonic() < deadline_s, g.dash.counters()
            time.sleep(0.05)
        while g.dash.dashboard.decimators['/battery/state'].last_ns < g.published_ns:
            assert time.monotonic() < deadline_s, g.dash.counters()
            time.sleep(0.05)
        kept = g.dash.counters()['kept']
        received = sum(kind == 'data' for kind, *_ in stalled.frames(time.monotonic() + 2.0))
    finally:
        stalled.close()
        g.close()
    # The dashboard went on to the end, and the SDK dropped what the stalled client missed.
    # On the way, the kernel buffers up to 4 MB (tcp_wmem) in the SDK's socket, ~19 k messages.
    assert kept >= 40_000 and received < kept / 2, (kept, received)


def test_port_in_use_is_a_one_line_error_naming_it(ros_context: Context,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(DtwinError, match=rf'port {port} on 127\.0\.0\.1 is already in use'):
            DashboardNode(port, context=ros_context)
        assert dashboard.main(['--port', str(port), '--domain-id', str(DOMAIN_ID)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('dtwin dashboard: error: dashboard: port ')
    assert str(port) in err[0]


@pytest.mark.slow
def test_spawn_dashboard_child_serves_stops_and_reports_a_taken_port() -> None:
    with spawn_dashboard(0, domain_id=DOMAIN_ID) as child:
        assert child.url.startswith('ws://127.0.0.1:')
        client = Client(child.url)
        client.close()
        taken = rf'port {child.port} on 127\.0\.0\.1 is already in use'
        with pytest.raises(DtwinError, match=taken):
            spawn_dashboard(child.port, domain_id=DOMAIN_ID)
        assert child.stop() == 0  # SIGINT: a clean shutdown


def test_a_client_offering_only_foxglove_websocket_v1_connects_and_decodes(graph: Graph) -> None:
    # The SDK knows only the new name, foxglove.sdk.v1; the dashboard's front renames the
    # handshake for clients (older Foxglove Studio, Lichtblick) that offer only the old one.
    client = Client(graph.dash.url, subprotocols=['foxglove.websocket.v1'])
    try:
        assert client.ws.subprotocol == 'foxglove.websocket.v1'
        assert client.server_info['op'] == 'serverInfo'
        client.subscribe('/battery/state', 7)
        graph.feed()
        data = [(t_ns, json.loads(payload)) for kind, sub_id, t_ns, payload in
                itertools.islice(client.frames(time.monotonic() + TIMEOUT_S), 200)
                if kind == 'data' and sub_id == 7]
    finally:
        client.close()
    assert len(data) >= 10
    stamps = [t for t, _ in data]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))  # sim time increases
    assert all(msg['t_s'] * 1e9 == pytest.approx(t) for t, msg in data)
    assert data[0][1]['voltage_v'] == pytest.approx(80.0)


def test_front_renames_only_an_offer_of_the_old_name_alone() -> None:
    request = (b'GET / HTTP/1.1\r\nHost: x\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n'
               b'\r\n')
    renamed, changed = dashboard_front.rename_offer(request)
    assert changed and b'Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n' in renamed
    both = request.replace(b'foxglove.websocket.v1', b'foxglove.sdk.v1, foxglove.websocket.v1')
    assert dashboard_front.rename_offer(both) == (both, False)  # the SDK picks its own name
    other = request.replace(b'foxglove.websocket.v1', b'chat')
    assert dashboard_front.rename_offer(other) == (other, False)  # refused by the SDK, as is
    answer = b'HTTP/1.1 101 Switching Protocols\r\nsec-websocket-protocol: foxglove.sdk.v1\r\n\r\n'
    assert dashboard_front.rename_answer(answer) == answer.replace(b'foxglove.sdk.v1',
                                                                   b'foxglove.websocket.v1')


def test_decimator_keeps_one_message_per_slot_and_notices_a_new_run() -> None:
    d = Decimator(50.0)
    kept = [k for k in range(1000) if d.keep(k * MS)]
    assert kept == list(range(0, 1000, 20))
    assert not d.restarted(990 * MS)  # out of order by 10 ms: the same run
    assert not d.restarted(0)  # back by 0.999 s: still the same run
    d.keep(2500 * MS)
    assert d.restarted(0)  # back by 2.5 s: a new run
    d.reset()
    assert d.keep(0)


def test_sim_clock_prefers_clock_topic_and_sends_each_time_once() -> None:
    clock = SimClock()
    assert clock.due() is None
    clock.observe(5 * MS)
    assert clock.due() == 5 * MS and clock.due() is None
    clock.observe(2 * MS, clock_topic=True)  # /clock from now on; never backwards
    clock.observe(9 * MS)  # a twin output no longer moves it
    assert clock.due() is None
    clock.observe(12 * MS, clock_topic=True)
    assert clock.due() == 12 * MS


def test_validator_metrics_keep_the_live_scores_names() -> None:
    msg = DiagnosticArray()
    msg.status = [DiagnosticStatus(name='validation: battery_power', message='running',
                                   values=[KeyValue(key='r', value='0.97'),
                                           KeyValue(key='unit', value='W')])]
    fields = diagnostics_fields(msg)
    assert fields['metrics'] == {'battery_power': {'r': 0.97, 'unit': 'W'}}
    assert fields['status'][0]['level'] == 0


def test_stamp_is_read_from_the_serialized_message() -> None:
    msg = BatteryState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345_000_000
    msg.header.frame_id = 'pack'
    assert cdr_stamp_ns(serialize_message(msg)) == 12_345_000_000
    clock = ClockMsg()
    clock.clock.sec, clock.clock.nanosec = 3, 7
    assert cdr_stamp_ns(serialize_message(clock)) == 3_000_000_007


def test_layout_file_plots_only_what_the_dashboard_serves() -> None:
    committed = json.loads(dashboard_layout.LAYOUT_PATH.read_text())
    assert committed == dashboard_layout.layout()  # regenerate: python -m ...dashboard.layout
    fields = {feed.topic: feed.fields for feed in FEEDS}
    panels = committed['configById']
    plots = [p for pid, p in panels.items() if pid.startswith('Plot!')]
    assert len(plots) >= 9
    for plot in plots:
        for series in plot['paths']:
            topic, field, *rest = series['value'].split('.')
            assert field in fields[topic], series['value']
            if topic == '/validation/metrics':  # metrics.<status name>.<key>
                assert rest[0] in LIVE_SCORE_NAMES and rest[1] in ('mae', 'rmse', 'r', 'nrmse')
    assert panels['map!gps']['followTopic'] == '/gps/fix'

    def leaves(node: Any) -> list[str]:
        return [node] if isinstance(node, str) else leaves(node['first']) + leaves(node['second'])

    assert sorted(leaves(committed['layout'])) == sorted(panels)  # every panel is on screen


def recorded_run(n: int, every_s: float = 0.01) -> np.ndarray:
    """A recorder's channel array: n records every 10 ms, 75 V / 20 A / 2000 rpm."""
    out = np.zeros((len(CHANNELS), n))
    out[CH['time_s']] = np.arange(n) * every_s
    out[CH['battery_voltage_v']] = 75.0
    out[CH['battery_current_a']] = 20.0
    out[CH['battery_power_w']] = 1500.0
    out[CH['soc']] = 0.8
    out[CH['motor_speed_rad_s']] = 2000.0 / 60.0 * 2.0 * math.pi
    return out


@pytest.mark.slow
def test_live_dashboard_serves_a_replay_as_it_records() -> None:
    measured = SimpleNamespace(
        battery_time_s=np.arange(0.0, 5.0, 0.02), terminal_voltage_v=np.full(250, 74.0),
        battery_current_a=np.full(250, 21.0), battery_power_w=np.full(250, 74.0 * 21.0),
        soc=np.full(250, math.nan),
        motor_time_s=np.arange(0.0, 5.0, 0.02), motor_speed_rpm=np.full(250, 1990.0))
    gps = SimpleNamespace(t_s=10.0 + np.arange(0.0, 5.0, 0.1), lat_deg=np.full(50, -33.9),
                          lon_deg=np.full(50, 18.8), alt_m=np.full(50, 110.0))
    rider = SimpleNamespace(t_s=10.0 + np.arange(0.0, 5.0, 0.02), throttle=np.full(250, 0.3),
                            brake=np.zeros(250))
    prepared = SimpleNamespace(measured=measured, trip=SimpleNamespace(gps=gps, rider=rider),
                               sim_start_s=10.0, drive=SimpleNamespace(grade_rad=np.zeros(5)),
                               rider_period_s=1.0, config=load_config(),
                               road=SimpleNamespace(time_s=np.array([0.0, 20.0]),
                                                    distance_m=np.array([0.0, 200.0])))
    dash = start_dashboard(0)
    try:
        dash.new_run(prepared)
        client = Client(dash.url)
        topics = ('/battery/state', '/telemetry/battery', '/gps/fix', '/validation/metrics')
        for sub_id, topic in enumerate(topics, start=1):
            client.subscribe(topic, sub_id)
        wait_for(lambda: all(dash.wants(t) for t in topics))
        channels = recorded_run(500)
        for filled in range(50, 501, 50):  # the recorder fills 0.5 s per poll
            dash.update(channels, filled)
            dash.counters()  # a round trip: the child has served this batch (as between polls)
        got: dict[int, list[tuple[int, bytes]]] = {1: [], 2: [], 3: [], 4: []}
        times = []
        for kind, sub_id, t_ns, payload in client.frames(time.monotonic() + TIMEOUT_S):
            if kind == 'time':
                times.append(t_ns)
            else:
                got[sub_id].append((t_ns, payload))
            if len(got[1]) >= 250 and len(got[2]) >= 250 and len(got[3]) >= 50 and \
                    len(got[4]) >= 4 and times and times[-1] == 4990 * MS:
                break
        client.close()
    finally:
        dash.stop()
    predicted = [json.loads(p) for _, p in got[1]]
    assert len(predicted) == 250  # 100 Hz records served at 50 Hz
    assert [t for t, _ in got[1]] == [k * 20 * MS for k in range(250)]
    assert predicted[10]['power_w'] == pytest.approx(1500.0)
    assert predicted[10]['current_a'] == pytest.approx(20.0)
    measured_msgs = [json.loads(p) for _, p in got[2]]
    assert len(measured_msgs) == 250 and measured_msgs[0]['voltage_v'] == 74.0
    assert 'soc' not in measured_msgs[0]  # not logged: left out (the schema says number)
    assert [t for t, _ in got[3]][:2] == [0, 100 * MS]  # GPS on the sim time base
    assert times[-1] == 4990 * MS  # the clock reached the last record
    assert [t for t, _ in got[4]] == [k * 1000 * MS for k in range(1, 5)]  # once a sim second
    scores = json.loads(got[4][-1][1])['metrics']
    assert scores['battery_power']['mae'] == pytest.approx(74.0 * 21.0 - 1500.0)
    assert scores['motor_speed']['mae'] == pytest.approx(10.0)
    assert scores['battery_power']['n'] == 201  # measured stamps 0..4.00 s
    assert scores['terminal_voltage']['n'] == 201  # the battery model alone, as the validator
    assert scores['energy']['distance_m'] == pytest.approx(40.0)  # 10 m/s GPS path, at 4 s

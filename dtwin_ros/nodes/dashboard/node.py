"""Live dashboard: a node that joins any running twin graph and serves its topics to Foxglove.

    python -m dtwin_ros.nodes.dashboard.node [--port 8765] [--host 127.0.0.1] [--rate-hz 50]

then open Foxglove, "Open connection" -> Foxglove WebSocket -> ws://127.0.0.1:8765, and import
config/foxglove_layout.json. What is served, and in which time base: `dashboard_feed.py`.
The options are also ROS parameters of the `dashboard` node (PARAMETERS: port, host, rate_hz;
`--ros-args -p port:=0 --params-file config/harness.yaml`), which override them.

The WebSocket server is the Foxglove SDK's, in `dashboard_server.DashboardServer`, behind a
front (dashboard_front.py) that owns the port, binds 127.0.0.1 unless told otherwise and lets in
clients offering either subprotocol name, `foxglove.sdk.v1` or the old `foxglove.websocket.v1`.
A replay serves itself more cheaply with `start_dashboard` (dashboard_live.py: a LiveDashboard
in a child process fed the recorded columns, no DDS readers).

Never stalling the graph:
- ROS side: the dashboard subscribes best-effort (a reliable writer never waits for it or
  resends to it), takes messages serialized (`raw=True`) and decodes only the ones it keeps
  (`rate_hz` per channel, 50 Hz by default), and only while a client subscribes to that
  channel. Still, each 1 kHz writer then serves one more reader: the composed engine runs about
  25-30 % slower with this node attached (benchmarks/bench_dashboard.py); a DDS content filter
  on the stamp was tried and cost more than it saved (the writer evaluates it per sample).
- WebSocket side: `channel.log` hands the message to the SDK, which queues it per client
  (`MESSAGE_BACKLOG` messages) and drops the oldest for a client that does not keep up; a
  client that vanishes is dropped. Nothing waits for a client (benchmarks/bench_dashboard.py).
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import selectors
import signal
import subprocess
import sys
import tempfile
import time
from typing import IO, Any

from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import NavSatFix, NavSatStatus

from dtwin_ros.errors import DtwinError
from dtwin_ros.nodes.dashboard.feed import (
    CLOCK_TOPIC,
    DEFAULT_RATE_HZ,
    FEEDS,
    GPS_TOPIC,
    Feed,
    cdr_stamp_ns,
)
from dtwin_ros.nodes.dashboard.live import start_dashboard
from dtwin_ros.nodes.dashboard.server import (
    DEFAULT_HOST,
    DEFAULT_PORT,
    MESSAGE_BACKLOG,
    DashboardServer,
    LiveDashboard,
)
from dtwin_ros.nodes.parameters import Param, declare_values, read_parameters
from dtwin_ros.nodes.run import run_node
from dtwin_ros.rosenv import ROS_ARGS_HELP, apply_ros_env_defaults

__all__ = ['DashboardExecutable', 'DashboardNode', 'DashboardProcess', 'LiveDashboard', 'main',
           'spawn_dashboard', 'start_dashboard']

PARAMETERS = {
    'port': Param(DEFAULT_PORT, 'WebSocket port (0: any free port)'),
    'host': Param(DEFAULT_HOST, 'address to bind'),
    'rate_hz': Param(DEFAULT_RATE_HZ, 'most messages per channel per second of sim time'),
}
SPIN_SLICE_S = 0.1  # how often the executable looks whether its context was shut down
# An observer's QoS: best effort, so a reliable publisher never waits for the dashboard.
DASHBOARD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                           reliability=ReliabilityPolicy.BEST_EFFORT,
                           durability=DurabilityPolicy.VOLATILE)


def _msg_class(ros_type: tuple[str, str]) -> type:
    return getattr(importlib.import_module(ros_type[0]), ros_type[1])


class DashboardNode(Node):
    """Subscribes to the graph's topics (FEEDS, /gps/fix, /clock) and serves them over the
    Foxglove WebSocket protocol on host:port (port 0: any free port, see `.port`)."""

    def __init__(self, port: int = DEFAULT_PORT, host: str = DEFAULT_HOST,
                 rate_hz: float = DEFAULT_RATE_HZ, *, context: Context | None = None,
                 node_name: str = 'dashboard', backlog: int = MESSAGE_BACKLOG) -> None:
        server = DashboardServer(port, host, rate_hz, backlog)  # a taken port: no node yet
        try:
            super().__init__(node_name, context=context)
        except BaseException:
            server.stop()
            raise
        self.dashboard = server
        for feed in FEEDS:
            msg_type = _msg_class(feed.ros_type)
            self._subscribe(feed.topic, msg_type, self._json_handler(feed, msg_type))
        self._subscribe(GPS_TOPIC, NavSatFix, self._on_fix)
        self.create_subscription(ClockMsg, CLOCK_TOPIC,
                                 lambda data: server.observe_clock(cdr_stamp_ns(data)),
                                 DASHBOARD_QOS, raw=True)

    @property
    def port(self) -> int:
        return self.dashboard.port

    @property
    def url(self) -> str:
        return self.dashboard.url

    def _subscribe(self, topic: str, msg_type: type, handler: Any) -> None:
        self.create_subscription(msg_type, topic, handler, DASHBOARD_QOS, raw=True)

    def _json_handler(self, feed: Feed, msg_type: type) -> Any:
        dashboard = self.dashboard

        def on_raw(data: bytes) -> None:
            t_ns = cdr_stamp_ns(data)
            if dashboard.admit(feed.topic, t_ns, feed.drives_clock) and \
                    dashboard.wants(feed.topic):
                dashboard.log(feed.topic, t_ns, feed.convert(deserialize_message(data, msg_type)))
        return on_raw

    def _on_fix(self, data: bytes) -> None:
        t_ns = cdr_stamp_ns(data)
        if not (self.dashboard.admit(GPS_TOPIC, t_ns) and self.dashboard.wants(GPS_TOPIC)):
            return
        msg = deserialize_message(data, NavSatFix)
        if msg.status.status != NavSatStatus.STATUS_NO_FIX:
            self.dashboard.log_fix(t_ns, msg.latitude, msg.longitude, msg.altitude)

    def counters(self) -> dict[str, int]:
        return self.dashboard.counters()

    def destroy_node(self) -> None:
        self.dashboard.stop()
        super().destroy_node()


class DashboardProcess:
    """A dashboard node in a child process (`spawn_dashboard`); `stop()` ends it."""

    def __init__(self, process: subprocess.Popen, url: str, log: IO[bytes]) -> None:
        self.process = process
        self.url = url
        self.port = int(url.rsplit(':', 1)[1])
        self._log = log

    def stop(self, timeout_s: float = 10.0) -> int:
        """SIGINT (a clean shutdown), then SIGKILL after timeout_s; returns the exit code."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout_s)
        self._log.close()
        if self.process.stdout is not None:
            self.process.stdout.close()
        return int(self.process.returncode)

    def __enter__(self) -> DashboardProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def spawn_dashboard(port: int = DEFAULT_PORT, host: str = DEFAULT_HOST, *,
                    rate_hz: float = DEFAULT_RATE_HZ, domain_id: int | None = None,
                    ready_timeout_s: float = 30.0) -> DashboardProcess:
    """Start the dashboard node in a child process and wait until it serves; DtwinError naming
    the port if it cannot (port in use). The child joins the ROS domain `domain_id` (default:
    this process's ROS_DOMAIN_ID). For a replay in this process, `start_dashboard` is cheaper."""
    env = apply_ros_env_defaults(dict(os.environ))
    cmd = [sys.executable, '-X', 'faulthandler', '-m', 'dtwin_ros.nodes.dashboard.node',
           *dashboard_argv(port, host, rate_hz, domain_id)]
    log = tempfile.TemporaryFile()
    process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log, stdin=subprocess.DEVNULL,
                               env=env)
    assert process.stdout is not None
    line = b''
    with selectors.DefaultSelector() as selector:
        selector.register(process.stdout, selectors.EVENT_READ)
        deadline_s = time.monotonic() + ready_timeout_s
        while not line.endswith(b'\n') and time.monotonic() < deadline_s:
            if selector.select(timeout=max(0.0, deadline_s - time.monotonic())):
                chunk = os.read(process.stdout.fileno(), 4096)
                if not chunk:  # the child exited before it served
                    break
                line += chunk
    found = re.search(rb'(ws://\S+:\d+)', line)
    if found is None:
        if process.poll() is None:
            process.kill()
        process.wait()
        process.stdout.close()
        log.seek(0)
        lines = log.read().decode(errors='replace').strip().splitlines()
        log.close()
        reason = lines[-1] if lines else f'no answer within {ready_timeout_s:g} s'
        reason = reason.removeprefix('dtwin dashboard: error: ').removeprefix('dashboard: ')
        raise DtwinError(f'dashboard: {reason}')
    return DashboardProcess(process, found.group(1).decode(), log)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='python -m dtwin_ros.nodes.dashboard.node',
                                description='Serve a running twin graph to Foxglove (WebSocket).',
                                epilog=ROS_ARGS_HELP)
    add_arguments(p)
    return p


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--port', type=int, default=DEFAULT_PORT,
                   help=f'WebSocket port (default {DEFAULT_PORT}; 0 = any free port)')
    p.add_argument('--host', default=DEFAULT_HOST,
                   help=f'address to bind (default {DEFAULT_HOST}: this machine only)')
    p.add_argument('--rate-hz', type=float, default=DEFAULT_RATE_HZ,
                   help=f'most messages per channel per second of sim time '
                        f'(default {DEFAULT_RATE_HZ:g})')
    p.add_argument('--domain-id', type=int, default=None,
                   help='ROS_DOMAIN_ID of the graph (default: the environment\'s)')


class DashboardExecutable(DashboardNode):
    """The dashboard as run_node runs it (nodes/run.py): `dashboard`, `dtwin dashboard`, the
    child of spawn_dashboard. Serves until SIGINT/SIGTERM; prints one 'dashboard: serving
    ws://HOST:PORT' line on stdout once it serves."""

    EXECUTABLE = 'dashboard'

    @classmethod
    def argument_parser(cls) -> argparse.ArgumentParser:
        return build_parser()

    @classmethod
    def prepare_process(cls, args: argparse.Namespace) -> dict[str, Any]:
        return {'domain_id': args.domain_id}  # the graph's domain (None: ROS_DOMAIN_ID)

    @classmethod
    def from_arguments(cls, args: argparse.Namespace, ros_argv: list[str]
                       ) -> DashboardExecutable:
        values = read_parameters(None, 'dashboard', PARAMETERS, {
            'port': int(args.port), 'host': args.host, 'rate_hz': float(args.rate_hz)})
        node = cls(values['port'], values['host'], values['rate_hz'])
        declare_values(node, PARAMETERS, values)
        print(f'dashboard: serving {node.url} (Foxglove WebSocket)', flush=True)
        return node

    def spin_until_done(self, executor: Any) -> None:
        while self.context.ok():  # in slices: an EventsExecutor in spin() misses signals
            executor.spin_once(timeout_sec=SPIN_SLICE_S)

    def finish(self, interrupted: bool) -> tuple[int, str | None]:
        return 0, None  # stopping is how a dashboard ends


def dashboard_argv(port: int, host: str, rate_hz: float, domain_id: int | None = None
                   ) -> list[str]:
    """The dashboard's flags for these settings (spawn_dashboard's child, `dtwin dashboard`)."""
    argv = ['--port', str(port), '--host', host, '--rate-hz', repr(float(rate_hz))]
    return argv + (['--domain-id', str(domain_id)] if domain_id is not None else [])


def main(argv: list[str] | None = None) -> int:
    return run_node(DashboardExecutable, argv)


if __name__ == '__main__':
    sys.exit(main())

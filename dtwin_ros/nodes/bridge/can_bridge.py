"""CAN bridge: a ROS 2 managed (lifecycle) node between a CAN bus (python-can) and the twin's
topics, described by a DBC and a signal map (hardware/can_map.py).

Parameters: dbc, signals (files), interface (socketcan, slcan, pcan, kvaser, virtual, ...),
channel, bitrate (0: leave the adapter's), watchdog_factor, start_grace_s, on_timeout (stop |
hold), lockstep_frames (latest | each), capacity_ah (0: config/roam_air.yaml's), n_steps (0: run
until stopped), autostart (configure + activate at once).
Lifecycle: configure loads and checks the DBC against the map and opens the bus; activate starts
publishing and sending; deactivate stops; cleanup and shutdown release the bus. A failure (bad
file, bus that cannot open, bus error while running, watchdog with on_timeout=stop) is an ERROR
on /diagnostics naming the cause; a bus error also takes the node back to unconfigured.
Reading: frames feeding /battery/state answer each /controller/dc_bus stamp k with a
/battery/state stamped k (step 0 once its readers are matched), the frames held between
arrivals (hardware/can_hold.py); /telemetry/* are published on each frame, stamped with the
newest graph step seen; /controller/dc_bus read from a bench controller's frames (HIL) drives
the twin's battery, published on each frame. Writing: write frames go out at their period_s
(wall clock) with the newest values of their topics (current in paper sign, converted in
nodes/contract.py).
"""

from __future__ import annotations

import math
import threading
import time
from functools import partial
from typing import Any

import can
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, State, TransitionCallbackReturn
from sensor_msgs.msg import BatteryState

from dtwin_ros.errors import DtwinError
from dtwin_ros.hardware.can_codec import FrameError, Watchdog, decode, encode
from dtwin_ros.hardware.can_hold import FrameHold
from dtwin_ros.hardware.can_map import CanMap, FrameRule, load_map
from dtwin_ros.nodes.bridge.topics import MSG_TYPES, status_array, telemetry_bytes, twin_fields
from dtwin_ros.nodes.contract import (
    LATCHED_QOS,
    ROLES,
    STREAM_QOS,
    Topic,
    battery_state_bytes,
    raw_stamp_ns,
    required_readers,
)
from dtwin_ros.nodes.twin.handshake import Handshake

STEP0_PEERS = ('controller', 'recorder')  # readers of /battery/state that take part in the
# twin's start handshake (nodes/twin/handshake.py); the source has none in every run
POLL_S = 0.02  # watchdog, step-0 and bus-error poll, wall clock
REPORT_S = 1.0  # counters on /diagnostics this often while active
OK, ERROR = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE
PARAMETERS: dict[str, Any] = {
    'dbc': '', 'signals': '', 'interface': 'virtual', 'channel': 'dtwin', 'bitrate': 0,
    'watchdog_factor': 3.0, 'start_grace_s': 10.0, 'on_timeout': 'stop',
    'lockstep_frames': 'latest', 'capacity_ah': 0.0, 'n_steps': 0,
    'battery_readers': -1, 'realtime': False, 'autostart': False,
}


class CanBridge(LifecycleNode):
    def __init__(self, *, context: Any = None, node_name: str = 'can_bridge',
                 overrides: dict[str, Any] | None = None) -> None:
        super().__init__(node_name, context=context)
        over = overrides or {}
        self.p = {k: self.declare_parameter(k, over.get(k, v)).value
                  for k, v in PARAMETERS.items()}
        self.status_pub = self.create_publisher(DiagnosticArray, Topic.STATUS, LATCHED_QOS)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(POLL_S, self._poll, clock=self.steady)
        self.lock = threading.Lock()
        self.error: str | None = None
        self.bus_error: str | None = None
        self.late_warnings: list[str] = []
        self.activated_ns = time.monotonic_ns()
        self.failed_at_s = 0.0
        self.warnings: list[str] = []
        self.finished = False
        self.state_label = 'unconfigured'
        self.bus: Any = None
        self.notifier: Any = None
        self.map: CanMap | None = None
        self.counts = {'frames': 0, 'unmapped': 0, 'error_frames': 0, 'bad_frames': 0,
                       'flagged': 0, 'steps': 0, 'held_steps': 0, 'sent': 0}
        self._reset()
        self.report()

    def _reset(self) -> None:
        self.active = False
        self.pubs: dict[str, Any] = {}
        self.subs: list[Any] = []
        self.send_timers: list[Any] = []
        self.hold: FrameHold | None = None
        self.pending: list[int] = []
        self.step0_sent = False
        self.graph_ns = -1
        self.write_fields: dict[str, dict[str, float]] = {}
        self.watchdog: Watchdog | None = None
        self.by_id: dict[tuple[int, bool], FrameRule] = {}
        self.holding: set[str] = set()  # frames gone quiet, held (on_timeout=hold)
        self.handshake: Handshake | None = None  # lockstep in a graph: step 0 after its readers

    # ---- lifecycle --------------------------------------------------------------------------

    def on_configure(self, state: State) -> TransitionCallbackReturn:
        self.p = {k: self.get_parameter(k).value for k in PARAMETERS}  # as set by now
        self.error, self.warnings, self.finished = None, [], False
        try:
            self.map = load_map(self.p['signals'], self.p['dbc'])
            if self.map.reads() and self.p['on_timeout'] not in ('stop', 'hold'):
                raise DtwinError(f'on_timeout: expected stop or hold, got '
                                 f'{self.p["on_timeout"]!r}')
            battery = self.map.frames_for(Topic.BATTERY)
            self.hold = FrameHold(tuple(f.name for f in battery), self.p['lockstep_frames'])
            self.watchdog = Watchdog(self.map.reads(), float(self.p['watchdog_factor']),
                                     float(self.p['start_grace_s']))
            self.capacity_ah = float(self.p['capacity_ah']) or _config_capacity_ah()
            self.by_id = self.map.by_id()
        except DtwinError as exc:
            return self._failed(str(exc))
        kwargs: dict[str, Any] = {'interface': self.p['interface'], 'channel': self.p['channel']}
        if self.p['bitrate']:
            kwargs['bitrate'] = int(self.p['bitrate'])
        if self.p['interface'] == 'slcan':
            kwargs['sleep_after_open'] = 0.0
        if self.p['interface'] == 'virtual':
            kwargs['receive_own_messages'] = False
        try:
            self.bus = can.Bus(**kwargs)
        except Exception as exc:  # CanInitializationError, OSError, ValueError, ImportError ...
            return self._failed(f'cannot open CAN bus {self.p["interface"]}:'
                                f'{self.p["channel"]} ({_one_line(exc)})')
        for topic in self.map.topics('read'):
            self.pubs[topic] = self.create_lifecycle_publisher(MSG_TYPES[topic], topic,
                                                               STREAM_QOS)
        # the graph's step: battery answers and the telemetry's stamps (unless the bridge is the
        # graph's DC bus itself: a bench controller driving the twin's battery, HIL)
        if self.map.reads() and Topic.DC_BUS not in self.pubs:
            self.subs.append(self.create_subscription(BatteryState, Topic.DC_BUS, self._on_dc_bus,
                                                      STREAM_QOS, raw=True))
        for topic in self.map.topics('write'):
            self.subs.append(self.create_subscription(
                MSG_TYPES[topic], topic, lambda m, t=topic: self._on_twin(t, m), STREAM_QOS,
                raw=True))
        if (Topic.BATTERY in self.pubs and not self.p['realtime']
                and int(self.p['battery_readers']) < 0):
            # the twin's start handshake as its battery: step 0 only once the controller and the
            # recorder have matched this writer from their side too (else it can be lost)
            self.handshake = Handshake(self, 'battery', ROLES, STEP0_PEERS)
        for rule in self.map.writes():
            self.send_timers.append(self.create_timer(rule.period_s, partial(self._send, rule),
                                                      clock=self.steady))
        return self._entered('inactive')

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        self.watchdog.start(time.monotonic())
        self.active = True
        self.activated_ns = time.monotonic_ns()
        super().on_activate(state)  # enables the lifecycle publishers
        # frames that came while inactive wait in the adapter's (or the OS's) queue until now
        self.notifier = can.Notifier(self.bus, [_Listener(self)], timeout=0.05)
        return self._entered('active')

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        self.active = False
        self._stop_notifier()
        super().on_deactivate(state)
        return self._entered('inactive')

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        self._release()
        return self._entered('unconfigured')

    def on_shutdown(self, state: State) -> TransitionCallbackReturn:
        self._release()
        return self._entered('finalized')

    def destroy_node(self) -> None:
        self._release()  # a node destroyed in any state lets go of the bus
        super().destroy_node()

    def _release(self) -> None:
        self.active = False
        self._stop_notifier()
        if self.bus is not None:
            try:
                self.bus.shutdown()
            except Exception as exc:  # a bus already gone: say so, release the rest
                self.warnings.append(f'bus shutdown: {_one_line(exc)}')
        for pub in self.pubs.values():
            self.destroy_lifecycle_publisher(pub)
        for sub in self.subs:
            self.destroy_subscription(sub)
        for timer in self.send_timers:
            timer.cancel()
            self.destroy_timer(timer)
        if self.handshake is not None:
            self.handshake.destroy()
        self.bus = self.notifier = None
        self._reset()

    def _stop_notifier(self) -> None:
        if self.notifier is not None:
            self.notifier.stop(timeout=1.0)
            self.notifier = None

    def _entered(self, label: str) -> TransitionCallbackReturn:
        self.state_label = label
        self.report()
        return OK

    def _failed(self, message: str) -> TransitionCallbackReturn:
        self.fail(message)
        return ERROR

    # ---- bus side (the notifier's thread) ---------------------------------------------------

    def on_frame(self, msg: Any) -> None:
        if msg.is_error_frame:
            self.counts['error_frames'] += 1
            return
        rule = self.by_id.get((msg.arbitration_id, msg.is_extended_id))
        if rule is None:
            self.counts['unmapped'] += 1
            return
        if not self.active or self.error:
            return
        self.counts['frames'] += 1
        try:
            decoded = decode(rule, msg.data)
        except FrameError as exc:
            self.counts['bad_frames'] += 1
            self._warn(str(exc))
            return
        if decoded.flags:
            self.counts['flagged'] += len(decoded.flags)
            for flag in decoded.flags:
                self._warn(flag)
        self.watchdog.seen(rule.name, time.monotonic())
        by_topic: dict[str, dict[str, float]] = {}
        for (topic, field), value in decoded.values.items():
            by_topic.setdefault(topic, {})[field] = value
        for topic, values in by_topic.items():
            if topic == Topic.BATTERY:
                self.hold.put(rule.name, values)
            else:
                t_ns = self.graph_ns if self.graph_ns >= 0 else \
                    time.monotonic_ns() - self.activated_ns
                self.pubs[topic].publish(telemetry_bytes(topic, t_ns, values))
        if Topic.BATTERY in by_topic:
            self._answer()

    # ---- twin side (the executor) -----------------------------------------------------------

    def _on_dc_bus(self, data: bytes) -> None:
        t_ns = raw_stamp_ns(data)
        self.graph_ns = max(self.graph_ns, t_ns)
        if Topic.BATTERY not in self.pubs:
            return
        with self.lock:
            self.pending.append(t_ns)
        self._answer()

    def _answer(self) -> None:
        """Publish /battery/state for every pending stamp the held frames can answer."""
        with self.lock:
            while self.pending and self.active and not self.error and not self.finished:
                values = self.hold.take()
                if values is None or 'voltage_v' not in values or 'current_a' not in values:
                    return  # nothing (good) received yet: out-of-range values are not held
                t_ns = self.pending.pop(0)
                soc = values.get('soc', math.nan)
                self.pubs[Topic.BATTERY].publish(battery_state_bytes(
                    t_ns, values['voltage_v'], values['current_a'], soc, self.capacity_ah))
                self.counts['steps'] += 1
                self.counts['held_steps'] = self.hold.held_steps
                n = int(self.p['n_steps'])
                if n and self.counts['steps'] > n:  # steps 0..n answered
                    self.finished = True
                    self.report()

    def _on_twin(self, topic: str, data: bytes) -> None:
        self.write_fields[topic] = twin_fields(topic, data)

    def _send(self, rule: FrameRule) -> None:
        if not self.active or self.error or self.bus is None:
            return
        fields: dict[str, float] = {}
        for topic in rule.topics:
            if topic not in self.write_fields:
                return  # nothing from the twin yet
            fields.update(self.write_fields[topic])
        data, flags = encode(rule, fields)
        for flag in flags:
            self.counts['flagged'] += 1
            self._warn(flag)
        try:
            self.bus.send(can.Message(arbitration_id=rule.frame_id, data=data,
                                      is_extended_id=rule.extended), timeout=0.01)
            self.counts['sent'] += 1
        except Exception as exc:  # can.CanError: a full queue, a bus-off adapter
            self.bus_error = _one_line(exc)

    # ---- watchdog, step 0, errors -----------------------------------------------------------

    def _poll(self) -> None:
        while self.late_warnings:
            self._warn(self.late_warnings.pop(0))
        bus_error = self.bus_error
        if bus_error and self.error is None:
            self.bus_error = None
            self.fail(f'CAN bus error on {self.p["interface"]}:{self.p["channel"]} ({bus_error})')
            if self.state_label == 'active':
                self.trigger_deactivate()
            if self.state_label == 'inactive':
                self.trigger_cleanup()
            return
        if not self.active or self.error or self.finished:
            return
        if not self.step0_sent and Topic.BATTERY in self.pubs:
            need = int(self.p['battery_readers'])
            if need < 0:
                need = required_readers(Topic.BATTERY, ROLES, bool(self.p['realtime']))
            if self.pubs[Topic.BATTERY].get_subscription_count() >= need and (
                    self.handshake is None or self.handshake.poll()):
                self.step0_sent = True
                with self.lock:
                    self.pending.insert(0, 0)
                self._answer()
        now_s = time.monotonic()
        if now_s - self.reported_s > REPORT_S:
            self.report()
        stale = [s for s in self.watchdog.stale(now_s)
                 if self.hold is None or self.hold.mode != 'each'
                 or s.frame not in self.hold.queues or not self.hold.queued(s.frame)]
        if stale and self.p['on_timeout'] == 'stop':
            self.fail('; '.join(s.text() for s in stale))
            return
        names = {s.frame for s in stale}
        for s in stale:  # hold: flag each frame once when it goes quiet
            if s.frame not in self.holding:
                self._warn(s.text() + ' (holding the last value)')
        self.holding = names

    def fail(self, message: str) -> None:
        if self.error is None:
            self.error = f'{self.get_name()}: {message}'
            self.failed_at_s = time.monotonic()
            if self.state_label != 'unconfigured' or not self.p['autostart']:
                self.get_logger().error(self.error)  # autostart: the caller prints it once
            self.report()

    def warn_later(self, text: str) -> None:
        self.late_warnings.append(text)  # from the bus thread; reported by _poll

    def _warn(self, text: str) -> None:
        if text not in self.warnings:
            self.warnings = (self.warnings + [text])[-20:]  # the newest 20, each once
            self.get_logger().warning(text)
            self.report()

    def report(self) -> None:
        self.reported_s = time.monotonic()
        self.status_pub.publish(status_array(
            self.get_name(), self.state_label, self.counts, self.error,
            self.warnings[-1] if self.warnings else None, self.finished, self.failed_at_s))


class _Listener(can.Listener):
    """python-can listener: frames and the notifier's errors into the node."""

    def __init__(self, node: CanBridge) -> None:
        self.node = node

    def on_message_received(self, msg: can.Message) -> None:
        self.node.on_frame(msg)

    def on_error(self, exc: Exception) -> None:
        """The notifier goes on after this: a bus gone (CanError, OSError) fails the bridge; a
        line the adapter garbled (a parse error in the interface) is a bad frame, flagged."""
        if isinstance(exc, (can.CanError, OSError)):
            self.node.bus_error = _one_line(exc)
        else:
            self.node.counts['bad_frames'] += 1
            self.node.warn_later(f'unreadable frame from the adapter ({_one_line(exc)})')


def _one_line(exc: BaseException) -> str:
    return ' '.join(str(exc).split())[:200] or type(exc).__name__


def _config_capacity_ah() -> float:
    from dtwin_ros.params import battery_params, load_config

    return float(battery_params(load_config()).capacity_ah)

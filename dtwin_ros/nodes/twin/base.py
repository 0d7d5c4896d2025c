"""What every twin node shares: ROS parameters from the schema, per-topic input buffers keyed by
step, the lockstep start barrier, the missing-input watchdog, real-time ticking and the status
report on /diagnostics.

Lockstep: a node steps k only when every input it needs for k is buffered, then stamps its
outputs k. Real time: the process's Ticker (nodes/twin/realtime.py) calls realtime_step(k) when
step k is due; the node steps with the latest inputs (zero-order hold).

Start (lockstep): outputs matched, then the handshake of nodes/twin/handshake.py with every peer,
with up to startup_timeout_s of no progress (no new match, no new peer). Watchdog: a node that has
not taken a step that needed the running loop (its first step, or its second for nodes whose first
uses initial states only) waits up to startup_timeout_s for its inputs; after that, a gap of
input_timeout_s in its inputs stops it with an error naming the topic, step and producer, unless
the producer is still matched (alive: a busy machine), which is waited for up to
ALIVE_PRODUCER_FACTOR times longer.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.task import Future

from dtwin_ros.errors import DtwinError
from dtwin_ros.nodes.contract import (
    LATCHED_QOS,
    PRODUCER,
    ROLES,
    STREAM_QOS,
    Topic,
    raw_stamp_ns,
    required_readers,
    set_stamp,
    stamp_ns,
    status_text,
    step_ns,
)
from dtwin_ros.nodes.twin.handshake import Handshake, StartClock, start_gate
from dtwin_ros.nodes.twin.run_params import (
    check_unknown_overrides,
    declare_dynamic,
    declare_run_options,
    run_parameters,
)
from dtwin_ros.params import SCHEMA, SHARED, Spec, check_value

POLL_S = 0.02  # barrier / watchdog poll period, wall clock
# A missing input whose producer is still matched (alive, maybe starved of CPU) is waited for
# this many input timeouts; a producer that is gone fails the node after one.
ALIVE_PRODUCER_FACTOR = 12


@dataclass(frozen=True)
class RunOptions:
    """How a node takes part in a run (not physics: those are its ROS parameters)."""

    dt_s: float
    steps_per_rider: int
    n_steps: int = 0  # last step to run; 0 = until stopped
    realtime: bool = False
    present: tuple[str, ...] = ROLES  # roles in the run, in this process or another
    input_timeout_s: float = 5.0
    startup_timeout_s: float = 30.0  # barrier, and the wait for the inputs of the first step
    t0_ns: int = 0  # real time: steady-clock (CLOCK_MONOTONIC) time of step 0; 0 = at start
    peers: tuple[str, ...] = ()  # lockstep: roles that announce readiness (nodes/twin/handshake.py)


class Inbox:
    """Messages of one input topic keyed by step; counts duplicates and out-of-order stamps."""

    __slots__ = ('topic', 'msgs', 'newest', 'latest', 'fresh', 'duplicates', 'out_of_order',
                 'off_grid', 'keep_every', 'required', 'stamp_of', 'dt_ns', 'subscription')

    def __init__(self, topic: str, keep_every: int = 1, required: bool = True,
                 stamp_of: Callable[[Any], int] = lambda m: 0, dt_ns: int = 1) -> None:
        self.topic = topic
        self.stamp_of = stamp_of  # the message's stamp, ns
        self.dt_ns = dt_ns
        self.subscription: Any = None
        self.required = required  # real time: the node starts stepping once it has one
        self.msgs: dict[int, Any] = {}
        self.newest = -1  # newest step received
        self.latest: Any = None  # newest message (real-time zero-order hold)
        self.fresh = False  # a message arrived since the last take_latest()
        self.duplicates = 0
        self.out_of_order = 0
        self.off_grid = 0
        self.keep_every = keep_every  # keep only steps that are multiples (vehicle's 1 Hz needs)

    def put(self, k: int, msg: Any) -> bool:
        """Buffer `msg` as step k; False (and counted) when it is a duplicate or stale stamp."""
        if k % self.keep_every:
            return False
        if k in self.msgs or k == self.newest:
            self.duplicates += 1
            return False
        if k < self.newest:
            self.out_of_order += 1  # counted; still buffered under its own step, so used right
        else:
            self.newest = k
        self.msgs[k] = msg
        self.latest = msg
        self.fresh = True
        return True

    def put_local(self, msg: Any) -> None:
        """A message handed over in-process by the real-time ticker (nodes/twin/realtime.py)."""
        self.put(self.stamp_of(msg) // self.dt_ns, msg)

    def take_latest(self) -> Any:
        self.fresh = False
        self.msgs.clear()
        return self.latest


class Tap:
    """An output publisher that also hands each message to in-process readers (real time):
    callables taking the message, e.g. Inbox.put_local or a recorder callback.

    It writes to DDS only while DDS has a reader (another process, a dashboard, a bag
    recorder): `refresh()`, called by the node's poll timer (POLL_S), looks. A reader that
    joins gets the stream within one poll; in-process readers are fed either way. A DDS write
    with no reader still costs ~10 us, a tenth of the real-time step budget for eight topics.
    """

    __slots__ = ('pub', 'sinks', 'topic_name', 'dds_readers')

    def __init__(self, pub: Publisher) -> None:
        self.pub = pub
        self.sinks: list[Callable[[Any], None]] = []
        self.topic_name = pub.topic_name
        self.dds_readers = True  # until refresh() has looked

    def refresh(self) -> None:
        self.dds_readers = self.pub.get_subscription_count() > 0

    def publish(self, msg: Any) -> None:
        if self.dds_readers:
            self.pub.publish(msg)
        for sink in self.sinks:
            sink(msg)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.pub, name)


class RawPublisher:
    """Lockstep output of serialized messages: `publish` is rclpy's publish_raw itself. rclpy's
    Publisher.publish checks the message's type and enters the handle's context on every call,
    about as long as the DDS write of a small message; a node publishes only while its
    executor spins, before the handle is destroyed, so the guard has nothing to guard here."""

    __slots__ = ('pub', 'publish')

    def __init__(self, pub: Publisher) -> None:
        self.pub = pub
        self.publish = pub.handle.publish_raw

    def __getattr__(self, name: str) -> Any:
        return getattr(self.pub, name)


class TwinNode(Node):
    """Base of the four powertrain nodes. Subclasses set ROLE and implement build_model(),
    missing(k) (the input topic step k still waits for, or None), step(k) and, for nodes with an
    initial state, publish_initial()."""

    ROLE = ''
    EXECUTABLE = ''  # = ROLE: `ros2 run dtwin_ros ROLE` (nodes/run.py)
    RIDER_ONLY = False  # True for the vehicle: it steps at rider steps only
    STEPS_FROM_INITIAL_STATE = 0  # 1: step 1 needs only the others' initial states

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.EXECUTABLE = cls.ROLE

    # ---- as its own process: run_node's protocol (nodes/run.py, nodes/twin/runner.py) -------

    @classmethod
    def argument_parser(cls) -> Any:
        from dtwin_ros.nodes.twin.runner import build_parser
        return build_parser(cls.ROLE)

    @classmethod
    def from_arguments(cls, args: Any, ros_argv: list[str]) -> TwinNode:
        from dtwin_ros.nodes.twin.runner import from_arguments
        return from_arguments(cls, ros_argv)

    def spin_until_done(self, executor: Any) -> None:
        from dtwin_ros.nodes.twin.runner import spin_until_done
        spin_until_done(self, executor)

    def finish(self, interrupted: bool) -> tuple[int, str | None]:
        from dtwin_ros.nodes.twin.runner import finish
        return finish(self, interrupted)

    def __init__(self, values: dict[str, Any] | None, options: RunOptions | None, *,
                 context: Context | None = None, model: Any = None,
                 node_name: str | None = None,
                 resolve: Callable[[str, str], str] | None = None) -> None:
        """`options` None: a node started alone takes its run options from ROS parameters
        (nodes/twin/run_params.py) and reports any parameter it does not know. `resolve(key,
        value)` turns a map-file parameter's value into the file to read."""
        super().__init__(node_name or self.ROLE, context=context)
        self.specs: dict[str, Spec] = {**SHARED, **SCHEMA[self.ROLE]}
        self.values = self._declare(values or {}, resolve)
        self.run_extras: dict[str, Any] = {}  # role-specific run parameters (initial_v_p_v)
        if options is None:
            fields, self.run_extras = declare_run_options(self, self.ROLE, self.values)
            options = RunOptions(**fields)
            model = self.run_extras.pop('model', model)
            check_unknown_overrides(self, {*self.specs, *run_parameters(self.ROLE)})
        self.options = options
        self.dt_s = options.dt_s
        self.dt_ns = step_ns(options.dt_s)
        self.spr = options.steps_per_rider
        self.model = model if model is not None else self.build_model(self.values)
        if self.has_parameter('input_timeout_s'):
            self.input_timeout_s = float(self.get_parameter('input_timeout_s').value)
        else:
            self.input_timeout_s = float(self.declare_parameter(
                'input_timeout_s', float(options.input_timeout_s),
                ParameterDescriptor(description='wall-clock wait for a missing input, s')).value)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.inboxes: list[Inbox] = []
        self._outputs: list[tuple[Tap, int]] = []
        self.connected = False
        self.next_step = 1
        self.steps = 0
        self.overruns = 0
        self.finished = False
        self.error: str | None = None
        self.failed_at_s = 0.0
        self.done = Future()  # completes when the node finishes or fails
        self._last_progress_s = time.monotonic()
        self._status_pub = self.create_publisher(DiagnosticArray, Topic.STATUS, LATCHED_QOS)
        self._status_msg = DiagnosticArray()
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._poll_timer = self.create_timer(POLL_S, self._poll, clock=self.steady)
        self.handshake: Handshake | None = None  # lockstep with peers: created in _poll
        self._start_clock: StartClock | None = None
        self._slow_warned = False

    @property
    def model(self) -> Any:
        """The component's parameter tuple; `model_args` is it as a plain tuple, what the
        models/node_kernels.py step functions take."""
        return self._model

    @model.setter
    def model(self, model: Any) -> None:
        self._model = model
        self.model_args = tuple(model) if isinstance(model, tuple) else model

    # ---- parameters -------------------------------------------------------------------------

    def _declare(self, values: dict[str, Any],
                 resolve: Callable[[str, str], str] | None) -> dict[str, Any]:
        """Declare the schema's parameters (defaults `values`; -p and parameter files override
        them) with dynamic typing, so `-p capacity_ah:=30` is accepted and checked here."""
        declared = {}
        for key, spec in self.specs.items():
            if key not in values:
                raise DtwinError(f'{self.get_name()}: parameter {key} has no value')
            value = declare_dynamic(self, key, values[key], spec.doc)
            value = check_value(f'{self.get_name()}.{key}', spec, value)
            if resolve is not None and spec.check == 'file':
                value = resolve(key, value)
            declared[key] = value
        return declared

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        values = dict(self.values)
        try:
            for p in params:
                if p.name == 'input_timeout_s':
                    check_value(f'{self.get_name()}.input_timeout_s',
                                Spec(float, 'positive', ''), p.value)
                    continue
                if p.name not in self.specs:
                    continue  # rclpy's own (use_sim_time ...)
                values[p.name] = check_value(f'{self.get_name()}.{p.name}', self.specs[p.name],
                                             p.value)
            model = self.build_model(values) if values != self.values else self.model
        except DtwinError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        for p in params:
            if p.name == 'input_timeout_s':
                self.input_timeout_s = float(p.value)
        self.values = values
        self.model = model  # takes effect from the next step
        return SetParametersResult(successful=True)

    # ---- wiring -----------------------------------------------------------------------------

    def add_input(self, topic: str, msg_type: type, keep_every: int = 1,
                  required: bool = True, raw: bool = True) -> Inbox:
        """Subscribe to `topic`; fast topics arrive as serialized bytes (nodes/wire.py)."""
        dt_ns = self.dt_ns
        stamp_of = raw_stamp_ns if raw else (lambda m: stamp_ns(m.header.stamp))
        inbox = Inbox(topic, 1 if self.options.realtime else keep_every, required, stamp_of,
                      dt_ns)
        self.inboxes.append(inbox)
        if self.options.realtime:  # any stamp will do: the latest message is used
            def on_msg(msg: Any) -> None:
                inbox.put(stamp_of(msg) // dt_ns, msg)
        else:
            def on_msg(msg: Any) -> None:
                t_ns = stamp_of(msg)
                if t_ns % dt_ns:
                    inbox.off_grid += 1
                elif inbox.put(t_ns // dt_ns, msg):
                    self._advance()

        inbox.subscription = self.create_subscription(msg_type, topic, on_msg, STREAM_QOS,
                                                      raw=raw)
        return inbox

    def add_output(self, topic: str, msg_type: type, raw: bool = False) -> Any:
        """A publisher of `topic`; raw: it publishes serialized bytes only (nodes/wire.py)."""
        tap = Tap(self.create_publisher(msg_type, topic, STREAM_QOS))
        self._outputs.append((tap, required_readers(topic, self.options.present,
                                                              self.options.realtime)))
        if self.options.realtime:
            return tap
        return RawPublisher(tap.pub) if raw else tap.pub  # lockstep: no in-process hand-over

    def hand_over(self, topic: str, sink: Callable[[Any], None]) -> None:
        """Real time: deliver `topic` to `sink` in-process; that reader leaves the barrier."""
        for i, (tap, need) in enumerate(self._outputs):
            if tap.topic_name == topic:
                tap.sinks.append(sink)
                self._outputs[i] = (tap, need - 1)
                return
        raise KeyError(topic)

    def local_input(self, inbox: Inbox) -> None:
        """Real time: `inbox` is fed in-process by the ticker; drop its DDS subscription."""
        if inbox.subscription is not None:
            self.destroy_subscription(inbox.subscription)
            inbox.subscription = None

    def stamp(self, msg: Any, k: int) -> Any:
        set_stamp(msg.header.stamp, k * self.dt_ns)
        return msg

    def t_ns(self, k: int) -> int:
        return k * self.dt_ns

    # ---- stepping ---------------------------------------------------------------------------

    def step_due(self, k: int) -> bool:
        return not self.RIDER_ONLY or (k - 1) % self.spr == 0

    def _advance(self) -> None:
        if not self.connected or self.finished or self.error:
            return
        n = self.options.n_steps
        while not self.finished:
            k = self.next_step
            if self.step_due(k):
                if self.missing(k) is not None:
                    return
                self.step(k)
                self.steps += 1
            self.next_step = k + (self.spr if self.RIDER_ONLY else 1)
            self._last_progress_s = time.monotonic()
            if n and self.next_step > n:
                self._finish()

    def realtime_step(self, k: int, overrun: bool) -> bool:
        """Real time: step k now with the latest inputs; False when not due or not started."""
        if self.finished or self.error or not self.connected or not self.step_due(k):
            return False
        if any(box.latest is None for box in self.inboxes if box.required) \
                or not self.ready_realtime():
            return False  # not started: some input has never arrived
        self.step(k)
        self.steps += 1
        if overrun:
            self.overruns += 1
        self.next_step = k + 1
        self._last_progress_s = time.monotonic()
        return True

    def finish_realtime(self) -> None:
        if not self.finished and not self.error:
            self._finish()

    def take(self, inbox: Inbox, k: int) -> Any:
        """The input for step k: exactly stamped k (lockstep) or the latest (real time)."""
        if self.options.realtime:
            return inbox.take_latest()
        return inbox.msgs.pop(k)

    def _finish(self) -> None:
        self.finished = True
        self.publish_status()
        self.done.set_result(True)

    def fail(self, message: str) -> None:
        if self.error is None:
            self.error = message
            self.failed_at_s = time.monotonic()
            self.get_logger().error(message)
            self.publish_status()
            if not self.done.done():
                self.done.set_result(False)

    def _poll(self) -> None:
        if self.finished or self.error:
            return
        now_s = time.monotonic()
        if not self.connected:
            self._poll_start(now_s)
            return
        if self.options.realtime:
            for tap, _ in self._outputs:
                tap.refresh()
        running = self.steps > self.STEPS_FROM_INITIAL_STATE  # the loop is known to run
        timeout_s = self.input_timeout_s if running else self.options.startup_timeout_s
        if now_s - self._last_progress_s > timeout_s:
            k = self.next_step
            topic = self.missing(k) if not self.options.realtime else None
            if topic is None and self.options.realtime:
                topic = next((b.topic for b in self.inboxes if b.latest is None), 'timer')
            alive = self._producer_alive(topic)
            if alive and now_s - self._last_progress_s <= ALIVE_PRODUCER_FACTOR * timeout_s:
                if not self._slow_warned:  # a busy machine: slower, not dead
                    self._slow_warned = True
                    self.get_logger().warning(
                        f'{self.get_name()}: {topic} for step {k} late by {timeout_s:g} s; its '
                        f'producer is still there, waiting up to {ALIVE_PRODUCER_FACTOR}x')
                return
            producer = PRODUCER.get(topic or '')
            limit_s = ALIVE_PRODUCER_FACTOR * timeout_s if alive else timeout_s
            heard = self._heard(topic)
            topic = self._resolved(topic)  # the name on the wire, after -r remaps
            gone = '' if alive else (', no longer there' if heard else
                                     f'; nobody publishes {topic}: start the {producer} role')
            self.fail(f'{self.get_name()}: no {topic} message for step {k} (t = '
                      f'{k * self.dt_s:.3f} s) within {limit_s:g} s'
                      + (f' (published by {producer}{gone})' if producer else ''))

    def _resolved(self, topic: str | None) -> str | None:
        for box in self.inboxes:
            if box.topic == topic and box.subscription is not None:
                return box.subscription.topic_name
        return topic

    def _heard(self, topic: str | None) -> bool:
        """Whether any message ever arrived on `topic`."""
        return any(box.latest is not None for box in self.inboxes if box.topic == topic)

    def _producer_alive(self, topic: str | None) -> bool:
        for box in self.inboxes:
            if box.topic == topic and box.subscription is not None:
                return box.subscription.get_publisher_count() > 0
        return False

    def _poll_start(self, now_s: float) -> None:
        """Before step 0: outputs matched (barrier), then the handshake with the peers; each
        may take up to startup_timeout_s without progress (StartClock)."""
        if self.options.peers and not self.options.realtime and self.handshake is None:
            self.handshake = Handshake(self, self.ROLE, self.options.present, self.options.peers)
        if self._start_clock is None:
            self._start_clock = StartClock(self, self._last_progress_s)
        idle_s = self._start_clock.idle_s(now_s, self.handshake)
        opened, error = start_gate(self, self._outputs, self.handshake, idle_s,
                                   self.options.startup_timeout_s)
        if error:
            self.fail(error)
        if not opened:
            return
        self.connected = True
        self._last_progress_s = now_s
        self.publish_initial()
        if not self.options.realtime:
            self._advance()

    def output_publishers(self) -> list[Publisher]:
        return [tap.pub for tap, _ in self._outputs]

    def status_publisher(self) -> Publisher:
        return self._status_pub

    # ---- report -----------------------------------------------------------------------------

    def counters(self) -> dict[str, int]:
        return {
            'steps': self.steps,
            'duplicates': sum(b.duplicates for b in self.inboxes),
            'out_of_order': sum(b.out_of_order for b in self.inboxes),
            'off_grid': sum(b.off_grid for b in self.inboxes),
            'overruns': self.overruns,
        }

    def publish_status(self) -> None:
        status = DiagnosticStatus()
        status.name = self.get_name()
        status.hardware_id = 'dtwin_ros'
        counts = self.counters()
        if self.error:
            status.level = DiagnosticStatus.ERROR
            status.message = self.error
        else:
            bad = counts['duplicates'] + counts['out_of_order'] + counts['off_grid']
            status.level = DiagnosticStatus.WARN if bad else DiagnosticStatus.OK
            status.message = 'finished' if self.finished else 'running'
        status.values = [KeyValue(key=k, value=str(v)) for k, v in counts.items()]
        status.values.append(KeyValue(key='finished', value=str(self.finished)))
        if self.error:  # wall clock, so the first failure can be told across processes
            status.values.append(KeyValue(key='failed_at_unix_s',
                                          value=repr(time.time() - time.monotonic()
                                                     + self.failed_at_s)))
        self._status_msg.status = [status]
        set_stamp(self._status_msg.header.stamp, (self.next_step - 1) * self.dt_ns)
        self._status_pub.publish(self._status_msg)
        if counts['duplicates'] or counts['out_of_order'] or counts['off_grid']:
            self.get_logger().warning(f'{self.get_name()}: {status_text(counts)}')

    # ---- subclass interface -----------------------------------------------------------------

    def build_model(self, values: dict[str, Any]) -> Any:
        raise NotImplementedError

    def missing(self, k: int) -> str | None:
        raise NotImplementedError

    def step(self, k: int) -> None:
        raise NotImplementedError

    def publish_initial(self) -> None:
        """Publish the state of step 0 (nodes that have one)."""

    def ready_realtime(self) -> bool:
        """Real time: whether the node can take its first step (beyond one of each input)."""
        return True


"""Composed engine: every node in one process, one EventsExecutor, the same topics as the
distributed graph. Lockstep by default (outputs identical to the fused engine, bit for bit);
`realtime=True` steps the nodes on wall-clock timers instead.

`external` leaves nodes out: another process (a real BMS, a test double) publishes their topics.
"""

from __future__ import annotations

import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from typing import Any

import numpy as np
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.task import Future

from dtwin_ros.engines.departure import wait_for_departures
from dtwin_ros.engines.graph import (
    GraphRunResult,
    GraphSpec,
    RunAbortedError,
    check_roles,
    external_params_file,
    prepare,
    silent_external,
)
from dtwin_ros.engines.request import RunRequest
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.run import DriveInputs
from dtwin_ros.nodes.harness.recorder import Recorder
from dtwin_ros.nodes.harness.source import DriveSource
from dtwin_ros.nodes.harness.status import StatusListener
from dtwin_ros.nodes.twin.base import ALIVE_PRODUCER_FACTOR, TwinNode
from dtwin_ros.nodes.twin.battery import BatteryNode
from dtwin_ros.nodes.twin.controller import ControllerNode
from dtwin_ros.nodes.twin.handshake import Handshake, StartClock
from dtwin_ros.nodes.twin.motor import MotorNode
from dtwin_ros.nodes.twin.realtime import Ticker, frozen_gc
from dtwin_ros.nodes.twin.vehicle import VehicleNode
from dtwin_ros.nodes.twin.warmup import compile_kernels
from dtwin_ros.params import TwinConfig, TwinModels
from dtwin_ros.rosenv import apply_ros_env_defaults

NODE_CLASSES: dict[str, type[TwinNode]] = {
    'battery': BatteryNode, 'controller': ControllerNode, 'motor': MotorNode,
    'vehicle': VehicleNode,
}
SPIN_SLICE_S = 0.1  # how often the engine checks for errors and progress
SETTLE_S = 5.0  # at most this long for late reports after the recorder is complete
REALTIME_LEAD_S = 0.5  # real time: step 0 this long after the start (nodes connect meanwhile)


def make_node(role: str, spec: GraphSpec, context: Context) -> TwinNode:
    extra: dict[str, Any] = {}
    if role == 'battery':
        extra['initial_v_p_v'] = spec.initial_v_p_v
    elif role == 'motor':
        extra['initial_speed_rad_s'] = spec.initial_speed_rad_s
    return NODE_CLASSES[role](spec.values[role], spec.options, context=context,
                              model=spec.model(role), **extra)


NodeFactory = Callable[[GraphSpec, Context], Node]
Progress = Callable[[int, int], None]  # (steps done, steps in the run)
Live = Callable[[np.ndarray, int], None]  # (recorder channels, complete columns)


def stall_limit_s(spec: GraphSpec) -> float:
    """No recorder progress for this long aborts the run: longer than any node's own wait for
    an input whose producer is alive (so a node names the cause first; a busy machine makes the
    run slower, not dead), and the startup wait before the first step."""
    o = spec.options
    return ALIVE_PRODUCER_FACTOR * o.input_timeout_s + 5.0


def run_graph_in_process(spec: GraphSpec, drive: DriveInputs, roles: tuple[str, ...],
                         context: Context, engine: str,
                         poll: Any = None, run_timeout_s: float | None = None,
                         source_factory: NodeFactory | None = None,
                         extra_nodes: tuple[NodeFactory, ...] = (),
                         progress: Progress | None = None,
                         settle: Callable[[], bool] | None = None,
                         stall_timeout_s: float | None = None,
                         live: Live | None = None,
                         external: tuple[str, ...] = (),
                         departing: tuple[str, ...] | None = None) -> GraphRunResult:
    """Spin the given nodes plus a drive source and a recorder until the recorder is complete.

    `poll(partial)` (called every SPIN_SLICE_S) may raise to abort, e.g. when a child process
    died. `source_factory` replaces the DriveSource (e.g. a trip player that also publishes the
    measured telemetry); `extra_nodes` are spun alongside (e.g. a validator, a dashboard).
    `progress(done, total)` and `live(channels, complete_columns)` (e.g. a dashboard) are called
    every slice (SPIN_SLICE_S of wall time; see _lockstep_slices and Ticker.spin). After the
    recorder is complete, spinning goes on until `settle()` is true (at most SETTLE_S), so late
    /diagnostics reports arrive.
    The run aborts when the recorder makes no progress for `stall_timeout_s` (default
    stall_limit_s; the startup timeout is added before the first step) and, only if given,
    after `run_timeout_s` in total. Ctrl-C raises KeyboardInterrupt with `.partial`. When it
    aborts while a topic of an `external` role has no publisher, the error names that topic
    and what to start (graph.silent_external). Before its nodes are destroyed, external nodes
    that finished leave the graph first (engines/departure.py), as do the `departing` roles
    (default: the external ones; the distributed engine's children too).
    """
    models = spec.built_models()
    nodes = [make_node(role, spec, context) for role in roles]
    if source_factory is None:
        source = DriveSource(drive.throttle, drive.brake, drive.grade_rad, drive.headwind_mps,
                             spec.options, context=context)
    else:
        source = source_factory(spec, context)
    extras = [factory(spec, context) for factory in extra_nodes]
    recorder = Recorder(models.motor, models.vehicle, spec.options,
                        record_every=spec.record_every, context=context)
    listener = StatusListener(context=context)
    o = spec.options
    recorder_ready = Handshake(recorder, 'recorder', o.present, o.peers) \
        if o.peers and not o.realtime else None
    recorder_clock = StartClock(recorder, time.monotonic())
    executor = EventsExecutor(context=context)
    for node in (*nodes, source, recorder, listener, *extras):
        executor.add_node(node)
    ticker = Ticker(nodes, recorder) if spec.options.realtime and nodes else None
    if spec.options.realtime and spec.options.t0_ns:
        recorder.start_clock_at_s(spec.options.t0_ns * 1e-9)
    stall_s = stall_limit_s(spec) if stall_timeout_s is None else float(stall_timeout_s)
    started_s = time.monotonic()
    seen_step, seen_s = -1, started_s
    total = spec.options.n_steps

    def partial() -> GraphRunResult:
        return _result(recorder, nodes, engine, listener, ticker, partial=True)

    def explained(message: str) -> str:  # a silent external role is the cause to name first
        silent = silent_external(recorder, external, spec.params_file)
        return message if silent is None else f'{message}; the cause: {silent}'

    cleanup = ExitStack()
    if ticker is not None:  # real time: the ticker spins until the slice's end
        def spin_slice() -> None:
            ticker.spin(executor, SPIN_SLICE_S)
    else:
        spin_slice = _lockstep_slices(executor, recorder, cleanup)
    try:
        if ticker is not None:
            cleanup.enter_context(frozen_gc())
        interrupted = cleanup.enter_context(ctrl_c_flag())
        while not recorder.finished:
            try:
                spin_slice()
            except RunAbortedError:
                raise
            except DtwinError as exc:  # raised in a callback: bad message on a topic
                raise RunAbortedError(str(exc), partial()) from None
            if interrupted.is_set():
                raise KeyboardInterrupt
            failed = [n for n in (*nodes, source) if n.error]
            if failed:  # the first to fail is the cause; the others starve after it
                first = min(failed, key=lambda n: n.failed_at_s)
                raise RunAbortedError(explained(first.error), partial())
            if poll is not None:
                try:
                    poll(partial, listener)
                except RunAbortedError as exc:
                    exc.args = (explained(str(exc)),)
                    raise
            now_s = time.monotonic()
            if recorder_ready is not None:  # the recorder's part of the start handshake
                if recorder_clock.idle_s(now_s, recorder_ready) == 0.0:
                    seen_s = now_s  # progress towards the start
                if recorder_ready.poll():
                    recorder_ready = None
            step = recorder.progress()
            if live is not None:
                live(recorder.out, max(step, 0) // recorder.every + 1)
            if step != seen_step:
                seen_step, seen_s = step, now_s
                if progress is not None:
                    progress(max(step, 0), total)
            limit_s = stall_s + (spec.options.startup_timeout_s if step < 1 else 0.0)
            if now_s - seen_s > limit_s:
                silent = silent_external(recorder, external, spec.params_file)
                cause = f': {silent}' if silent else f'; {_waiting(listener)}'
                raise RunAbortedError(f'{engine}: no progress for {limit_s:g} s (recorder at '
                                      f'step {step}){cause}', partial())
            if run_timeout_s is not None and now_s - started_s > run_timeout_s:
                raise RunAbortedError(f'{engine}: run not finished after {run_timeout_s:g} s '
                                      f'(recorder at step {step})', partial())
        if settle is not None:
            deadline = time.monotonic() + SETTLE_S
            while not settle() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=SPIN_SLICE_S)
            executor.spin_once(timeout_sec=0.0)
        wait_for_departures(executor, recorder, listener,
                            external if departing is None else departing, SPIN_SLICE_S)
        return _result(recorder, nodes, engine, listener, ticker)
    except KeyboardInterrupt as exc:
        exc.partial = partial()  # type: ignore[attr-defined]  # scored by replay/pipeline.py
        raise
    finally:
        cleanup.close()
        executor.shutdown()
        for node in (*nodes, source, recorder, listener, *extras):
            node.destroy_node()


def _lockstep_slices(executor: EventsExecutor, recorder: Recorder,
                     cleanup: ExitStack) -> Callable[[], None]:
    """spin_slice() for lockstep: spin until a steady timer (or the recorder's completion) ends
    the slice; spin_until_future_complete's own timeout does not return while messages keep
    arriving. The timer is cancelled when `cleanup` closes."""
    slice_end: list[Future] = [Future()]

    def end_slice() -> None:
        if not slice_end[0].done():
            slice_end[0].set_result(True)

    timer = recorder.create_timer(SPIN_SLICE_S, end_slice,
                                  clock=Clock(clock_type=ClockType.STEADY_TIME))
    cleanup.callback(timer.cancel)
    recorder.done.add_done_callback(lambda _: end_slice())

    def spin_slice() -> None:
        slice_end[0] = Future()
        executor.spin_until_future_complete(slice_end[0], timeout_sec=2 * SPIN_SLICE_S)
    return spin_slice


@contextmanager
def ctrl_c_flag() -> Iterator[threading.Event]:
    """Ctrl-C (SIGINT) sets the returned flag; the spin loop raises KeyboardInterrupt between
    slices. Raised where the signal lands, it could land inside a callback that the executor's
    C++ called, and a distributed launcher was seen to lose it there and run on. Off the main
    thread (no signals there) the flag is never set."""
    flag = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    previous = signal.signal(signal.SIGINT, lambda *_: flag.set())
    try:
        yield flag
    finally:  # None: the previous handler was not set from Python
        signal.signal(signal.SIGINT, signal.default_int_handler if previous is None else previous)


def _waiting(listener: StatusListener) -> str:
    """What the other nodes reported last (for a stalled run)."""
    if not listener.latest:
        return 'no node has reported on /diagnostics'
    return '; '.join(f'{name}: {s.message}' for name, s in sorted(listener.latest.items()))


def _result(recorder: Recorder, nodes: list[TwinNode], engine: str, listener: StatusListener,
            ticker: Ticker | None, partial: bool = False) -> GraphRunResult:
    counters: dict[str, dict[str, Any]] = {
        name: s.counters() for name, s in listener.latest.items()}  # other processes' nodes
    counters.update({n.get_name(): n.counters() for n in nodes})
    counters[recorder.get_name()] = recorder.counters()
    if ticker is not None:
        counters['ticker'] = ticker.counters()
    channels = recorder.channels(partial=partial)
    steps = recorder.options.n_steps if not partial else int(max(0, channels.shape[1] - 1)
                                                             * recorder.every)
    return GraphRunResult(channels, recorder.energy_j(), steps, recorder.wall_s(), engine,
                          nodes=counters)


def _external_failure(partial: Callable[[], GraphRunResult], listener: StatusListener) -> None:
    """An external node (a CAN bridge, another process) reporting an error on /diagnostics
    stops the run with its message (e.g. the bridge's watchdog naming a frame and signals)."""
    first = listener.first_failure()
    if first is not None:
        raise RunAbortedError(first.message, partial())


class ComposedEngine:
    name = 'composed'
    graph = True

    def run(self, request: RunRequest) -> GraphRunResult:
        """Run the node graph in this process; returns the same channels as the fused engine.

        wall_s counts from the first recorded message (the graph connected) to the last; in real
        time from step 0's wall-clock time; compile_s is the kernels' compile (or cache load)
        before it. Raises RunAbortedError (a DtwinError, with `.partial`) when a node fails or
        the run stalls.
        """
        apply_ros_env_defaults()
        check_roles(request.external, 'external')
        spec = prepare(request)
        compile_s = compile_kernels(spec.built_models())
        if request.realtime:
            spec.start_at(time.monotonic_ns() + int(REALTIME_LEAD_S * 1e9))
        roles = tuple(r for r in NODE_CLASSES if r not in request.external)
        params_file = external_params_file(spec, request.external, request.log_dir)
        temporary = params_file.parent if params_file is not None and request.log_dir is None \
            and not request.keep_temp else None
        context = Context()
        rclpy.init(context=context, domain_id=request.domain_id)
        try:
            result = run_graph_in_process(spec, request.drive, roles, context, 'composed',
                                          poll=_external_failure if request.external else None,
                                          run_timeout_s=request.run_timeout_s,
                                          source_factory=request.source_factory,
                                          extra_nodes=request.extra_nodes,
                                          progress=request.progress,
                                          stall_timeout_s=request.stall_timeout_s,
                                          live=request.live, external=request.external)
        finally:
            rclpy.shutdown(context=context)
            if temporary is not None:
                shutil.rmtree(temporary, ignore_errors=True)
        result.compile_s = compile_s
        return result


COMPOSED = ComposedEngine()


def run_composed(models_or_config: TwinModels | TwinConfig | None, drive: DriveInputs,
                 dt_s: float, steps_per_rider: int, duration_s: float | None = None,
                 record_every: int = 1, **options: Any) -> GraphRunResult:
    """COMPOSED.run(RunRequest(...)); `options` are RunRequest fields (realtime, external, ...)."""
    return COMPOSED.run(RunRequest(models_or_config, drive, dt_s, steps_per_rider, duration_s,
                                   record_every, **options))

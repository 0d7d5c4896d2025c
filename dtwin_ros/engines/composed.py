"""Composed engine: every node in one process, one EventsExecutor, the same topics as the
distributed graph. Lockstep by default (outputs identical to the fused engine, bit for bit);
`realtime=True` steps the nodes on wall-clock timers instead.

`external` leaves nodes out: another process (a real BMS, a test double) publishes their topics.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from dtwin_ros.engines.drive import DriveInputs
from dtwin_ros.engines.graph import GraphRunResult, GraphSpec, RunAbortedError, check_roles, prepare
from dtwin_ros.errors import DtwinError
from dtwin_ros.nodes.base import TwinNode
from dtwin_ros.nodes.battery import BatteryNode
from dtwin_ros.nodes.controller import ControllerNode
from dtwin_ros.nodes.motor import MotorNode
from dtwin_ros.nodes.recorder import Recorder
from dtwin_ros.nodes.source import DriveSource
from dtwin_ros.nodes.vehicle import VehicleNode
from dtwin_ros.params import TwinConfig, TwinModels
from dtwin_ros.rosenv import apply_ros_env_defaults

NODE_CLASSES: dict[str, type[TwinNode]] = {
    'battery': BatteryNode, 'controller': ControllerNode, 'motor': MotorNode,
    'vehicle': VehicleNode,
}
SPIN_SLICE_S = 0.1  # how often the engine checks for errors and the deadline


def make_node(role: str, spec: GraphSpec, context: Context) -> TwinNode:
    extra: dict[str, Any] = {}
    if role == 'battery':
        extra['initial_v_p_v'] = spec.initial_v_p_v
    elif role == 'motor':
        extra['initial_speed_rad_s'] = spec.initial_speed_rad_s
    return NODE_CLASSES[role](spec.values[role], spec.options, context=context,
                              model=spec.model(role), **extra)


NodeFactory = Callable[[GraphSpec, Context], Node]


def run_graph_in_process(spec: GraphSpec, drive: DriveInputs, roles: tuple[str, ...],
                         context: Context, engine: str,
                         poll: Any = None, run_timeout_s: float | None = None,
                         source_factory: NodeFactory | None = None,
                         extra_nodes: tuple[NodeFactory, ...] = ()) -> GraphRunResult:
    """Spin the given nodes plus a drive source and a recorder until the recorder is complete.

    `poll()` (called every SPIN_SLICE_S) may raise to abort, e.g. when a child process died.
    `source_factory` replaces the DriveSource (e.g. a trip player that also publishes the measured
    telemetry); `extra_nodes` are spun alongside (e.g. a validator, a dashboard).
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
    executor = EventsExecutor(context=context)
    for node in (*nodes, source, recorder, *extras):
        executor.add_node(node)
    if run_timeout_s is None:
        sim_s = spec.options.n_steps * spec.options.dt_s
        run_timeout_s = 60.0 + (2.0 * sim_s if spec.options.realtime else 0.0)
    deadline = time.monotonic() + run_timeout_s

    def partial() -> GraphRunResult:
        return _result(recorder, nodes, engine, partial=True)

    try:
        while not recorder.finished:
            try:
                executor.spin_until_future_complete(recorder.done, timeout_sec=SPIN_SLICE_S)
            except RunAbortedError:
                raise
            except DtwinError as exc:  # raised in a callback: bad message on a topic
                raise RunAbortedError(str(exc), partial()) from None
            failed = [n for n in (*nodes, source) if n.error]
            if failed:  # the first to fail is the cause; the others starve after it
                first = min(failed, key=lambda n: n.failed_at_s)
                raise RunAbortedError(first.error, partial())
            if poll is not None:
                poll(partial)
            if time.monotonic() > deadline:
                raise RunAbortedError(f'{engine}: run not finished after {run_timeout_s:g} s '
                                 f'(recorder at step {recorder.progress()})', partial())
        return _result(recorder, nodes, engine)
    finally:
        executor.shutdown()
        for node in (*nodes, source, recorder, *extras):
            node.destroy_node()


def _result(recorder: Recorder, nodes: list[TwinNode], engine: str,
            partial: bool = False) -> GraphRunResult:
    counters = {n.get_name(): n.counters() for n in nodes}
    counters[recorder.get_name()] = recorder.counters()
    channels = recorder.channels(partial=partial)
    steps = recorder.options.n_steps if not partial else int(max(0, channels.shape[1] - 1)
                                                             * recorder.every)
    return GraphRunResult(channels, recorder.energy_j(), steps, recorder.wall_s(), engine,
                          nodes=counters)


def run_composed(models_or_config: TwinModels | TwinConfig | None, drive: DriveInputs,
                 dt_s: float, steps_per_rider: int, duration_s: float | None = None,
                 record_every: int = 1, *, realtime: bool = False,
                 external: tuple[str, ...] = (), input_timeout_s: float = 5.0,
                 domain_id: int | None = None,
                 run_timeout_s: float | None = None,
                 source_factory: NodeFactory | None = None,
                 extra_nodes: tuple[NodeFactory, ...] = ()) -> GraphRunResult:
    """Run the node graph in this process; returns the same channels as run_fused.

    wall_s counts from the first recorded message (the graph connected) to the last.
    Raises RunAbortedError (a DtwinError, with `.partial`) when a node fails or the run stalls.
    """
    apply_ros_env_defaults()
    check_roles(external, 'external')
    spec = prepare(models_or_config, drive, dt_s, steps_per_rider, duration_s, record_every,
                   realtime=realtime, input_timeout_s=input_timeout_s)
    roles = tuple(r for r in NODE_CLASSES if r not in external)
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        return run_graph_in_process(spec, drive, roles, context, 'composed',
                                    run_timeout_s=run_timeout_s, source_factory=source_factory,
                                    extra_nodes=extra_nodes)
    finally:
        rclpy.shutdown(context=context)

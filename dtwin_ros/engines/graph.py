"""What the node-graph engines (composed, distributed) share: turning a RunRequest
(engines/request.py) into the nodes' parameter values and run options, with the same duration
rule and initial state as the fused engine."""

from __future__ import annotations

import sys
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from dtwin_ros.engines.request import RunRequest
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.run import RunResult
from dtwin_ros.nodes.contract import NODE_ROLES, PRODUCER, READERS, ROLES
from dtwin_ros.nodes.twin.base import RunOptions
from dtwin_ros.nodes.twin.runner import node_values
from dtwin_ros.params import DEFAULT_CONFIG, TwinConfig, TwinModels, build_models, load_config


@dataclass
class GraphRunResult(RunResult):
    """RunResult plus each node's counters (steps, duplicates, out_of_order, off_grid, overruns)."""

    nodes: dict[str, dict[str, Any]] = field(default_factory=dict)

    def report(self) -> str:
        lines = [f'{name}: ' + ' '.join(f'{k}={v}' for k, v in c.items())
                 for name, c in self.nodes.items()]
        return '\n'.join(lines)


class RunAbortedError(DtwinError):
    """The graph stopped before the end; `partial` holds what was recorded so far."""

    def __init__(self, message: str, partial: RunResult | None = None) -> None:
        super().__init__(message)
        self.partial = partial


@dataclass
class GraphSpec:
    config: TwinConfig  # gives the nodes' ROS parameters
    models: TwinModels | None  # prebuilt model parameters (when the caller passed models)
    values: dict[str, dict[str, Any]]  # role -> parameter values (absolute map paths)
    options: RunOptions
    initial_v_p_v: float
    initial_speed_rad_s: float
    record_every: int
    params_file: Path | None = None  # the run's parameter file, when one was written

    def model(self, role: str) -> Any:
        return None if self.models is None else getattr(self.models, role)

    def start_at(self, t0_ns: int) -> None:
        """Real time: step 0 at this steady-clock (CLOCK_MONOTONIC) time, for every node."""
        self.options = replace(self.options, t0_ns=int(t0_ns))

    def built_models(self) -> TwinModels:
        return self.models if self.models is not None else build_models(self.config)


def prepare(request: RunRequest, present: tuple[str, ...] = ROLES) -> GraphSpec:
    """The nodes' parameter values and run options for `request` (its duration rule and initial
    conditions are the fused engine's: engines/request.py)."""
    drive, dt_s, steps_per_rider = request.drive, request.dt_s, request.steps_per_rider
    n_steps = request.n_steps()
    if getattr(drive, 'target_speed_mps', None) is not None:
        raise DtwinError(f'{drive.name}: target-speed rides (rider model in the loop) run in the '
                         'fused engine only')
    models = request.models if isinstance(request.models, TwinModels) else request.prebuilt
    if isinstance(request.models, TwinConfig):
        config = request.models
    else:
        config = load_config(DEFAULT_CONFIG)
    fast_rate_hz = 1.0 / dt_s
    if 1.0 / fast_rate_hz != dt_s:
        raise DtwinError(f'time step {dt_s!r} s has no exact rate in Hz')
    config = config.with_overrides({
        '*': {'fast_rate_hz': fast_rate_hz, 'rider_rate_hz': fast_rate_hz / steps_per_rider},
        'battery': {'initial_soc': float(drive.initial_soc)},
    })
    built = models if models is not None else build_models(config)
    if built.controller.current_loop_steps != 1:
        raise DtwinError('controller.current_loop_hz above fast_rate_hz runs in the fused engine '
                         'only (the node graph steps the current loop at the topic rate)')
    omega0 = request.initial_speed_rad_s(built)
    # lockstep: every role of the run in the start handshake but those another program provides
    peers = () if request.realtime else tuple(r for r in present if r not in request.external)
    options = RunOptions(float(dt_s), int(steps_per_rider), n_steps, request.realtime,
                         tuple(present), float(request.input_timeout_s),
                         float(request.startup_timeout_s), peers=peers)
    values = {role: node_values(config, role) for role in NODE_ROLES}
    return GraphSpec(config, models, values, options, float(drive.initial_v_p_v), float(omega0),
                     int(request.record_every))


def check_roles(names: tuple[str, ...], what: str) -> tuple[str, ...]:
    for name in names:
        if name not in NODE_ROLES:
            raise DtwinError(f'{what}: unknown node {name!r} (expected one of '
                             + ', '.join(NODE_ROLES) + ')')
    return tuple(names)


def role_params(spec: GraphSpec, role: str) -> dict[str, Any]:
    """One role's ROS parameters for this run, its run options included
    (nodes/twin/run_params.py): all a node started with `--params-file` needs to take part in
    the lockstep run bit for bit (real time: it steps on its own clock, t0_ns unset)."""
    o = spec.options
    values = {**spec.values[role], 'n_steps': o.n_steps, 'present': ','.join(o.present),
              'input_timeout_s': o.input_timeout_s, 'startup_timeout_s': o.startup_timeout_s}
    if o.peers:  # lockstep: the start handshake (an external role is not waited for)
        values['peers'] = ','.join(o.peers)
    if o.realtime:
        values['realtime'] = True
    if role == 'battery':
        values['initial_v_p_v'] = spec.initial_v_p_v
    if role == 'motor':
        values['initial_speed_rad_s'] = spec.initial_speed_rad_s
    return values


def write_params_file(spec: GraphSpec, path: Path) -> Path:
    """The run's ROS 2 parameter file: one block per node role (role_params)."""
    blocks = {role: {'ros__parameters': role_params(spec, role)} for role in NODE_ROLES}
    path.write_text(yaml.safe_dump(blocks, sort_keys=False))
    return path


def external_params_file(spec: GraphSpec, external: tuple[str, ...],
                         folder: str | Path | None) -> Path | None:
    """With external roles: write the run's parameter file (in `folder`, else a new temporary
    folder /tmp/dtwin_external_*, which the caller removes after the run unless asked to keep
    it), record it on `spec` and say on stderr what to start."""
    if not external:
        return None
    folder = Path(folder) if folder is not None else Path(tempfile.mkdtemp(
        prefix='dtwin_external_'))
    folder.mkdir(parents=True, exist_ok=True)
    spec.params_file = write_params_file(spec, folder / 'params.yaml')
    for role in external:
        print(f'dtwin: waiting for the external {role} role; {start_hint(role, spec.params_file)}',
              file=sys.stderr, flush=True)
    return spec.params_file


def start_hint(role: str, params_file: Path | None = None) -> str:
    """What to start for an external role (docs/HARDWARE.md, "The contract an external node
    keeps")."""
    file = str(params_file) if params_file is not None else 'FILE'
    where = '' if params_file is not None else ("; FILE: the run's parameters, e.g. "
                                                'config/roam_air.yaml')
    return (f'start it: `{role} --ros-args --params-file {file}` (`ros2 run dtwin_ros {role} '
            f'...` under a ROS install{where}) or a bridge: `dtwin bridge can ...`')


def silent_external(node: Any, external: tuple[str, ...],
                    params_file: Path | None = None) -> str | None:
    """The first topic an external role must publish (one the graph reads) that has no
    publisher in the ROS graph as `node` sees it, as a sentence naming what to start; None when
    every such topic has one."""
    for role in external:
        for topic, producer in PRODUCER.items():
            if producer == role and READERS.get(topic) and node.count_publishers(topic) == 0:
                return (f'nobody publishes {topic} (the external {role} role); '
                        + start_hint(role, params_file))
    return None

"""One way to call an engine: a RunRequest (what to run, how) given to `engine(name).run(request)`.

Engines: 'fused' (one compiled loop, engines/fused.py), 'composed' (the node graph in one
process) and 'distributed' (one process per node); each returns a RunResult with the same
channels. The graph engines are imported only when asked for (they need rclpy).

The request carries the shared rules: `n_steps()` (the whole ride by default, never beyond it)
and the initial conditions (`initial_speed_rad_s()`: motor speed from the ride's initial bike
speed; SoC and V_p come from the DriveInputs). `domain_id` None means the environment's
ROS_DOMAIN_ID (callers that want isolation pass one from engines/domains.py).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.run import DriveInputs, RunResult
from dtwin_ros.params import TwinConfig, TwinModels, build_models, rates

Progress = Callable[[int, int], None]  # (steps done, steps in the run)


@dataclass(frozen=True)
class RunRequest:
    """Everything an engine needs. `models` may be prebuilt TwinModels, a TwinConfig (the graph
    engines take their nodes' ROS parameters from it) or None (the bundled config)."""

    models: TwinModels | TwinConfig | None
    drive: DriveInputs
    dt_s: float
    steps_per_rider: int
    duration_s: float | None = None  # None: the whole ride
    record_every: int = 1
    rider: Any = None  # models.rider.RiderParams (fused engine; None: its default)
    realtime: bool = False  # graph engines: wall-clock timers instead of lockstep
    external: tuple[str, ...] = ()  # graph engines: roles another process provides
    domain_id: int | None = None  # ROS domain (None: the environment's ROS_DOMAIN_ID)
    input_timeout_s: float = 5.0  # graph engines: no input progress for this long (wall clock)
    startup_timeout_s: float = 30.0  # graph engines: waiting for peers before step 1
    run_timeout_s: float | None = None
    stall_timeout_s: float | None = None
    log_dir: str | Path | None = None  # distributed: children's logs (default: a temp dir)
    keep_temp: bool = False  # graph engines: keep the temporary folder (params.yaml, logs)
    progress: Progress | None = None
    live: Callable[..., None] | None = None  # graph engines: live(channels, complete_columns)
    source_factory: Callable[..., Any] | None = None  # graph engines: replaces the DriveSource
    extra_nodes: tuple[Callable[..., Any], ...] = field(default=())

    @classmethod
    def for_config(cls, config: TwinConfig, drive: DriveInputs, **options: Any) -> RunRequest:
        """A request at the config's rates (fast step, steps per rider step)."""
        dt_s, steps_per_rider = rates(config)
        return cls(config, drive, dt_s, steps_per_rider, **options)

    def with_(self, **changes: Any) -> RunRequest:
        return replace(self, **changes)

    def n_steps(self) -> int:
        """Fast steps to run: the whole ride by default, never beyond it."""
        if self.record_every < 1:
            raise DtwinError('record_every must be >= 1')
        available_s = self.drive.rider_steps * self.steps_per_rider * self.dt_s
        duration_s = available_s if self.duration_s is None else float(self.duration_s)
        if duration_s <= 0 or duration_s > available_s + 1e-9:
            raise DtwinError(f'{self.drive.name}: duration {duration_s:g} s outside the ride\'s '
                             f'{available_s:g} s')
        return int(round(duration_s / self.dt_s))

    def built_models(self) -> TwinModels:
        if isinstance(self.models, TwinModels):
            return self.models
        if isinstance(self.models, TwinConfig):
            return build_models(self.models)
        from dtwin_ros.params import DEFAULT_CONFIG, load_config
        return build_models(load_config(DEFAULT_CONFIG))

    def initial_speed_rad_s(self, models: TwinModels | None = None) -> float:
        """Motor speed of step 0 from the ride's initial bike speed (as every engine starts)."""
        vp = (models or self.built_models()).vehicle
        return self.drive.initial_speed_mps * vp.sprocket_ratio / vp.wheel_radius_m

    def graph_only(self) -> list[str]:
        """The options set that only a node graph can honour (for a clear error)."""
        names = []
        if self.realtime:
            names.append('realtime')
        if self.external:
            names.append('external')
        if self.source_factory is not None or self.extra_nodes:
            names.append('trip player / extra nodes')
        return names


class Engine(Protocol):
    name: str
    graph: bool  # a ROS node graph (takes a domain, realtime, external roles, hooks)

    def run(self, request: RunRequest) -> RunResult: ...


ENGINES: dict[str, tuple[str, str]] = {
    'fused': ('dtwin_ros.engines.fused_engine', 'FUSED'),
    'composed': ('dtwin_ros.engines.composed', 'COMPOSED'),
    'distributed': ('dtwin_ros.engines.distributed', 'DISTRIBUTED'),
}


def engine(name: str) -> Engine:
    """The engine called `name`; DtwinError if it is unknown or cannot be imported."""
    if name not in ENGINES:
        raise DtwinError(f'unknown engine {name!r} (expected one of: {", ".join(ENGINES)})')
    module_name, attribute = ENGINES[name]
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise DtwinError(f'engine {name} is not available ({exc})') from None
    return getattr(module, attribute)


def run(name: str, request: RunRequest) -> RunResult:
    return engine(name).run(request)

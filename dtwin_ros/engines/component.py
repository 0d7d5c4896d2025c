"""One twin component alone on recorded signals of its neighbours (paper Table 11): the one runner.

    run_component(role, config, signals, time_s, engine='composed' | 'fused', ...) -> dict

engine 'composed' runs the real node and its topics against a component player
(nodes/harness/component_player.py); 'fused' steps the same model functions in one loop. Both give
the same numbers up to the float32 the ROS messages carry. `COMPONENTS` is the registry: a role's
signals, its step grid, its fused loop and how the player's rows read back. Adding a component is
one `Component` entry (and its role in the component player).

- battery: needs current_a (A, paper sign, + = discharge); a logged current is the current over
  the interval that ends at its stamp (cyclers and BMS loggers log so: the backward hold of
  models/battery_alone.py), I[k] for fast steps k = 1..n, n dt the span of time_s. Returns
  'time_s', 'voltage_v', 'soc' at `record_steps` (default every step 0..n; step 0 = rested pack).
- vehicle: needs motor_speed_rad_s; optional grade_rad, headwind_mps, motor_position_rad (0 when
  absent). Rider step j uses the latest sample at or before t_j = t_0 + j spr dt (`hold_at`);
  returns 'time_s' (t_0 + (j spr + 1) dt, the node's stamp), 'load_torque_nm', 'load_force_n'.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.battery_alone import HOLD_BACKWARD, run_on_current
from dtwin_ros.models.vehicle import road_load
from dtwin_ros.params import (
    DEFAULT_CONFIG,
    TwinConfig,
    TwinModels,
    build_models,
    load_config,
    rates,
)

ENGINES = ('fused', 'composed')
Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Component:
    needs: tuple[str, ...]  # signals it must be given
    optional: tuple[str, ...]  # signals held at zero when absent
    rider_grid: bool  # steps at the rider rate (hold_at) rather than every fast step
    fused: Callable[..., dict[str, np.ndarray]]  # (models, signals, time_s, dt_s, spr, **run)
    read_back: Callable[[list[int], np.ndarray, float, float], dict[str, np.ndarray]]


def hold_at(time_s: np.ndarray, values: np.ndarray, at_s: np.ndarray) -> np.ndarray:
    """Zero-order hold: the latest sample at or before each time (the first before them)."""
    idx = np.searchsorted(time_s, at_s + 1e-12, side='right') - 1
    return np.asarray(values, dtype=np.float64)[np.maximum(idx, 0)]


def hold_until(time_s: np.ndarray, values: np.ndarray, at_s: np.ndarray) -> np.ndarray:
    """Zero-order hold backwards: the first sample at or after each time (sample i holds over
    (t[i-1], t[i]]); the last sample after the end."""
    idx = np.searchsorted(time_s, at_s - 1e-12, side='left')
    return np.asarray(values, dtype=np.float64)[np.minimum(idx, len(time_s) - 1)]


def _fast_steps(time_s: np.ndarray, dt_s: float) -> int:
    return int(np.floor((time_s[-1] - time_s[0]) / dt_s + 1e-9))


def _battery_fused(models: TwinModels, signals: dict[str, np.ndarray], time_s: np.ndarray,
                   dt_s: float, spr: int, *, soc0: float, v_p0_v: float,
                   record_steps: np.ndarray | None, progress: Progress | None
                   ) -> dict[str, np.ndarray]:
    if record_steps is None:  # every fast step, as the node publishes them
        record_steps = np.arange(_fast_steps(time_s, dt_s) + 1)
    run = run_on_current(models.battery, time_s, signals['current_a'], soc0, v_p0_v, dt_s=dt_s,
                         hold=HOLD_BACKWARD, wire_float32=True, record_steps=record_steps,
                         progress=progress)
    return {'time_s': run.time_s, 'voltage_v': run.voltage_v, 'soc': run.soc}


def _battery_rows(steps: list[int], rows: np.ndarray, t0_s: float, dt_s: float
                  ) -> dict[str, np.ndarray]:
    return {'time_s': t0_s + dt_s * np.array(steps, dtype=np.float64),
            'voltage_v': rows[:, 0], 'soc': rows[:, 2]}


def _rider_inputs(role: str, signals: dict[str, np.ndarray], time_s: np.ndarray, dt_s: float,
                  spr: int) -> dict[str, np.ndarray]:
    rider_dt_s = dt_s * spr
    n_rider = int(np.floor((time_s[-1] - time_s[0]) / rider_dt_s + 1e-9)) + 1
    at_s = time_s[0] + rider_dt_s * np.arange(n_rider)
    c = COMPONENTS[role]
    return {name: hold_at(time_s, signals[name], at_s) if name in signals else np.zeros(n_rider)
            for name in (*c.needs, *c.optional)}


def _vehicle_fused(models: TwinModels, signals: dict[str, np.ndarray], time_s: np.ndarray,
                   dt_s: float, spr: int, **_: Any) -> dict[str, np.ndarray]:
    inputs = _rider_inputs('vehicle', signals, time_s, dt_s, spr)
    loads = np.array([road_load(models.vehicle, float(w), float(g), float(h))[:2]
                      for w, g, h in zip(inputs['motor_speed_rad_s'], inputs['grade_rad'],
                                         inputs['headwind_mps'], strict=True)])
    j = np.arange(loads.shape[0])
    return {'time_s': float(time_s[0]) + dt_s * (j * spr + 1),
            'load_torque_nm': loads[:, 0], 'load_force_n': loads[:, 1]}


def _vehicle_rows(steps: list[int], rows: np.ndarray, t0_s: float, dt_s: float
                  ) -> dict[str, np.ndarray]:
    return {'time_s': t0_s + dt_s * rows[:, 2], 'load_torque_nm': rows[:, 0],
            'load_force_n': rows[:, 1]}


COMPONENTS: dict[str, Component] = {
    'battery': Component(('current_a',), (), False, _battery_fused, _battery_rows),
    'vehicle': Component(('motor_speed_rad_s',), ('grade_rad', 'headwind_mps',
                                                  'motor_position_rad'), True,
                         _vehicle_fused, _vehicle_rows),
}


def check_signals(role: str, signals: dict[str, np.ndarray], time_s: np.ndarray) -> np.ndarray:
    """time_s as float64 after checking the role and every signal; DtwinError names the fault."""
    if role not in COMPONENTS:
        raise DtwinError(f'component: unknown role {role!r} (expected one of '
                         + ', '.join(COMPONENTS) + ')')
    time_s = np.asarray(time_s, dtype=np.float64)
    if time_s.ndim != 1 or time_s.size < 2 or np.any(np.diff(time_s) <= 0):
        raise DtwinError('component: time_s must be ascending with at least 2 samples')
    for name in COMPONENTS[role].needs:
        if name not in signals:
            raise DtwinError(f'component {role}: missing signal {name!r}')
    for name, values in signals.items():
        if np.shape(values) != time_s.shape:
            raise DtwinError(f'component {role}: {name} has {np.size(values)} samples, '
                             f'time_s {time_s.size}')
        if not np.all(np.isfinite(values)):
            raise DtwinError(f'component {role}: {name} has NaN or infinite samples')
    return time_s


def component_inputs(role: str, signals: dict[str, np.ndarray], time_s: np.ndarray,
                     dt_s: float, steps_per_rider: int) -> tuple[dict[str, np.ndarray], int]:
    """The player's input series on the node's step grid, and the node's n_steps."""
    time_s = check_signals(role, signals, time_s)
    if COMPONENTS[role].rider_grid:
        inputs = _rider_inputs(role, signals, time_s, dt_s, steps_per_rider)
        return inputs, (next(iter(inputs.values())).size - 1) * steps_per_rider + 1
    n = _fast_steps(time_s, dt_s)
    at_s = time_s[0] + dt_s * np.arange(1, n + 1)
    return {k: hold_until(time_s, v, at_s) for k, v in signals.items()}, n


def run_component(role: str, config: TwinConfig | None, signals: dict[str, np.ndarray],
                  time_s: np.ndarray, *, engine: str = 'composed',
                  initial_soc: float | None = None, initial_v_p_v: float = 0.0,
                  record_steps: np.ndarray | None = None, progress: Progress | None = None,
                  input_timeout_s: float = 5.0, domain_id: int | None = None,
                  window: int = 50) -> dict[str, np.ndarray]:
    """Run the `role` component alone against recorded neighbour signals (module doc).

    `config` gives its parameters (default: the bundled config); `initial_soc` (battery) defaults
    to the config's initial_soc; `record_steps` (battery) picks the fast steps returned.
    Raises DtwinError on bad signals or a stalled node.
    """
    time_s = check_signals(role, signals, time_s)
    if engine not in ENGINES:
        raise DtwinError(f'component: unknown engine {engine!r} (expected one of '
                         + ', '.join(ENGINES) + ')')
    config = config if config is not None else load_config(DEFAULT_CONFIG)
    if initial_soc is not None:
        config = config.with_overrides({'battery': {'initial_soc': float(initial_soc)}})
    dt_s, spr = rates(config)
    if engine == 'fused':
        return COMPONENTS[role].fused(
            build_models(config), signals, time_s, dt_s, spr,
            soc0=float(config.node('battery')['initial_soc']), v_p0_v=initial_v_p_v,
            record_steps=record_steps, progress=progress)
    inputs, n_steps = component_inputs(role, signals, time_s, dt_s, spr)
    steps, rows = _run_graph(role, config, inputs, n_steps, dt_s, spr, initial_v_p_v,
                             input_timeout_s, domain_id, window)
    result = COMPONENTS[role].read_back(steps, rows, float(time_s[0]), dt_s)
    if record_steps is not None and not COMPONENTS[role].rider_grid:
        result = {k: v[np.asarray(record_steps, dtype=np.int64)] for k, v in result.items()}
    return result


def _run_graph(role: str, config: TwinConfig, inputs: dict[str, np.ndarray], n_steps: int,
               dt_s: float, spr: int, initial_v_p_v: float, input_timeout_s: float,
               domain_id: int | None, window: int) -> tuple[list[int], np.ndarray]:
    """The node alone in its own context against a component player: (steps, output rows)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor

    from dtwin_ros.engines.composed import NODE_CLASSES, SPIN_SLICE_S
    from dtwin_ros.nodes.harness.component_player import ComponentPlayer
    from dtwin_ros.nodes.twin.base import RunOptions
    from dtwin_ros.nodes.twin.runner import node_values
    from dtwin_ros.rosenv import apply_ros_env_defaults

    apply_ros_env_defaults()
    options = RunOptions(dt_s, spr, n_steps, present=(role, 'recorder'),
                         input_timeout_s=input_timeout_s)
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        extra: dict[str, Any] = {'initial_v_p_v': initial_v_p_v} if role == 'battery' else {}
        node = NODE_CLASSES[role](node_values(config, role), options, context=context, **extra)
        player = ComponentPlayer(role, inputs, options, window=window, context=context)
        executor = EventsExecutor(context=context)
        executor.add_node(node)
        executor.add_node(player)
        try:
            while not player.done.done():
                executor.spin_until_future_complete(player.done, timeout_sec=SPIN_SLICE_S)
                if node.error:
                    raise DtwinError(f'component {role}: {node.error}')
            if player.error:
                raise DtwinError(player.error)
        finally:
            executor.shutdown()
            node.destroy_node()
            player.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    steps = sorted(player.outputs)
    return steps, np.array([player.outputs[k] for k in steps], dtype=np.float64)

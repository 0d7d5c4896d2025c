"""Component runs (paper Table 11): one twin node alone, through the real node and its topics,
fed with recorded signals of its neighbours by a component player
(nodes/harness/component_player.py).

    run_component('battery', config, {'current_a': i_a}, time_s)
        -> {'time_s', 'voltage_v', 'soc', 'current_a', 'temperature_c'}  (fast steps 0..n;
           step 0 = rested pack; temperature_c as BatteryState.temperature carries it)
    run_component('vehicle', config, {'motor_speed_rad_s': w, 'grade_rad': g?,
                                      'headwind_mps': v?, 'motor_position_rad': th?}, time_s)
        -> {'time_s', 'load_torque_nm', 'load_force_n'}  (one per rider step)

Signals are sampled at `time_s` (ascending, s, any rate) and held: the value at step time t is the
latest sample at or before t (`hold_at`). Battery: a logged current is the current over the
interval that ends at its stamp (`hold_until`: cyclers and BMS loggers log so, their first row
of a step comes one logging period into it), I[k] for k = 1..n with n dt the span of time_s
(paper sign, + = discharge). Vehicle: rider step j uses the
held speed at t_j = t_0 + j spr dt; its load is stamped j spr + 1, and 'time_s' gives that stamp.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor

from dtwin_ros.engines.composed import NODE_CLASSES, SPIN_SLICE_S
from dtwin_ros.errors import DtwinError
from dtwin_ros.nodes.harness.component_player import ComponentPlayer
from dtwin_ros.nodes.twin.base import RunOptions
from dtwin_ros.nodes.twin.runner import node_values
from dtwin_ros.params import DEFAULT_CONFIG, TwinConfig, load_config, rates
from dtwin_ros.rosenv import apply_ros_env_defaults

COMPONENTS = ('battery', 'vehicle')
NEEDS = {'battery': ('current_a',), 'vehicle': ('motor_speed_rad_s',)}
OPTIONAL_ZERO = ('grade_rad', 'headwind_mps', 'motor_position_rad')


def hold_at(time_s: np.ndarray, values: np.ndarray, at_s: np.ndarray) -> np.ndarray:
    """Zero-order hold: the latest sample at or before each time (the first before them)."""
    idx = np.searchsorted(time_s, at_s + 1e-12, side='right') - 1
    return np.asarray(values, dtype=np.float64)[np.maximum(idx, 0)]


def hold_until(time_s: np.ndarray, values: np.ndarray, at_s: np.ndarray) -> np.ndarray:
    """Zero-order hold backwards: the first sample at or after each time (sample i holds over
    (t[i-1], t[i]]); the last sample after the end."""
    idx = np.searchsorted(time_s, at_s - 1e-12, side='left')
    return np.asarray(values, dtype=np.float64)[np.minimum(idx, len(time_s) - 1)]


def component_inputs(role: str, signals: dict[str, np.ndarray], time_s: np.ndarray,
                     dt_s: float, steps_per_rider: int) -> tuple[dict[str, np.ndarray], int]:
    """The player's input series on the node's step grid, and the node's n_steps."""
    time_s = np.asarray(time_s, dtype=np.float64)
    if time_s.ndim != 1 or time_s.size < 2 or np.any(np.diff(time_s) <= 0):
        raise DtwinError('component: time_s must be ascending with at least 2 samples')
    for name in NEEDS[role]:
        if name not in signals:
            raise DtwinError(f'component {role}: missing signal {name!r}')
    for name, values in signals.items():
        if np.shape(values) != time_s.shape:
            raise DtwinError(f'component {role}: {name} has {np.size(values)} samples, '
                             f'time_s {time_s.size}')
        if not np.all(np.isfinite(values)):
            raise DtwinError(f'component {role}: {name} has NaN or infinite samples')
    span_s = time_s[-1] - time_s[0]
    if role == 'battery':
        n = int(np.floor(span_s / dt_s + 1e-9))
        at_s = time_s[0] + dt_s * np.arange(1, n + 1)
        return {'current_a': hold_until(time_s, signals['current_a'], at_s)}, n
    rider_dt_s = dt_s * steps_per_rider
    n_rider = int(np.floor(span_s / rider_dt_s + 1e-9)) + 1
    at_s = time_s[0] + rider_dt_s * np.arange(n_rider)
    inputs = {name: hold_at(time_s, signals[name], at_s) if name in signals
              else np.zeros(n_rider) for name in (*NEEDS[role], *OPTIONAL_ZERO)}
    return inputs, (n_rider - 1) * steps_per_rider + 1


def run_component(role: str, config: TwinConfig | None, signals: dict[str, np.ndarray],
                  time_s: np.ndarray, *, initial_soc: float | None = None,
                  initial_v_p_v: float = 0.0, input_timeout_s: float = 5.0,
                  domain_id: int | None = None, window: int = 50) -> dict[str, np.ndarray]:
    """Run the `role` node alone against recorded neighbour signals; returns its predictions.

    `config` gives the node's parameters (default: the bundled config); `initial_soc` (battery)
    defaults to its initial_soc parameter. Raises DtwinError on bad signals or a stalled node.
    """
    if role not in COMPONENTS:
        raise DtwinError(f'component: unknown role {role!r} (expected one of '
                         + ', '.join(COMPONENTS) + ')')
    apply_ros_env_defaults()
    config = config if config is not None else load_config(DEFAULT_CONFIG)
    if initial_soc is not None:
        config = config.with_overrides({'battery': {'initial_soc': float(initial_soc)}})
    dt_s, spr = rates(config)
    inputs, n_steps = component_inputs(role, signals, time_s, dt_s, spr)
    options = RunOptions(dt_s, spr, n_steps, present=(role, 'recorder'),
                         input_timeout_s=input_timeout_s)
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        return _spin(role, config, inputs, options, context, window, initial_v_p_v,
                     float(np.asarray(time_s)[0]))
    finally:
        rclpy.shutdown(context=context)


def _spin(role: str, config: TwinConfig, inputs: dict[str, np.ndarray], options: RunOptions,
          context: Context, window: int, initial_v_p_v: float, t0_s: float
          ) -> dict[str, np.ndarray]:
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
    steps = sorted(player.outputs)
    rows = np.array([player.outputs[k] for k in steps], dtype=np.float64)
    if role == 'battery':
        return {'time_s': t0_s + options.dt_s * np.array(steps, dtype=np.float64),
                'voltage_v': rows[:, 0], 'current_a': rows[:, 1], 'soc': rows[:, 2],
                'temperature_c': rows[:, 3]}
    return {'time_s': t0_s + options.dt_s * rows[:, 2], 'load_torque_nm': rows[:, 0],
            'load_force_n': rows[:, 1]}

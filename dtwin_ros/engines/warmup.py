"""Compile (or load from numba's on-disk cache) every kernel the twin nodes call, once, up front.

On a fresh machine each process of the distributed engine would otherwise compile the same
kernels at the same time (10-20 s each on 2 cores), long enough to trip startup timeouts. The
parent calls `compile_kernels()` before it spawns the children, so they only load the cache.

Every kernel is called with the argument types the nodes pass (model parameter tuples built from
the config as the nodes build them, Python floats for every scalar), so the specialisations that
land in the cache are the ones the nodes look up. test/engines/test_warmup.py checks that a node
graph run adds no new specialisation after the warm-up.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from dtwin_ros.models.battery import battery_step, ecm_parameters, terminal_voltage
from dtwin_ros.models.battery_alone import BatteryAlone, run_battery_alone
from dtwin_ros.models.controller import INITIAL_STATE, controller_step, torque_reference
from dtwin_ros.models.motor import copper_loss_w, motor_step, phase_currents
from dtwin_ros.models.transforms import abc_to_dq, dq_to_abc
from dtwin_ros.models.vehicle import road_load

if TYPE_CHECKING:
    from dtwin_ros.params import TwinModels


def kernels() -> dict[str, Any]:
    """The compiled functions the nodes and the recorder call, by name. The recorder's
    wire_power_w lives next to rclpy code, so it is imported here (lazily) and left out when
    rclpy is not installed."""
    found: dict[str, Any] = {
        'battery_step': battery_step, 'terminal_voltage': terminal_voltage,
        'controller_step': controller_step, 'torque_reference': torque_reference,
        'motor_step': motor_step, 'phase_currents': phase_currents, 'road_load': road_load,
        'copper_loss_w': copper_loss_w,  # controller node, with the controller's parameters
        'abc_to_dq': abc_to_dq, 'dq_to_abc': dq_to_abc,  # real time: commands held in dq
        # the validator's battery model alone (nodes/validation/scorer.py)
        'run_battery_alone': run_battery_alone, 'ecm_parameters': ecm_parameters,
    }
    try:
        from dtwin_ros.nodes.harness.recorder import _f32, wire_power_w
    except ImportError:  # pragma: no cover - no rclpy: no recorder either
        return found
    found['wire_power_w'] = wire_power_w
    found['_f32'] = _f32  # the float32 rounding wire_power_w calls
    return found


def compile_kernels(models: TwinModels | None = None) -> float:
    """Call each node kernel once with the nodes' argument types; returns the wall seconds it
    took (compiling, loading the cache, or nothing when this process already has them).
    `models` defaults to the bundled config's."""
    from dtwin_ros.params import DEFAULT_CONFIG, build_models, load_config

    start_s = time.perf_counter()
    m = models if models is not None else build_models(load_config(DEFAULT_CONFIG))
    dt_s = 0.001
    terminal_voltage(m.battery, 0.8, 0.0, 0.0)  # battery node, step 0
    battery_step(m.battery, 0.8, 0.0, 1.0, dt_s)
    torque_reference(m.controller, 0.5, 0.0, 10.0, 0.8)  # controller node
    controller_step(m.controller, INITIAL_STATE, 1.0, 72.0, 1.0, 0.8, 0.0, 0.0, 0.0, 0.0, 10.0,
                    dt_s)
    copper_loss_w(m.controller, 1.0, 1.0)
    motor_step(m.motor, 0.0, 0.0, 10.0, 0.0, 1.0, -0.5, -0.5, 1.0, dt_s)  # motor node
    phase_currents(m.motor, 0.0, 0.0, 0.0)
    road_load(m.vehicle, 10.0, 0.0, 0.0)  # vehicle node and recorder
    abc_to_dq(1.0, -0.5, -0.5, 0.5)  # controller and motor nodes, real time
    dq_to_abc(1.0, 0.0, 0.5)
    BatteryAlone(m.battery).step(np.array([0.0, 0.02]), np.array([1.0, 1.0]),  # validator
                                 np.array([78.0, 78.0]))
    found = kernels()
    if 'wire_power_w' in found:  # recorder
        found['wire_power_w'](72.0, 1.0)
        found['_f32'](72.0)
    return time.perf_counter() - start_s

"""Compile (or load from numba's on-disk cache) every kernel the twin nodes call, once, up front.

On a fresh machine each process of the distributed engine would otherwise compile the same
kernels at the same time (10-20 s each on 2 cores), long enough to trip startup timeouts. The
parent calls `compile_kernels()` before it spawns the children, so they only load the cache.

Every kernel is called with the argument types the nodes pass (model parameter tuples built from
the config as the nodes build them, the models' state and input tuples, Python floats for every
scalar), so the specialisations that land in the cache are the ones the nodes look up.
test/engines/test_warmup.py checks that a node graph run adds no new specialisation after the
warm-up.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from dtwin_ros.models import battery, controller, motor, node_kernels, recording, vehicle
from dtwin_ros.models.battery_alone import BatteryAlone, battery_loop

if TYPE_CHECKING:
    from dtwin_ros.params import TwinModels


def kernels() -> dict[str, Any]:
    """The compiled functions the nodes, their wire contract and the recorder call, by name."""
    return {
        'battery.step': battery.step, 'battery.terminal_voltage': battery.terminal_voltage,
        'battery.terminal_voltage_at': battery.terminal_voltage_at,
        'controller.reference': controller.reference, 'controller.step': controller.step,
        'motor.step': motor.step, 'motor.output': motor.output, 'motor.with_load': motor.with_load,
        **{f'node_kernels.{name}': getattr(node_kernels, name) for name in (
            'battery_step', 'controller_step', 'motor_step')},
        'vehicle.step': vehicle.step, 'vehicle.distance_m': vehicle.distance_m,
        'vehicle.road_load': vehicle.road_load,  # recorder: the slope force
        **{f'recording.{name}': getattr(recording, name) for name in (
            'f32', 'battery_power_w', 'record_battery', 'record_battery_temperature',
            'record_thermal', 'record_motor', 'record_currents',
            'record_torques', 'add_energy_steps', 'set_kinetic_energy')},
        # the validator's battery model alone (nodes/validation/scorer.py)
        'battery_loop': battery_loop, 'battery.ecm_parameters': battery.ecm_parameters,
    }


def compile_kernels(models: TwinModels | None = None) -> float:
    """Call each node kernel once with the nodes' argument types; returns the wall seconds it
    took (compiling, loading the cache, or nothing when this process already has them).
    `models` defaults to the bundled config's."""
    from dtwin_ros.params import DEFAULT_CONFIG, build_models, load_config

    start_s = time.perf_counter()
    m = models if models is not None else build_models(load_config(DEFAULT_CONFIG))
    dt_s = 0.001
    bs = battery.initial_state(m.battery, 0.8)  # battery node
    battery.terminal_voltage(m.battery, bs.soc, bs.v_p_v, 0.0)
    battery.terminal_voltage_at(m.battery, bs.soc, bs.v_p_v, bs.temperature_c, 0.0)
    battery.step(m.battery, bs, 1.0, dt_s)
    node_kernels.battery_step(tuple(m.battery), tuple(bs), 1.0, dt_s)
    cs = controller.initial_state(m.controller)  # controller node
    cs = controller.reference(m.controller, cs, 0.5, 0.0, 10.0, 0.8)
    controller.step(m.controller, cs, controller.ControllerInputs(
        72.0, 1.0, 0.8, 0.0, 0.0, 0.0, 0.0, 10.0, 0, True, 25.0), dt_s)
    node_kernels.controller_step(tuple(m.controller), tuple(cs), (
        72.0, 1.0, 0.8, 0.0, 0.0, 0.0, 0.0, 10.0, 0, True, 25.0), dt_s)
    ms = motor.initial_state(m.motor, 10.0)  # motor node
    motor.output(m.motor, ms)
    ms = motor.with_load(ms, 1.0, 0.0)
    motor.step(m.motor, ms, motor.MotorInputs(1.0, -0.5, -0.5, 0.0), dt_s)
    node_kernels.motor_step(tuple(m.motor), tuple(ms), (1.0, -0.5, -0.5, 0.0), dt_s)
    vs = vehicle.initial_state(m.vehicle)  # vehicle node
    vehicle.step(m.vehicle, vs, vehicle.VehicleInputs(10.0, 0.0, 0.0, 0.0), 1.0)
    vehicle.distance_m(m.vehicle, 1.0)
    vehicle.road_load(m.vehicle, 0.0, 0.0, 0.0)  # recorder
    out = np.zeros((len(recording.CHANNELS), 1))
    recording.f32(1.0)  # nodes/contract.py: /controller/dc_bus current
    recording.battery_power_w(72.0, 1.0)
    recording.record_battery(out, 0, 0.0, 72.0, 1.0, 0.8)
    recording.record_battery_temperature(out, 0, 25.0)
    recording.record_thermal(out, 0, 25.0, 25.0, 1.0)
    recording.record_motor(out, 0, 0.07, 1.0, 10.0, 1.0)
    recording.record_currents(out, 0, 0.0, 1.0)
    recording.record_torques(out, 0, 1.0, 1.0)
    energy = np.zeros(len(recording.ENERGY_KEYS))
    recording.add_energy_steps(energy, m.motor, m.vehicle, dt_s,
                               np.zeros((1, len(recording.STEP_TERMS))), 1)
    recording.set_kinetic_energy(energy, m.motor, 0.0, 10.0)
    BatteryAlone(m.battery).step(np.array([0.0, 0.02]), np.array([1.0, 1.0]),  # validator
                                 np.array([78.0, 78.0]))
    return time.perf_counter() - start_s

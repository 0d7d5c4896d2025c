"""The fast components' step functions with plain tuples for arguments, for callers outside
numba (the nodes, one step per call).

numba's dispatcher types a plain tuple of floats and arrays on a fast path, and a NamedTuple
several times slower: each call of `controller.step` with its NamedTuple parameters, state and
inputs spent more in the dispatcher than in the kernel (docs/PERFORMANCE.md). These wrappers take
`tuple(params)`, `tuple(state)` and the inputs' values in their NamedTuple's field order, rebuild
the NamedTuples inside numba (free) and call the one `step`; they return what `step` returns.
"""

from __future__ import annotations

from dtwin_ros.models import battery, controller, motor
from dtwin_ros.models.jit import njit


@njit
def battery_step(p: tuple, s: tuple, current_a: float, dt_s: float) -> tuple:
    """battery.step(BatteryParams(*p), BatteryState(*s), current_a, dt_s)."""
    return battery.step(battery.BatteryParams(*p), battery.BatteryState(*s), current_a, dt_s)


@njit
def controller_step(p: tuple, s: tuple, u: tuple, dt_s: float) -> tuple:
    """controller.step(ControllerParams(*p), ControllerState(*s), ControllerInputs(*u), dt_s)."""
    return controller.step(controller.ControllerParams(*p), controller.ControllerState(*s),
                           controller.ControllerInputs(*u), dt_s)


@njit
def motor_step(p: tuple, s: tuple, u: tuple, dt_s: float) -> tuple:
    """motor.step(MotorParams(*p), MotorState(*s), MotorInputs(*u), dt_s)."""
    return motor.step(motor.MotorParams(*p), motor.MotorState(*s), motor.MotorInputs(*u), dt_s)

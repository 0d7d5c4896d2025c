"""The controller's current loop and the motor together at the current-loop rate, inside one
fast (lockstep) step.

`cp.current_loop_steps` = n sub-steps of dt_s / n: each runs `controller.step` from the motor's
latest currents, angle and speed, then `motor.step` with its voltages (the exact electrical step
of models/motor.py). The pack's state (bus voltage, current, SoC, temperature) is the one of
step k - 1 for
every sub-step: the battery and everything on the topics stay at the fast rate. n = 1 is the
paper's loop: one controller step and one motor step per fast step.

Interface: `current_loop_step(cp, mp, vp, cs, ms, mo, bus_voltage_v, bus_current_a, soc,
battery_temperature_c, slope_force_n, dt_s, energy) -> (cs, co, ms, mo, bus_current_a)`; it adds
each sub-step's drive energy terms (recording.add_drive_energy, the friction brake's with the
motor state's held brake demand) to `energy`; bus_current_a is the mean over the
sub-steps (what the pack sees over the fast step); co is the last sub-step's output.
"""

from __future__ import annotations

from dtwin_ros.models import controller, motor
from dtwin_ros.models.controller import ControllerInputs, ControllerParams, ControllerState
from dtwin_ros.models.jit import njit
from dtwin_ros.models.motor import MotorInputs, MotorOutput, MotorParams, MotorState
from dtwin_ros.models.recording import add_drive_energy
from dtwin_ros.models.vehicle import VehicleParams


@njit(inline=True)
def current_loop_step(
    cp: ControllerParams, mp: MotorParams, vp: VehicleParams, cs: ControllerState,
    ms: MotorState, mo: MotorOutput, bus_voltage_v: float, bus_current_a: float, soc: float,
    battery_temperature_c: float, slope_force_n: float, dt_s: float, energy,
) -> tuple:
    """One fast step of the current loop and the motor (see the module docstring)."""
    n = cp.current_loop_steps
    h = dt_s / n
    cs, co, ms, mo = _sub_step(cp, mp, vp, cs, ms, mo, bus_voltage_v, bus_current_a, soc,
                               battery_temperature_c, slope_force_n, h, energy)
    i_bus_sum = co.bus_current_a
    for _ in range(1, n):  # straight-line code for n = 1 (the paper's loop)
        cs, co, ms, mo = _sub_step(cp, mp, vp, cs, ms, mo, bus_voltage_v, bus_current_a, soc,
                                   battery_temperature_c, slope_force_n, h, energy)
        i_bus_sum += co.bus_current_a
    return cs, co, ms, mo, i_bus_sum / n


@njit(inline=True)
def _sub_step(
    cp: ControllerParams, mp: MotorParams, vp: VehicleParams, cs: ControllerState,
    ms: MotorState, mo: MotorOutput, bus_voltage_v: float, bus_current_a: float, soc: float,
    battery_temperature_c: float, slope_force_n: float, h: float, energy,
) -> tuple:
    """controller.step, then motor.step with its voltages, over h; their drive energy added."""
    cs, co = controller.step(cp, cs, ControllerInputs(
        bus_voltage_v, bus_current_a, soc, mo.i_a_a, mo.i_b_a, mo.i_c_a, ms.theta_m_rad,
        ms.omega_m_rad_s, 0, True, battery_temperature_c), h)
    before = ms
    ms, mo = motor.step(mp, ms, MotorInputs(co.v_a_v, co.v_b_v, co.v_c_v, before.theta_m_rad), h)
    add_drive_energy(energy, mp, vp, h, co.dc_power_w, co.ac_power_w, before.i_d_a,
                     before.i_q_a, before.omega_m_rad_s, ms.omega_m_rad_s, ms.load_torque_nm,
                     slope_force_n, ms.brake_demand_nm, mo.torque_e_nm)
    return cs, co, ms, mo

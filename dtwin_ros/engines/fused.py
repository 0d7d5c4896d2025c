"""Fused engine: one compiled loop stepping the four models in the dataflow order of
docs/DESIGN.md §2.

Per fast step k (sim time t_k = k dt; k = 0 is the initial state):
  1. at rider steps ((k-1) % steps_per_rider == 0): Algorithm 1 from the rider sample, the motor
     speed and SoC of step k-1; the vehicle's load torque from the same speed, grade and wind;
  2. controller from the battery state and motor feedback of step k-1 -> phase voltages, I_bus[k];
  3. motor with v_abc[k] and the held load torque and brake demand -> currents, speed, angle of
     step k (2-3 repeat at the current-loop rate when it is faster: models/current_loop.py);
  4. battery with I_bus[k] (and the bike speed of step k: the thermal model's airflow) -> V_t[k],
     SoC[k], T[k].
Values that cross a float32 message field in the node graph (sensor_msgs/BatteryState voltage,
current and percentage; sensor_msgs/Joy throttle) are rounded to float32 here too, and recorded as
such, so every engine agrees to the bit. With a target speed, the rider model (models/rider.py)
sets throttle and brake at each rider step from the bike speed of step k-1.
The loop carries each model's own state value (BatteryState, ControllerState, MotorState,
VehicleState) through the same `step` functions the nodes call, and records channels and energy
with the kernels of models/recording.py, which the graph's recorder uses too.
"""

from __future__ import annotations

import time

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.models import battery, controller, motor, vehicle
from dtwin_ros.models.battery import terminal_voltage
from dtwin_ros.models.current_loop import current_loop_step
from dtwin_ros.models.jit import njit
from dtwin_ros.models.recording import (
    ENERGY_KEYS,
    add_battery_energy,
    battery_power_w,
    f32,
    record_battery,
    record_battery_temperature,
    record_currents,
    record_held,
    record_motor,
    record_thermal,
    record_torques,
    set_kinetic_energy,
)
from dtwin_ros.models.rider import DEFAULT_RIDER, RiderParams, rider_step
from dtwin_ros.models.run import CHANNELS, DriveInputs, RunResult
from dtwin_ros.models.vehicle import NO_LOAD, VehicleInputs, bike_speed_mps
from dtwin_ros.params import TwinModels


@njit
def _record(out, r, t_s, v_msg, i_msg, soc_msg, vp, ms, mo, torque_ref_nm, torque_cmd_nm, vo,
            throttle, brake, temperature_c, cs, derate):
    record_battery(out, r, t_s, v_msg, i_msg, soc_msg)
    record_battery_temperature(out, r, temperature_c)
    record_thermal(out, r, cs.winding_temperature_c, cs.inverter_temperature_c, derate)
    record_motor(out, r, vp.wheel_radius_m / vp.sprocket_ratio, ms.theta_m_rad,
                 ms.omega_m_rad_s, mo.torque_e_nm)
    record_currents(out, r, ms.i_d_a, ms.i_q_a)
    record_torques(out, r, torque_ref_nm, torque_cmd_nm)
    record_held(out, r, vo.load_torque_nm, throttle, brake)


@njit
def _fused_loop(bp, cp, mp, vp, rp, throttle_in, brake_in, grade, wind, target, use_rider, bs, cs,
                ms, vs, n_steps, dt_s, steps_per_rider, record_every, out, energy):
    v_msg = f32(terminal_voltage(bp, bs.soc, bs.v_p_v, 0.0))
    soc_msg = f32(bs.soc)
    i_msg = 0.0
    mo = motor.output(mp, ms)
    omega0 = ms.omega_m_rad_s
    vo = NO_LOAD
    throttle = 0.0
    brake = 0.0
    rider_integral_m = 0.0
    rider_dt_s = steps_per_rider * dt_s
    t_msg = f32(bs.temperature_c)
    _record(out, 0, 0.0, v_msg, i_msg, soc_msg, vp, ms, mo, 0.0, 0.0, vo, throttle, brake,
            bs.temperature_c, cs, 1.0)
    r = 1
    for k in range(1, n_steps + 1):
        if (k - 1) % steps_per_rider == 0:
            j = (k - 1) // steps_per_rider
            if use_rider:
                throttle, brake, rider_integral_m = rider_step(
                    rp, rider_integral_m, target[j], bike_speed_mps(vp, ms.omega_m_rad_s),
                    rider_dt_s)
                throttle = f32(throttle)
            else:
                throttle = throttle_in[j]
                brake = brake_in[j]
            brake = f32(brake)  # sensor_msgs/Joy axes[1], float32
            cs = controller.reference(cp, cs, throttle, brake, ms.omega_m_rad_s, soc_msg)
            vs, vo = vehicle.step(vp, vs, VehicleInputs(ms.omega_m_rad_s, grade[j], wind[j],
                                                        brake), rider_dt_s)
            ms = motor.with_load(ms, vo.load_torque_nm, vo.brake_demand_nm)
        cs, co, ms, mo, i_bus = current_loop_step(cp, mp, vp, cs, ms, mo, v_msg, i_msg,
                                                  soc_msg, t_msg, vo.slope_force_n, dt_s,
                                                  energy)
        i_msg = f32(i_bus)
        bs, v_t = battery.step_moving(bp, bs, i_msg, dt_s, bike_speed_mps(vp, ms.omega_m_rad_s))
        v_msg = f32(v_t)
        soc_msg = f32(bs.soc)
        t_msg = f32(bs.temperature_c)
        add_battery_energy(energy, dt_s, battery_power_w(v_msg, i_msg))
        if k % record_every == 0:
            _record(out, r, k * dt_s, v_msg, i_msg, soc_msg, vp, ms, mo, cs.torque_ref_nm,
                    co.torque_cmd_nm, vo, throttle, brake, bs.temperature_c, cs, co.derate)
            r += 1
    set_kinetic_energy(energy, mp, omega0, ms.omega_m_rad_s)
    return r


def fused_steps(drive: DriveInputs, dt_s: float, steps_per_rider: int,
                duration_s: float | None, record_every: int) -> int:
    """Fast steps of a run (the whole ride by default, never beyond it); DtwinError otherwise."""
    available_s = drive.rider_steps * steps_per_rider * dt_s
    duration_s = available_s if duration_s is None else float(duration_s)
    if duration_s <= 0 or duration_s > available_s + 1e-9:
        raise DtwinError(f'{drive.name}: duration {duration_s:g} s outside the ride\'s '
                         f'{available_s:g} s')
    if record_every < 1:
        raise DtwinError('record_every must be >= 1')
    return int(round(duration_s / dt_s))


def drive_arguments(drive: DriveInputs) -> tuple:
    """The ride's arguments of `_fused_loop` (throttle ... use_rider), shared by all variants."""
    use_rider = drive.target_speed_mps is not None
    target = drive.target_speed_mps if use_rider else np.zeros(0)
    return drive.throttle, drive.brake, drive.grade_rad, drive.headwind_mps, target, use_rider


def initial_states(models: TwinModels, drive: DriveInputs) -> tuple:
    """(battery, controller, motor, vehicle) states of step 0 for this ride."""
    omega0 = drive.initial_speed_mps * models.vehicle.sprocket_ratio / models.vehicle.wheel_radius_m
    return (battery.initial_state(models.battery, drive.initial_soc, drive.initial_v_p_v),
            controller.initial_state(models.controller),
            motor.initial_state(models.motor, omega0),
            vehicle.initial_state(models.vehicle))


def run_fused(models: TwinModels, drive: DriveInputs, dt_s: float, steps_per_rider: int,
              duration_s: float | None = None, record_every: int = 1,
              rider: RiderParams = DEFAULT_RIDER) -> RunResult:
    """Run the whole ride in one compiled loop; returns the recorded channels and energy totals.

    Memory is the output arrays only: (len(CHANNELS) x steps / record_every) float64.
    """
    n_steps = fused_steps(drive, dt_s, steps_per_rider, duration_s, record_every)
    out = np.empty((len(CHANNELS), n_steps // record_every + 1))
    energy = np.zeros(len(ENERGY_KEYS))
    start = time.perf_counter()
    r = _fused_loop(models.battery, models.controller, models.motor, models.vehicle, rider,
                    *drive_arguments(drive), *initial_states(models, drive),
                    n_steps, float(dt_s), int(steps_per_rider), int(record_every), out, energy)
    wall_s = time.perf_counter() - start
    totals = dict(zip(ENERGY_KEYS, energy.tolist(), strict=True))
    return RunResult(out[:, :r], totals, n_steps, wall_s, 'fused')

"""Fused engine: one compiled loop stepping the four models in the dataflow order of DESIGN.md §2.

Per fast step k (sim time t_k = k dt; k = 0 is the initial state):
  1. at rider steps ((k-1) % steps_per_rider == 0): Algorithm 1 from the rider sample, the motor
     speed and SoC of step k-1; the vehicle's load torque from the same speed, grade and wind;
  2. controller from the battery state and motor feedback of step k-1 -> phase voltages, I_bus[k];
  3. motor with v_abc[k] and the held load torque -> currents, speed, angle of step k;
  4. battery with I_bus[k] -> V_t[k], SoC[k].
Values that cross a float32 message field in the node graph (sensor_msgs/BatteryState voltage,
current and percentage; sensor_msgs/Joy throttle) are rounded to float32 here too, and recorded as
such, so every engine agrees to the bit. With a target speed, the rider model (models/rider.py)
sets throttle and brake at each rider step from the bike speed of step k-1.
"""

from __future__ import annotations

import time

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.battery import battery_step, terminal_voltage
from dtwin_ros.models.controller import INITIAL_STATE, controller_step, torque_reference
from dtwin_ros.models.jit import njit
from dtwin_ros.models.motor import copper_loss_w, motor_step, phase_currents
from dtwin_ros.models.rider import DEFAULT_RIDER, RiderParams, rider_step
from dtwin_ros.models.run import CHANNELS, ENERGY_KEYS, DriveInputs, RunResult, _f32
from dtwin_ros.models.vehicle import bike_speed_mps, road_load
from dtwin_ros.params import TwinModels


@njit
def _record(out, r, t_s, v_t, i_bus, soc, omega, tau_e, i_d, i_q, theta, vp, tau_ref, tau_cmd,
            tau_l, throttle, brake):
    out[0, r] = t_s
    out[1, r] = v_t
    out[2, r] = i_bus
    out[3, r] = v_t * i_bus
    out[4, r] = soc
    out[5, r] = omega
    out[6, r] = tau_e
    out[7, r] = i_d
    out[8, r] = i_q
    out[9, r] = vp.wheel_radius_m / vp.sprocket_ratio * omega
    out[10, r] = vp.wheel_radius_m / vp.sprocket_ratio * theta
    out[11, r] = tau_ref
    out[12, r] = tau_cmd
    out[13, r] = tau_l
    out[14, r] = throttle
    out[15, r] = brake


@njit
def _fused_loop(bp, cp, mp, vp, rp, throttle_in, brake_in, grade, wind, target, use_rider, soc0,
                v_p0, omega0, n_steps, dt_s, steps_per_rider, record_every, out, energy):
    soc = soc0
    v_p = v_p0
    v_t = terminal_voltage(bp, soc, v_p, 0.0)
    v_msg = _f32(v_t)
    soc_msg = _f32(soc)
    i_msg = 0.0
    i_d = 0.0
    i_q = 0.0
    omega = omega0
    theta = 0.0
    tau_e = 0.0
    i_a = 0.0
    i_b = 0.0
    i_c = 0.0
    cstate = INITIAL_STATE
    tau_ref = 0.0
    tau_cmd = 0.0
    tau_l = 0.0
    f_slope = 0.0
    throttle = 0.0
    brake = 0.0
    rider_integral_m = 0.0
    rider_dt_s = steps_per_rider * dt_s
    _record(out, 0, 0.0, v_msg, 0.0, soc_msg, omega, tau_e, i_d, i_q, theta, vp, tau_ref, tau_cmd,
            tau_l, throttle, brake)
    r = 1
    for k in range(1, n_steps + 1):
        if (k - 1) % steps_per_rider == 0:
            j = (k - 1) // steps_per_rider
            if use_rider:
                throttle, brake, rider_integral_m = rider_step(
                    rp, rider_integral_m, target[j], bike_speed_mps(vp, omega), rider_dt_s)
                throttle = _f32(throttle)
            else:
                throttle = throttle_in[j]
                brake = brake_in[j]
            tau_ref = torque_reference(cp, throttle, brake, omega, soc_msg)
            tau_l, _, _, f_slope = road_load(vp, omega, grade[j], wind[j])
        cstate, co = controller_step(cp, cstate, tau_ref, v_msg, i_msg, soc_msg, i_a, i_b, i_c,
                                     theta, omega, dt_s)
        tau_cmd = co.torque_cmd_nm
        i_bus = _f32(co.bus_current_a)
        omega_prev = omega
        i_d, i_q, omega, theta, tau_e = motor_step(mp, i_d, i_q, omega, theta, co.v_a_v, co.v_b_v,
                                                   co.v_c_v, tau_l, dt_s)
        i_a, i_b, i_c = phase_currents(mp, i_d, i_q, theta)
        v_t, soc, v_p = battery_step(bp, soc, v_p, i_bus, dt_s)
        v_msg = _f32(v_t)
        soc_msg = _f32(soc)
        i_msg = i_bus
        # Energy bookkeeping (J), speeds averaged over the step as the semi-implicit update implies.
        omega_avg = 0.5 * (omega_prev + omega)
        energy[0] += v_t * i_bus * dt_s
        energy[1] += co.dc_power_w * dt_s
        energy[2] += co.ac_power_w * dt_s
        energy[3] += copper_loss_w(mp, co.i_d_a, co.i_q_a) * dt_s
        if omega_prev != 0.0 or omega != 0.0:
            energy[4] += (mp.coulomb_friction_nm * abs(omega_avg)
                          + mp.viscous_friction_nms * omega_avg * omega_avg) * dt_s
        energy[5] += tau_l * omega_avg * dt_s
        if tau_l != 0.0:
            energy[6] += f_slope * vp.wheel_radius_m / vp.sprocket_ratio * omega_avg * dt_s
        if k % record_every == 0:
            _record(out, r, k * dt_s, v_msg, i_bus, soc_msg, omega, tau_e, i_d, i_q, theta, vp,
                    tau_ref, tau_cmd, tau_l, throttle, brake)
            r += 1
    energy[7] = 0.5 * mp.inertia_kgm2 * (omega * omega - omega0 * omega0)
    return r


def run_fused(models: TwinModels, drive: DriveInputs, dt_s: float, steps_per_rider: int,
              duration_s: float | None = None, record_every: int = 1,
              rider: RiderParams = DEFAULT_RIDER) -> RunResult:
    """Run the whole ride in one compiled loop; returns the recorded channels and energy totals.

    Memory is the output arrays only: (len(CHANNELS) x steps / record_every) float64.
    """
    available_s = drive.rider_steps * steps_per_rider * dt_s
    duration_s = available_s if duration_s is None else float(duration_s)
    if duration_s <= 0 or duration_s > available_s + 1e-9:
        raise DtwinError(f'{drive.name}: duration {duration_s:g} s outside the ride\'s '
                         f'{available_s:g} s')
    n_steps = int(round(duration_s / dt_s))
    if record_every < 1:
        raise DtwinError('record_every must be >= 1')
    out = np.empty((len(CHANNELS), n_steps // record_every + 1))
    energy = np.zeros(len(ENERGY_KEYS))
    omega0 = drive.initial_speed_mps * models.vehicle.sprocket_ratio / models.vehicle.wheel_radius_m
    start = time.perf_counter()
    use_rider = drive.target_speed_mps is not None
    target = drive.target_speed_mps if use_rider else np.zeros(0)
    r = _fused_loop(models.battery, models.controller, models.motor, models.vehicle, rider,
                    drive.throttle, drive.brake, drive.grade_rad, drive.headwind_mps, target,
                    use_rider, float(drive.initial_soc), float(drive.initial_v_p_v),
                    float(omega0), n_steps, float(dt_s), int(steps_per_rider), int(record_every),
                    out, energy)
    wall_s = time.perf_counter() - start
    totals = dict(zip(ENERGY_KEYS, energy.tolist(), strict=True))
    return RunResult(out[:, :r], totals, n_steps, wall_s, 'fused')

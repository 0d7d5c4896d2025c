"""Quasi-static engine: one step per rider period (1 s on a cycle), each solved in closed form from
the same component equations the 1 kHz engines step (models/); docs/PERFORMANCE.md compares them.

Per step of length h (rider inputs, Algorithm 1's tau_ref and the vehicle's load held, as in the
fused engine): the rider model and `controller.reference` from the speed and SoC at the step's
start; `vehicle.step` for tau_l; the controller's operating point (`controller.current_references`:
MTPA / flux weakening, at the start's speed and bus voltage) with its battery limits in steady
state instead of the limiting PI loops' transient (the largest |tau*| <= |tau_ref| whose mean
current is the unlimited step's current clipped to the limits, the current recorded at a limited
step's end the limit; the peak voltage while charging); the current loop's first-order lag
(eq. 18, time constant T_i: i = i_ref / K_i + (i_0 - i_ref / K_i) e^{-t/T_i}) and the shaft
(eq. 38, Coulomb friction sticking at rest) integrated exactly (models/lagged_shaft.py); the
motor's dq voltages (eq. 34-35) and the
inverter map (`controller.dc_power_w`) on Gauss-Legendre nodes of each piece of the step; the pack
current from the terminal power (eq. 1) and the step's mean current through `battery.step`, whose
RC branch is the exact solution over the step (eq. 47). Viscous friction uses the step's start
speed; the inverter gain K_r is taken as 1 (the loop's design, eq. 20-24). The friction brake
(motor.friction_brake_nm, regeneration first) splits the shaft's step where its blend changes
form (models/lagged_shaft.py). Thermal models, when on: pack, winding and inverter stepped
exactly with the step's mean heat; derating from the step's start temperatures.
Outputs: the channels of models/recording.py, one record per step (instantaneous values at its
end), and the same energy terms (exact integrals over each step, add_interval_energy).
Refused where the 1 kHz dynamics are the point (real time, external nodes, players, hooks).
"""

from __future__ import annotations

import math
import time

import numpy as np

from dtwin_ros.engines.fused import drive_arguments, initial_states
from dtwin_ros.engines.request import RunRequest
from dtwin_ros.errors import DtwinError
from dtwin_ros.models import battery, controller, motor, vehicle
from dtwin_ros.models.battery import (
    BatteryState,
    battery_step_at,
    current_for_power,
    ecm_parameters_at,
    open_circuit_voltage_at,
    polarisation_after,
    terminal_voltage_at,
    thermal_step,
)
from dtwin_ros.models.controller import (
    SQRT3,
    ControllerState,
    current_references,
    dc_power_w,
    derate_factor,
    lumped_temperature,
)
from dtwin_ros.models.jit import njit
from dtwin_ros.models.lagged_shaft import (
    angle_gain,
    brake_breaks,
    lag_integral,
    net_torque,
    piece_torque,
    quadratic_in_lag,
    shaft_motion,
    speed_at,
    speed_gain,
)
from dtwin_ros.models.motor import (
    MotorState,
    copper_loss_w,
    dq_voltages,
    electromagnetic_torque,
    friction_brake_nm,
    magnetic_energy_j,
)
from dtwin_ros.models.recording import (
    ENERGY_KEYS,
    add_interval_energy,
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
from dtwin_ros.models.vehicle import VehicleInputs, bike_speed_mps
from dtwin_ros.params import TwinModels

# Gauss-Legendre nodes and weights on [-1, 1] (exact for polynomials of degree 7).
GL_X = (-0.8611363115940526, -0.3399810435848563, 0.3399810435848563, 0.8611363115940526)
GL_W = (0.3478548451374538, 0.6521451548625461, 0.6521451548625461, 0.3478548451374538)
NODES = 5 * 3 * len(GL_X)  # up to five brake-blend pieces a step, each in three parts
LIMIT_ITERATIONS = 30  # the limiter's root search: at most, on the fraction of tau_ref
LIMIT_TOLERANCE = 1e-9  # bracket width, fraction of tau_ref
LIMIT_EXCESS_TOLERANCE = 1e-4  # A (or V) beyond the limit: close enough


@njit
def _powers_at(cp, mp, a_d, a_q, b_d, b_q, lag_s, t, omega):
    """(P_ac, P_dc) at time t: the motor's dq voltages for the lagging currents (eq. 34-35) and
    the DC-bus power through the inverter map."""
    e = math.exp(-t / lag_s)
    i_d = a_d + b_d * e
    i_q = a_q + b_q * e
    v_d, v_q = dq_voltages(mp, i_d, i_q, -b_d * e / lag_s, -b_q * e / lag_s, omega)
    ac_w = 1.5 * (v_d * i_d + v_q * i_q)
    return ac_w, dc_power_w(cp, ac_w, i_d, i_q, omega)


@njit
def _pack_maps(bp, soc, temperature_c):
    """(V_oc, R_s, R_p, tau_p discharging, R_s, R_p, tau_p charging, T) at this SoC and pack
    temperature (eq. 26-29), looked up once a step."""
    r_s_d, r_p_d, tau_d = ecm_parameters_at(bp, soc, 1.0, temperature_c)
    r_s_c, r_p_c, tau_c = ecm_parameters_at(bp, soc, -1.0, temperature_c)
    return (open_circuit_voltage_at(bp, soc, temperature_c), r_s_d, r_p_d, tau_d, r_s_c, r_p_c,
            tau_c, temperature_c)


@njit
def _pack_current(pack, v_p_v, power_w):
    """The pack current for a terminal power, with the maps of its direction."""
    r_s_ohm = pack[1] if power_w >= 0.0 else pack[4]
    return current_for_power(pack[0], r_s_ohm, v_p_v, power_w)


@njit
def _evaluate(bp, cp, mp, pack, soc, v_p_v, w0, i_d0, i_q0, v_bus_v, torque_cmd_nm, resist_nm,
              brake_nm, h_s, work):
    """One step at the command torque_cmd: (w_h, turned_rad, i_d_h, i_q_h, copper_j, ac_j,
    inverter_j, charged_j, i_mean_a, i_max_a, i_min_a, v_charge_max_v, p_end_w, i_d_ref,
    i_q_ref, brake_j, pack_heat_w); work holds the nodes (time, weight, P_dc, pack current)."""
    lag_s = cp.current_lag_s
    i_d_ref, i_q_ref = current_references(cp, torque_cmd_nm, cp.pole_pairs * w0,
                                          v_bus_v / SQRT3)
    a_d = i_d_ref / cp.current_feedback_gain
    a_q = i_q_ref / cp.current_feedback_gain
    b_d = i_d0 - a_d
    b_q = i_q0 - a_q
    c0, c1, c2 = quadratic_in_lag(
        electromagnetic_torque(mp, a_d, a_q),
        electromagnetic_torque(mp, a_d + 0.5 * b_d, a_q + 0.5 * b_q),
        electromagnetic_torque(mp, a_d + b_d, a_q + b_q))
    inv_j = 1.0 / mp.inertia_kgm2
    # The shaft piece by piece of the brake's blend (models/lagged_shaft.py), each in three
    # parts (moving, standing still, moving from rest) with Gauss-Legendre nodes on each part:
    # the inverter loss, the brake's heat and the nodes of the pack current.
    breaks = brake_breaks(c0, c1, c2, lag_s, brake_nm, h_s)
    turned = 0.0
    w_a = w0
    inverter_j = 0.0
    charged_j = 0.0
    brake_j = 0.0
    n = 0
    t_a = 0.0
    for b in range(len(breaks) + 1):
        t_b = breaks[b] if b < len(breaks) else h_s
        if t_b <= t_a:
            continue
        dur = t_b - t_a
        k, d1, d2 = piece_torque(c0, c1, c2, lag_s, resist_nm, brake_nm, t_a, t_b)
        e_a = math.exp(-t_a / lag_s)
        t_stop, t_go = shaft_motion(k, d1, d2, lag_s, w_a, dur, inv_j)
        w_b = 0.0
        if t_stop > 0.0:
            turned += angle_gain(w_a, k, d1, d2, lag_s, 0.0, t_stop, inv_j)
            if t_stop >= dur:
                w_b = max(0.0, w_a + speed_gain(k, d1, d2, lag_s, 0.0, dur, inv_j))
        if t_go < dur:
            turned += angle_gain(0.0, k, d1, d2, lag_s, t_go, dur, inv_j)
            w_b = max(0.0, speed_gain(k, d1, d2, lag_s, t_go, dur, inv_j))
        for part in range(3):
            lo = 0.0 if part == 0 else (t_stop if part == 1 else t_go)
            hi = t_stop if part == 0 else (t_go if part == 1 else dur)
            if hi <= lo:
                continue
            half = 0.5 * (hi - lo)
            for g in range(len(GL_X)):
                t = lo + half * (GL_X[g] + 1.0)
                omega = speed_at(t, w_a, t_stop, t_go, k, d1, d2, lag_s, inv_j)
                ac_w, dc_w = _powers_at(cp, mp, a_d, a_q, b_d * e_a, b_q * e_a, lag_s, t,
                                        omega)
                w = half * GL_W[g]
                inverter_j += w * (dc_w - ac_w)
                if dc_w < 0.0:
                    charged_j -= w * dc_w
                if omega > 0.0 and brake_nm > 0.0:
                    brake_j += w * omega * friction_brake_nm(
                        brake_nm, omega, net_torque(c0, c1 * e_a, c2 * e_a * e_a, lag_s, t))
                work[n, 0] = t_a + t
                work[n, 1] = w
                work[n, 2] = dc_w
                n += 1
        w_a = w_b
        t_a = t_b
    turned = max(0.0, turned)
    w_h = w_a
    q0, q1, q2 = quadratic_in_lag(
        copper_loss_w(mp, a_d, a_q), copper_loss_w(mp, a_d + 0.5 * b_d, a_q + 0.5 * b_q),
        copper_loss_w(mp, a_d + b_d, a_q + b_q))
    copper_j = lag_integral(q0, q1, q2, lag_s, h_s)
    e_h = math.exp(-h_s / lag_s)
    i_d_h = a_d + b_d * e_h
    i_q_h = a_q + b_q * e_h
    # AC energy: copper + shaft work (eq. 38 times omega) + the inductances' energy change.
    ac_j = (copper_j + 0.5 * mp.inertia_kgm2 * (w_h * w_h - w0 * w0) + resist_nm * turned
            + brake_j + magnetic_energy_j(mp, i_d_h, i_q_h) - magnetic_energy_j(mp, i_d0, i_q0))
    _, p_end_w = _powers_at(cp, mp, a_d, a_q, b_d, b_q, lag_s, h_s, w_h)
    # The pack: current from the terminal power at each node (V_p first held, then along the
    # RC branch's exact path for the step's mean current), whose mean drives battery.step.
    i_mean = 0.0
    for m in range(n):
        i_mean += work[m, 1] * _pack_current(pack, v_p_v, work[m, 2])
    i_mean /= h_s
    if battery.direction_current(bp, i_mean, v_p_v) >= 0.0:
        r_p_ohm, tau_p_s = pack[2], pack[3]
    else:
        r_p_ohm, tau_p_s = pack[5], pack[6]
    i_sum = 0.0
    heat_j = 0.0
    i_max = -math.inf
    i_min = math.inf
    v_charge_max = -math.inf
    for m in range(n + 1):
        t = work[m, 0] if m < n else h_s
        p_w = work[m, 2] if m < n else p_end_w
        v_p_t = polarisation_after(v_p_v, i_mean, r_p_ohm, tau_p_s, t)
        i_a = _pack_current(pack, v_p_t, p_w)
        if m < n:
            i_sum += work[m, 1] * i_a
            work[m, 3] = i_a
            r_s_ohm = pack[1] if p_w >= 0.0 else pack[4]
            heat_j += work[m, 1] * battery.heat_w(bp, soc, pack[7], i_a,
                                                  pack[0] - i_a * r_s_ohm - v_p_t)
        i_max = max(i_max, i_a)
        i_min = min(i_min, i_a)
        if i_a < 0.0:
            v_charge_max = max(v_charge_max, p_w / i_a)
    return (w_h, turned, i_d_h, i_q_h, copper_j, ac_j, inverter_j, charged_j, i_sum / h_s,
            i_max, i_min, v_charge_max, p_end_w, i_d_ref, i_q_ref, brake_j, heat_j / h_s)


@njit
def _clipped_mean_a(cp, res, work) -> float:
    """The step's mean current with the unlimited step's current clipped to the limits: what the
    limiting loops of Algorithm 3 let through, in steady state (they act once the current
    reaches a limit, and hold it there)."""
    if res[9] <= cp.bus_current_upper_a and res[10] >= -cp.bus_current_lower_a:
        return res[8]
    total = 0.0
    duration = 0.0
    for m in range(NODES):
        if work[m, 1] == 0.0:
            break
        total += work[m, 1] * min(max(work[m, 3], -cp.bus_current_lower_a),
                                  cp.bus_current_upper_a)
        duration += work[m, 1]
    return total / duration


@njit
def _excess(cp, soc, res, clipped_mean_a, current_limited) -> float:
    """> 0 when a step breaks a battery limit: with current_limited (the unlimited step reached
    a current limit, Algorithm 3) its mean current beyond the clipped mean; below the
    regeneration SoC while charging, its peak voltage beyond the upper one (Algorithm 4)."""
    over = -1.0  # within every limit (a finite value for the root search)
    if current_limited:
        over = res[8] - clipped_mean_a if clipped_mean_a >= 0.0 else clipped_mean_a - res[8]
    if soc < cp.soc_threshold and res[10] < 0.0:
        over = max(over, res[11] - cp.bus_voltage_upper_v)
    return over


@njit
def _limited_step(bp, cp, mp, soc, temperature_c, v_p_v, w0, i_d0, i_q0, v_bus_v, torque_ref_nm,
                  resist_nm, brake_nm, h_s, work):
    """(tau_cmd, the step at it): tau_ref, or the largest |tau| below it within the limits
    (regula falsi, Illinois variant, on the fraction of tau_ref; the bracket's feasible end)."""
    for m in range(NODES):
        work[m, 1] = 0.0
    pack = _pack_maps(bp, soc, temperature_c)
    res = _evaluate(bp, cp, mp, pack, soc, v_p_v, w0, i_d0, i_q0, v_bus_v, torque_ref_nm, resist_nm,
                    brake_nm, h_s, work)
    clipped_a = _clipped_mean_a(cp, res, work)
    limited = res[9] > cp.bus_current_upper_a or res[10] < -cp.bus_current_lower_a
    f_hi = _excess(cp, soc, res, clipped_a, limited)
    if torque_ref_nm == 0.0 or f_hi <= 0.0:
        return torque_ref_nm, res
    lo, hi = 0.0, 1.0
    f_lo = _excess(cp, soc, _evaluate(bp, cp, mp, pack, soc, v_p_v, w0, i_d0, i_q0, v_bus_v, 0.0,
                                      resist_nm, brake_nm, h_s, work), clipped_a, limited)
    side = 0
    for _ in range(LIMIT_ITERATIONS):
        if f_lo > 0.0 or hi - lo < LIMIT_TOLERANCE:
            break
        mid = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        mid = min(max(mid, lo + 0.01 * (hi - lo)), hi - 0.01 * (hi - lo))
        f_mid = _excess(cp, soc, _evaluate(bp, cp, mp, pack, soc, v_p_v, w0, i_d0, i_q0, v_bus_v,
                                           mid * torque_ref_nm, resist_nm, brake_nm, h_s, work),
                        clipped_a, limited)
        if f_mid > 0.0:
            hi, f_hi = mid, f_mid
            if side == 1:
                f_lo *= 0.5
            side = 1
        else:
            lo, f_lo = mid, f_mid
            if side == -1:
                f_hi *= 0.5
            side = -1
        if abs(f_mid) < LIMIT_EXCESS_TOLERANCE:
            break
    torque_cmd = lo * torque_ref_nm
    return torque_cmd, _evaluate(bp, cp, mp, pack, soc, v_p_v, w0, i_d0, i_q0, v_bus_v, torque_cmd,
                                 resist_nm, brake_nm, h_s, work)


@njit
def _record(out, r, t_s, v_t, i_a, bs, cs, derate, vp, mp, ms, torque_ref_nm, torque_cmd_nm,
            load_nm, throttle, brake):
    record_battery(out, r, t_s, f32(v_t), f32(i_a), f32(bs.soc))
    record_battery_temperature(out, r, bs.temperature_c)
    record_thermal(out, r, cs.winding_temperature_c, cs.inverter_temperature_c, derate)
    record_motor(out, r, vp.wheel_radius_m / vp.sprocket_ratio, ms.theta_m_rad,
                 ms.omega_m_rad_s, electromagnetic_torque(mp, ms.i_d_a, ms.i_q_a))
    record_currents(out, r, ms.i_d_a, ms.i_q_a)
    record_torques(out, r, torque_ref_nm, torque_cmd_nm)
    record_held(out, r, load_nm, throttle, brake)


@njit
def _quasi_loop(bp, cp, mp, vp, rp, throttle_in, brake_in, grade, wind, target, use_rider, bs,
                cs, ms, vs, n_steps, h_s, substeps, out, energy, work):
    v_t = terminal_voltage_at(bp, bs.soc, bs.v_p_v, bs.temperature_c, 0.0)
    omega0 = ms.omega_m_rad_s
    throttle = 0.0
    brake = 0.0
    slope_n = 0.0
    torque_cmd = 0.0
    rider_integral_m = 0.0
    derate = 1.0
    _record(out, 0, 0.0, v_t, 0.0, bs, cs, derate, vp, mp, ms, 0.0, 0.0, 0.0, throttle, brake)
    for s in range(n_steps):
        if s % substeps == 0:
            j = s // substeps
            if use_rider:
                throttle, brake, rider_integral_m = rider_step(
                    rp, rider_integral_m, target[j], bike_speed_mps(vp, ms.omega_m_rad_s),
                    h_s * substeps)
                throttle = f32(throttle)
            else:
                throttle = throttle_in[j]
                brake = brake_in[j]
            brake = f32(brake)  # sensor_msgs/Joy axes[1], float32, as the fused engine
            cs = controller.reference(cp, cs, throttle, brake, ms.omega_m_rad_s, f32(bs.soc))
            vs, vo = vehicle.step(vp, vs, VehicleInputs(ms.omega_m_rad_s, grade[j], wind[j],
                                                        brake), h_s * substeps)
            ms = motor.with_load(ms, vo.load_torque_nm, vo.brake_demand_nm)
            slope_n = vo.slope_force_n
        # Thermal derating (controller.derate_factor) of the pack temperature carried at the
        # step's start, on the reference the limiter then bounds.
        derate = derate_factor(cp, cs.winding_temperature_c, cs.inverter_temperature_c,
                               f32(bs.temperature_c))
        torque_ref = cs.torque_ref_nm * derate
        w0 = ms.omega_m_rad_s
        friction_nm = mp.coulomb_friction_nm + mp.viscous_friction_nms * w0
        torque_cmd, res = _limited_step(bp, cp, mp, f32(bs.soc), bs.temperature_c, bs.v_p_v, w0,
                                        ms.i_d_a, ms.i_q_a, v_t, torque_ref,
                                        ms.load_torque_nm + friction_nm, ms.brake_demand_nm, h_s,
                                        work)
        w_h, turned, i_d_h, i_q_h, copper_j, ac_j, inverter_j, charged_j, i_mean = res[:9]
        _, soc_h, v_p_h = battery_step_at(bp, bs.soc, bs.v_p_v, bs.temperature_c, i_mean, h_s)
        temperature_h = bs.temperature_c
        if bp.heat_capacity_j_per_k > 0.0:  # the step's mean heat and airflow, held (exact)
            temperature_h = thermal_step(bp, temperature_h, res[16],
                                         bike_speed_mps(vp, turned / h_s), h_s)
        temperature_0 = bs.temperature_c
        bs = BatteryState(soc_h, v_p_h, temperature_h)
        # The controller's winding and inverter observer: the step's mean copper loss (its own
        # R_s) and inverter loss, held over the step (controller.lumped_temperature, exact).
        cs = ControllerState(
            cs.integ_d_as, cs.integ_q_as, cs.integ_ilim_nm, cs.integ_vlim_nm, cs.torque_ref_nm,
            lumped_temperature(cs.winding_temperature_c,
                               copper_j * cp.r_s_ohm / mp.r_s_ohm / h_s,
                               cp.winding_heat_capacity_j_per_k,
                               cp.winding_heat_transfer_w_per_k, cp.ambient_c, h_s),
            lumped_temperature(cs.inverter_temperature_c, inverter_j / h_s,
                               cp.inverter_heat_capacity_j_per_k,
                               cp.inverter_heat_transfer_w_per_k, cp.ambient_c, h_s))
        dc_j = ac_j + inverter_j
        add_interval_energy(energy, vp, dc_j, charged_j, dc_j, ac_j, copper_j,
                            friction_nm * turned, turned, ms.load_torque_nm, slope_n, res[15])
        ms = MotorState(i_d_h, i_q_h, w_h, ms.theta_m_rad + turned, ms.load_torque_nm,
                        ms.brake_demand_nm)
        r_s_ohm, _, _ = ecm_parameters_at(bp, bs.soc, res[12], temperature_0)
        i_end = current_for_power(open_circuit_voltage_at(bp, bs.soc, temperature_0), r_s_ohm,
                                  bs.v_p_v, res[12])
        if torque_cmd != torque_ref:  # the limiting loops hold the current at its limit
            i_end = min(max(i_end, -cp.bus_current_lower_a), cp.bus_current_upper_a)
        v_t = terminal_voltage_at(bp, bs.soc, bs.v_p_v, temperature_0, i_end)
        _record(out, s + 1, (s + 1) * h_s, v_t, i_end, bs, cs, derate, vp, mp, ms,
                cs.torque_ref_nm, torque_cmd, ms.load_torque_nm, throttle, brake)
    set_kinetic_energy(energy, mp, omega0, ms.omega_m_rad_s)


def quasi_steps(drive: DriveInputs, rider_period_s: float, duration_s: float | None,
                substeps: int) -> int:
    """Quasi-static steps of a run: the whole ride by default, never beyond it."""
    available_s = drive.rider_steps * rider_period_s
    duration_s = available_s if duration_s is None else float(duration_s)
    if duration_s <= 0 or duration_s > available_s + 1e-9:
        raise DtwinError(f'{drive.name}: duration {duration_s:g} s outside the ride\'s '
                         f'{available_s:g} s')
    if substeps < 1:
        raise DtwinError('quasistatic: substeps must be >= 1')
    return max(1, int(round(duration_s / rider_period_s * substeps)))


def run_quasistatic(models: TwinModels, drive: DriveInputs, rider_period_s: float,
                    duration_s: float | None = None, rider: RiderParams = DEFAULT_RIDER,
                    substeps: int = 1) -> RunResult:
    """The ride in quasi-static steps of rider_period_s / substeps; one record a step."""
    n_steps = quasi_steps(drive, rider_period_s, duration_s, substeps)
    out = np.empty((len(CHANNELS), n_steps + 1))
    energy = np.zeros(len(ENERGY_KEYS))
    work = np.zeros((NODES, 4))
    start = time.perf_counter()
    _quasi_loop(models.battery, models.controller, models.motor, models.vehicle, rider,
                *drive_arguments(drive), *initial_states(models, drive), n_steps,
                float(rider_period_s) / substeps, int(substeps), out, energy, work)
    wall_s = time.perf_counter() - start
    return RunResult(out, dict(zip(ENERGY_KEYS, energy.tolist(), strict=True)), n_steps, wall_s,
                     'quasistatic')


def compile_quasistatic(models: TwinModels, rider: RiderParams = DEFAULT_RIDER) -> float:
    """Compile (or load) the loop for these argument types, open loop and rider; seconds."""
    start_s = time.perf_counter()
    for target in (None, np.ones(1)):
        one = DriveInputs(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), 0.5,
                          name='warm-up', target_speed_mps=target)
        run_quasistatic(models, one, 1.0, rider=rider)
    return time.perf_counter() - start_s


class QuasistaticEngine:
    name = 'quasistatic'
    graph = False

    def run(self, request: RunRequest) -> RunResult:
        unsupported = request.graph_only()
        if unsupported:
            raise DtwinError(f'{", ".join(unsupported)}: need the 1 kHz dynamics of a graph '
                             'engine (composed or distributed), not the quasistatic engine')
        rider_period_s = request.dt_s * request.steps_per_rider
        models = request.built_models()
        rider = DEFAULT_RIDER if request.rider is None else request.rider
        compile_s = compile_quasistatic(models, rider)
        result = run_quasistatic(models, request.drive, rider_period_s,
                                 duration_s=request.duration_s, rider=rider)
        result.compile_s = compile_s
        return result


QUASISTATIC = QuasistaticEngine()

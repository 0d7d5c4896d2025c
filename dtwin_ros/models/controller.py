"""Motor controller: torque reference, FOC with MTPA and flux weakening, PI current loops, battery
current/voltage limiting and the DC-bus power balance (paper Section 3.2, eq. 6-24, 31-33,
Algorithms 1-4).

Current loop: the model-based PI of eq. 23-24 (closed loop = first-order lag of eq. 18 with time
constant T_i * K_i). Eq. 15-17 write the same gains with a 2*pi factor, i.e. a bandwidth of
1/T_i Hz; `pi_gains_eq15_17` gives them for reference, while the loop uses the eq. 23-24 form that
Table 4's "desired lag T_i = 0.5 s" describes.

Thermal derating (docs/THERMAL.md): the controller carries lumped winding and inverter
temperatures (a thermal observer, as sensorless controllers do), C dT/dt = P - hA (T - T_amb), the
winding heated by eq. 39's copper loss from its feedback currents, the inverter by its own loss
P_dc - P_ac (the efficiency map); both solved exactly per step. It scales |tau*| after the battery
limits by the smallest of three linear bands (1 below the start, 0 at the limit): winding,
inverter and pack temperature (BatteryState.temperature). Heat capacity 0 = that model off (its
temperature stays at the ambient); with every temperature below its band the factor is exactly 1.

Interface: `initial_state(p)`; `reference(p, state, throttle, brake, omega_m, soc)` at rider steps;
`step(p, state, ControllerInputs, dt_s) -> (ControllerState, ControllerOutput)` at the fast rate.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from dtwin_ros.models.jit import njit
from dtwin_ros.models.lookup import bracket, interp
from dtwin_ros.models.motor import copper_loss_w
from dtwin_ros.models.transforms import abc_to_dq, dq_to_abc

SQRT3 = math.sqrt(3.0)


class ControllerParams(NamedTuple):
    # Motor parameters as the controller knows them (Table 8, docs/DESIGN.md §4).
    r_s_ohm: float
    l_d_h: float
    l_q_h: float
    lambda_pm_wb: float
    pole_pairs: float
    # Current loop (Table 4) and inverter.
    current_lag_s: float  # T_i
    current_feedback_gain: float  # K_i of eq. 18-24 (not the integral gain of eq. 17)
    inverter_gain: float  # K_r of eq. 20-24
    stator_current_max_a: float  # i_s,max, peak
    base_speed_e_rad_s: float  # omega_base, electrical (Algorithm 2)
    # Torque reference (Algorithm 1, Section 4.3).
    soc_threshold: float  # SoC_th, fraction
    regen_min_speed_rad_s: float  # omega_th at the motor shaft
    prop_speed_axis_rad_s: np.ndarray
    prop_torque_nm: np.ndarray  # tau_prop(omega) >= 0
    brake_speed_axis_rad_s: np.ndarray
    brake_torque_nm: np.ndarray  # tau_brake(omega) <= 0
    # Battery limits (Algorithms 3-4) and their PI gains (estimates).
    bus_current_upper_a: float
    bus_current_lower_a: float
    bus_voltage_upper_v: float
    current_limit_kp_nm_per_a: float
    current_limit_ki_nm_per_as: float
    voltage_limit_kp_nm_per_v: float
    voltage_limit_ki_nm_per_vs: float
    # MTPA lookup tables indexed by |tau*| (eq. 31-32), ascending torque.
    mtpa_torque_nm: np.ndarray
    mtpa_i_d_a: np.ndarray
    mtpa_i_q_a: np.ndarray
    # Inverter efficiency map (Figure 6 grid): eff[i_torque, j_speed].
    eff_torque_axis_nm: np.ndarray
    eff_speed_axis_rpm: np.ndarray
    eff_map: np.ndarray
    # Thermal observer and derating (module doc); heat capacity 0 = that model off.
    winding_heat_capacity_j_per_k: float = 0.0
    winding_heat_transfer_w_per_k: float = 0.0
    inverter_heat_capacity_j_per_k: float = 0.0
    inverter_heat_transfer_w_per_k: float = 0.0
    ambient_c: float = 25.0
    winding_derate_start_c: float = 140.0  # derate bands: full torque below start, 0 at limit
    winding_limit_c: float = 160.0
    inverter_derate_start_c: float = 85.0
    inverter_limit_c: float = 100.0
    pack_derate_start_c: float = 55.0
    pack_limit_c: float = 65.0
    # Current-loop sub-steps per fast step (models/current_loop.py); 1 = the paper's loop.
    current_loop_steps: int = 1


class ControllerState(NamedTuple):
    integ_d_as: float  # integral of (i_d* - K_i i_d), A s (eq. 23)
    integ_q_as: float  # integral of (i_q* - K_i i_q), A s (eq. 24)
    integ_ilim_nm: float  # current-limit PI integrator, N m (<= 0)
    integ_vlim_nm: float  # voltage-limit PI integrator, N m (<= 0)
    torque_ref_nm: float  # tau_ref of Algorithm 1, held between rider steps
    winding_temperature_c: float  # the observer's stator winding temperature, deg C
    inverter_temperature_c: float  # inverter (power stage) temperature, deg C


class ControllerInputs(NamedTuple):
    """The previous step's feedback: the pack state as carried and the motor's angle, speed and
    phase currents. In real time the motor feedback may be older than step k - 1."""

    bus_voltage_v: float
    bus_current_a: float  # paper sign (+ = discharge)
    soc: float
    i_a_a: float
    i_b_a: float
    i_c_a: float
    theta_m_rad: float  # rotor angle the currents were measured at
    omega_m_rad_s: float
    feedback_age_steps: int  # steps the motor feedback is older than k - 1 (0 in lockstep)
    new_feedback: bool  # False: the same feedback as last step (integrators hold)
    battery_temperature_c: float  # pack temperature as carried, deg C (derating)


class ControllerOutput(NamedTuple):
    v_a_v: float
    v_b_v: float
    v_c_v: float
    bus_current_a: float  # I_bus drawn from the battery, paper sign (+ = discharge)
    torque_cmd_nm: float  # tau* after limiting
    i_d_ref_a: float
    i_q_ref_a: float
    i_d_a: float  # feedback currents (eq. 13-14)
    i_q_a: float
    v_d_v: float
    v_q_v: float
    ac_power_w: float  # 3/2 (v_d i_d + v_q i_q), into the motor
    dc_power_w: float  # drawn from the DC bus
    copper_loss_w: float  # eq. 39 from the controller's R_s and feedback (its estimate only)
    derate: float  # thermal derating factor applied to |tau*|, 0-1 (1 = none)


def initial_state(p: ControllerParams) -> ControllerState:
    """Integrators empty, no torque requested, winding and inverter at the ambient."""
    return ControllerState(0.0, 0.0, 0.0, 0.0, 0.0, p.ambient_c, p.ambient_c)


@njit
def lumped_temperature(temperature_c: float, heat_w: float, c_j_per_k: float,
                       h_a_w_per_k: float, ambient_c: float, dt_s: float) -> float:
    """C dT/dt = P - hA (T - T_amb) over dt with P held (exact); C = 0: the model is off."""
    if c_j_per_k <= 0.0:
        return temperature_c
    if h_a_w_per_k <= 0.0:
        return temperature_c + heat_w * dt_s / c_j_per_k
    t_inf_c = ambient_c + heat_w / h_a_w_per_k
    return t_inf_c + (temperature_c - t_inf_c) * math.exp(-h_a_w_per_k * dt_s / c_j_per_k)


@njit
def derate_band(temperature_c: float, start_c: float, limit_c: float) -> float:
    """1 below start, 0 at and above limit, linear between (a controller's derating curve)."""
    if temperature_c <= start_c:
        return 1.0
    if temperature_c >= limit_c:
        return 0.0
    return (limit_c - temperature_c) / (limit_c - start_c)


@njit
def derate_factor(p: ControllerParams, winding_c: float, inverter_c: float,
                  pack_c: float) -> float:
    """The smallest of the winding, inverter and pack bands (a NaN pack temperature: none)."""
    f = min(derate_band(winding_c, p.winding_derate_start_c, p.winding_limit_c),
            derate_band(inverter_c, p.inverter_derate_start_c, p.inverter_limit_c))
    if pack_c == pack_c:
        f = min(f, derate_band(pack_c, p.pack_derate_start_c, p.pack_limit_c))
    return f


def pi_gains_eq15_17(
    r_s_ohm: float, l_d_h: float, l_q_h: float, lag_s: float
) -> tuple[float, float, float]:
    """(K_p,d, K_p,q, K_i) of eq. 15-17."""
    w = 2.0 * math.pi / lag_s
    return l_d_h * w, l_q_h * w, r_s_ohm * w


def mtpa_tables(
    lambda_pm_wb: float, l_d_h: float, l_q_h: float, pole_pairs: float, i_s_max_a: float,
    points: int = 201,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Torque-indexed MTPA tables (torque, i_d, i_q) for |i_s| from 0 to i_s,max.

    Eq. 31-32 evaluated for each current magnitude, with (L_q - L_d) in the denominators: as
    printed, (L_d - L_q) with Table 8's L_d < L_q selects the other root (i_d ~ -33 kA). The
    torque follows from eq. 37; for a saliency-free motor (L_d = L_q) MTPA is i_d = 0.
    """
    i_s = np.linspace(0.0, i_s_max_a, points)
    saliency_h = l_q_h - l_d_h
    if saliency_h == 0.0:
        i_d = np.zeros_like(i_s)
    else:
        a = lambda_pm_wb / (4.0 * saliency_h)
        i_d = a - np.sign(a) * np.sqrt(a * a + i_s**2 / 2.0)  # eq. 31
    i_q = np.sqrt(np.maximum(i_s**2 - i_d**2, 0.0))  # eq. 32
    torque = 1.5 * pole_pairs * (lambda_pm_wb * i_q + (l_d_h - l_q_h) * i_d * i_q)  # eq. 37
    if np.any(np.diff(torque) <= 0):
        raise ValueError('MTPA torque must rise with stator current')
    return torque, i_d, i_q


@njit
def torque_reference(
    p: ControllerParams, throttle: float, brake: float, omega_m_rad_s: float, soc: float
) -> float:
    """Algorithm 1, evaluated at the rider rate (1 Hz). Any brake demand > 0 is the pressed lever
    (the logical brake signal); the friction brake supplies the rest (models/vehicle.py)."""
    if brake > 0.0 and soc < p.soc_threshold and omega_m_rad_s >= p.regen_min_speed_rad_s:
        return interp(omega_m_rad_s, p.brake_speed_axis_rad_s, p.brake_torque_nm)
    if throttle > 0.0:
        return interp(omega_m_rad_s, p.prop_speed_axis_rad_s, p.prop_torque_nm) * throttle
    return 0.0


@njit
def inverter_efficiency(p: ControllerParams, torque_nm: float, speed_rpm: float) -> float:
    """Bilinear lookup of the efficiency map at (|tau|, |n|), clamped to the grid."""
    tq = p.eff_torque_axis_nm
    sp = p.eff_speed_axis_rpm
    x = min(max(abs(torque_nm), tq[0]), tq[-1])
    y = min(max(abs(speed_rpm), sp[0]), sp[-1])
    i = bracket(x, tq)
    j = bracket(y, sp)
    fx = (x - tq[i]) / (tq[i + 1] - tq[i])
    fy = (y - sp[j]) / (sp[j + 1] - sp[j])
    e = p.eff_map
    low = e[i, j] * (1.0 - fy) + e[i, j + 1] * fy
    high = e[i + 1, j] * (1.0 - fy) + e[i + 1, j + 1] * fy
    return low * (1.0 - fx) + high * fx


@njit
def dc_power_w(p: ControllerParams, ac_power_w: float, i_d_a: float, i_q_a: float,
               omega_m_rad_s: float) -> float:
    """DC-bus power for the AC power into the motor: the inverter efficiency map (Figure 6) at
    the torque the controller estimates from the currents (eq. 37) and the speed; motoring
    draws P_ac / eta, regeneration returns P_ac * eta."""
    torque_est = 1.5 * p.pole_pairs * (p.lambda_pm_wb * i_q_a
                                       + (p.l_d_h - p.l_q_h) * i_d_a * i_q_a)
    eff = inverter_efficiency(p, torque_est, omega_m_rad_s * 30.0 / math.pi)
    return ac_power_w / eff if ac_power_w >= 0.0 else ac_power_w * eff


@njit
def limit_torque(
    p: ControllerParams, torque_ref_nm: float, bus_current_a: float, bus_voltage_v: float,
    soc: float, integ_ilim_nm: float, integ_vlim_nm: float, dt_s: float,
) -> tuple[float, float, float]:
    """Battery current (Algorithm 3) and voltage (Algorithm 4) limiting PI loops.

    Each loop's integrator is clamped to <= 0 and its output to a torque *reduction* >= 0, so the
    loops only ever reduce |tau*|. Returns (tau_cmd, integ_ilim, integ_vlim).
    """
    if bus_current_a > 0.0:
        e_i = p.bus_current_upper_a - bus_current_a
    elif bus_current_a < 0.0:
        e_i = p.bus_current_lower_a - abs(bus_current_a)
    else:
        e_i = 0.0
    if bus_current_a < 0.0 and soc < p.soc_threshold:
        e_v = p.bus_voltage_upper_v - bus_voltage_v
    else:
        e_v = 0.0
    integ_ilim_nm = min(0.0, integ_ilim_nm + p.current_limit_ki_nm_per_as * e_i * dt_s)
    integ_vlim_nm = min(0.0, integ_vlim_nm + p.voltage_limit_ki_nm_per_vs * e_v * dt_s)
    reduction = max(0.0, -(p.current_limit_kp_nm_per_a * e_i + integ_ilim_nm)) + max(
        0.0, -(p.voltage_limit_kp_nm_per_v * e_v + integ_vlim_nm)
    )
    magnitude = max(0.0, abs(torque_ref_nm) - reduction)
    return math.copysign(magnitude, torque_ref_nm), integ_ilim_nm, integ_vlim_nm


@njit
def current_references(
    p: ControllerParams, torque_nm: float, omega_e_rad_s: float, v_s_max_v: float
) -> tuple[float, float]:
    """(i_d*, i_q*) by Algorithm 2: MTPA tables below base speed, eq. 33 above."""
    t_abs = abs(torque_nm)
    if abs(omega_e_rad_s) <= p.base_speed_e_rad_s:
        i_d = interp(t_abs, p.mtpa_torque_nm, p.mtpa_i_d_a)
        i_q = interp(t_abs, p.mtpa_torque_nm, p.mtpa_i_q_a)
        return i_d, math.copysign(i_q, torque_nm)
    i_s_max = p.stator_current_max_a
    ld, lq, lam = p.l_d_h, p.l_q_h, p.lambda_pm_wb
    k = lam * lam + lq * lq * i_s_max * i_s_max - (v_s_max_v / omega_e_rad_s) ** 2
    den = ld * ld - lq * lq
    if den == 0.0:
        i_d_fw = -k / (2.0 * lam * ld)  # limit of eq. 33 as L_d -> L_q
    else:
        disc = (lam * ld) ** 2 - den * k
        i_d_fw = (-lam * ld + math.sqrt(disc)) / den if disc >= 0.0 else -i_s_max  # eq. 33
    i_d_fw = max(min(i_d_fw, 0.0), -i_s_max)
    i_q_fw = math.sqrt(i_s_max * i_s_max - i_d_fw * i_d_fw)
    tau_fw = 1.5 * p.pole_pairs * (lam * i_q_fw + (ld - lq) * i_d_fw * i_q_fw)
    if abs(tau_fw) < t_abs:
        return i_d_fw, math.copysign(i_q_fw, torque_nm)
    return i_d_fw, torque_nm / (1.5 * p.pole_pairs * (lam + (ld - lq) * i_d_fw))


@njit
def reference(
    p: ControllerParams, s: ControllerState, throttle: float, brake: float, omega_m_rad_s: float,
    soc: float,
) -> ControllerState:
    """The state with a new torque reference (Algorithm 1), at a rider step."""
    return ControllerState(s.integ_d_as, s.integ_q_as, s.integ_ilim_nm, s.integ_vlim_nm,
                           torque_reference(p, throttle, brake, omega_m_rad_s, soc),
                           s.winding_temperature_c, s.inverter_temperature_c)


@njit
def step(
    p: ControllerParams, s: ControllerState, u: ControllerInputs, dt_s: float
) -> tuple[ControllerState, ControllerOutput]:
    """One fast-loop step from the previous step's battery and motor feedback.

    Feedback older than step k - 1 (real time, across processes): the currents are taken at the
    angle they were measured at and the voltages set at the angle extrapolated to k - 1
    (theta + age omega dt), since a stale angle (omega_e dt is up to 2 rad per step at top speed)
    turns the voltage vector against the back-EMF. Without new feedback the current-loop
    integrators hold (the same error is not integrated twice). In lockstep neither applies.
    """
    omega_e = p.pole_pairs * u.omega_m_rad_s  # eq. 36
    theta_e = p.pole_pairs * u.theta_m_rad
    i_d, i_q = abc_to_dq(u.i_a_a, u.i_b_a, u.i_c_a, theta_e)  # eq. 11-14
    if u.feedback_age_steps > 0:
        theta_e = p.pole_pairs * (u.theta_m_rad + u.feedback_age_steps * u.omega_m_rad_s * dt_s)
    bus_voltage_v = u.bus_voltage_v
    torque_cmd, integ_ilim, integ_vlim = limit_torque(
        p, s.torque_ref_nm, u.bus_current_a, bus_voltage_v, u.soc, s.integ_ilim_nm,
        s.integ_vlim_nm, dt_s,
    )
    derate = derate_factor(p, s.winding_temperature_c, s.inverter_temperature_c,
                           u.battery_temperature_c)
    if derate < 1.0:
        torque_cmd *= derate
    v_s_max = bus_voltage_v / SQRT3  # space-vector modulation limit
    i_d_ref, i_q_ref = current_references(p, torque_cmd, omega_e, v_s_max)
    # Model-based PI current controllers (eq. 23-24).
    ti_ki = p.current_lag_s * p.current_feedback_gain
    e_d = i_d_ref - p.current_feedback_gain * i_d
    e_q = i_q_ref - p.current_feedback_gain * i_q
    if u.new_feedback:
        integ_d = s.integ_d_as + e_d * dt_s
        integ_q = s.integ_q_as + e_q * dt_s
    else:
        integ_d = s.integ_d_as
        integ_q = s.integ_q_as
    v_d = (p.r_s_ohm / ti_ki * integ_d + p.l_d_h / ti_ki * e_d - omega_e * p.l_q_h * i_q)
    v_q = (p.r_s_ohm / ti_ki * integ_q + p.l_q_h / ti_ki * e_q
           + omega_e * (p.lambda_pm_wb + p.l_d_h * i_d))
    v_d /= p.inverter_gain
    v_q /= p.inverter_gain
    v_mag = math.sqrt(v_d * v_d + v_q * v_q)
    if v_mag > v_s_max:  # saturate the voltage vector; hold the integrators (anti-windup)
        scale = v_s_max / v_mag
        v_d *= scale
        v_q *= scale
        integ_d = s.integ_d_as
        integ_q = s.integ_q_as
    v_a, v_b, v_c = dq_to_abc(v_d, v_q, theta_e)  # eq. 6-10
    # DC bus from the power balance with the inverter efficiency map (Figure 6).
    ac_power = 1.5 * (v_d * i_d + v_q * i_q)
    dc_power = dc_power_w(p, ac_power, i_d, i_q, u.omega_m_rad_s)
    i_bus = dc_power / bus_voltage_v
    copper_w = copper_loss_w(p, i_d, i_q)  # eq. 39 with the controller's R_s
    winding_c = lumped_temperature(s.winding_temperature_c, copper_w,
                                   p.winding_heat_capacity_j_per_k,
                                   p.winding_heat_transfer_w_per_k, p.ambient_c, dt_s)
    inverter_c = lumped_temperature(s.inverter_temperature_c, dc_power - ac_power,
                                    p.inverter_heat_capacity_j_per_k,
                                    p.inverter_heat_transfer_w_per_k, p.ambient_c, dt_s)
    state = ControllerState(integ_d, integ_q, integ_ilim, integ_vlim, s.torque_ref_nm, winding_c,
                            inverter_c)
    out = ControllerOutput(
        v_a, v_b, v_c, i_bus, torque_cmd, i_d_ref, i_q_ref, i_d, i_q, v_d, v_q, ac_power, dc_power,
        copper_w, derate,
    )
    return state, out

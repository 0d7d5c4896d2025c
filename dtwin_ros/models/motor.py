"""IPMSM dq model with drivetrain mechanics (paper eq. 34-40).

The dq electrical equations (eq. 34-35) are integrated exactly over each step for the voltage
held in the rotor frame during it, at the step's speed: at a given speed they are linear,
di/dt = A(omega_e) i + b, and `electrical_step` applies the closed-form 2x2 matrix exponential,
so the plant is right for any controller and any omega_e dt (docs/MOTOR.md). Speed uses the new
torque (semi-implicit Euler) and the angle the new speed. The rotor angle is kept unwrapped (it
doubles as the odometer: distance = r_wheel / N_sprocket * theta_m).

Interface: `initial_state(p, omega_m)`; `with_load(state, tau_l, brake_demand_nm)` when the
vehicle's load or the rider's brake demand changes;
`step(p, state, MotorInputs, dt_s) -> (MotorState, MotorOutput)`; `output(p, state)` for step 0;
`electrical_step(p, i_d, i_q, v_d, v_q, omega_e, dt_s)` for the currents alone.
A command computed for another rotor angle than the present one (real time: a late command) is
held in the rotor frame, i.e. re-projected to the present angle.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from dtwin_ros.models.jit import njit
from dtwin_ros.models.transforms import abc_to_dq, dq_to_abc


class MotorParams(NamedTuple):
    r_s_ohm: float  # stator resistance per phase (Table 8)
    l_d_h: float  # d-axis inductance (Table 8)
    l_q_h: float  # q-axis inductance (Table 8)
    lambda_pm_wb: float  # permanent-magnet flux linkage (Table 8)
    pole_pairs: float  # P (estimate, docs/DESIGN.md §4)
    inertia_kgm2: float  # J of the loaded motorcycle at the motor shaft (eq. 38)
    coulomb_friction_nm: float  # tau_f (Table 9)
    viscous_friction_nms: float  # B (Section 4.4: negligible)


class MotorState(NamedTuple):
    i_d_a: float
    i_q_a: float
    omega_m_rad_s: float
    theta_m_rad: float  # unwrapped
    load_torque_nm: float  # tau_l at the shaft in force (held between the vehicle's updates)
    brake_demand_nm: float  # rider's brake demand at the shaft, >= 0 (held likewise)


class MotorInputs(NamedTuple):
    v_a_v: float  # phase voltages commanded for this step
    v_b_v: float
    v_c_v: float
    command_theta_m_rad: float  # rotor angle the command was computed for


class MotorOutput(NamedTuple):
    torque_e_nm: float  # tau_e (eq. 37)
    i_a_a: float  # phase currents fed back to the controller
    i_b_a: float
    i_c_a: float


def initial_state(p: MotorParams, omega_m_rad_s: float = 0.0) -> MotorState:
    """No current, at the rotor angle 0, no load yet."""
    return MotorState(0.0, 0.0, float(omega_m_rad_s), 0.0, 0.0, 0.0)


@njit
def electromagnetic_torque(p: MotorParams, i_d_a: float, i_q_a: float) -> float:
    """tau_e = 3/2 P [lambda_pm i_q + (L_d - L_q) i_d i_q] (eq. 37)."""
    return 1.5 * p.pole_pairs * (p.lambda_pm_wb * i_q_a + (p.l_d_h - p.l_q_h) * i_d_a * i_q_a)


@njit
def copper_loss_w(p: MotorParams, i_d_a: float, i_q_a: float) -> float:
    """P_copper = 3/2 R_s (i_d^2 + i_q^2) (eq. 39)."""
    return 1.5 * p.r_s_ohm * (i_d_a * i_d_a + i_q_a * i_q_a)


@njit
def dq_voltages(
    p: MotorParams, i_d_a: float, i_q_a: float, di_d_a_s: float, di_q_a_s: float,
    omega_m_rad_s: float,
) -> tuple[float, float]:
    """(v_d, v_q) that drive the currents at the rates di/dt at this speed: eq. 34-35 solved
    for the voltages (their steady state with di/dt = 0)."""
    omega_e = p.pole_pairs * omega_m_rad_s  # eq. 36
    v_d = p.r_s_ohm * i_d_a + p.l_d_h * di_d_a_s - omega_e * p.l_q_h * i_q_a
    v_q = (p.r_s_ohm * i_q_a + p.l_q_h * di_q_a_s
           + omega_e * (p.l_d_h * i_d_a + p.lambda_pm_wb))
    return v_d, v_q


@njit
def magnetic_energy_j(p: MotorParams, i_d_a: float, i_q_a: float) -> float:
    """Energy in the stator inductances, 3/2 * 1/2 (L_d i_d^2 + L_q i_q^2), J (dq frame)."""
    return 0.75 * (p.l_d_h * i_d_a * i_d_a + p.l_q_h * i_q_a * i_q_a)


@njit
def mechanical_loss_w(p: MotorParams, omega_m_rad_s: float) -> float:
    """P_mech = omega_m^2 B + |omega_m| tau_f (eq. 40)."""
    return omega_m_rad_s * omega_m_rad_s * p.viscous_friction_nms + abs(
        omega_m_rad_s
    ) * p.coulomb_friction_nm


@njit
def friction_brake_nm(brake_demand_nm: float, omega_m_rad_s: float,
                      torque_e_nm: float) -> float:
    """The friction brake's torque at the shaft (>= 0): the demand less the regeneration the
    motor gives while it turns (regeneration first, Algorithm 1; friction for the rest); at rest
    the whole demand holds (a standing motor's torque is no brake)."""
    if brake_demand_nm <= 0.0:
        return 0.0
    if omega_m_rad_s == 0.0:
        return brake_demand_nm
    regen_nm = max(0.0, -math.copysign(1.0, omega_m_rad_s) * torque_e_nm)
    return max(0.0, brake_demand_nm - regen_nm)


@njit
def shaft_acceleration(
    p: MotorParams, torque_e_nm: float, omega_m_rad_s: float, load_torque_nm: float,
    brake_torque_nm: float,
) -> float:
    """d omega_m / dt of eq. 38, with Coulomb friction and the friction brake opposing motion and
    sticking at rest (the brake holds up to its torque). The road load acts while the shaft
    turns (eq. 46: none at rest), so a load held from a rider step cannot push a stopped bike
    backwards."""
    if omega_m_rad_s == 0.0:
        load_torque_nm = 0.0
    drive_nm = torque_e_nm - p.viscous_friction_nms * omega_m_rad_s - load_torque_nm
    dry_nm = p.coulomb_friction_nm + brake_torque_nm
    if omega_m_rad_s > 0.0:
        return (drive_nm - dry_nm) / p.inertia_kgm2
    if omega_m_rad_s < 0.0:
        return (drive_nm + dry_nm) / p.inertia_kgm2
    if abs(drive_nm) <= dry_nm:
        return 0.0
    return (drive_nm - math.copysign(dry_nm, drive_nm)) / p.inertia_kgm2


@njit
def with_load(s: MotorState, load_torque_nm: float, brake_demand_nm: float) -> MotorState:
    """The state with a new load torque and brake demand at the shaft (the vehicle's, at rider
    steps)."""
    return MotorState(s.i_d_a, s.i_q_a, s.omega_m_rad_s, s.theta_m_rad, load_torque_nm,
                      brake_demand_nm)


# Below this |eigenvalue spread| * dt the exponential's sin(x)/x, sinh(x)/x use their series.
_SERIES_LIMIT = 1e-4


@njit
def electrical_step(
    p: MotorParams, i_d_a: float, i_q_a: float, v_d_v: float, v_q_v: float,
    omega_e_rad_s: float, dt_s: float,
) -> tuple[float, float]:
    """Currents after dt_s of eq. 34-35 with v_d, v_q and omega_e held, solved exactly.

    i' = A i + b with A = [[-R/L_d, omega_e L_q/L_d], [-omega_e L_d/L_q, -R/L_q]] and
    b = [v_d/L_d, (v_q - omega_e lambda_pm)/L_q]; det A = R^2/(L_d L_q) + omega_e^2 > 0, so the
    steady state i_ss = -A^-1 b exists and i(dt) = i_ss + exp(A dt) (i(0) - i_ss). With
    m = tr(A)/2 and N = A - m I (N^2 = disc I, disc = delta^2 - omega_e^2, delta = R/2
    (1/L_q - 1/L_d)): exp(A dt) = e^(m dt) [c I + s N], c = cos or cosh(sqrt|disc| dt),
    s = sin or sinh(sqrt|disc| dt)/sqrt|disc|; L_d = L_q gives delta = 0, a pure rotation.
    """
    r, ld, lq = p.r_s_ohm, p.l_d_h, p.l_q_h
    w = omega_e_rad_s
    a11 = -r / ld
    a12 = w * lq / ld
    a21 = -w * ld / lq
    a22 = -r / lq
    b1 = v_d_v / ld
    b2 = (v_q_v - w * p.lambda_pm_wb) / lq
    det = a11 * a22 - a12 * a21
    ss_d = (a12 * b2 - a22 * b1) / det  # -A^-1 b
    ss_q = (a21 * b1 - a11 * b2) / det
    m = 0.5 * (a11 + a22)
    delta = 0.5 * (a11 - a22)
    disc = delta * delta + a12 * a21
    x = math.sqrt(abs(disc)) * dt_s
    if x < _SERIES_LIMIT:  # cos/cosh(x) ~ 1 + sign x^2/2, sin/sinh(x)/x ~ 1 + sign x^2/6
        sign = 1.0 if disc > 0.0 else -1.0
        c = 1.0 + sign * 0.5 * x * x
        s = dt_s * (1.0 + sign * x * x / 6.0)
    elif disc > 0.0:
        c = math.cosh(x)
        s = math.sinh(x) / x * dt_s
    else:
        c = math.cos(x)
        s = math.sin(x) / x * dt_s
    decay = math.exp(m * dt_s)
    e_d = i_d_a - ss_d
    e_q = i_q_a - ss_q
    i_d_new = ss_d + decay * ((c + s * delta) * e_d + s * a12 * e_q)
    i_q_new = ss_q + decay * (s * a21 * e_d + (c - s * delta) * e_q)
    return i_d_new, i_q_new


@njit
def step(
    p: MotorParams, s: MotorState, u: MotorInputs, dt_s: float
) -> tuple[MotorState, MotorOutput]:
    """One step with phase voltages v_abc[n] (held in the rotor frame over the step) and the load
    torque in force."""
    v_a, v_b, v_c = u.v_a_v, u.v_b_v, u.v_c_v
    if u.command_theta_m_rad != s.theta_m_rad:  # hold the command in the rotor frame
        v_d, v_q = abc_to_dq(v_a, v_b, v_c, p.pole_pairs * u.command_theta_m_rad)
        v_a, v_b, v_c = dq_to_abc(v_d, v_q, p.pole_pairs * s.theta_m_rad)
    omega = s.omega_m_rad_s
    v_d, v_q = abc_to_dq(v_a, v_b, v_c, p.pole_pairs * s.theta_m_rad)
    i_d_new, i_q_new = electrical_step(p, s.i_d_a, s.i_q_a, v_d, v_q, p.pole_pairs * omega,
                                       dt_s)  # eq. 34-36
    torque_e_nm = electromagnetic_torque(p, i_d_new, i_q_new)
    brake_nm = friction_brake_nm(s.brake_demand_nm, omega, torque_e_nm)
    omega_new = omega + dt_s * shaft_acceleration(p, torque_e_nm, omega, s.load_torque_nm,
                                                  brake_nm)
    if omega * omega_new < 0.0:  # friction and brake cannot reverse the shaft: it stops
        omega_new = 0.0
    theta_new = s.theta_m_rad + dt_s * omega_new
    i_a, i_b, i_c = phase_currents(p, i_d_new, i_q_new, theta_new)
    return (MotorState(i_d_new, i_q_new, omega_new, theta_new, s.load_torque_nm,
                       s.brake_demand_nm),
            MotorOutput(torque_e_nm, i_a, i_b, i_c))


@njit
def output(p: MotorParams, s: MotorState) -> MotorOutput:
    """Torque and phase currents of a state (step 0)."""
    i_a, i_b, i_c = phase_currents(p, s.i_d_a, s.i_q_a, s.theta_m_rad)
    return MotorOutput(electromagnetic_torque(p, s.i_d_a, s.i_q_a), i_a, i_b, i_c)


@njit
def phase_currents(
    p: MotorParams, i_d_a: float, i_q_a: float, theta_m_rad: float
) -> tuple[float, float, float]:
    """Stator-frame currents fed back to the controller (inverse of eq. 11-14)."""
    return dq_to_abc(i_d_a, i_q_a, p.pole_pairs * theta_m_rad)


@njit
def drive_currents(
    p: MotorParams, interval_s, v_d_v, v_q_v, omega_e_rad_s, i_d_a, i_q_a, torque_e_nm,
) -> None:
    """The currents and torque (eq. 37) of an open-loop run, in place: sample i + 1 from sample
    i with the voltage and speed of sample i held over interval_s[i] (`electrical_step`);
    i_d_a[0], i_q_a[0] hold the initial currents on entry. A dynamometer run: the speed is
    imposed, not integrated."""
    torque_e_nm[0] = electromagnetic_torque(p, i_d_a[0], i_q_a[0])
    for i in range(interval_s.shape[0]):
        i_d_a[i + 1], i_q_a[i + 1] = electrical_step(
            p, i_d_a[i], i_q_a[i], v_d_v[i], v_q_v[i], omega_e_rad_s[i], interval_s[i])
        torque_e_nm[i + 1] = electromagnetic_torque(p, i_d_a[i + 1], i_q_a[i + 1])

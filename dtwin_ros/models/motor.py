"""IPMSM dq model with drivetrain mechanics (paper eq. 34-40).

Electrical states are integrated with forward Euler at the fast rate, the same discretisation as a
discrete Simulink PMSM block: with the controller's decoupling terms (eq. 23-24) computed from the
same step's feedback the cross-coupling cancels exactly, so the closed current loop is the
discrete first-order lag of eq. 18. Speed uses the new torque (semi-implicit Euler) and the angle
the new speed. The rotor angle is kept unwrapped (it doubles as the odometer: distance =
r_wheel / N_sprocket * theta_m).

Interface: `initial_state(p, omega_m)`; `with_load(state, tau_l, brake_demand_nm)` when the
vehicle's load or the rider's brake demand changes;
`step(p, state, MotorInputs, dt_s) -> (MotorState, MotorOutput)`; `output(p, state)` for step 0.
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


@njit
def step(
    p: MotorParams, s: MotorState, u: MotorInputs, dt_s: float
) -> tuple[MotorState, MotorOutput]:
    """One step with phase voltages v_abc[n] and the load torque in force."""
    v_a, v_b, v_c = u.v_a_v, u.v_b_v, u.v_c_v
    if u.command_theta_m_rad != s.theta_m_rad:  # hold the command in the rotor frame
        v_d, v_q = abc_to_dq(v_a, v_b, v_c, p.pole_pairs * u.command_theta_m_rad)
        v_a, v_b, v_c = dq_to_abc(v_d, v_q, p.pole_pairs * s.theta_m_rad)
    omega = s.omega_m_rad_s
    omega_e = p.pole_pairs * omega  # eq. 36
    v_d, v_q = abc_to_dq(v_a, v_b, v_c, p.pole_pairs * s.theta_m_rad)
    di_d = v_d / p.l_d_h - p.r_s_ohm / p.l_d_h * s.i_d_a + p.l_q_h / p.l_d_h * omega_e * s.i_q_a
    di_q = (
        v_q / p.l_q_h
        - p.r_s_ohm / p.l_q_h * s.i_q_a
        - p.l_d_h / p.l_q_h * omega_e * s.i_d_a
        - p.lambda_pm_wb * omega_e / p.l_q_h
    )  # eq. 34-35
    i_d_new = s.i_d_a + dt_s * di_d
    i_q_new = s.i_q_a + dt_s * di_q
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

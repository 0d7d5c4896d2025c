"""IPMSM dq model with drivetrain mechanics (paper eq. 34-40).

Electrical states are integrated with forward Euler at the fast rate, the same discretisation as a
discrete Simulink PMSM block: with the controller's decoupling terms (eq. 23-24) computed from the
same step's feedback the cross-coupling cancels exactly, so the closed current loop is the
discrete first-order lag of eq. 18. Speed uses the new torque (semi-implicit Euler) and the angle
the new speed. The rotor angle is kept unwrapped (it doubles as the odometer: distance =
r_wheel / N_sprocket * theta_m).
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
    pole_pairs: float  # P (estimate, DESIGN.md §4)
    inertia_kgm2: float  # J of the loaded motorcycle at the motor shaft (eq. 38)
    coulomb_friction_nm: float  # tau_f (Table 9)
    viscous_friction_nms: float  # B (Section 4.4: negligible)


@njit
def electromagnetic_torque(p: MotorParams, i_d_a: float, i_q_a: float) -> float:
    """tau_e = 3/2 P [lambda_pm i_q + (L_d - L_q) i_d i_q] (eq. 37)."""
    return 1.5 * p.pole_pairs * (p.lambda_pm_wb * i_q_a + (p.l_d_h - p.l_q_h) * i_d_a * i_q_a)


@njit
def copper_loss_w(p: MotorParams, i_d_a: float, i_q_a: float) -> float:
    """P_copper = 3/2 R_s (i_d^2 + i_q^2) (eq. 39)."""
    return 1.5 * p.r_s_ohm * (i_d_a * i_d_a + i_q_a * i_q_a)


@njit
def mechanical_loss_w(p: MotorParams, omega_m_rad_s: float) -> float:
    """P_mech = omega_m^2 B + |omega_m| tau_f (eq. 40)."""
    return omega_m_rad_s * omega_m_rad_s * p.viscous_friction_nms + abs(
        omega_m_rad_s
    ) * p.coulomb_friction_nm


@njit
def shaft_acceleration(
    p: MotorParams, torque_e_nm: float, omega_m_rad_s: float, load_torque_nm: float
) -> float:
    """d omega_m / dt of eq. 38, with Coulomb friction opposing motion and sticking at rest."""
    drive_nm = torque_e_nm - p.viscous_friction_nms * omega_m_rad_s - load_torque_nm
    if omega_m_rad_s > 0.0:
        return (drive_nm - p.coulomb_friction_nm) / p.inertia_kgm2
    if omega_m_rad_s < 0.0:
        return (drive_nm + p.coulomb_friction_nm) / p.inertia_kgm2
    if abs(drive_nm) <= p.coulomb_friction_nm:
        return 0.0
    return (drive_nm - math.copysign(p.coulomb_friction_nm, drive_nm)) / p.inertia_kgm2


@njit
def motor_step(
    p: MotorParams,
    i_d_a: float,
    i_q_a: float,
    omega_m_rad_s: float,
    theta_m_rad: float,
    v_a_v: float,
    v_b_v: float,
    v_c_v: float,
    load_torque_nm: float,
    dt_s: float,
) -> tuple[float, float, float, float, float]:
    """One step with phase voltages v_abc[n] and load torque; returns
    (i_d[n], i_q[n], omega_m[n], theta_m[n], tau_e[n])."""
    omega_e = p.pole_pairs * omega_m_rad_s  # eq. 36
    v_d, v_q = abc_to_dq(v_a_v, v_b_v, v_c_v, p.pole_pairs * theta_m_rad)
    di_d = v_d / p.l_d_h - p.r_s_ohm / p.l_d_h * i_d_a + p.l_q_h / p.l_d_h * omega_e * i_q_a  # 34
    di_q = (
        v_q / p.l_q_h
        - p.r_s_ohm / p.l_q_h * i_q_a
        - p.l_d_h / p.l_q_h * omega_e * i_d_a
        - p.lambda_pm_wb * omega_e / p.l_q_h
    )  # eq. 35
    i_d_new = i_d_a + dt_s * di_d
    i_q_new = i_q_a + dt_s * di_q
    torque_e_nm = electromagnetic_torque(p, i_d_new, i_q_new)
    omega_new = omega_m_rad_s + dt_s * shaft_acceleration(
        p, torque_e_nm, omega_m_rad_s, load_torque_nm
    )
    if omega_m_rad_s * omega_new < 0.0:  # friction cannot reverse the shaft: it stops
        omega_new = 0.0
    theta_new = theta_m_rad + dt_s * omega_new
    return i_d_new, i_q_new, omega_new, theta_new, torque_e_nm


@njit
def phase_currents(
    p: MotorParams, i_d_a: float, i_q_a: float, theta_m_rad: float
) -> tuple[float, float, float]:
    """Stator-frame currents fed back to the controller (inverse of eq. 11-14)."""
    return dq_to_abc(i_d_a, i_q_a, p.pole_pairs * theta_m_rad)


class Motor:
    """IPMSM with explicit state (i_d, i_q, omega_m, theta_m)."""

    def __init__(self, params: MotorParams, omega_m_rad_s: float = 0.0) -> None:
        self.params = params
        self.i_d_a = 0.0
        self.i_q_a = 0.0
        self.omega_m_rad_s = float(omega_m_rad_s)
        self.theta_m_rad = 0.0
        self.torque_e_nm = 0.0

    def step(
        self, v_abc_v: tuple[float, float, float], load_torque_nm: float, dt_s: float
    ) -> tuple[float, float, float]:
        """Apply phase voltages for one step; returns the phase currents i_abc[n]."""
        (self.i_d_a, self.i_q_a, self.omega_m_rad_s, self.theta_m_rad,
         self.torque_e_nm) = motor_step(
            self.params, self.i_d_a, self.i_q_a, self.omega_m_rad_s, self.theta_m_rad,
            float(v_abc_v[0]), float(v_abc_v[1]), float(v_abc_v[2]), float(load_torque_nm), dt_s,
        )
        return phase_currents(self.params, self.i_d_a, self.i_q_a, self.theta_m_rad)

"""Longitudinal vehicle dynamics: road loads at the motor shaft (paper eq. 41-46).

Interface: `initial_state(p)`; `step(p, state, VehicleInputs, dt_s) -> (VehicleState,
VehicleOutput)` at the rider rate. The loads are algebraic in the motor speed; the state is the
road (grade, wind) in force, held between samples.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from dtwin_ros.models.jit import njit


class VehicleParams(NamedTuple):
    mass_kg: float  # gross vehicle mass m (Table 5: 229.2-313.2 kg)
    gravity_mps2: float  # g (Table 5)
    rolling_resistance_coefficient: float  # C_rr (Table 5, 9)
    drag_coefficient: float  # C_d (Table 5, 9)
    frontal_area_m2: float  # A (Table 5)
    air_density_kgpm3: float  # rho_air (Table 5)
    wheel_radius_m: float  # r_wheel (Table 5)
    sprocket_ratio: float  # N_sprocket (Table 5)


class VehicleState(NamedTuple):
    grade_rad: float  # road grade in force
    headwind_mps: float  # + opposes motion


class VehicleInputs(NamedTuple):
    omega_m_rad_s: float  # motor speed of the previous step
    grade_rad: float
    headwind_mps: float


class VehicleOutput(NamedTuple):
    load_torque_nm: float  # tau_l at the motor shaft (eq. 46)
    load_force_n: float  # F_l at the wheel (eq. 44)
    speed_mps: float  # v_bike (eq. 45)
    slope_force_n: float  # F_slope (eq. 42)


NO_LOAD = VehicleOutput(0.0, 0.0, 0.0, 0.0)


def initial_state(p: VehicleParams) -> VehicleState:
    """Flat road, still air."""
    return VehicleState(0.0, 0.0)


@njit
def bike_speed_mps(p: VehicleParams, omega_m_rad_s: float) -> float:
    """v_bike = r_wheel / N_sprocket * omega_m (eq. 45)."""
    return p.wheel_radius_m / p.sprocket_ratio * omega_m_rad_s


@njit
def distance_m(p: VehicleParams, theta_m_rad: float) -> float:
    """Distance ridden, r_wheel / N_sprocket * theta_m (the unwrapped rotor angle)."""
    return p.wheel_radius_m / p.sprocket_ratio * theta_m_rad


@njit
def road_load(
    p: VehicleParams, omega_m_rad_s: float, grade_rad: float, headwind_mps: float
) -> tuple[float, float, float, float]:
    """Returns (tau_l at the motor N m, F_l at the wheel N, v_bike m/s, F_slope N), eq. 41-46.

    headwind_mps is positive when the wind opposes motion. The aerodynamic term uses
    (v + v_wind)|v + v_wind| so that a tailwind faster than the bike pushes it (eq. 43 squares).
    """
    v_mps = bike_speed_mps(p, omega_m_rad_s)
    f_roll = p.rolling_resistance_coefficient * p.mass_kg * p.gravity_mps2 * math.cos(grade_rad)
    f_slope = p.mass_kg * p.gravity_mps2 * math.sin(grade_rad)  # eq. 42
    v_air = v_mps + headwind_mps
    f_aero = 0.5 * p.air_density_kgpm3 * p.drag_coefficient * p.frontal_area_m2 * v_air * abs(v_air)
    f_load = f_roll + f_slope + f_aero  # eq. 44
    if v_mps > 0.0:  # eq. 46
        return p.wheel_radius_m / p.sprocket_ratio * f_load, f_load, v_mps, f_slope
    return 0.0, f_load, v_mps, f_slope


@njit
def step(
    p: VehicleParams, s: VehicleState, u: VehicleInputs, dt_s: float
) -> tuple[VehicleState, VehicleOutput]:
    """Road loads for this rider step's speed, grade and wind (dt_s: the rider period, unused)."""
    tau_l, f_l, v_mps, f_slope = road_load(p, u.omega_m_rad_s, u.grade_rad, u.headwind_mps)
    return VehicleState(u.grade_rad, u.headwind_mps), VehicleOutput(tau_l, f_l, v_mps, f_slope)


def motor_inertia_kgm2(p: VehicleParams, drivetrain_inertia_kgm2: float) -> float:
    """J at the motor shaft of the loaded motorcycle: m (r/N)^2 + rotating parts
    (docs/DESIGN.md §4)."""
    return p.mass_kg * (p.wheel_radius_m / p.sprocket_ratio) ** 2 + drivetrain_inertia_kgm2

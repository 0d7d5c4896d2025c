"""Longitudinal vehicle dynamics: road loads at the motor shaft (paper eq. 41-46)."""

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


@njit
def bike_speed_mps(p: VehicleParams, omega_m_rad_s: float) -> float:
    """v_bike = r_wheel / N_sprocket * omega_m (eq. 45)."""
    return p.wheel_radius_m / p.sprocket_ratio * omega_m_rad_s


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


def motor_inertia_kgm2(p: VehicleParams, drivetrain_inertia_kgm2: float) -> float:
    """J at the motor shaft of the loaded motorcycle: m (r/N)^2 + rotating parts (DESIGN.md §4)."""
    return p.mass_kg * (p.wheel_radius_m / p.sprocket_ratio) ** 2 + drivetrain_inertia_kgm2


class Vehicle:
    """Vehicle dynamics at the rider rate; state is the last load it computed."""

    def __init__(self, params: VehicleParams) -> None:
        self.params = params
        self.load_torque_nm = 0.0
        self.load_force_n = 0.0
        self.speed_mps = 0.0

    def step(self, omega_m_rad_s: float, grade_rad: float, headwind_mps: float) -> float:
        self.load_torque_nm, self.load_force_n, self.speed_mps, _ = road_load(
            self.params, float(omega_m_rad_s), float(grade_rad), float(headwind_mps)
        )
        return self.load_torque_nm

"""Road load and drivetrain efficiency from ordinary rides, mass given: least squares on the power
balance of logged battery power against speed.

Wheel power (eq. 41-45 on a flat road in still air, with eq. 38's inertia at the wheel):
  P_w = (m_eff a + C_rr m g + 0.5 rho C_dA v^2) v,   m_eff = m + J_drive (N / r)^2
Battery power: P_b = P_w / eta_m when P_w >= 0 (motoring), P_w eta_r when braking.
Speed and battery power are smoothed and a = dv/dt taken by one Savitzky-Golay filter of
SMOOTH_S (the current follows the torque with the controller's lag; the logged speed is noisy).
Fitted: C_rr, C_dA (m^2), eta_m, and eta_r where the rides brake enough (MIN_REGEN_SHARE of the
motoring energy). `fit_road(rides, vehicle) -> RoadFit`; `predict_power(fit, ride)`.
Ill-posed fits raise IllPosedError with the reason.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import savgol_filter

from dtwin_ros.characterisation.ride_common import (
    MAX_CORRELATION,
    MAX_REL_STDERR,
    Estimate,
    IllPosedError,
    Ride,
    covariance,
    worst_pair,
)

SMOOTH_S = 2.0
MIN_REGEN_SHARE = 0.05
MIN_ACCEL_RMS_MPS2 = 0.1
MIN_SPEED_STD_MPS = 1.0
UNITS = {'rolling_resistance_coefficient': '', 'cda_m2': 'm^2', 'eta_motoring': '',
         'eta_regen': ''}
PAIR_REASONS = {
    frozenset({'rolling_resistance_coefficient', 'eta_motoring'}):
        'the ride has too little acceleration to separate the drivetrain efficiency from '
        'rolling resistance',
    frozenset({'cda_m2', 'eta_motoring'}):
        'the ride has too little acceleration to separate the drivetrain efficiency from drag',
    frozenset({'rolling_resistance_coefficient', 'cda_m2'}):
        'the ride\'s speed varies too little to separate drag from rolling resistance',
}


class RoadVehicle(NamedTuple):
    mass_kg: float  # gross
    gravity_mps2: float
    air_density_kgpm3: float
    rotating_mass_kg: float  # J_drive (N / r)^2


class PowerTerms(NamedTuple):
    """The smoothed ride on its grid: speed v, acceleration a, battery power P_b."""

    t_s: np.ndarray
    speed_mps: np.ndarray
    accel_mps2: np.ndarray
    battery_w: np.ndarray


class RoadFit(NamedTuple):
    estimates: dict[str, Estimate]
    not_fitted: dict[str, str]
    values: dict[str, float]  # every parameter of the model (eta_regen = eta_m if not fitted)
    rmse_w: float
    condition: float
    samples: int
    at_bound: dict[str, float]  # parameters the fit pushed to a physical limit (eta = 1, C = 0)


def power_terms(ride: Ride) -> PowerTerms:
    """Smoothed speed, its derivative and battery power V I of a uniform-grid ride."""
    dt = float(ride.t_s[1] - ride.t_s[0])
    n = max(5, int(round(SMOOTH_S / dt)) | 1)
    n = min(n, ride.t_s.size - (1 - ride.t_s.size % 2))
    v = savgol_filter(ride.speed_mps, n, 2)
    a = savgol_filter(ride.speed_mps, n, 2, deriv=1, delta=dt)
    p = savgol_filter(ride.voltage_v * ride.current_a, n, 2)
    return PowerTerms(ride.t_s, np.maximum(v, 0.0), a, p)


def wheel_power_w(vehicle: RoadVehicle, terms: PowerTerms, c_rr: float, cda_m2: float
                  ) -> np.ndarray:
    v = terms.speed_mps
    m_eff = vehicle.mass_kg + vehicle.rotating_mass_kg
    force = (m_eff * terms.accel_mps2 + c_rr * vehicle.mass_kg * vehicle.gravity_mps2
             + 0.5 * vehicle.air_density_kgpm3 * cda_m2 * v * v)
    return force * v


def battery_power_w(values: dict[str, float], vehicle: RoadVehicle, terms: PowerTerms
                    ) -> np.ndarray:
    p_w = wheel_power_w(vehicle, terms, values['rolling_resistance_coefficient'],
                        values['cda_m2'])
    return np.where(p_w >= 0.0, p_w / values['eta_motoring'], p_w * values['eta_regen'])


def predict_power(fit: RoadFit, vehicle: RoadVehicle, ride: Ride) -> np.ndarray:
    """Battery power (W, + = discharge) the fit predicts from the ride's speed."""
    return battery_power_w(fit.values, vehicle, power_terms(ride))


def fit_road(rides: list[Ride], vehicle: RoadVehicle) -> RoadFit:
    terms = [power_terms(r) for r in rides]
    accel = np.concatenate([t.accel_mps2 for t in terms])
    speed = np.concatenate([t.speed_mps for t in terms])
    measured = np.concatenate([t.battery_w for t in terms])
    if float(np.sqrt(np.mean(accel ** 2))) < MIN_ACCEL_RMS_MPS2:
        raise IllPosedError(PAIR_REASONS[frozenset({'rolling_resistance_coefficient',
                                               'eta_motoring'})])
    if float(np.std(speed)) < MIN_SPEED_STD_MPS:
        raise IllPosedError(PAIR_REASONS[frozenset({'rolling_resistance_coefficient', 'cda_m2'})])
    not_fitted: dict[str, str] = {}
    free = ['rolling_resistance_coefficient', 'cda_m2', 'eta_motoring']
    start = {'rolling_resistance_coefficient': 0.01, 'cda_m2': 0.5, 'eta_motoring': 0.85,
             'eta_regen': 0.7}
    p_w0 = np.concatenate([wheel_power_w(vehicle, t, 0.01, 0.5) for t in terms])
    braking = float(-np.sum(p_w0[p_w0 < 0]))
    motoring = float(np.sum(p_w0[p_w0 > 0]))
    if braking >= MIN_REGEN_SHARE * motoring:
        free.append('eta_regen')
    else:
        not_fitted['eta_regen'] = (f'the ride brakes with {braking / max(motoring, 1e-9):.1%} '
                                   f'of its motoring energy (at least {MIN_REGEN_SHARE:.0%} '
                                   'needed); eta_regen = eta_motoring')
    lower = {'rolling_resistance_coefficient': 0.0, 'cda_m2': 0.0, 'eta_motoring': 0.2,
             'eta_regen': 0.05}
    upper = {'rolling_resistance_coefficient': 0.2, 'cda_m2': 5.0, 'eta_motoring': 1.0,
             'eta_regen': 1.0}

    def unpack(x: np.ndarray) -> dict[str, float]:
        values = dict(start, **dict(zip(free, (float(xi) for xi in x), strict=True)))
        if 'eta_regen' not in free:
            values['eta_regen'] = values['eta_motoring']
        return values

    def residual(x: np.ndarray) -> np.ndarray:
        values = unpack(x)
        return np.concatenate([battery_power_w(values, vehicle, t) for t in terms]) - measured

    sol = least_squares(residual, np.array([start[n] for n in free]),
                        bounds=([lower[n] for n in free], [upper[n] for n in free]),
                        x_scale='jac')
    values = unpack(sol.x)
    cov, cond = covariance(sol.jac, sol.fun)
    estimates = {n: Estimate(values[n], float(math.sqrt(max(cov[k, k], 0.0))), UNITS[n])
                 for k, n in enumerate(free)}
    i, j, corr = worst_pair(cov)
    if corr > MAX_CORRELATION:
        raise IllPosedError(PAIR_REASONS.get(frozenset({free[i], free[j]}),
                                        f'the ride does not separate {free[i]} from {free[j]} '
                                        f'(correlation {corr:.3f})'))
    for name, e in estimates.items():
        if e.stderr > MAX_REL_STDERR * abs(e.value):
            raise IllPosedError(f'the ride does not determine {name} (std error '
                           f'{e.stderr / max(abs(e.value), 1e-12):.0%} of its value)')
    at_bound = {n: b for n in free for b in (lower[n], upper[n])
                if abs(values[n] - b) <= 1e-6 * (upper[n] - lower[n])}
    return RoadFit(estimates, not_fitted, values, float(np.sqrt(np.mean(sol.fun ** 2))), cond,
                   int(measured.size), at_bound)

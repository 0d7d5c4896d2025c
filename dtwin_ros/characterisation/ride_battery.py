"""The pack's Thevenin ECM from ordinary rides (no bench): R_s, one RC pair (R_p, tau_p) and,
where the rides allow, the OCV offset and the capacity, by least squares on the terminal voltage.

Model: the twin's own battery (models/battery_alone.py, eq. 1, 30, 47) with constant R_s, R_p,
tau_p (both directions) and the prior's OCV map + offset, fed the logged current, V_p starting at
its steady state for the first current. Each ride's initial SoC is fitted too (a nuisance
parameter) unless the rides give theirs (a BMS value): without them an OCV offset is not
separable from the initial SoC and is not fitted. The capacity is fitted only when the rides
move at least MIN_CHARGE_SWING of the prior's charge.
`fit_battery(rides, prior) -> BatteryFit`; `predict_voltage(params, ride, soc0)`.
Ill-posed fits raise IllPosedError with the reason.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import least_squares

from dtwin_ros.characterisation.ride_common import (
    MAX_CORRELATION,
    MAX_REL_STDERR,
    Estimate,
    IllPosedError,
    Ride,
    covariance,
    worst_pair,
)
from dtwin_ros.models.battery import BatteryParams
from dtwin_ros.models.battery_alone import (
    run_on_current,
    soc_matching_voltage,
    steady_polarisation_v,
)

MIN_CHARGE_SWING = 0.10  # of the prior capacity: below it the capacity is not fitted
MIN_CURRENT_STD_A = 0.5
NAMES = ('r_s_ohm', 'r_p_ohm', 'tau_p_s', 'ocv_offset_v', 'capacity_ah')
UNITS = ('ohm', 'ohm', 's', 'V', 'A h')
PAIR_REASONS = {
    frozenset({'r_p_ohm', 'tau_p_s'}): 'the ride has too few sustained current steps to resolve '
                                       'the RC pair (R_p and tau_p trade off)',
    frozenset({'r_s_ohm', 'r_p_ohm'}): 'the ride\'s current changes too slowly to separate R_s '
                                       'from the RC pair',
    frozenset({'r_s_ohm', 'tau_p_s'}): 'the ride\'s current changes too slowly to separate R_s '
                                       'from the RC pair',
    frozenset({'ocv_offset_v', 'capacity_ah'}): 'the ride moves too little charge to separate '
                                                'the capacity from the OCV offset',
}


class BatteryFit(NamedTuple):
    params: BatteryParams  # the prior with the fitted values in
    estimates: dict[str, Estimate]
    not_fitted: dict[str, str]  # parameter -> why it kept the prior's value
    rmse_v: float
    condition: float
    samples: int
    initial_soc: list[float]  # each ride's SoC at its first sample (fitted, or as logged)


def with_values(prior: BatteryParams, r_s: float, r_p: float, tau: float, offset: float,
                capacity: float) -> BatteryParams:
    """The prior with constant ECM values, its OCV map shifted by `offset` and `capacity`."""
    ones = np.ones_like(prior.soc_axis)
    return prior._replace(capacity_ah=capacity, ocv_v=prior.ocv_v + offset,
                          r_s_discharge_ohm=r_s * ones, r_p_discharge_ohm=r_p * ones,
                          tau_p_discharge_s=tau * ones, r_s_charge_ohm=r_s * ones,
                          r_p_charge_ohm=r_p * ones, tau_p_charge_s=tau * ones,
                          temperature_axis_c=np.zeros(0), ocv_table_v=np.zeros((0, 0)),
                          ecm_table=np.zeros((0, 6, 0)))


def predict_voltage(params: BatteryParams, ride: Ride, soc0: float | None = None,
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(terminal voltage V, SoC) of `params` fed the ride's current from its first sample:
    SoC from `soc0`, else matching the first voltage; V_p at its steady state for that current."""
    i0, v0 = float(ride.current_a[0]), float(ride.voltage_v[0])
    soc = soc_matching_voltage(params, v0, i0) if soc0 is None else soc0
    v_p = steady_polarisation_v(params, soc, i0)
    run = run_on_current(params, ride.t_s, ride.current_a, soc, v_p, initial_current_a=i0)
    return run.voltage_v, run.soc


def _pre_check(rides: list[Ride]) -> None:
    current = np.concatenate([r.current_a for r in rides])
    if float(np.std(current)) < MIN_CURRENT_STD_A:
        raise IllPosedError(f'the ride\'s current barely changes (std {np.std(current):.2f} '
                            'A): R_s cannot be told from the OCV')


def fit_battery(rides: list[Ride], prior: BatteryParams,
                soc0: list[float | None] | None = None) -> BatteryFit:
    """Fit R_s, R_p, tau_p and each ride's initial SoC (+ the OCV offset when `soc0` gives
    them instead, + the capacity when the rides move enough charge)."""
    _pre_check(rides)
    logged = soc0 is not None and all(s is not None for s in soc0)
    not_fitted: dict[str, str] = {}
    free = ['r_s_ohm', 'r_p_ohm', 'tau_p_s']
    if logged:
        free.append('ocv_offset_v')
    else:
        not_fitted['ocv_offset_v'] = ('no logged SoC: an OCV offset cannot be told from the '
                                      'initial SoC (fitted per ride instead)')
    swing = max(abs(float(np.sum(np.diff(r.t_s) * r.current_a[1:]))) / 3600.0 for r in rides)
    if swing >= MIN_CHARGE_SWING * prior.capacity_ah:
        free.append('capacity_ah')
    else:
        not_fitted['capacity_ah'] = (f'the ride moves {swing / prior.capacity_ah:.1%} of the '
                                     f'pack\'s charge (at least {MIN_CHARGE_SWING:.0%} needed)')
    n_shared = len(free)
    r_s0 = float(np.interp(0.5, prior.soc_axis, prior.r_s_discharge_ohm))
    r_p0 = float(np.interp(0.5, prior.soc_axis, prior.r_p_discharge_ohm))
    tau0 = float(np.interp(0.5, prior.soc_axis, prior.tau_p_discharge_s))
    start = {'r_s_ohm': r_s0, 'r_p_ohm': r_p0, 'tau_p_s': tau0, 'ocv_offset_v': 0.0,
             'capacity_ah': prior.capacity_ah}
    soc_start = ([float(s) for s in soc0] if logged else  # type: ignore[union-attr]
                 [soc_matching_voltage(prior, float(r.voltage_v[0]), float(r.current_a[0]))
                  for r in rides])
    # log-parameters for the positive ones: scale-free steps and positivity
    positive = {'r_s_ohm', 'r_p_ohm', 'tau_p_s', 'capacity_ah'}
    bounds = {'r_s_ohm': (1e-5, 10.0), 'r_p_ohm': (1e-6, 10.0), 'tau_p_s': (0.5, 2000.0),
              'ocv_offset_v': (-5.0, 5.0),
              'capacity_ah': (0.05 * prior.capacity_ah, 20.0 * prior.capacity_ah)}

    def unpack(x: np.ndarray) -> tuple[dict[str, float], list[float]]:
        values = dict(start)
        for name, xi in zip(free, x[:n_shared], strict=True):
            values[name] = math.exp(xi) if name in positive else xi
        return values, (soc_start if logged else list(x[n_shared:]))

    def params_of(v: dict[str, float]) -> BatteryParams:
        return with_values(prior, v['r_s_ohm'], v['r_p_ohm'], v['tau_p_s'], v['ocv_offset_v'],
                           v['capacity_ah'])

    measured = np.concatenate([r.voltage_v for r in rides])

    def residual(x: np.ndarray) -> np.ndarray:
        v, socs = unpack(x)
        bp = params_of(v)
        return np.concatenate([predict_voltage(bp, r, s)[0] for r, s in
                               zip(rides, socs, strict=True)]) - measured

    def t(name: str, value: float) -> float:
        return math.log(value) if name in positive else value

    x0 = [t(n, start[n]) for n in free] + ([] if logged else soc_start)
    lower = [t(n, bounds[n][0]) for n in free] + ([] if logged else [0.0] * len(rides))
    upper = [t(n, bounds[n][1]) for n in free] + ([] if logged else [1.0] * len(rides))
    x0 = np.clip(x0, np.array(lower) + 1e-9, np.array(upper) - 1e-9)
    sol = least_squares(residual, x0, bounds=(lower, upper), x_scale='jac')
    values, socs = unpack(sol.x)
    # standard errors in the natural units: d value = value d(log value)
    scale = np.array([values[n] if n in positive else 1.0 for n in free]
                     + [1.0] * (sol.x.size - n_shared))
    cov, cond = covariance(sol.jac / scale, sol.fun)
    estimates = {n: Estimate(values[n], float(math.sqrt(max(cov[k, k], 0.0))),
                             UNITS[NAMES.index(n)]) for k, n in enumerate(free)}
    _verdict(free, estimates, cov[:n_shared, :n_shared], cond)
    return BatteryFit(params_of(values), estimates, not_fitted,
                      float(np.sqrt(np.mean(sol.fun ** 2))), cond, int(measured.size),
                      [float(s) for s in socs])


def _verdict(free: list[str], estimates: dict[str, Estimate], cov: np.ndarray,
             cond: float) -> None:
    """IllPosedError naming why, when a parameter is not determined or two are not separated."""
    if len(free) > 1:
        i, j, corr = worst_pair(cov)
        pair = frozenset({free[i], free[j]})
        if corr > MAX_CORRELATION:
            raise IllPosedError(PAIR_REASONS.get(pair, f'the ride does not separate {free[i]} from '
                                            f'{free[j]} (correlation {corr:.3f})'))
    for name in free:
        e = estimates[name]
        if name == 'ocv_offset_v':
            continue  # an offset near zero has a large relative error by nature
        if e.stderr > MAX_REL_STDERR * abs(e.value):
            raise IllPosedError(f'the ride does not determine {name} (std error '
                           f'{e.stderr / abs(e.value):.0%} of its value; condition {cond:.2g})')

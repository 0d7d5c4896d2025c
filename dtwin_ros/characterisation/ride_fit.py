"""A twin fitted to ordinary rides: the battery (ride_battery.py) and the road load and
drivetrain (ride_road.py) on the samples of a training window, scored on the rest beside a naive
baseline, and the result as a --config fragment.

`fit_rides(rides, config, train_s=None, soc0=None) -> RideFitResult`: rides on uniform grids
(ride_common.uniform_ride), `train_s` (A, B) in s since each ride's start (None: everything).
Held-out scores (samples outside the window, each contiguous stretch predicted from its own first
sample): battery power (W) r, NRMSE, RMSE; energy (Wh, % error); terminal voltage RMSE (V) -
for the physics fit (power from speed by the power balance; voltage by the ECM fed the logged
current) and for the baseline (power: least squares on 1, v, v^2, v^3; voltage: linear in the
A h drawn since the ride's start and in I). `fragment_text`/`fragment_maps` give the YAML.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from dtwin_ros.characterisation.ride_battery import BatteryFit, fit_battery, predict_voltage
from dtwin_ros.characterisation.ride_common import IllPosedError, Ride, window
from dtwin_ros.characterisation.ride_road import (
    RoadFit,
    RoadVehicle,
    fit_road,
    power_terms,
    predict_power,
)
from dtwin_ros.errors import DtwinError
from dtwin_ros.models import metrics
from dtwin_ros.params import TwinConfig, battery_params

MIN_SEGMENT_S = 10.0  # held-out stretches shorter than this are not scored


class RideFitResult(NamedTuple):
    battery: BatteryFit | str  # the fit, or why it is ill-posed
    road: RoadFit | str
    vehicle: RoadVehicle
    scores: dict[str, Any]  # held-out scores, {} without held-out samples
    train_samples: int
    test_samples: int
    ride_soc0: list[float | None]  # each ride's SoC at its start by the battery fit (or None)


def road_vehicle(config: TwinConfig) -> RoadVehicle:
    v, m = config.node('vehicle'), config.node('motor')
    ratio = m['sprocket_ratio'] / m['wheel_radius_m']
    return RoadVehicle(v['gross_mass_kg'], v['gravity_mps2'], v['air_density_kgpm3'],
                       m['drivetrain_inertia_kgm2'] * ratio * ratio)


def _segments(ride: Ride, mask: np.ndarray) -> list[Ride]:
    """Contiguous stretches of `ride` where mask holds, at least MIN_SEGMENT_S long."""
    return [window(ride, m) for m in segment_masks(ride, mask)]


def _drawn_ah(ride: Ride) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.diff(ride.t_s) * ride.current_a[1:])]) / 3600.0


def _speed_terms(ride: Ride) -> tuple[np.ndarray, np.ndarray]:
    t = power_terms(ride)
    v = t.speed_mps
    return np.column_stack([np.ones_like(v), v, v * v, v ** 3]), t.battery_w


def fit_rides(rides: list[Ride], config: TwinConfig, train_s: tuple[float, float] | None = None,
              soc0: list[float | None] | None = None) -> RideFitResult:
    in_train = [(r.t_s >= train_s[0]) & (r.t_s <= train_s[1]) if train_s else
                np.ones(r.t_s.size, bool) for r in rides]
    owners = [(i, seg) for i, (r, m) in enumerate(zip(rides, in_train, strict=True))
              for seg in segment_masks(r, m)]
    train = [window(rides[i], seg) for i, seg in owners]
    if not train:
        raise DtwinError(f'--train-s {train_s[0]:g}:{train_s[1]:g}: no ride has '
                         f'{MIN_SEGMENT_S:g} s inside it' if train_s else 'no ride to fit')
    prior = battery_params(config)
    vehicle = road_vehicle(config)
    train_soc0 = None
    if soc0 is not None and not train_s:
        train_soc0 = soc0
    try:
        battery: BatteryFit | str = fit_battery(train, prior, train_soc0)
    except IllPosedError as exc:
        battery = str(exc)
    ride_soc0: list[float | None] = [None] * len(rides)
    if isinstance(battery, BatteryFit):  # back to each ride's start by Coulomb counting
        for (i, seg), soc in zip(owners, battery.initial_soc, strict=True):
            if ride_soc0[i] is None:
                k = int(np.argmax(seg))
                ride_soc0[i] = soc + float(_drawn_ah(rides[i])[k]) / battery.params.capacity_ah
    try:
        road: RoadFit | str = fit_road(train, vehicle)
    except IllPosedError as exc:
        road = str(exc)
    test = [seg for r, m in zip(rides, in_train, strict=True) for seg in _segments(r, ~m)]
    scores = (_held_out(rides, in_train, train, battery, road, vehicle, ride_soc0) if test
              else {})
    return RideFitResult(battery, road, vehicle, scores, sum(s.t_s.size for s in train),
                         sum(s.t_s.size for s in test), ride_soc0)


def _held_out(rides: list[Ride], in_train: list[np.ndarray], train: list[Ride],
              battery: BatteryFit | str, road: RoadFit | str, vehicle: RoadVehicle,
              ride_soc0: list[float | None]) -> dict[str, Any]:
    """Scores on the held-out stretches: each ride predicted whole from its first sample (the
    ECM's state carries over from the training part), compared where it was not trained."""
    a_tr, b_tr = zip(*(_speed_terms(s) for s in train), strict=True)
    coef_p = np.linalg.lstsq(np.vstack(a_tr), np.concatenate(b_tr), rcond=None)[0]
    designs = [np.column_stack([np.ones(r.t_s.size), _drawn_ah(r), r.current_a]) for r in rides]
    coef_v = np.linalg.lstsq(np.vstack([d[m] for d, m in zip(designs, in_train, strict=True)]),
                             np.concatenate([r.voltage_v[m] for r, m in
                                             zip(rides, in_train, strict=True)]), rcond=None)[0]
    series: dict[str, list[np.ndarray]] = {k: [] for k in (
        'measured_p', 'measured_v', 'base_p', 'base_v', 'phys_p', 'phys_v', 't')}
    for ride, mask, design, soc0 in zip(rides, in_train, designs, ride_soc0, strict=True):
        whole = {'measured_p': ride.voltage_v * ride.current_a, 'measured_v': ride.voltage_v,
                 'base_p': _speed_terms(ride)[0] @ coef_p, 'base_v': design @ coef_v,
                 't': ride.t_s}
        if isinstance(road, RoadFit):
            whole['phys_p'] = predict_power(road, vehicle, ride)
        if isinstance(battery, BatteryFit):
            whole['phys_v'] = predict_voltage(battery.params, ride, soc0)[0]
        for seg in segment_masks(ride, ~mask):
            for key, values in whole.items():
                series[key].append(values[seg])
    t_cat = series['t']
    joined = {k: np.concatenate(v) if v else None for k, v in series.items() if k != 't'}
    return {'baseline': held_out_scores(joined['base_p'], joined['base_v'], joined['measured_p'],
                                joined['measured_v'], t_cat),
            'physics': held_out_scores(joined['phys_p'], joined['phys_v'], joined['measured_p'],
                               joined['measured_v'], t_cat),
            'held_out_s': float(sum(t[-1] - t[0] for t in t_cat))}


def segment_masks(ride: Ride, mask: np.ndarray) -> list[np.ndarray]:
    """Masks of the contiguous stretches where `mask` holds, at least MIN_SEGMENT_S long."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    out = []
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        if ride.t_s[stop - 1] - ride.t_s[start] >= MIN_SEGMENT_S:
            idx = np.zeros(ride.t_s.size, bool)
            idx[start:stop] = True
            out.append(idx)
    return out


def _energy_wh(power_w: np.ndarray, t_cat: list[np.ndarray]) -> float:
    total, k = 0.0, 0
    for t in t_cat:
        total += metrics.energy_wh(power_w[k:k + t.size], t)
        k += t.size
    return total


def held_out_scores(p: np.ndarray | None, v: np.ndarray | None, measured_p: np.ndarray,
            measured_v: np.ndarray, t_cat: list[np.ndarray]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if p is not None:
        measured_wh = _energy_wh(measured_p, t_cat)
        predicted_wh = _energy_wh(p, t_cat)
        out['battery_power'] = metrics.score(p, measured_p)
        error, pct = metrics.error_and_percent(predicted_wh, measured_wh)
        out['energy'] = {'measured_wh': measured_wh, 'predicted_wh': predicted_wh,
                         'error_wh': error, 'error_pct': pct}
    if v is not None:
        out['terminal_voltage'] = metrics.score(v, measured_v)
    return out


def results_json(result: RideFitResult) -> dict[str, Any]:
    def group(fit: BatteryFit | RoadFit | str, rmse_key: str) -> dict[str, Any]:
        if isinstance(fit, str):
            return {'ill_posed': fit}
        at_bound = getattr(fit, 'at_bound', {})
        return {'estimates': {k: {**e.as_dict(), 'at_bound': k in at_bound}
                              for k, e in fit.estimates.items()},
                'not_fitted': fit.not_fitted, rmse_key: getattr(fit, rmse_key),
                'condition_number': fit.condition, 'samples': fit.samples}
    return {'battery': group(result.battery, 'rmse_v'), 'road': group(result.road, 'rmse_w'),
            'vehicle': result.vehicle._asdict(), 'train_samples': result.train_samples,
            'test_samples': result.test_samples, 'held_out': result.scores}


def twin_rolling_resistance(road: RoadFit, config: TwinConfig) -> float:
    """The fitted C_rr less the config motor's Coulomb friction (eq. 40), which a ride cannot
    tell from rolling resistance and the twin adds on its own: tau_f N / (r m g), at least 0."""
    m, v = config.node('motor'), config.node('vehicle')
    friction = (m['coulomb_friction_nm'] * m['sprocket_ratio'] / m['wheel_radius_m']
                / (v['gross_mass_kg'] * v['gravity_mps2']))
    return max(road.values['rolling_resistance_coefficient'] - friction, 0.0)


def inverter_efficiency(road: RoadFit, config: TwinConfig, rides: list[Ride]) -> float:
    """A constant inverter efficiency that gives the twin the fitted motoring efficiency: eta_m
    times (wheel + copper) / wheel energy over the rides' motoring samples, the copper loss of
    the config motor (eq. 39 with i_q = tau / (1.5 P lambda)); the friction is in the fitted
    C_rr (twin_rolling_resistance). Clipped to [0.5, 1]."""
    m = config.node('motor')
    vehicle = road_vehicle(config)
    v = np.concatenate([power_terms(r).speed_mps for r in rides])
    p_w = np.concatenate([predict_power(road, vehicle, r) for r in rides]) * road.values[
        'eta_motoring']
    moving = (p_w > 0) & (v > 0.5)
    if not np.any(moving):
        return 1.0
    torque = p_w[moving] / v[moving] * m['wheel_radius_m'] / m['sprocket_ratio']
    i_q = torque / (1.5 * m['pole_pairs'] * m['lambda_pm_wb'])
    copper_w = 1.5 * m['r_s_ohm'] * i_q * i_q
    eta = road.values['eta_motoring'] * float(np.sum(p_w[moving] + copper_w)
                                              / np.sum(p_w[moving]))
    return float(min(max(eta, 0.5), 1.0)) if math.isfinite(eta) else 1.0

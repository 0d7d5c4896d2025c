"""Fit the battery's lumped thermal model (models/battery.py) to a measured temperature.

    fit_thermal(params, time_s, current_a, temperature_c, ambient_c, soc0) -> ThermalFit

Inputs: a log's stamps (s, ascending), current (A, + = discharge) and surface temperature (deg C),
the cell's ECM (BatteryParams of its --config; its heat capacity and h A are the unknowns), the
chamber (ambient) temperature (deg C) and the initial SoC. The heat is the ECM's own,
Q = I (V_oc - V_t) (- I T dU/dT with a dudt_v_per_k map column): the coupled model is stepped
sample by sample (each current held over its interval, exact for the RC branch and the thermal
ODE), from the first measured temperature, and scipy `least_squares` fits C (J/K) and h A (W/K),
in log space (both > 0), to the measured temperature. Outputs: the parameters, their standard
errors from the Jacobian, the residual (RMSE, max, K) and the predicted series.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.optimize import least_squares

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.battery import BatteryParams, heat_w
from dtwin_ros.models.battery_alone import HOLD_BACKWARD, run_on_current
from dtwin_ros.models.jit import njit

C_START_J_PER_K = (10.0, 100.0, 1000.0)  # starts spanning a cell to a small pack
HA_START_W_PER_K = 0.05  # a still-air 18650 is ~0.02-0.1 W/K; the fit moves it by decades


class ThermalFit(NamedTuple):
    heat_capacity_j_per_k: float
    heat_transfer_w_per_k: float
    heat_capacity_se_j_per_k: float  # standard error (Jacobian, residual variance)
    heat_transfer_se_w_per_k: float
    rmse_c: float
    max_error_c: float
    predicted_c: np.ndarray  # at each sample
    voltage_v: np.ndarray  # the ECM's V_t at each sample (sample 0: the rested cell's)
    heat_w: float  # mean heat generated, W
    time_constant_s: float  # C / h A


@njit
def _heat_j(p: BatteryParams, time_s: np.ndarray, current_a: np.ndarray, volts: np.ndarray,
            soc: np.ndarray, temp_c: np.ndarray) -> float:
    """Heat generated over the steps at the stamps, J (step n: I[n], the maps at T[n-1])."""
    heat_j = 0.0
    for n in range(1, time_s.size):
        heat_j += heat_w(p, soc[n], temp_c[n - 1], current_a[n], volts[n]) * (time_s[n]
                                                                             - time_s[n - 1])
    return heat_j


def simulate(params: BatteryParams, time_s: np.ndarray, current_a: np.ndarray,
             temperature0_c: float, soc0: float) -> tuple[np.ndarray, np.ndarray, float]:
    """(temperature deg C, V_t V at each sample, heat generated J) of the coupled model on the
    stamps (models/battery_alone.py, backward hold), from a rested cell."""
    time_s = np.ascontiguousarray(time_s, dtype=np.float64)
    current_a = np.ascontiguousarray(current_a, dtype=np.float64)
    run = run_on_current(params, time_s, current_a, soc0, 0.0, hold=HOLD_BACKWARD,
                         temperature0_c=temperature0_c)
    heat_j = _heat_j(params, time_s, current_a, run.voltage_v, run.soc, run.temperature_c)
    return run.temperature_c, run.voltage_v, heat_j


def fit_thermal(params: BatteryParams, time_s: np.ndarray, current_a: np.ndarray,
                temperature_c: np.ndarray, ambient_c: float, soc0: float) -> ThermalFit:
    """Least-squares C and h A (module doc); DtwinError when the log cannot identify them."""
    span_k = float(np.max(temperature_c) - np.min(temperature_c))
    if span_k < 0.5:
        raise DtwinError(f'the measured temperature moves by {span_k:.2f} K only: nothing to fit '
                         'a heat capacity to')
    base = params._replace(ambient_c=float(ambient_c), heat_transfer_w_per_k_per_mps=0.0)

    def model(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        p = base._replace(heat_capacity_j_per_k=float(np.exp(x[0])),
                          heat_transfer_w_per_k=float(np.exp(x[1])))
        return simulate(p, time_s, current_a, float(temperature_c[0]), soc0)

    def residual(x: np.ndarray) -> np.ndarray:
        return model(x)[0] - temperature_c

    best = None
    for c0 in C_START_J_PER_K:
        sol = least_squares(residual, np.log([c0, HA_START_W_PER_K]), method='trf',
                            x_scale=1.0, diff_step=1e-4)
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    c_j, ha_w = (float(v) for v in np.exp(best.x))
    pred, volts, heat_j = model(best.x)
    err = pred - temperature_c
    dof = max(err.size - 2, 1)
    try:
        cov = np.linalg.inv(best.jac.T @ best.jac) * float(err @ err) / dof
        se = np.sqrt(np.maximum(np.diag(cov), 0.0)) * np.array([c_j, ha_w])  # d exp(x) = e^x dx
    except np.linalg.LinAlgError:
        se = np.full(2, np.nan)
    heat = heat_j / float(time_s[-1] - time_s[0])
    return ThermalFit(c_j, ha_w, float(se[0]), float(se[1]), float(np.sqrt(np.mean(err ** 2))),
                      float(np.max(np.abs(err))), pred, volts, heat, c_j / ha_w)


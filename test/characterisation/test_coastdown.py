"""Coast-down fits recover known tau_f, C_d and C_rr from simulated runs (paper Section 4.4)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.characterisation.coastdown import (
    fit_runs,
    loaded_inertia_kgm2,
    params_from_config,
)
from dtwin_ros.errors import DtwinError

TRUE_CD = 0.65
TRUE_CRR = 0.011
TRUE_TAU_F_NM = 2.17
PARAMS = params_from_config()  # config/roam_air.yaml


def simulate(unloaded: bool, v0_mps: float, wind_mps: float, rng: np.random.Generator,
             sample_hz: float = 10.0, dt_s: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Motor speed (rad/s) of one coast from v0, with 3 s of cruising first (Newton, eq. 38)."""
    p = PARAMS
    r_n = p['wheel_radius_m'] / p['sprocket_ratio']
    j = p['drivetrain_inertia_kgm2'] if unloaded else loaded_inertia_kgm2(p)
    omega, t, ts, ws = v0_mps / r_n, 0.0, [], []
    next_sample = 0.0
    while omega > 0 and t < 200:
        if t >= next_sample - 1e-12:
            ts.append(t)
            ws.append(omega)
            next_sample += 1.0 / sample_hz
        if t >= 3.0:
            torque = TRUE_TAU_F_NM
            if not unloaded:
                v = omega * r_n
                force = (TRUE_CRR * p['mass_kg'] * p['gravity_mps2']
                         + 0.5 * p['air_density_kgpm3'] * TRUE_CD * p['frontal_area_m2']
                         * (v + wind_mps) ** 2)
                torque += r_n * force
            omega -= torque / j * dt_s
        t += dt_s
    return np.array(ts), np.array(ws)


def write_runs(tmp_path: Path, unloaded: bool, n_runs: int, seed: int = 1) -> list[Path]:
    rng = np.random.default_rng(seed)
    paths = []
    for k in range(n_runs):
        wind = 0.0 if unloaded else (0.5 if k % 2 else -0.5)  # both directions
        t, w = simulate(unloaded, 22.0 if not unloaded else 30.0, wind, rng)
        path = tmp_path / f'run{k}.csv'
        if k % 2:  # bike speed from a sensor, 0.05 m/s noise
            r_n = PARAMS['wheel_radius_m'] / PARAMS['sprocket_ratio']
            v = w * r_n + rng.normal(0, 0.05, w.size)
            np.savetxt(path, np.column_stack([t, v]), delimiter=',', header='time_s,speed_mps',
                       comments='')
        else:  # motor encoder, 5 rpm noise, 1 rpm resolution
            rpm = np.round(w * 60 / (2 * np.pi) + rng.normal(0, 5.0, w.size))
            np.savetxt(path, np.column_stack([t, rpm]), delimiter=',',
                       header='time_s,motor_rpm', comments='')
        paths.append(path)
    return paths


def test_unloaded_recovers_tau_f(tmp_path: Path) -> None:
    res = fit_runs(write_runs(tmp_path, True, 6), unloaded=True)
    assert res.tau_f_nm == pytest.approx(TRUE_TAU_F_NM, rel=0.05)
    assert 0 < res.tau_f_nm_std < 0.05 * TRUE_TAU_F_NM
    assert res.cd is None and res.crr is None


def test_loaded_recovers_cd_and_crr(tmp_path: Path) -> None:
    res = fit_runs(write_runs(tmp_path, False, 8), unloaded=False)
    assert res.cd == pytest.approx(TRUE_CD, rel=0.05)
    assert res.crr == pytest.approx(TRUE_CRR, rel=0.10)
    assert res.cd_std > 0 and res.crr_std > 0


def test_single_run_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(DtwinError, match='run0.csv.*>= 2 runs'):
        fit_runs(write_runs(tmp_path, False, 1), unloaded=False)


def test_no_deceleration_is_an_error(tmp_path: Path) -> None:
    paths = write_runs(tmp_path, True, 2)
    t = np.arange(0, 10, 0.1)
    np.savetxt(paths[1], np.column_stack([t, np.full_like(t, 3000.0)]), delimiter=',',
               header='time_s,motor_rpm', comments='')
    with pytest.raises(DtwinError, match='run1.csv.*no deceleration'):
        fit_runs(paths, unloaded=True)


def test_wrong_columns_is_an_error(tmp_path: Path) -> None:
    paths = write_runs(tmp_path, True, 2)
    paths[0].write_text('time_s,speed_kph\n0,1\n1,0\n')
    with pytest.raises(DtwinError, match='run0.csv.*expected columns'):
        fit_runs(paths, unloaded=True)


def test_unknown_override_names_valid_keys(tmp_path: Path) -> None:
    with pytest.raises(DtwinError, match='mass_kg'):
        fit_runs(write_runs(tmp_path, True, 2), unloaded=True, overrides={'mass': 1.0})

"""The energy breakdown closes the balance, and each term matches its equation of the paper.

One fused run, 120 s of WMTC part 1 on a steady 2 % climb (launches, cruising, regeneration
into a stop), recorded every fast step so that the integrals below are exact to the step.
Tolerances: the residual (the motor's forward-Euler step and its magnetic energy) within 0.1 %
of the terminal energy; each term against its equation within 0.5 %.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.engines.request import RunRequest, engine
from dtwin_ros.io.cycle import cycle_drive, read_cycle
from dtwin_ros.models.breakdown import BREAKDOWN_TERMS, breakdown_rows, energy_breakdown
from dtwin_ros.params import build_models, load_config, rates

CYCLES = Path(__file__).resolve().parents[2] / 'cycles'
GRADE = 0.02  # rise/run


@pytest.fixture(scope='module')
def run():
    config = load_config()
    models = build_models(config)
    dt_s, spr = rates(config)
    t, v, _ = read_cycle(CYCLES / 'wmtc_part1.csv')
    drive, _ = cycle_drive(t[:121], v[:121], np.full(121, GRADE), spr * dt_s, 0.8, 'climb')
    result = engine('fused').run(RunRequest(models, drive, dt_s, spr, record_every=1))
    soc = result['soc']
    return models, dt_s, result, energy_breakdown(result.energy_j, models.battery,
                                                  float(soc[0]), float(soc[-1]))


def test_the_terms_sum_to_the_pack_energy_with_a_small_residual(run):
    _, _, _, b = run
    summed = sum(b[f'{t}_wh'] for t in BREAKDOWN_TERMS if t != 'regen')
    assert summed == pytest.approx(b['ocv_side_wh'], rel=1e-12)
    assert abs(b['residual_wh']) < 1e-3 * b['terminal_wh']
    assert abs(b['bus_wh']) < 1e-4 * b['terminal_wh']
    assert b['regen_wh'] > 1.0 and b['battery_loss_wh'] > 0  # it braked into a stop
    rows = breakdown_rows(b)
    assert rows[-3][1] == b['ocv_side_wh'] and rows[-3][2] == pytest.approx(100.0)


def test_each_term_matches_its_equation(run):
    models, dt_s, r, b = run
    vp, mp = models.vehicle, models.motor
    v = r['vehicle_speed_mps']
    v_mean = 0.5 * (v[1:] + v[:-1])  # the step's mean speed, as recording.py
    moving = r['load_torque_nm'][1:] != 0.0  # the load acts while the bike moves (eq. 46)
    theta = np.arctan(GRADE)
    weight_n = vp.mass_kg * vp.gravity_mps2
    # eq. 41 and 42: rolling and slope force times the distance ridden under load
    path_m = np.sum(v_mean[moving]) * dt_s
    assert b['rolling_wh'] * 3600 == pytest.approx(
        vp.rolling_resistance_coefficient * weight_n * np.cos(theta) * path_m, rel=5e-3)
    assert b['grade_wh'] * 3600 == pytest.approx(weight_n * np.sin(theta) * path_m, rel=5e-3)
    # eq. 43: aerodynamic drag in still air, the speed at each rider step held over it
    spr = int(round(1.0 / dt_s))
    held = np.repeat(v[:-1:spr], spr)[:v_mean.size]
    aero_n = 0.5 * vp.air_density_kgpm3 * vp.drag_coefficient * vp.frontal_area_m2 * held ** 2
    assert b['aero_wh'] * 3600 == pytest.approx(np.sum((aero_n * v_mean)[moving]) * dt_s,
                                                rel=5e-3)
    # eq. 39: copper loss 3/2 R_s (i_d^2 + i_q^2) at each step's start
    copper_w = 1.5 * mp.r_s_ohm * (r['i_d_a'][:-1] ** 2 + r['i_q_a'][:-1] ** 2)
    assert b['copper_wh'] * 3600 == pytest.approx(np.sum(copper_w) * dt_s, rel=5e-3)
    # eq. 40: Coulomb friction times the motor's angle turned
    omega = r['motor_speed_rad_s']
    turned_rad = np.sum(np.abs(0.5 * (omega[1:] + omega[:-1]))) * dt_s
    assert b['friction_wh'] * 3600 == pytest.approx(mp.coulomb_friction_nm * turned_rad,
                                                    rel=5e-3)
    # regeneration recovered: the terminal energy into the pack while it charged
    p = r['battery_power_w'][1:]
    assert b['regen_wh'] * 3600 == pytest.approx(-np.sum(p[p < 0]) * dt_s, rel=1e-9)

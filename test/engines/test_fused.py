"""Whole-powertrain behaviour of the fused engine: energy conservation, limits, top speed."""

import math

import numpy as np
import pytest

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.run import DriveInputs
from dtwin_ros.params import build_models, load_config, rates
from dtwin_ros.synthetic.demo_ride import synthetic_ride

CONFIG = load_config()
MODELS = build_models(CONFIG)
DT_S, SPR = rates(CONFIG)


def ride(throttle, brake=None, grade=0.0, wind=0.0, soc=0.7, speed_mps=0.0, target=None):
    n = len(throttle)
    return DriveInputs(np.asarray(throttle, float), np.zeros(n) if brake is None else brake,
                       np.full(n, grade), np.full(n, wind), soc, speed_mps,
                       target_speed_mps=target)


def test_energy_is_conserved_over_a_whole_ride():
    result = run_fused(MODELS, synthetic_ride(600.0), DT_S, SPR, record_every=100)
    e = result.energy_j
    # battery terminal energy = inverter + copper + friction losses + friction-brake heat + road
    # work (rolling, drag, potential energy) + change of kinetic energy.
    supplied = e['battery']
    accounted = ((e['dc_bus'] - e['ac']) + e['copper'] + e['friction'] + e['brake'] + e['road']
                 + e['kinetic'])
    assert supplied > 1e6  # a real ride: megajoules
    assert accounted == pytest.approx(supplied, rel=0.01)
    assert e['slope'] != 0.0 and abs(e['slope']) < e['road']
    assert min(e['dc_bus'] - e['ac'], e['copper'], e['friction'], e['brake']) > 0.0


def test_full_throttle_from_standstill_reaches_roam_air_top_speed():
    result = run_fused(MODELS, ride(np.ones(150)), DT_S, SPR, record_every=1000)
    v_kmh = result['vehicle_speed_mps'] * 3.6
    top = v_kmh[-1]
    assert 80.0 <= top <= 95.0
    assert abs(v_kmh[-1] - v_kmh[-11]) < 0.5  # settled
    assert result['motor_speed_rad_s'][-1] * 30 / math.pi < 3800.0  # never flux-weakens


def test_battery_current_limits_hold_apart_from_the_transient():
    throttle = np.r_[np.ones(60), np.zeros(40)]
    brake = np.r_[np.zeros(60), np.ones(40)]
    result = run_fused(MODELS, ride(throttle, brake, soc=0.5), DT_S, SPR)
    i_a = result['battery_current_a']
    t_s = result['time_s']
    assert i_a.max() < 80.0 * 1.10 and i_a.min() > -50.0 * 1.10
    settled = t_s > 3.0
    assert np.mean(i_a[settled] > 80.5) < 0.02
    assert np.mean(i_a[settled] < -50.5) < 0.02
    assert np.any(i_a < -40.0)  # regeneration reached the charge limit at speed


def test_propulsion_torque_stays_within_envelope():
    result = run_fused(MODELS, synthetic_ride(240.0), DT_S, SPR, record_every=10)
    cp = MODELS.controller
    omega = result['motor_speed_rad_s']
    envelope = np.interp(omega, cp.prop_speed_axis_rad_s, cp.prop_torque_nm)
    assert np.all(result['torque_ref_nm'] <= 54.0 + 1e-9)
    assert np.all(result['motor_torque_nm'] <= 54.0)
    # The reference is set at 1 Hz from the speed then; the shaft torque lags it (T_i = 0.5 s),
    # so the delivered torque stays within the envelope at the present speed (+1 % margin).
    assert np.all(result['motor_torque_nm'] <= envelope * 1.01 + 0.05)


def test_no_regeneration_above_95_percent_soc():
    throttle = np.r_[np.ones(30), np.zeros(30)]
    brake = np.r_[np.zeros(30), np.ones(30)]
    result = run_fused(MODELS, ride(throttle, brake, soc=0.99), DT_S, SPR)
    high = result['soc'] > 0.95
    assert high.all()
    assert result['battery_current_a'][high].min() >= -1e-6


def test_regeneration_is_voltage_limited_between_80_and_95_percent():
    throttle = np.r_[np.ones(20), np.zeros(20)]
    brake = np.r_[np.zeros(20), np.ones(20)]
    full = run_fused(MODELS, ride(throttle, brake, soc=0.6), DT_S, SPR)
    limited = run_fused(MODELS, ride(throttle, brake, soc=0.93), DT_S, SPR)
    braking = full['time_s'] > 23.0
    assert limited['battery_voltage_v'][braking].max() < 84.0 + 0.5
    assert -limited['battery_current_a'][braking].min() < -full['battery_current_a'][braking].min()


def test_steady_cruise_torque_balances_road_load():
    n = 120
    target = np.full(n, 50.0 / 3.6)
    result = run_fused(MODELS, ride(np.zeros(n), target=target), DT_S, SPR, record_every=1000)
    v = result['vehicle_speed_mps'][-20:]
    assert np.mean(v) == pytest.approx(50.0 / 3.6, abs=0.3)
    vp = MODELS.vehicle
    force_n = 0.01 * vp.mass_kg * 9.81 + 0.5 * 1.186 * 0.68 * 0.85 * np.mean(v) ** 2
    expected_nm = force_n * 0.2953 / 4 + MODELS.motor.coulomb_friction_nm
    assert np.mean(result['motor_torque_nm'][-20:]) == pytest.approx(expected_nm, rel=0.03)


def test_runs_are_deterministic_and_record_every_decimates():
    drive = synthetic_ride(30.0)
    a = run_fused(MODELS, drive, DT_S, SPR)
    b = run_fused(MODELS, drive, DT_S, SPR, record_every=10)
    assert np.array_equal(a.channels[:, ::10], b.channels)
    assert a.steps == 30000 and a.channels.shape[1] == 30001


def test_duration_beyond_the_ride_is_an_error():
    with pytest.raises(DtwinError, match='duration'):
        run_fused(MODELS, synthetic_ride(10.0), DT_S, SPR, duration_s=20.0)


def test_bad_inputs_are_named():
    with pytest.raises(DtwinError, match='throttle'):
        ride(np.array([0.5, 1.5]))
    with pytest.raises(DtwinError, match='grade_rad'):
        DriveInputs(np.zeros(2), np.zeros(2), np.array([0.0, np.nan]), np.zeros(2), 0.5)


def test_a_20khz_current_loop_conserves_energy_and_keeps_the_papers_figures():
    """current_loop_hz = 20 kHz: 20 sub-steps of the current loop and plant per fast step."""
    fast = build_models(CONFIG.with_overrides({'controller': {'current_loop_hz': 20000.0}}))
    drive = synthetic_ride(300.0)
    paper = run_fused(MODELS, drive, DT_S, SPR, record_every=100)
    real = run_fused(fast, drive, DT_S, SPR, record_every=100)
    e = real.energy_j
    accounted = ((e['dc_bus'] - e['ac']) + e['copper'] + e['friction'] + e['brake'] + e['road']
                 + e['kinetic'])
    assert accounted == pytest.approx(e['battery'], rel=0.01)
    assert e['brake'] == pytest.approx(paper.energy_j['brake'], rel=0.02)
    assert e['battery'] == pytest.approx(paper.energy_j['battery'], rel=0.01)
    assert not np.array_equal(real['i_q_a'], paper['i_q_a'])  # the sub-steps did run


def test_graph_engines_refuse_a_faster_current_loop():
    from dtwin_ros.engines.graph import prepare
    from dtwin_ros.engines.request import RunRequest
    fast = CONFIG.with_overrides({'controller': {'current_loop_hz': 10000.0}})
    with pytest.raises(DtwinError, match='fused engine only'):
        prepare(RunRequest(fast, synthetic_ride(10.0), DT_S, SPR))

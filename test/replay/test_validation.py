"""score_run / battery_only_voltage / RunningScore: the report of paper Section 5."""

import dataclasses
import math

import numpy as np
import pytest
from support.from_run import synthetic_trip_record

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.io.bag import write_trip_bag
from dtwin_ros.models import metrics
from dtwin_ros.models.run import RunResult
from dtwin_ros.nodes.validation.scorer import RunningScore
from dtwin_ros.params import build_models, load_config, rates
from dtwin_ros.replay.prepare import prepare_trip
from dtwin_ros.replay.scoring import (
    REPORT_KEYS,
    battery_only_voltage,
    empty_report,
    measured_soc_change,
    score_run,
)

CONFIG = load_config()


def replay(prepared, duration_s=None) -> RunResult:
    dt_s, steps_per_rider = rates(prepared.config)
    return run_fused(build_models(prepared.config), prepared.drive, dt_s, steps_per_rider,
                     duration_s=duration_s, record_every=10)


@pytest.fixture(scope='module')
def prepared(tmp_path_factory):
    record = synthetic_trip_record(60.0, noise=1.0, seed=3)
    return prepare_trip(write_trip_bag(tmp_path_factory.mktemp('bag') / 'trip.mcap', record),
                        CONFIG)


@pytest.fixture(scope='module')
def report(prepared):
    return score_run(prepared, replay(prepared))


def assert_has_report_keys(report):
    for key, inner in REPORT_KEYS.items():
        assert key in report, key
        for sub in inner or ():
            assert sub in report[key], f'{key}.{sub}'


def test_report_has_every_key(report):
    assert_has_report_keys(report)
    assert set(report['terminal_voltage_twin']) == {'mae', 'rmse', 'range', 'nrmse', 'r'}
    assert report['trip'] == 'synthetic twin trip' and report['engine'] == 'fused'
    assert report['complete'] is True
    assert report['sim']['steps'] == 60_000 and report['sim']['realtime_factor'] > 1


def test_twin_replaying_its_own_trip_scores_high(report):
    assert report['battery_power']['r'] > 0.9 and report['motor_speed']['r'] > 0.9
    assert report['battery_power']['nrmse'] < 0.05 and report['motor_speed']['nrmse'] < 0.05
    assert report['terminal_voltage']['r'] > 0.95
    assert abs(report['energy']['error_pct']) < 3.0
    assert report['distance']['predicted_m'] == pytest.approx(report['distance']['measured_m'],
                                                              rel=0.03)
    assert report['distance']['measured_motor_m'] == pytest.approx(
        report['distance']['measured_m'], rel=0.02)


def test_energy_and_wh_per_km_follow_the_measured_series(prepared, report):
    m = prepared.measured
    measured_wh = metrics.energy_wh(m.battery_power_w, m.battery_time_s)
    energy = report['energy']
    assert energy['measured_wh'] == pytest.approx(measured_wh)
    assert energy['measured_wh_per_km'] == pytest.approx(
        measured_wh / (report['distance']['measured_m'] / 1000.0))
    assert energy['error_wh_per_km'] == pytest.approx(
        energy['predicted_wh_per_km'] - energy['measured_wh_per_km'])
    assert energy['error_pct'] == pytest.approx(
        100.0 * energy['error_wh_per_km'] / energy['measured_wh_per_km'])
    # Table 12 divides both energies by the trip's (measured) distance: % error = energy % error
    assert energy['error_pct'] == pytest.approx(
        100.0 * (energy['predicted_wh'] - energy['measured_wh']) / energy['measured_wh'])
    assert energy['predicted_wh_per_km_twin_distance'] == pytest.approx(
        energy['predicted_wh'] / (report['distance']['predicted_m'] / 1000.0))


def test_battery_only_voltage_starts_at_the_measured_voltage(prepared):
    model = battery_only_voltage(prepared)
    m = prepared.measured
    np.testing.assert_array_equal(model.time_s, m.battery_time_s)
    assert model.voltage_v[0] == pytest.approx(m.terminal_voltage_v[0], abs=1e-3)
    # discharging over the ride: SoC falls by the Coulomb count of the measured current
    capacity_ah = CONFIG.node('battery')['capacity_ah']
    charge_ah = metrics.energy_wh(m.battery_current_a, m.battery_time_s)  # A h by trapezoid
    assert model.soc[0] - model.soc[-1] == pytest.approx(charge_ah / capacity_ah, rel=0.01)


def test_measured_soc_change_logged_or_coulomb(prepared, report):
    assert report['soc']['measured_source'] == 'coulomb'
    assert report['soc']['measured_change_pct'] < 0
    soc = np.linspace(0.80, 0.77, prepared.measured.soc.size)
    logged = dataclasses.replace(prepared,
                                 measured=dataclasses.replace(prepared.measured, soc=soc))
    change_pct, source = measured_soc_change(logged, prepared.duration_s)
    assert source == 'logged' and change_pct == pytest.approx(-3.0)


def test_a_short_run_is_incomplete_and_scored_on_its_span(prepared):
    short = score_run(prepared, replay(prepared, duration_s=30.0))
    assert short['complete'] is False and short['compared_s'] == pytest.approx(30.0)
    assert short['battery_power']['r'] > 0.9


def test_empty_report_has_every_key(prepared):
    empty = empty_report(prepared, 'fused')
    assert_has_report_keys(empty)
    assert empty['complete'] is False and empty['battery_power']['r'] is None


def test_running_score_matches_batch_metrics():
    rng = np.random.default_rng(1)
    t = np.arange(500) * 0.02
    measured = 75.0 + 0.1 * np.sin(t) + 0.01 * rng.standard_normal(t.size)  # large offset
    predicted = measured + 0.02 * rng.standard_normal(t.size) + 0.005
    running = RunningScore()
    running.update(t[0], predicted[0], measured[0])  # one sample
    for start in range(1, 500, 37):  # then uneven batches
        running.update(t[start:start + 37], predicted[start:start + 37],
                       measured[start:start + 37])
    expected = metrics.score(predicted, measured)
    for key, value in running.as_dict().items():
        assert value == pytest.approx(expected[key], rel=1e-9), key
    assert running.count == 500
    assert running.predicted_wh == pytest.approx(metrics.energy_wh(predicted, t), rel=1e-12)
    assert running.measured_wh == pytest.approx(metrics.energy_wh(measured, t), rel=1e-12)


def test_running_score_undefined_and_bad_input():
    running = RunningScore()
    assert math.isnan(running.r) and math.isnan(running.mae)
    running.update([0.0, 1.0], [2.0, 2.0], [1.0, 1.0])
    assert math.isnan(running.r) and math.isnan(running.nrmse) and running.mae == 1.0
    with pytest.raises(ValueError, match='backwards'):
        running.update(0.5, 1.0, 1.0)
    with pytest.raises(ValueError, match='NaN'):
        running.update(2.0, math.nan, 1.0)

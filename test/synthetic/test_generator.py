"""Synthetic trip generator (dtwin_ros/synthetic/generator.py, table10.py): a perturbed plant logged
like telemetry; bags round-trip; reproducible; shaped after Table 10."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.io.bag import read_trip_bag, write_trip_bag
from dtwin_ros.models.road import haversine_m
from dtwin_ros.models.run import DriveInputs
from dtwin_ros.params import build_models, load_config, rates
from dtwin_ros.synthetic.generator import generate_trip
from dtwin_ros.synthetic.table10 import TRIPS

CONFIG = load_config()
BAGS = Path(__file__).resolve().parents[2] / 'bags'


def short(spec, duration_s=60.0, **changes):
    """The spec cut to `duration_s` at the same average speed."""
    return dataclasses.replace(spec, distance_km=spec.avg_speed_kmh * duration_s / 3600.0,
                               **changes)


@pytest.fixture(scope='module')
def trip1_short():
    return generate_trip(short(TRIPS[0]), CONFIG)  # flat, high speed, starts in motion


def twin_prediction(trip):
    """The nominal twin (metadata values) replaying the logged 1 Hz rider commands."""
    record, meta = trip.record, trip.record.metadata
    config = CONFIG.with_overrides({
        '*': {'gross_mass_kg': meta['gross_mass_kg']},
        'vehicle': {k: meta[k] for k in ('drag_coefficient', 'frontal_area_m2',
                                         'rolling_resistance_coefficient', 'air_density_kgpm3')}})
    dt_s, spr = rates(config)
    n = int(trip.duration_s)
    period = np.floor(record.rider.t_s).astype(int)  # command j holds over [j, j+1) s
    throttle = np.array([np.median(record.rider.throttle[period == j]) for j in range(n)])
    brake = np.array([np.mean(record.rider.brake[period == j]) for j in range(n)])
    grade = trip.grade_rad[trip.preroll_s:trip.preroll_s + n]  # true road: isolate the plant
    speed0 = record.motor.speed_rad_s[0] * 0.2953 / 4.0
    drive = DriveInputs(np.clip(throttle, 0, 1), brake, grade, np.zeros(n), meta['initial_soc'],
                        initial_speed_mps=speed0)
    return run_fused(build_models(config), drive, dt_s, spr, record_every=spr)


def test_short_trip_writes_and_reads_back(tmp_path, trip1_short):
    record = trip1_short.record
    path = write_trip_bag(tmp_path / 'short.mcap', record)
    assert path.is_file()
    back = read_trip_bag(path)
    assert back.metadata == record.metadata
    assert back.metadata['synthetic'] is True
    assert back.start_time_ns == record.start_time_ns
    np.testing.assert_array_equal(back.gps.lat_deg, record.gps.lat_deg)
    np.testing.assert_array_equal(back.motor.speed_rad_s, record.motor.speed_rad_s)
    for log in ('gps', 'rider', 'battery', 'motor', 'wind'):
        np.testing.assert_array_equal(back.stamps_ns(getattr(back, log).t_s),
                                      record.stamps_ns(getattr(record, log).t_s))
    np.testing.assert_allclose(back.battery.voltage_v, record.battery.voltage_v, atol=1e-5)
    np.testing.assert_allclose(back.battery.current_a, record.battery.current_a, atol=1e-5)
    np.testing.assert_array_equal(back.rider.brake, record.rider.brake)
    assert back.wind.speed_mps.size == 2  # two weather-app reports on a windy trip


def test_logs_look_like_telemetry(trip1_short):
    r = trip1_short.record
    for log in (r.gps, r.rider, r.battery, r.motor):
        dt = np.diff(log.t_s)
        assert 0.012 < np.median(dt) < 0.028  # ~50 Hz
        assert np.std(dt[dt < 0.03]) > 1e-4  # with jitter
    assert np.max(np.diff(r.gps.t_s)) > 0.1  # a GPS dropout
    np.testing.assert_allclose(r.battery.voltage_v * 10, np.rint(r.battery.voltage_v * 10),
                               atol=1e-6)  # 0.1 V steps
    np.testing.assert_allclose(r.battery.current_a * 10, np.rint(r.battery.current_a * 10),
                               atol=1e-6)  # 0.1 A steps
    rpm = r.motor.speed_rad_s * 30 / math.pi
    np.testing.assert_allclose(rpm, np.rint(rpm), atol=1e-6)  # whole rpm
    # starts in motion (Table 10 trip 1): ~72 km/h at the first sample
    assert r.motor.speed_rad_s[0] * 0.2953 / 4 * 3.6 == pytest.approx(72.0, abs=5.0)
    # near Stellenbosch
    assert r.gps.lat_deg[0] == pytest.approx(-33.93, abs=0.02)
    assert r.gps.lon_deg[0] == pytest.approx(18.86, abs=0.02)


def test_metadata_is_nominal_not_the_truth(trip1_short):
    meta, truth = trip1_short.record.metadata, trip1_short.truth
    assert meta['gross_mass_kg'] == 229.2 and meta['drag_coefficient'] == 0.61  # Tables 5, 9
    assert truth.drag_coefficient != meta['drag_coefficient']
    assert abs(truth.drag_coefficient - 0.61) <= 0.054  # within Table 9's spread
    assert abs(truth.mass_kg - 229.2) <= 4.0
    assert 0.78 <= truth.frontal_area_m2 <= 0.93  # Table 5


def test_measured_signals_differ_from_the_twin_but_correlate(trip1_short):
    predicted = twin_prediction(trip1_short)
    record = trip1_short.record
    t_s = predicted['time_s']
    motor = np.interp(t_s, record.motor.t_s, record.motor.speed_rad_s)
    voltage = np.interp(t_s, record.battery.t_s, record.battery.voltage_v)
    speed_rmse = np.sqrt(np.mean((predicted['motor_speed_rad_s'] - motor) ** 2))
    assert np.corrcoef(predicted['motor_speed_rad_s'], motor)[0, 1] > 0.9
    assert speed_rmse > 1.0  # rad/s: the plant is not the twin
    assert np.corrcoef(predicted['battery_voltage_v'][1:], voltage[1:])[0, 1] > 0.8
    assert np.mean(np.abs(predicted['battery_voltage_v'] - voltage)) > 0.1  # V


def test_same_seed_same_trip_other_seed_other_trip(trip1_short):
    again = generate_trip(short(TRIPS[0]), CONFIG)
    for log in ('gps', 'rider', 'battery', 'motor', 'wind'):
        a, b = getattr(again.record, log), getattr(trip1_short.record, log)
        for name in a.__dataclass_fields__:
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    other = generate_trip(short(TRIPS[0], seed=7), CONFIG)
    assert other.truth.drag_coefficient != trip1_short.truth.drag_coefficient
    assert not np.array_equal(other.record.battery.voltage_v[:100],
                              trip1_short.record.battery.voltage_v[:100])


def test_trip2_has_table10_shape():
    spec = TRIPS[1]  # flat, low speed: 39.97 km/h, 1.99 km, 2 deg
    trip = generate_trip(spec, CONFIG)
    s = trip.summary
    assert s['distance_km'] == pytest.approx(1.99, rel=0.10)
    assert s['avg_speed_kmh'] == pytest.approx(39.97, rel=0.10)
    assert s['max_slope_deg'] <= 2.0 + 1e-6
    gps = trip.record.gps
    gps_km = np.sum(haversine_m(gps.lat_deg[:-1], gps.lon_deg[:-1], gps.lat_deg[1:],
                                gps.lon_deg[1:])) / 1000.0
    assert gps_km == pytest.approx(1.99, rel=0.10)  # what a user measures from the bag
    assert trip.record.motor.speed_rad_s[0] == 0.0  # from rest
    assert np.any(trip.record.rider.brake)  # electrical braking to the stops
    assert 10.0 < s['wh_per_km'] < 150.0


def test_bundled_bag_reads_and_says_synthetic():
    trip = read_trip_bag(BAGS / 'trip4_constant_downhill.mcap')
    assert trip.metadata['synthetic'] is True
    assert 'SYNTHETIC' in trip.metadata['description']
    duration_s = trip.battery.t_s[-1]
    assert duration_s == pytest.approx(2.08 / 66.28 * 3600, abs=2.0)  # Table 10 trip 4

"""prepare_trip: trip bag -> engine inputs, trip configuration, measured series."""

import math

import numpy as np
import pytest
from support.from_run import synthetic_trip_record

from dtwin_ros.errors import DtwinError
from dtwin_ros.io.bag import write_trip_bag
from dtwin_ros.io.record import BatteryLog, GpsTrack, MotorLog, RiderLog, TripRecord, WindReports
from dtwin_ros.models.battery import terminal_voltage
from dtwin_ros.models.road import step_distance_m
from dtwin_ros.params import battery_params, load_config
from dtwin_ros.replay.prepare import RPM_PER_RAD_S, prepare_trip
from dtwin_ros.synthetic.demo_ride import synthetic_ride

CONFIG = load_config()
MOTOR_RAD_PER_M = (CONFIG.node('vehicle')['sprocket_ratio']
                   / CONFIG.node('vehicle')['wheel_radius_m'])


@pytest.fixture(scope='module')
def config():
    return CONFIG


@pytest.fixture(scope='module')
def record():
    return synthetic_trip_record(40.0, noise=0.0)


def northbound(n_s: float = 20.0, rate_hz: float = 50.0, t0_s: float = 0.0, speed_mps=10.0,
               metadata=None, soc=np.nan, wind=None) -> TripRecord:
    """A hand-made trip: straight north at a constant speed (0.1 deg of lat = 11.1 km)."""
    k = np.arange(int(n_s * rate_hz))
    t = t0_s + k / rate_hz
    lat = -33.9 + np.degrees(speed_mps * (t - t0_s) / 6_371_008.8)
    motor_rad_s = np.full(t.size, speed_mps * MOTOR_RAD_PER_M)
    throttle = np.where((t % 1.0) < 0.5, 0.25, 0.75)  # changes every half second
    brake = k % 250 == 149  # one 20 ms press at t0 + 2.98 s, every 5 s
    return TripRecord(
        gps=GpsTrack(t, lat, np.full(t.size, 18.86), np.full(t.size, 100.0)),
        rider=RiderLog(t, throttle, brake),
        battery=BatteryLog(t, np.full(t.size, 78.0), np.full(t.size, 20.0), np.full(t.size, soc)),
        motor=MotorLog(t, motor_rad_s),
        wind=wind if wind is not None else WindReports([0.0, 10.0], [4.0, 4.0], [0.0, 180.0]),
        metadata=dict(metadata or {'name': 'north'}),
    )


def test_bag_replay_inputs_match_the_ride_that_made_it(tmp_path, config, record):
    bag = write_trip_bag(tmp_path / 'trip.mcap', record)
    prepared = prepare_trip(bag, config)
    drive = synthetic_ride(40.0)
    assert prepared.sim_start_s == 0.0
    assert prepared.duration_s == 40.0 and prepared.drive.rider_steps == 40
    np.testing.assert_array_equal(prepared.drive.throttle, drive.throttle[:40])
    np.testing.assert_array_equal(prepared.drive.brake, drive.brake[:40])
    # headwind: reports every 10 s hold the ride's value at the report time
    np.testing.assert_allclose(prepared.drive.headwind_mps[::10], drive.headwind_mps[:40:10],
                               atol=1e-9)
    # grade from GPS altitude: the 4 % climb from t = 60 s is not in the first 40 s
    assert np.max(np.abs(prepared.drive.grade_rad)) < 0.01
    assert prepared.source == str(bag) and prepared.name == 'synthetic twin trip'
    assert prepared.initial_soc_source == 'voltage'
    assert prepared.drive.initial_soc == pytest.approx(0.7, abs=0.002)
    # GPS path length over the sim span: the raw fixes' haversine sum (smoothing keeps it)
    raw_m = float(np.sum(step_distance_m(record.gps.lat_deg, record.gps.lon_deg)))
    assert prepared.measured_distance_m == pytest.approx(raw_m, rel=0.01)
    assert prepared.measured_distance_m > 300.0


def test_measured_series_are_on_the_sim_time_base(config, record):
    prepared = prepare_trip(record, config)
    m = prepared.measured
    assert m.battery_time_s[0] == 0.0 and m.battery_time_s[-1] == pytest.approx(40.0)
    np.testing.assert_allclose(m.battery_power_w, m.terminal_voltage_v * m.battery_current_a)
    np.testing.assert_allclose(m.motor_speed_rpm, record.motor.speed_rad_s[:m.motor_time_s.size]
                               * 30.0 / math.pi)
    assert not m.soc_logged


def test_rider_period_mean_and_brake_majority(config):
    prepared = prepare_trip(northbound(t0_s=0.013), config)
    assert prepared.sim_start_s == 1.0  # sim step j is trip time 1 + j
    # throttle 0.25 / 0.75 in each half second: the period's mean, not the sample at 1 + j
    np.testing.assert_allclose(prepared.drive.throttle, 0.5, atol=0.011)
    # a 20 ms press within a second is not a brake period; the brake stays logical
    assert prepared.drive.brake.sum() == 0.0


def test_held_commands_stamped_just_after_the_second_are_not_delayed(config):
    """A logger stamps each 1 Hz command a few ms after the second it changed at (with jitter):
    the sample in force at the second is still the previous command; the period mean is not."""
    rng = np.random.default_rng(5)
    trip = northbound(n_s=20.0)
    t = np.sort(trip.rider.t_s + rng.uniform(-0.003, 0.003, trip.rider.t_s.size))
    t = t - t[0]
    commands = np.round(rng.uniform(0.0, 1.0, 21), 2)
    pressed = np.zeros(21, dtype=bool)
    pressed[[4, 9]] = True
    second = np.floor(t).astype(int)
    trip.rider = RiderLog(t, commands[second], pressed[second])
    prepared = prepare_trip(trip, config)
    n = prepared.drive.rider_steps
    np.testing.assert_array_equal(prepared.drive.throttle, np.float32(commands[:n]))
    np.testing.assert_array_equal(np.flatnonzero(prepared.drive.brake), [4, 9])


def test_headwind_from_heading_and_reports(config):
    prepared = prepare_trip(northbound(), config)
    # riding north: wind FROM north (0 deg) is a headwind, then FROM south a tailwind
    np.testing.assert_allclose(prepared.drive.headwind_mps[:10], 4.0, atol=1e-6)
    np.testing.assert_allclose(prepared.drive.headwind_mps[10:], -4.0, atol=1e-6)


def test_start_in_motion_and_metadata_overrides(config):
    meta = {'name': 'moving', 'gross_mass_kg': 313.2, 'drag_coefficient': 0.7,
            'frontal_area_m2': 0.9, 'rolling_resistance_coefficient': 0.02,
            'air_density_kgpm3': 1.19, 'initial_soc': 0.85}
    prepared = prepare_trip(northbound(t0_s=0.37, metadata=meta), config)
    assert prepared.sim_start_s == 1.0  # first whole second with every log running
    assert prepared.drive.initial_speed_mps == pytest.approx(10.0)
    assert prepared.initial_soc_source == 'metadata' and prepared.drive.initial_soc == 0.85
    vehicle = prepared.config.node('vehicle')
    assert vehicle['gross_mass_kg'] == 313.2 and vehicle['drag_coefficient'] == 0.7
    assert vehicle['frontal_area_m2'] == 0.9 and vehicle['rolling_resistance_coefficient'] == 0.02
    assert vehicle['air_density_kgpm3'] == 1.19
    assert all(prepared.config.node(n)['gross_mass_kg'] == 313.2 for n in ('battery', 'motor'))
    assert prepared.config.node('battery')['initial_soc'] == 0.85
    assert prepared.config.node('motor')['initial_speed_rpm'] == pytest.approx(
        10.0 * MOTOR_RAD_PER_M * RPM_PER_RAD_S)
    assert config.node('vehicle')['gross_mass_kg'] != 313.2  # the caller's config is untouched


def test_initial_soc_from_logged_soc_then_from_loaded_voltage(config):
    logged = prepare_trip(northbound(soc=0.66), config)
    assert logged.initial_soc_source == 'logged'
    assert logged.drive.initial_soc == pytest.approx(0.66, abs=1e-6)
    from_voltage = prepare_trip(northbound(), config)
    assert from_voltage.initial_soc_source == 'voltage'
    # under 20 A load, the RC branch at its steady state V_p = I R_p: the SoC and V_p whose loaded
    # terminal voltage is the measured 78 V (eq. 1)
    params = battery_params(config)
    drive = from_voltage.drive
    assert drive.initial_v_p_v > 0.0
    assert terminal_voltage(params, drive.initial_soc, drive.initial_v_p_v, 20.0) == pytest.approx(
        78.0, abs=0.05)


def test_logs_that_barely_overlap_are_rejected(config):
    trip = northbound(n_s=1.5)
    with pytest.raises(DtwinError, match='overlap for 1.48 s'):
        prepare_trip(trip, config)


def test_a_trip_builds_its_battery_parameters_once(monkeypatch) -> None:
    import dtwin_ros.params as params
    from dtwin_ros.replay.scoring import battery_only_voltage
    built = []
    real = params.battery_params
    monkeypatch.setattr(params, 'battery_params', lambda config: built.append(1) or real(config))
    prepared = prepare_trip(northbound(), CONFIG)  # initial SoC from the voltage: uses the pack
    battery_only_voltage(prepared)
    assert prepared.initial_soc_source == 'voltage' and len(built) == 1
    assert prepared.models.battery.capacity_ah == CONFIG.node('battery')['capacity_ah']

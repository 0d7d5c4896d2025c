"""Replay of a ride without throttle: the rider model follows the logged wheel speed."""

import dataclasses

import numpy as np
import pytest
from support.ride_logs import EUC

from dtwin_ros.io.ride_import import ride_to_trip
from dtwin_ros.io.ride_log import read_ride_log
from dtwin_ros.params import battery_params, load_config
from dtwin_ros.replay.pipeline import replay_prepared
from dtwin_ros.replay.prepare import prepare_trip, wheel_distance_m
from dtwin_ros.replay.scoring import pack_voltage_warning


@pytest.fixture(scope='module')
def euc_trip():
    return ride_to_trip(read_ride_log(EUC))


def test_prepared_ride_follows_the_log(euc_trip):
    prepared = prepare_trip(euc_trip, load_config())
    assert prepared.ride_mode
    assert prepared.rider_period_s == pytest.approx(0.2)  # the log's 5 Hz, not 1 Hz
    drive = prepared.drive
    assert not np.any(drive.throttle) and not np.any(drive.brake)
    grid_s = prepared.sim_start_s + prepared.rider_period_s * np.arange(1, drive.throttle.size + 1)
    # during period j the rider aims at the speed logged at its end
    np.testing.assert_allclose(drive.target_speed_mps,
                               np.interp(grid_s, euc_trip.wheel.t_s, euc_trip.wheel.speed_mps))
    assert not np.any(drive.grade_rad)  # no GPS: flat
    # distance from the wheel: the logged odometer (1041 m over the ride)
    assert wheel_distance_m(euc_trip.wheel)[-1] == pytest.approx(1041.0)
    assert prepared.measured_distance_m == pytest.approx(1041.0, abs=6.0)
    # the measured motor speed is the wheel speed x N / r
    vehicle = prepared.config.node('vehicle')
    speed_mps = prepared.measured.motor_speed_rpm * np.pi / 30 * vehicle['wheel_radius_m'] \
        / vehicle['sprocket_ratio']
    assert speed_mps.max() == pytest.approx(euc_trip.wheel.speed_mps.max())


def test_wrong_vehicle_is_warned(euc_trip):
    # a 16S wheel on the 20S Roam Air configuration
    prepared = prepare_trip(euc_trip, load_config())
    warning = pack_voltage_warning(prepared)
    assert warning is not None and '\n' not in warning
    assert '64.7 V' in warning and 'roam_air.yaml' in warning and '--config' in warning


def _scaled_to_roam_air(trip):
    """The same ride with its voltage mapped onto the Roam Air's OCV window and no SoC."""
    ocv_v = battery_params(load_config()).ocv_v
    v = trip.battery.voltage_v
    scaled = ocv_v[2] + (v - v.min()) / (v.max() - v.min()) * (ocv_v[-2] - ocv_v[2])
    battery = dataclasses.replace(trip.battery, voltage_v=scaled,
                                  soc=np.full(scaled.size, np.nan))
    return dataclasses.replace(trip, battery=battery)


def test_matching_pack_is_not_warned(euc_trip):
    prepared = prepare_trip(_scaled_to_roam_air(euc_trip), load_config())
    assert pack_voltage_warning(prepared) is None


def test_ride_replay_report(euc_trip, tmp_path):
    prepared = prepare_trip(euc_trip, load_config())
    outcome = replay_prepared(prepared, 'fused', tmp_path, duration_s=60.0)
    report = outcome.report
    for key in ('battery_power', 'terminal_voltage', 'motor_speed'):
        assert np.isfinite(report[key]['rmse'])
    assert np.isfinite(report['energy']['error_pct'])
    assert report['distance']['measured_source'] == 'wheel'
    assert len(report['warnings']) == 1 and 'another vehicle' in report['warnings'][0]
    # the rider model follows the logged speed: motor speed (= wheel speed) r close to 1
    assert report['motor_speed']['r'] > 0.9
    assert (tmp_path / 'report.json').exists() and (tmp_path / 'report.html').exists()

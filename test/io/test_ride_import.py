"""`dtwin import` of ride logs: bags hold what was logged, quirks are reported, hints are sane."""

from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin
from support.ride_logs import EUC, VESC, euc_lines, make_bag, shift_minutes, write

from dtwin_ros.cli.main import main
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.bag import bag_topics, read_trip_bag
from dtwin_ros.io.map_hints import map_hint, propose
from dtwin_ros.io.ride_import import import_ride


def test_wheellog_import_holds_what_was_logged(tmp_path, capsys):
    out = tmp_path / 'euc.mcap'
    assert main(['import', str(EUC), '--out', str(out), '--mass-kg', '95']) == 0
    printed = capsys.readouterr()
    assert 'wheellog log, ride 1/1' in printed.err and 'dropped: 6 idle_edges' in printed.err
    assert set(bag_topics(out)) == {'/trip/metadata', '/telemetry/battery', '/telemetry/wheel',
                                    '/environment/wind_report'}
    trip = read_trip_bag(out)
    assert trip.rider is None and trip.motor is None and trip.gps is None
    assert trip.metadata['gross_mass_kg'] == 95
    assert trip.metadata['ride_log'] == {'format': 'wheellog', 'ride': 1, 'n_rides': 1,
                                         'rows_read': 1660, 'dropped': {'idle_edges': 6}}
    first = euc_lines()[1].split(',')
    assert trip.battery.voltage_v[0] == pytest.approx(float(first[3]))
    assert trip.battery.current_a[0] == pytest.approx(float(first[4]))  # paper sign kept
    assert trip.wheel.speed_mps[0] == pytest.approx(float(first[2]) / 3.6)
    assert trip.wheel.distance_m[-1] == pytest.approx(1041.0)


def test_all_rides_one_bag_each(tmp_path):
    lines = euc_lines()
    path = write(tmp_path, [lines[0]] + lines[1:] + [shift_minutes(r, 30) for r in lines[1:400]])
    written = import_ride(path, tmp_path / 'out.mcap', all_rides=True)
    assert [p.name for _, p in written] == ['out_ride1.mcap', 'out_ride2.mcap']
    assert read_trip_bag(tmp_path / 'out_ride2.mcap').metadata['name'] == 'ride_ride2'


def test_vesc_and_bag_import(tmp_path):
    assert main(['import', str(VESC), '--out', str(tmp_path / 'vesc')]) == 0
    assert read_trip_bag(tmp_path / 'vesc').battery.t_s.size == 300
    bag = make_bag(tmp_path / 'theirs', StoragePlugin.MCAP, 'geometry_msgs/msg/TwistStamped')
    assert main(['import', str(bag), '--out', str(tmp_path / 'ours.mcap'),
                 '--topic', '/bms/state=battery', '--topic', '/wheel/odom=speed']) == 0
    trip = read_trip_bag(tmp_path / 'ours.mcap')
    assert trip.gps is not None and trip.gps.t_s.size >= 9  # fixes within the ride
    assert 'gps_altitude' not in trip.metadata  # logged
    np.testing.assert_allclose(trip.battery.current_a[:3], [10.0, 10.1, 10.2], atol=1e-6)


def test_foreign_csv_errors_are_one_line(tmp_path, capsys):
    foreign = write(tmp_path, ['date,roll,pitch,Speed (km/h),Battery Voltage,motor current',
                               '2020-01-01,0,0,10,50,3', '2020-01-02,0,0,11,50,3'], 'f.csv')
    assert main(['import', str(foreign), '--out', str(tmp_path / 'x')]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count('\n') == 0 and err.startswith('dtwin: error: ')
    assert "--map 'Speed (km/h)=speed_kmh'" in err
    assert "--map 'Battery Voltage=pack_voltage_v'" in err
    assert 'motor current=pack_current_a' not in err  # a motor current is no pack current
    assert 'roll=' not in err and 'date=' not in err
    assert 'no likely column for time_s, pack_current_a' in err
    with pytest.raises(DtwinError, match='exists already'):
        (tmp_path / 'again').mkdir()
        import_ride(EUC, tmp_path / 'again')


def test_map_hint_never_maps_twice():
    header = ['Voltage', 'voltage_filtered', 'time', 'lat', 'date', 'roll', 'Throttle %']
    found = propose(header, ['pack_voltage_v', 'battery_voltage_v', 'time_s', 'lat_deg',
                             'lon_deg', 'throttle'])
    assert found == {'pack_voltage_v': 'Voltage', 'battery_voltage_v': 'voltage_filtered',
                     'time_s': 'time', 'lat_deg': 'lat', 'throttle': 'Throttle %'}
    assert len(set(found.values())) == len(found)
    assert map_hint(['a', 'b'], ['time_s']).startswith('no likely column for time_s')
    assert 'columns: a, b' in map_hint(['a', 'b'], ['time_s'])


TRIP_HEADER = ('time_s,lat_deg,lon_deg,alt_m,throttle,brake,battery_voltage_v,'
               'battery_current_a,motor_rpm')


def trip_csv(path: Path, header: str = TRIP_HEADER) -> Path:
    rows = [f'{0.02 * k},-33.93,18.86,110,0.5,0,80,20,{1000 + k}' for k in range(100)]
    return write(path.parent, [header] + rows, path.name)


def main_raise(argv: list[str]) -> None:
    """Run a sub-command and let its DtwinError through (main() prints it and returns 2)."""
    from dtwin_ros.cli.main import build_parser
    args = build_parser().parse_args(argv)
    args.func(args)


def test_trip_csv_still_imports(tmp_path):
    csv_path = trip_csv(tmp_path / 'trip.csv')
    assert main(['import', str(csv_path), '--out', str(tmp_path / 'trip_bag')]) == 0
    trip = read_trip_bag(tmp_path / 'trip_bag')
    assert trip.rider is not None and trip.wheel is None
    with pytest.raises(DtwinError, match='--ride, --all and --topic apply to ride logs'):
        main_raise(['import', str(csv_path), '--out', str(tmp_path / 'b2'), '--ride', '2'])


def test_trip_csv_hint_is_sane(tmp_path):
    header = TRIP_HEADER.replace('battery_voltage_v', 'Vbat').replace('motor_rpm', 'roll')
    path = trip_csv(tmp_path / 'short.csv', header)
    with pytest.raises(DtwinError) as info:
        main_raise(['import', str(path), '--out', str(tmp_path / 'b')])
    message = str(info.value)
    assert "--map 'Vbat=battery_voltage_v'" in message
    assert 'roll=' not in message and 'no likely column for motor_rpm' in message

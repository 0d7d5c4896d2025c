"""CSV importer and `dtwin import`."""

import json
import math

import numpy as np
import pytest

from dtwin_ros.cli.main import main
from dtwin_ros.errors import DtwinError
from dtwin_ros.io import csv_import
from dtwin_ros.io.bag import read_trip_bag

HEADER = csv_import.REQUIRED_COLUMNS + ('soc',)


def _rows(n: int = 100) -> list[dict[str, float]]:
    """n samples at 50 Hz; throttle ramps, brake pressed on every 10th sample."""
    return [{'time_s': 0.02 * k, 'lat_deg': -33.93 + 1e-6 * k, 'lon_deg': 18.86,
             'alt_m': 110.0 + 0.01 * k, 'throttle': k / (n - 1), 'brake': float(k % 10 == 0),
             'battery_voltage_v': 80.0 - 0.01 * k, 'battery_current_a': 20.0 + 0.1 * k,
             'motor_rpm': 1000.0 + k, 'soc': 0.9} for k in range(n)]


def write_csv(path, rows, header=HEADER, rename=None):
    rename = rename or {}
    lines = [','.join(rename.get(h, h) for h in header)]
    for row in rows:
        lines.append(','.join('' if (isinstance(row.get(h), float) and math.isnan(row[h]))
                              else f'{row[h]!r}' if h in row else '' for h in header))
    path.write_text('\n'.join(lines) + '\n')
    return path


def test_import_round_trip(tmp_path):
    csv_path = write_csv(tmp_path / 'ride.csv', _rows())
    trip = csv_import.import_csv(csv_path, tmp_path / 'ride_bag', metadata={'gross_mass_kg': 229.2})
    read = read_trip_bag(tmp_path / 'ride_bag')
    assert read.metadata == {'name': 'ride', 'synthetic': False, 'initial_soc': 0.9,
                             'gross_mass_kg': 229.2}
    np.testing.assert_allclose(read.gps.t_s, 0.02 * np.arange(100), atol=1e-9)
    np.testing.assert_allclose(read.motor.speed_rad_s, (1000.0 + np.arange(100)) * math.pi / 30)
    np.testing.assert_allclose(read.battery.current_a, 20.0 + 0.1 * np.arange(100), rtol=1e-6)
    assert read.rider.brake.sum() == 10 and read.rider.brake[0] and not read.rider.brake[1]
    assert trip.wind.t_s.size == 0


def test_missing_required_column_names_column_and_file(tmp_path):
    header = tuple(h for h in HEADER if h != 'battery_voltage_v')
    csv_path = write_csv(tmp_path / 'short.csv', _rows(), header)
    with pytest.raises(DtwinError, match=r"short.csv: missing required column 'battery_voltage_v'"):
        csv_import.read_csv_columns(csv_path)


def test_column_map_for_another_logger(tmp_path):
    csv_path = write_csv(tmp_path / 'other.csv', _rows(), rename={'battery_voltage_v': 'Vbat',
                                                                  'motor_rpm': 'RPM'})
    columns = csv_import.read_csv_columns(csv_path, {'Vbat': 'battery_voltage_v',
                                                   'RPM': 'motor_rpm'})
    assert columns['battery_voltage_v'][0] == 80.0 and columns['motor_rpm'][-1] == 1099.0
    with pytest.raises(DtwinError, match="unknown column 'motor_rpn'.*did you mean 'motor_rpm'"):
        csv_import.read_csv_columns(csv_path, {'RPM': 'motor_rpn'})


def test_nan_and_out_of_range_rejected_with_count_and_first_time(tmp_path):
    rows = _rows()
    for k in (10, 20, 30):
        rows[k]['throttle'] = math.nan  # blank cells
    rows[50]['battery_voltage_v'] = 800.0
    csv_path = write_csv(tmp_path / 'gappy.csv', rows)
    with pytest.raises(DtwinError) as caught:
        csv_import.import_csv(csv_path, tmp_path / 'out_bag')
    message = str(caught.value)
    assert message.startswith(f'{csv_path}: bad values, rerun with --fill')
    assert 'throttle: 3 NaN/missing value(s) (first at t=0.200 s)' in message
    assert 'battery_voltage_v: 1 value(s) outside [0, 200] (first 800 at t=1.000 s)' in message
    assert '\n' not in message and not (tmp_path / 'out_bag').exists()


def test_fill_interpolates_and_clips(tmp_path):
    rows = _rows()
    rows[10]['throttle'] = math.nan  # neighbours 9/99 and 11/99 -> 10/99
    rows[20]['throttle'] = 1.2  # clipped to 1
    rows[50]['battery_voltage_v'] = 800.0  # treated as missing: (80 - 0.49 + 80 - 0.51)/2
    csv_path = write_csv(tmp_path / 'gappy.csv', rows)
    notes: list[str] = []
    columns = csv_import.read_csv_columns(csv_path)
    trip = csv_import.trip_from_columns(csv_path, columns, fill=True, notes=notes)
    assert trip.rider.throttle[10] == pytest.approx(10 / 99)
    assert trip.rider.throttle[20] == 1.0
    assert trip.battery.voltage_v[50] == pytest.approx(79.5)
    assert any(note.startswith('filled throttle') for note in notes)


def test_time_gap_rejected_then_filled(tmp_path):
    rows = [r for r in _rows() if not 40 <= int(round(r['time_s'] / 0.02)) < 90]  # 0.78 .. 1.8 s
    csv_path = write_csv(tmp_path / 'gap.csv', rows)
    columns = csv_import.read_csv_columns(csv_path)
    with pytest.raises(DtwinError, match=r'time_s: 1 gap\(s\) > 0.5 s \(first at t=0.780 s\)'):
        csv_import.trip_from_columns(csv_path, columns, max_gap_s=0.5)
    trip = csv_import.trip_from_columns(csv_path, columns, max_gap_s=0.5, fill=True)
    assert trip.gps.t_s.size == 100
    np.testing.assert_allclose(np.diff(trip.gps.t_s), 0.02, atol=1e-9)


def test_non_increasing_time_always_rejected(tmp_path):
    rows = _rows()
    rows[5]['time_s'] = rows[4]['time_s']
    csv_path = write_csv(tmp_path / 'dup.csv', rows)
    with pytest.raises(DtwinError, match=r'time_s: 1 non-increasing step\(s\) \(first at row 7'):
        csv_import.trip_from_columns(csv_path, csv_import.read_csv_columns(csv_path), fill=True)


def test_blank_soc_column_is_not_logged(tmp_path):
    rows = _rows()
    for row in rows:
        row['soc'] = math.nan
    csv_path = write_csv(tmp_path / 'nosoc.csv', rows)
    trip = csv_import.trip_from_columns(csv_path, csv_import.read_csv_columns(csv_path))
    assert np.all(np.isnan(trip.battery.soc)) and 'initial_soc' not in trip.metadata


def test_cli_help_lists_columns(capsys):
    with pytest.raises(SystemExit) as caught:
        main(['import', '--help'])
    assert caught.value.code == 0
    out = capsys.readouterr().out
    assert '--fill' in out and '--map' in out and 'battery_current_a' in out


def test_cli_import_with_scale_brake_levels_wind_and_metadata(tmp_path, capsys):
    rows = _rows()
    for row in rows:  # a logger in percent with the paper's brake levels (-1 no, 0 brake)
        row['throttle'] *= 100.0
        row['brake'] -= 1.0
    csv_path = write_csv(tmp_path / 'pct.csv', rows)
    meta_path = tmp_path / 'meta.json'
    meta_path.write_text(json.dumps({'name': 'trip 5', 'gross_mass_kg': 250.0}))
    out = tmp_path / 'pct.mcap'
    code = main(['import', str(csv_path), '--out', str(out), '--scale', 'throttle=0.01',
                 '--brake-levels=-1,0', '--wind-speed-mps', '4.7', '--wind-from-deg', '200',
                 '--metadata', str(meta_path), '--mass-kg', '229.2'])
    assert code == 0 and 'wrote' in capsys.readouterr().out
    trip = read_trip_bag(out)
    assert trip.metadata['name'] == 'trip 5' and trip.metadata['gross_mass_kg'] == 229.2
    assert trip.rider.throttle.max() == pytest.approx(1.0) and trip.rider.brake.sum() == 10
    np.testing.assert_array_equal(trip.wind.speed_mps, [4.7])


def test_cli_errors_are_one_line_exit_2(tmp_path, capsys):
    header = tuple(h for h in HEADER if h != 'motor_rpm')
    csv_path = write_csv(tmp_path / 'bad.csv', _rows(), header)
    assert main(['import', str(csv_path), '--out', str(tmp_path / 'b')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('dtwin: error: ') and "missing required column 'motor_rpm'" in err
    assert err.count('\n') == 1
    assert main(['import', str(tmp_path / 'none.csv'), '--out', str(tmp_path / 'b')]) == 2
    assert 'none.csv: CSV file not found' in capsys.readouterr().err


def _percent_throttle_csv(tmp_path):
    rows = _rows()
    for row in rows:
        row['throttle'] *= 100.0  # a logger in percent
    return write_csv(tmp_path / 'pct.csv', rows)


def test_percent_throttle_points_to_scale_not_fill(tmp_path, capsys):
    csv_path = _percent_throttle_csv(tmp_path)
    for extra in ([], ['--fill']):  # --fill would clip 0-100 % to 0-1: rejected as well
        assert main(['import', str(csv_path), '--out', str(tmp_path / 'b.mcap'), *extra]) == 2
        err = capsys.readouterr().err
        assert err.count('\n') == 1 and 'throttle:' in err
        assert 'looks like percent: rerun with --scale throttle=0.01' in err
        assert 'rerun with --fill' not in err and not (tmp_path / 'b.mcap').exists()
    assert main(['import', str(csv_path), '--out', str(tmp_path / 'b.mcap'), '--scale',
                 'throttle=0.01']) == 0  # the advice, as given, works


def test_unit_hints_for_millivolts_and_sign_but_not_a_glitch():
    volts = np.linspace(76.0, 80.0, 100)
    assert csv_import.unit_hint('battery_voltage_v', volts * 1000.0) == \
        'looks like milli-units: rerun with --scale battery_voltage_v=0.001'
    assert csv_import.unit_hint('soc', np.full(10, 90.0)).endswith('--scale soc=0.01')
    assert csv_import.unit_hint('motor_rpm', -np.linspace(500.0, 3000.0, 50)).endswith(
        '--scale motor_rpm=-1')
    glitch = np.r_[np.linspace(0.0, 1.0, 99), 1.2]  # a fraction with one bad sample
    assert csv_import.unit_hint('throttle', glitch) is None
    spike = np.r_[volts, 800.0]  # one corrupt sample, not a unit
    assert csv_import.unit_hint('battery_voltage_v', spike) is None


def test_existing_bag_names_the_force_flag(tmp_path, capsys):
    csv_path = write_csv(tmp_path / 'ride.csv', _rows())
    out = tmp_path / 'ride.mcap'
    assert main(['import', str(csv_path), '--out', str(out)]) == 0
    capsys.readouterr()
    assert main(['import', str(csv_path), '--out', str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f'dtwin: error: {out}: exists already; rerun with --force to replace it\n'
    assert 'overwrite' not in err
    assert main(['import', str(csv_path), '--out', str(out), '--force']) == 0

"""Ride logs of any vehicle: formats, units, sign, and every real-log quirk reported."""

import numpy as np
import pytest
from support.ride_logs import EUC, VESC, euc_lines, shift_minutes, write

from dtwin_ros.errors import DtwinError
from dtwin_ros.io.ride_log import read_ride_log


def test_wheellog_units_and_sign():
    log = read_ride_log(EUC)
    assert log.format == 'wheellog'
    lines = euc_lines()
    first = lines[1].split(',')  # 15.38 km/h, 64.41 V, 5.70 A discharging
    assert log.speed_mps[0] == pytest.approx(float(first[2]) / 3.6)
    assert log.pack_voltage_v[0] == pytest.approx(float(first[3]))
    assert log.pack_current_a[0] == pytest.approx(float(first[4]))
    assert log.soc[0] == pytest.approx(0.90)
    assert np.all(np.diff(log.t_s) > 0) and log.t_s[0] == 0.0
    assert log.period_s == pytest.approx(0.2, abs=0.01)
    # the logged trip distance is the wheel speed's integral (within the 1 m resolution)
    assert log.distance_m[-1] == pytest.approx(np.trapezoid(log.speed_mps, log.t_s), rel=0.03)
    assert log.lat_deg is None and log.power_w is not None
    # V * I is the logged power
    np.testing.assert_allclose(log.power_w, log.pack_voltage_v * log.pack_current_a,
                               rtol=0.02, atol=3.0)
    # the trailing idle rows (0 km/h, 0.01 A) are trimmed and counted
    assert log.dropped == {'idle_edges': 6}
    assert log.t_s.size + 6 == len(lines) - 1 == log.rows_read


def test_vesc_tool_log_midnight_wrap():
    log = read_ride_log(VESC)
    assert log.format == 'vesc'
    assert log.t_s.size == 300 and log.period_s == pytest.approx(0.1)
    assert log.t_s[-1] == pytest.approx(29.9)  # through midnight, no clock step back
    assert log.pack_current_a[0] == pytest.approx(12.0)
    assert log.pack_current_a[-1] == pytest.approx(-3.0)  # regen: negative
    assert log.soc[0] == pytest.approx(0.82)
    assert log.distance_m[0] == 0.0 and log.distance_m[-1] > 150.0
    assert log.lat_deg is None  # gnss 0 = no fix
    assert log.dropped == {}


def test_clock_back_repeated_and_junk(tmp_path):
    lines = euc_lines()
    header, rows = lines[0], lines[1:]
    quirky = rows[:100] + [rows[99]] * 3 + [rows[50], rows[60]] + rows[100:] \
        + ['2020-05-16,08:0', 'garbage', ',,,,,']
    log = read_ride_log(write(tmp_path, [header] + quirky))
    assert log.dropped['repeated'] == 3
    assert log.dropped['clock_back'] == 2
    assert log.dropped['junk'] == 3
    assert log.t_s.size == read_ride_log(EUC).t_s.size
    assert np.all(np.diff(log.t_s) > 0)


def test_zero_voltage_rows(tmp_path):
    lines = euc_lines()
    row = lines[200].split(',')
    zeros = []
    for k in range(4):
        cells = list(row)
        cells[1] = cells[1][:-3] + f'{int(cells[1][-3:]) + 10 * (k + 1):03d}'
        cells[2:8] = ['0.00'] * 6
        zeros.append(','.join(cells))
    log = read_ride_log(write(tmp_path, lines[:201] + zeros + lines[201:]))
    assert log.dropped['zero_voltage'] == 4
    assert np.all(log.pack_voltage_v > 50.0)


def test_long_gap_splits_rides(tmp_path):
    lines = euc_lines()
    header, rows = lines[0], lines[1:]
    second = [shift_minutes(r, 30) for r in rows[:400]]  # 30 min later, a shorter ride
    path = write(tmp_path, [header] + rows + second)
    longest = read_ride_log(path)
    assert (longest.ride, longest.n_rides) == (1, 2)
    assert longest.dropped['other_rides'] == 400
    two = read_ride_log(path, ride=2)
    assert two.t_s.size == 400 and two.ride == 2
    assert two.start_unix_s - longest.start_unix_s == pytest.approx(1800.0, abs=1.0)
    both = read_ride_log(path, all_rides=True)
    assert [r.t_s.size for r in both] == [longest.t_s.size, 400]
    with pytest.raises(DtwinError, match='--ride 3: the log holds 2 ride'):
        read_ride_log(path, ride=3)


def test_mapped_csv_and_scale(tmp_path):
    lines = ['t,Speed (km/h),Vbat,Ibat_charge', '0,0,50.0,-10', '0.5,3.6,49.9,-11',
             '1.0,7.2,49.8,-12'] + [f'{1 + 0.5 * k},10.8,49.7,-12' for k in range(1, 30)]
    path = write(tmp_path, lines)
    with pytest.raises(DtwinError) as info:
        read_ride_log(path)
    message = str(info.value)
    assert "--map 'Speed (km/h)=speed_kmh'" in message and "--map 'Vbat=pack_voltage_v'" in message
    assert '\n' not in message
    log = read_ride_log(path, {'t': 'time_s', 'Speed (km/h)': 'speed_kmh', 'Vbat': 'pack_voltage_v',
                               'Ibat_charge': 'pack_current_a'}, scale={'pack_current_a': -1.0})
    assert log.format == 'mapped'
    assert log.speed_mps[-1] == pytest.approx(3.0)
    assert log.pack_current_a[0] == pytest.approx(10.0)
    with pytest.raises(DtwinError, match="unknown column 'pack_volts'"):
        read_ride_log(path, {'Vbat': 'pack_volts'})


def test_bad_files(tmp_path):
    bad = tmp_path / 'latin1.csv'
    bad.write_bytes('date,time,speed,voltage,current\n2020-05-16,08:00:00,1,\xb050,1\n'
                    .encode('latin-1'))
    with pytest.raises(DtwinError, match='latin1.csv: cannot read CSV: not UTF-8'):
        read_ride_log(bad)
    idle = write(tmp_path, [euc_lines()[0]] + euc_lines()[-3:], 'idle.csv')
    with pytest.raises(DtwinError, match='no ride left after cleaning'):
        read_ride_log(idle)

"""`dtwin characterise ride` on the real electric-unicycle log (data/real/euc_wheellog, Apache-2.0):
the fit runs, its errors stay within sensible bounds, the fragment layers; bad input is one line
with exit code 2."""

import json
from pathlib import Path

import pytest

from dtwin_ros.cli.main import main
from dtwin_ros.params import battery_params, config_layers, load_config

REPO = Path(__file__).resolve().parents[2]
EUC_LOG = REPO / 'data' / 'real' / 'euc_wheellog' / '2020_05_16_08_02_06.csv'
# spec-sheet numbers of a 16S, 16 in wheel (the README's evidence section says where from)
EUC_SPEC = ['--kind', 'unicycle', '--pack-series', '16', '--pack-parallel', '4', '--cell',
            'panasonic_18650pf', '--capacity-ah', '14', '--wheel-diameter-in', '16',
            '--motor-peak-power-w', '2000', '--top-speed-kmh', '35', '--mass-kg', '95']


@pytest.fixture(scope='module')
def euc_fit(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('euc')
    vehicle = tmp / 'euc.yaml'
    assert main(['vehicle', 'new', str(vehicle), *EUC_SPEC]) == 0
    out = tmp / 'fit'
    assert main(['characterise', 'ride', str(EUC_LOG), '--config', str(vehicle), '--out',
                 str(out), '--train-s', '0:168']) == 0
    return vehicle, out, json.loads((out / 'fit.json').read_text())


def test_real_log_fit_is_sensible(euc_fit):
    _, out, fit = euc_fit
    battery = fit['battery']['estimates']
    assert 0.05 < battery['r_s_ohm']['value'] < 0.5  # a 16S4P pack of 18650s: 0.1-0.3 ohm
    assert battery['r_s_ohm']['rel_stderr'] < 0.1
    assert 'capacity_ah' in fit['battery']['not_fitted']  # 0.24 A h of 14 moved
    road = fit['road']['estimates']
    assert 0.5 < road['eta_motoring']['value'] <= 1.0
    held = fit['held_out']
    assert held['held_out_s'] > 150
    phys, base = held['physics'], held['baseline']
    assert phys['battery_power']['r'] > 0.7 and phys['battery_power']['nrmse'] < 0.2
    assert abs(phys['energy']['error_pct']) < 50
    assert phys['terminal_voltage']['rmse'] < 0.5  # V, of a 61-67 V pack
    assert phys['battery_power']['r'] > base['battery_power']['r']
    assert phys['terminal_voltage']['rmse'] < base['terminal_voltage']['rmse']
    twin = held['twin']  # the whole twin with the fitted fragment, following the logged speed
    assert twin['battery_power']['r'] > 0.6 and abs(twin['energy']['error_pct']) < 50
    assert twin['terminal_voltage']['rmse'] < 1.5
    assert (out / 'fit.png').stat().st_size > 10_000


def test_fragment_layers_over_the_vehicle(euc_fit):
    vehicle, out, fit = euc_fit
    config = load_config(*config_layers([vehicle, out / 'vehicle.yaml']))
    r_s = fit['battery']['estimates']['r_s_ohm']['value']
    assert config.node('battery')['ecm_map_file'] == 'vehicle_ecm.csv'
    crr = fit['road']['estimates']['rolling_resistance_coefficient']['value']
    m, v = config.node('motor'), config.node('vehicle')  # the twin adds its motor's friction
    friction = m['coulomb_friction_nm'] / m['wheel_radius_m'] / (v['gross_mass_kg'] * 9.81)
    assert v['rolling_resistance_coefficient'] == pytest.approx(crr - friction, 1e-4)
    assert battery_params(config).r_s_discharge_ohm[0] == pytest.approx(r_s, rel=1e-4)


@pytest.mark.parametrize('flags, message', [
    (['--train-s', '9:3'], '--train-s 9:3: expected 0 <= A < B'),
    (['--train-s', 'abc'], '--train-s abc: expected A:B'),
    (['--map', 'nonsense'], "--map 'nonsense': expected NAME=VALUE"),
])
def test_bad_flags_are_one_line_exit_2(tmp_path, capsys, flags, message):
    assert main(['characterise', 'ride', str(EUC_LOG), '--out', str(tmp_path), *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and err.count('\n') == 0


def test_log_without_current_is_one_line_exit_2(tmp_path, capsys):
    log = tmp_path / 'bad.csv'
    log.write_text('date,time,speed,voltage\n2020-05-16,08:02:10.002,15.3,64.4\n')
    assert main(['characterise', 'ride', str(log), '--out', str(tmp_path / 'o')]) == 2
    err = capsys.readouterr().err.strip()
    assert 'bad.csv' in err and err.count('\n') == 0


def test_cruise_log_says_why_instead_of_numbers(tmp_path, capsys):
    """A mapped CSV of a steady cruise: the road fit is ill-posed, the battery still fits."""
    log = tmp_path / 'cruise.csv'
    rows = ['t,kmh,volts,amps']
    for k in range(1500):
        amps = 8.0 + 6.0 * ((k // 50) % 2)  # current steps (a headwind on and off)
        rows.append(f'{k * 0.2:.1f},30.0,{64.0 - 0.2 * amps:.3f},{amps:.2f}')
    log.write_text('\n'.join(rows) + '\n')
    out = tmp_path / 'fit'
    code = main(['characterise', 'ride', str(log), '--map', 't=time_s', '--map', 'kmh=speed_kmh',
                 '--map', 'volts=pack_voltage_v', '--map', 'amps=pack_current_a', '--out',
                 str(out)])
    assert code == 0  # the battery fitted
    text = capsys.readouterr().out
    assert 'road: ill-posed: the ride has too little acceleration' in text
    fit = json.loads((out / 'fit.json').read_text())
    assert 'estimates' not in fit['road'] and 'too little acceleration' in fit['road']['ill_posed']
    assert 'road load not fitted' in (out / 'vehicle.yaml').read_text()


def test_all_rides_of_a_log_fit_together(tmp_path, capsys):
    """The real log twice, 5 min apart in one file: --all-rides fits both rides at once."""
    lines = EUC_LOG.read_text().splitlines()
    later = [ln.replace('2020-05-16,08:0', '2020-05-16,08:1', 1) for ln in lines[1:]]
    log = tmp_path / 'two.csv'
    log.write_text('\n'.join([lines[0], *lines[1:], *later]) + '\n')
    vehicle = tmp_path / 'euc.yaml'
    assert main(['vehicle', 'new', str(vehicle), *EUC_SPEC]) == 0
    out = tmp_path / 'fit'
    assert main(['characterise', 'ride', str(log), '--all-rides', '--config', str(vehicle),
                 '--out', str(out)]) == 0
    fit = json.loads((out / 'fit.json').read_text())
    assert len(fit['logs']) == 2 and 'ride 2/2' in fit['logs'][1]
    assert fit['battery']['samples'] > 3000

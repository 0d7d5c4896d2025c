"""`dtwin component battery|vehicle CSV`: measured signals in, Table 11 scores out."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.characterisation.cycler import read_cycler_csv
from dtwin_ros.cli.main import main
from dtwin_ros.models import battery
from dtwin_ros.params import DEFAULT_CONFIG, build_models, load_config

LEAF = Path(__file__).resolve().parents[1] / 'data' / 'nissan_leaf_cell'  # test/data/README.md
CELL = LEAF / 'cell.yaml'
BITRODE = 'Exclude,Time(s),Cycle,Loop,Loop,Loop,Step,StepTime(s),Current(A),Voltage(V),Power(W)'
BITRODE_MAP = ['--map', 'Time(s)=time_s', '--map', 'Current(A)=current_a',
               '--map', 'Voltage(V)=voltage_v', '--current-sign', 'discharge-negative']


def pack_log(soc0: float = 0.8, seconds: float = 12.0) -> tuple[np.ndarray, np.ndarray,
                                                                 np.ndarray]:
    """A 10 Hz log of the default pack (its step function run at 1 ms by hand): 2 s rest, then a
    varying discharge and a regen burst; each logged current is the current over the interval
    that ends at its stamp, as cyclers log (engines/component.py hold_until)."""
    p = build_models(load_config()).battery
    time_s = np.round(np.arange(0.0, seconds, 0.1), 1)
    current_a = np.where(time_s < 2.0, 0.0, 40.0 + 20.0 * np.sin(time_s))
    current_a[(time_s > 8.0) & (time_s < 9.0)] = -25.0
    current_a = np.round(current_a, 2)
    state = battery.initial_state(p, soc0)
    voltage_v = [battery.terminal_voltage(p, state.soc, state.v_p_v, 0.0)]
    for k in range(1, time_s.size):
        for _ in range(100):
            state, v_t = battery.step(p, state, current_a[k], 0.001)
        voltage_v.append(v_t)
    return time_s, current_a, np.round(np.array(voltage_v), 5)


def write_bitrode(path: Path, time_s, current_a, voltage_v, repeat_row: int | None = None) -> Path:
    """As a Bitrode exports: vendor names, a duplicate 'Loop', current + = charge, gzip."""
    rows = [BITRODE]
    for i, (t, a, v) in enumerate(zip(time_s, current_a, voltage_v, strict=True)):
        rows.append(f'No,{t:.1f},1,1,1,1,4,{t:.1f},{-a:.2f},{v:.5f},{-a * v:.1f}')
        if i == repeat_row:  # a repeated stamp, the earlier reading garbled
            rows[-1:] = [f'No,{t:.1f},1,1,1,1,4,{t:.1f},0.00,1.0,0', rows[-1]]
    with gzip.open(path, 'wt') as fh:
        fh.write('\n'.join(rows) + '\n')
    return path


def run_json(capsys, argv: list[str]) -> tuple[dict, str]:
    assert main(argv) == 0
    captured = capsys.readouterr()
    return json.loads(captured.out), captured.err


def test_a_bitrode_export_through_map_and_sign(tmp_path, capsys):
    log = pack_log()
    path = write_bitrode(tmp_path / 'pack.csv.gz', *log, repeat_row=50)
    result, err = run_json(capsys, ['component', 'battery', str(path), *BITRODE_MAP, '--json'])
    assert {'mae_mv', 'rmse_mv', 'max_mv', 'r', 'soc_end', 'steps'} <= set(result)
    assert result['steps'] == 11_900 and result['samples'] == 120
    assert result['rmse_mv'] < 0.01 and result['max_mv'] < 0.02 and result['r'] > 0.99999
    assert result['soc_start'] == pytest.approx(0.8, abs=1e-4)  # from the rested voltage
    assert 'OCV map at the rested voltage' in result['initial_soc_from']
    charge_ah = np.sum(log[1][:-1] * 0.1) / 3600.0
    assert result['soc_end'] == pytest.approx(0.8 - charge_ah / 45.0, abs=2e-4)
    assert '1 repeated time stamp(s), the last row of each kept' in err
    # the sign option matters: read as discharge-positive, the pack charges instead
    flipped, _ = run_json(capsys, ['component', 'battery', str(path), *BITRODE_MAP[:-1],
                                   'discharge-positive', '--json', '--initial-soc', '0.8'])
    assert flipped['soc_end'] > 0.8 and flipped['rmse_mv'] > 100.0


def test_the_cycler_names_and_the_sign_are_detected_as_characterise_hppc_does(tmp_path, capsys):
    path = write_bitrode(tmp_path / 'pack.csv.gz', *pack_log())
    given, _ = run_json(capsys, ['component', 'battery', str(path), *BITRODE_MAP, '--json'])
    found, err = run_json(capsys, ['component', 'battery', str(path), '--json'])
    assert found == given
    assert 'current sign from the voltage response: discharge-negative' in err
    log = read_cycler_csv(path)  # the reader of characterise hppc: the same names and sign
    assert log.current_a[30] == pytest.approx(pack_log()[1][30], abs=1e-9)


def test_the_composed_engine_scores_the_same(tmp_path, capfd):  # capfd: rclpy wants fileno
    path = write_bitrode(tmp_path / 'pack.csv.gz', *pack_log(seconds=4.0))
    fused, _ = run_json(capfd, ['component', 'battery', str(path), *BITRODE_MAP, '--json'])
    graph, _ = run_json(capfd, ['component', 'battery', str(path), *BITRODE_MAP, '--json',
                                 '--engine', 'composed'])
    assert graph['engine'] == 'composed' and graph['steps'] == fused['steps']
    assert graph['rmse_mv'] == pytest.approx(fused['rmse_mv'], abs=0.01)  # float32 V_t
    assert graph['soc_end'] == pytest.approx(fused['soc_end'], abs=1e-6)


def test_out_writes_the_plot_and_the_predicted_series(tmp_path, capsys):
    path = write_bitrode(tmp_path / 'pack.csv.gz', *pack_log(seconds=4.0))
    out = tmp_path / 'out'
    assert main(['component', 'battery', str(path), *BITRODE_MAP, '--out', str(out)]) == 0
    assert 'RMSE' in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ['component_battery.png', 'predicted.csv',
                                                     'score.json']
    assert (out / 'component_battery.png').read_bytes()[:4] == b'\x89PNG'
    table = np.genfromtxt(out / 'predicted.csv', delimiter=',', names=True)
    assert table.dtype.names == ('time_s', 'current_a', 'measured_voltage_v',
                                 'predicted_voltage_v', 'error_mv', 'predicted_soc')
    assert table.size == 40 and np.max(np.abs(table['error_mv'])) < 0.02
    assert json.loads((out / 'score.json').read_text())['steps'] == 3900


def test_a_fitted_fragment_lays_over_the_defaults(tmp_path, capsys):
    path = write_bitrode(tmp_path / 'pack.csv.gz', *pack_log())
    fragment = tmp_path / 'fit' / 'battery.yaml'
    fragment.parent.mkdir()
    fragment.write_text('battery:\n  ros__parameters:\n    capacity_ah: 22.5\n')
    base, _ = run_json(capsys, ['component', 'battery', str(path), *BITRODE_MAP, '--json'])
    half, _ = run_json(capsys, ['component', 'battery', str(path), *BITRODE_MAP, '--json',
                                '--config', str(fragment)])
    assert half['capacity_ah'] == 22.5
    assert 0.8 - half['soc_end'] == pytest.approx(2.0 * (0.8 - base['soc_end']), rel=1e-3)
    again, _ = run_json(capsys, ['component', 'battery', str(path), *BITRODE_MAP, '--json',
                                 '--config', str(fragment), '--capacity-ah', '45'])
    assert again['soc_end'] == pytest.approx(base['soc_end'], abs=1e-9)


@pytest.mark.parametrize('edit, argv, message', [
    ('foreign', [], "missing required column 'time_s' (and 'current_a', 'voltage_v') (header: "
                    "Exclude, secs, Cycle"),
    ('headerless', BITRODE_MAP, 'no header row (the first row is numbers: No,0.0,1,1...)'),
    ('foreign', ['--map', 'secs=time_s'], "missing required column 'current_a'"),
    (None, BITRODE_MAP + ['--map', 'Power(W)=watts'], "--map Power(W)=watts: unknown"),
    ('nan', BITRODE_MAP, 'column current_a: 1 blank, NaN or non-numeric value(s), first at t='),
    ('backwards', BITRODE_MAP, 'column time_s goes backwards at row'),
    ('moving', BITRODE_MAP, '--initial-soc is needed: the log does not start at rest'),
    (None, BITRODE_MAP + ['--initial-soc', '1.5'], '--initial-soc 1.5: must be within 0-1'),
    (None, BITRODE_MAP + ['--config', 'nowhere.yaml'], 'nowhere.yaml: parameter file not found'),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, edit, argv, message):
    time_s, current_a, voltage_v = pack_log(seconds=4.0)
    if edit == 'backwards':
        time_s = time_s.copy()
        time_s[10] = 0.5
    if edit == 'moving':
        current_a = current_a + 10.0
    path = write_bitrode(tmp_path / 'log.csv.gz', time_s, current_a, voltage_v)
    if edit == 'foreign':
        lines = gzip.open(path, 'rt').read().splitlines()
        lines[0] = lines[0].replace('Time(s)', 'secs').replace('Current(A)', 'amps').replace(
            'Voltage(V)', 'volts')
        path.write_bytes(gzip.compress(('\n'.join(lines) + '\n').encode()))
    if edit == 'headerless':
        lines = gzip.open(path, 'rt').read().splitlines()[1:]
        path.write_bytes(gzip.compress(('\n'.join(lines) + '\n').encode()))
    if edit == 'nan':
        lines = gzip.open(path, 'rt').read().splitlines()
        lines[5] = lines[5].replace(',-0.00,', ',,').replace(',0.00,', ',,')
        path.write_bytes(gzip.compress(('\n'.join(lines) + '\n').encode()))
    assert main(['component', 'battery', str(path), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith('dtwin: error: ') and message in err, err
    assert err.count('\n') == 1


def test_the_real_nissan_leaf_cell_through_its_cycler_export(capsys):
    # three SoC steps of the 25 C HPPC test (discharge and regen pulses, 0.1-60 s sampling),
    # starting on the 1 h rest after the second step; the cell fragment is a stand-in (C/15 OCV)
    path = LEAF / 'NissanLeaf-cell-Low-Current-HPPC-25C-2_21000-29500s.csv.gz'
    result, err = run_json(capsys, ['component', 'battery', str(path), *BITRODE_MAP,
                                    '--config', str(CELL), '--start-s', '21430',
                                    '--duration-s', '8000', '--json'])
    assert result['capacity_ah'] == 33.1 and result['steps'] > 7_900_000
    assert 'rested voltage 4.0480 V' in result['initial_soc_from']
    assert result['rmse_mv'] < 25.0 and result['r'] > 0.9  # measured: 16.6 mV, r 0.960
    assert result['soc_end'] < result['soc_start'] - 0.05


def test_default_config_is_the_first_layer():
    assert load_config().path == DEFAULT_CONFIG


def coastdown_log(path: Path, seconds: float = 40.0) -> Path:
    """A coast-down of the default bike from 60 km/h (no drive, no brake), 2 Hz GPS speed:
    m_eff dv/dt = -(F_l(v) + tau_f N / r), integrated at 1 ms (eq. 41-46, 51)."""
    from dtwin_ros.models.vehicle import road_load
    models = build_models(load_config())
    vp, mp = models.vehicle, models.motor
    gear_m = vp.wheel_radius_m / vp.sprocket_ratio
    m_eff_kg = mp.inertia_kgm2 / gear_m ** 2
    v, rows = 60.0 / 3.6, []
    for k in range(int(seconds * 1000) + 1):
        if k % 500 == 0:
            rows.append(f'{k / 1000:.1f},{v * 3.6:.5f}')
        force_n = road_load(vp, v / gear_m, 0.0, 0.0)[1]
        v = max(0.0, v - (force_n + mp.coulomb_friction_nm / gear_m) / m_eff_kg * 0.001)
    path.write_text('secs,kmh\n' + '\n'.join(rows) + '\n')
    return path


def test_vehicle_scores_the_road_load_of_a_coastdown(tmp_path, capsys):
    path = coastdown_log(tmp_path / 'coast.csv')
    argv = ['component', 'vehicle', str(path), '--map', 'secs=time_s', '--map', 'kmh=speed_kmh',
            '--json', '--coastdown']
    fused, _ = run_json(capsys, argv)
    assert fused['steps'] == 41 and fused['reference'].startswith('coast-down')
    assert {'mae_n', 'rmse_n', 'max_n', 'r', 'distance_m', 'road_load_work_wh'} <= set(fused)
    assert fused['rmse_n'] < 1.0 and fused['r'] > 0.999  # a road load of 22-110 N
    assert 40.0 < fused['mean_load_force_n'] < 70.0
    assert fused['distance_m'] == pytest.approx(350.0, rel=0.05)
    heavier, _ = run_json(capsys, argv + ['--mass-kg', '300'])
    assert heavier['rmse_n'] > 5.0  # the log is of the 229.2 kg bike: a wrong mass shows
    out = tmp_path / 'out'
    _, err = run_json(capsys, argv[:-2] + ['--json', '--out', str(out)])
    assert 'not scored' in err and (out / 'component_vehicle.png').is_file()


def test_vehicle_engines_agree(tmp_path, capfd):
    path = coastdown_log(tmp_path / 'coast.csv', seconds=6.0)
    argv = ['component', 'vehicle', str(path), '--map', 'secs=time_s', '--map', 'kmh=speed_kmh',
            '--json', '--coastdown']
    fused, _ = run_json(capfd, argv)
    graph, _ = run_json(capfd, argv + ['--engine', 'composed'])
    assert graph['steps'] == fused['steps'] == 7
    for key in ('rmse_n', 'mae_n', 'max_n', 'road_load_work_wh', 'mean_load_force_n'):
        assert graph[key] == fused[key], key


def test_our_column_names_units_and_a_logged_soc(tmp_path, capsys):
    time_s, current_a, voltage_v = pack_log(seconds=4.0)
    rows = ['time_s,current_a,voltage_v,soc']
    for i, (t, a, v) in enumerate(zip(time_s, current_a, voltage_v, strict=True)):
        soc = '' if 0 < i < time_s.size - 1 else ('0.8' if i == 0 else '0.79')  # sparse SoC
        rows.append(f'{t:.1f},{a * 1000:.0f},{v * 1000:.2f},{soc}')
    path = tmp_path / 'log.csv'
    path.write_text('\n'.join(rows) + '\n')
    result, _ = run_json(capsys, ['component', 'battery', str(path), '--current-unit', 'mA',
                                  '--voltage-unit', 'mV', '--json'])
    assert result['rmse_mv'] < 0.02
    assert result['measured_soc_change_pct'] == pytest.approx(-1.0)


def leaf_hppc() -> Path:
    """The whole 25 C Leaf HPPC export (data/real/nissan_leaf_cell: ORNL, MIT)."""
    leaf = Path(__file__).resolve().parents[2] / 'data' / 'real' / 'nissan_leaf_cell'
    return leaf / 'NissanLeaf-cell-Low-Current-HPPC-25C-2.csv.gz'


def test_the_cells_own_hppc_fit_predicts_its_last_steps_and_says_where_the_map_ends(
        tmp_path, capsys):
    """characterise hppc -> its fragment as a --config layer -> component battery on the last two
    SoC steps and the discharge to 3.0 V: inside the map the error stays small; below the map's
    lowest SoC (V_oc held there, eq. 26) it does not, and the output says so."""
    test = leaf_hppc()
    assert main(['characterise', 'hppc', str(test), '--out', str(tmp_path / 'fit')]) == 0
    capsys.readouterr()
    fragment = (tmp_path / 'fit' / 'battery.yaml').read_text()
    assert 'rest_current_a: 0.6' in fragment and 'capacity_ah: 30.48' in fragment
    result, err = run_json(capsys, ['component', 'battery', str(test), *BITRODE_MAP, '--config',
                                    str(tmp_path / 'fit' / 'battery.yaml'), '--start-s', '50000',
                                    '--json'])
    assert result['soc_start'] == pytest.approx(0.17, abs=0.01)  # from the 1 h rest's voltage
    assert result['soc_end'] == pytest.approx(0.0, abs=0.02)  # the test's own capacity
    assert 500 < result['samples_outside_map'] < result['samples']
    assert result['max_in_map_mv'] < 100.0 < result['max_mv']  # measured: 78 mV, 446 mV
    assert result['rmse_in_map_mv'] < 60.0  # measured: 45 mV
    assert 'outside the OCV map' in err

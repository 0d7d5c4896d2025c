"""`dtwin characterise thermal LOG` and the temperature score of `dtwin component battery`: a log
made by the model itself gives back its heat capacity and h A; the real 18650PF LA92 log gives a
physical c_p; bad logs are one line, exit 2; the fitted fragment predicts another cycle."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from dtwin_ros.characterisation.thermal import simulate
from dtwin_ros.cli.main import main
from dtwin_ros.params import DEFAULT_CONFIG, battery_params, load_config

REPO = Path(__file__).resolve().parents[2]
PF = REPO / 'test' / 'data' / 'panasonic_18650pf'
REAL = REPO / 'data' / 'real' / 'panasonic_18650pf_10C'
CELL_C_J_PER_K, CELL_HA_W_PER_K = 40.0, 0.08


def model_log(path: Path, temperature: bool = True) -> Path:
    """2 h of a square-wave discharge of the 18650PF cell config at 10 C ambient, its temperature
    from the model with known C and h A (what the fit must give back)."""
    p = battery_params(load_config(DEFAULT_CONFIG, PF / 'cell.yaml'))._replace(
        heat_capacity_j_per_k=CELL_C_J_PER_K, heat_transfer_w_per_k=CELL_HA_W_PER_K,
        ambient_c=10.0)
    time_s = np.arange(0.0, 7200.0, 1.0)
    current_a = np.where(time_s < 60.0, 0.0, np.where((time_s // 120) % 2 == 0, 4.0, 0.5))
    temp_c, volts, _ = simulate(p, time_s, current_a, 10.0, 1.0)
    volts[0] = 4.14
    cols = 'time_s,current_a,voltage_v' + (',Temp' if temperature else '')
    rows = [cols] + [f'{t:.1f},{i:.3f},{v:.5f}' + (f',{c:.6f}' if temperature else '')
                     for t, i, v, c in zip(time_s, current_a, volts, temp_c, strict=True)]
    path.write_text('\n'.join(rows) + '\n')
    return path


def test_a_model_log_gives_back_its_heat_capacity_and_ha(tmp_path: Path, capsys) -> None:
    log = model_log(tmp_path / 'log.csv')
    assert main(['characterise', 'thermal', str(log), '--config', str(PF / 'cell.yaml'),
                 '--ambient-c', '10', '--map', 'Temp=temperature_c', '--initial-soc', '1',
                 '--out', str(tmp_path / 'out'), '--json']) == 0
    res = json.loads(capsys.readouterr().out)
    assert res['heat_capacity_j_per_k'] == pytest.approx(CELL_C_J_PER_K, rel=1e-3)
    assert res['heat_transfer_w_per_k'] == pytest.approx(CELL_HA_W_PER_K, rel=1e-3)
    assert res['temperature_rmse_c'] < 1e-3
    frag = tmp_path / 'out' / 'battery_thermal.yaml'
    values = yaml.safe_load(frag.read_text())['battery']['ros__parameters']
    assert values['ambient_temperature_c'] == 10.0
    p = battery_params(load_config(DEFAULT_CONFIG, PF / 'cell.yaml', frag))
    assert p.heat_capacity_j_per_k == pytest.approx(CELL_C_J_PER_K, rel=1e-3)
    assert (tmp_path / 'out' / 'thermal_fit.png').stat().st_size > 0


@pytest.mark.parametrize('extra, message', [
    ([], 'missing column temperature_c'),
    (['--ambient-c', 'nan'], '--ambient-c nan: outside'),
    (['--mass-kg', '-1'], '--mass-kg -1: must be > 0'),
])
def test_bad_input_is_one_line_exit_2(tmp_path: Path, capsys, extra, message) -> None:
    log = model_log(tmp_path / 'log.csv', temperature=bool(extra))
    argv = ['characterise', 'thermal', str(log), '--config', str(PF / 'cell.yaml'),
            '--ambient-c', '10', '--initial-soc', '1', '--map', 'Temp=temperature_c', *extra]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_a_flat_temperature_is_refused(tmp_path: Path, capsys) -> None:
    path = tmp_path / 'flat.csv'
    path.write_text('time_s,current_a,voltage_v,temperature_c\n'
                    + ''.join(f'{t},{0.0 if t < 5 else 1.0},4.0,20.0\n' for t in range(60)))
    assert main(['characterise', 'thermal', str(path), '--config', str(PF / 'cell.yaml'),
                 '--ambient-c', '20', '--initial-soc', '1']) == 2
    assert 'nothing to fit' in capsys.readouterr().err


def test_component_battery_scores_the_temperature(tmp_path: Path, capsys) -> None:
    log = model_log(tmp_path / 'log.csv')
    frag = tmp_path / 'thermal.yaml'
    frag.write_text(yaml.safe_dump({'battery': {'ros__parameters': {
        'heat_capacity_j_per_k': CELL_C_J_PER_K, 'heat_transfer_w_per_k': CELL_HA_W_PER_K,
        'ambient_temperature_c': 10.0}}}))
    argv = ['component', 'battery', str(log), '--config', str(PF / 'cell.yaml'), '--config',
            str(frag), '--map', 'Temp=temperature_c', '--initial-soc', '1', '--json']
    assert main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    # the same model at 1 ms steps instead of the log's 1 s (the heat of V_p within a second):
    # a difference of a few hundredths of the ~7 K rise
    assert res['temperature_rmse_c'] < 0.15
    assert abs(res['temperature_peak_error_c']) < 0.15
    off_argv = ['component', 'battery', str(log), '--config', str(PF / 'cell.yaml'), '--map',
                'Temp=temperature_c', '--initial-soc', '1', '--json']
    assert main(off_argv) == 0  # thermal off: scored against the constant temperature_c
    off = json.loads(capsys.readouterr().out)
    assert off['temperature_peak_error_c'] < -1.0


def test_real_18650pf_la92_fit_is_physical(tmp_path: Path, capsys) -> None:
    """Fitted on the real LA92 log: C is the cell's ~45 g times a Li-ion c_p (0.8-1.3 J/(g K))
    and the lumped model follows the surface temperature within a kelvin RMS."""
    assert main(['characterise', 'thermal', str(REAL / 'drive_LA92_10C.csv.gz'), '--config',
                 str(PF / 'cell.yaml'), '--ambient-c', '10', '--initial-soc', '1',
                 '--mass-kg', '0.045', '--json']) == 0
    res = json.loads(capsys.readouterr().out)
    assert 0.8 <= res['specific_heat_j_per_gk'] <= 1.3
    assert 0.02 < res['heat_transfer_w_per_k'] < 0.5
    assert res['temperature_rmse_c'] < 1.0

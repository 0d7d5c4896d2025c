"""`dtwin characterise ... --json` prints the documented keys and writes YAML, CSV, PNG."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from dtwin_ros.cli.main import main

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_coastdown import write_runs  # noqa: E402
from test_hppc import thevenin_log, write_log  # noqa: E402
from test_motor_tests import readings, write  # noqa: E402


def run_json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict:
    assert main(['characterise', *argv, '--json']) == 0
    return json.loads(capsys.readouterr().out)


def test_hppc_json_and_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = tmp_path / 'data'
    data.mkdir()
    write_log(data / 'hppc_soc050.csv', thevenin_log(np.random.default_rng(2)))
    out = tmp_path / 'out'
    res = run_json(capsys, ['hppc', str(data), '--out', str(out)])
    assert set(res) == {'soc', 'ocv_v', 'discharge', 'charge'}
    for direction in ('discharge', 'charge'):
        assert set(res[direction]) == {'r_s_ohm', 'r_p_ohm', 'tau_p_s'}
    assert res['soc'] == [0.5]
    params = yaml.safe_load((out / 'battery.yaml').read_text())['battery']['ros__parameters']
    assert params == {'ocv_map_file': 'battery_ocv.csv', 'ecm_map_file': 'battery_ecm.csv'}
    ecm = np.loadtxt(out / 'battery_ecm.csv', delimiter=',', skiprows=2)
    assert ecm[1] == pytest.approx(res['discharge']['r_s_ohm'][0], rel=1e-4)
    for name in ('battery_ocv.csv', 'battery_ecm.csv', 'hppc_fit.png'):
        assert (out / name).stat().st_size > 0


def test_coastdown_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    paths = [str(p) for p in write_runs(tmp_path, False, 2)]
    res = run_json(capsys, ['coastdown', *paths, '--mass-kg', '229.2', '--out', str(tmp_path)])
    assert set(res) == {'tau_f_nm', 'tau_f_nm_std', 'cd', 'cd_std', 'crr', 'crr_std'}
    assert 0.5 < res['cd'] < 0.8 and res['tau_f_nm'] == 2.17
    params = yaml.safe_load((tmp_path / 'vehicle.yaml').read_text())['vehicle']['ros__parameters']
    assert set(params) == {'drag_coefficient', 'rolling_resistance_coefficient'}
    assert (tmp_path / 'coastdown_fit.png').stat().st_size > 0


def test_coastdown_unloaded_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    paths = [str(p) for p in write_runs(tmp_path, True, 3)]
    res = run_json(capsys, ['coastdown', '--unloaded', *paths, '--out', str(tmp_path)])
    assert res['cd'] is None and res['tau_f_nm'] == pytest.approx(2.17, rel=0.05)
    assert res['tau_f_nm_std'] > 0
    fragment = yaml.safe_load((tmp_path / 'motor_friction.yaml').read_text())
    params = fragment['motor']['ros__parameters']
    assert params['coulomb_friction_nm'] == pytest.approx(res['tau_f_nm'], rel=1e-6)


def test_motor_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, readings(np.random.default_rng(4)))
    res = run_json(capsys, ['motor', str(path), '--out', str(tmp_path / 'o')])
    assert set(res) == {'r_s_ohm', 'l_d_h', 'l_q_h', 'lambda_pm_wb'}
    params = yaml.safe_load((tmp_path / 'o' / 'motor.yaml').read_text())['motor']
    assert params['ros__parameters']['l_d_h'] == pytest.approx(res['l_d_h'], rel=1e-6)


def test_error_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['characterise', 'hppc', str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('dtwin: error: ') and str(tmp_path) in err and err.count('\n') == 1

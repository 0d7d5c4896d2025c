"""`dtwin characterise ... --json` prints the documented keys and writes YAML, CSV, PNG; --help
works for every TEST; coastdown takes its vehicle parameters from --config, flags override."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from dtwin_ros.cli.main import main
from dtwin_ros.params import DEFAULT_CONFIG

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
    write_log(data / 'hppc_soc060.csv', thevenin_log(np.random.default_rng(5)))
    out = tmp_path / 'out'
    res = run_json(capsys, ['hppc', str(data), '--out', str(out)])
    assert set(res) == {'soc', 'ocv_v', 'discharge', 'charge', 'notes'}
    for direction in ('discharge', 'charge'):
        assert set(res[direction]) == {'r_s_ohm', 'r_p_ohm', 'tau_p_s'}
    assert res['soc'] == [0.5, 0.6] and res['notes'] == []
    params = yaml.safe_load((out / 'battery.yaml').read_text())['battery']['ros__parameters']
    assert params == {'ocv_map_file': 'battery_ocv.csv', 'ecm_map_file': 'battery_ecm.csv'}
    ecm = np.loadtxt(out / 'battery_ecm.csv', delimiter=',', skiprows=2)
    assert ecm[0, 1] == pytest.approx(res['discharge']['r_s_ohm'][0], rel=1e-4)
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


def test_regen_json_and_outputs(regen_bags: dict[float, Path], tmp_path: Path,
                                capsys: pytest.CaptureFixture[str]) -> None:
    bags = [str(regen_bags[soc]) for soc in (0.7, 0.94, 0.96)]
    res = run_json(capsys, ['regen', *bags, '--out', str(tmp_path)])
    assert {'speed_kmh', 'torque_nm', 'soc_threshold_pct', 'min_speed_kmh',
            'full_regen_below_soc_pct', 'coasting_regen'} <= set(res)
    assert len(res['speed_kmh']) == len(res['torque_nm']) >= 3
    assert 94.0 < res['soc_threshold_pct'] < 96.0 and res['coasting_regen'] is False
    fragment = yaml.safe_load((tmp_path / 'controller_regen.yaml').read_text())
    params = fragment['controller']['ros__parameters']
    assert params['soc_threshold'] == pytest.approx(res['soc_threshold_pct'] / 100, rel=1e-6)
    assert params['regen_min_speed_kmh'] == pytest.approx(res['min_speed_kmh'], rel=1e-6)
    assert params['regen_envelope_file'] == 'torque_envelope_regen.csv'
    envelope = np.loadtxt(tmp_path / 'torque_envelope_regen.csv', delimiter=',', skiprows=2)
    assert envelope[1:-1, 1] == pytest.approx(res['torque_nm'], abs=1e-3)
    for name in ('regen_events.csv', 'regen_fit.png'):
        assert (tmp_path / name).stat().st_size > 0


def test_regen_bad_bag_is_one_line_exit_2(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / 'empty').mkdir()
    assert main(['characterise', 'regen', str(tmp_path / 'empty')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('dtwin: error: ') and 'empty: not a bag' in err and err.count('\n') == 1


def test_coastdown_reads_config_and_flags_override(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    paths = [str(p) for p in write_runs(tmp_path, False, 2)]
    config_dir = tmp_path / 'config'
    shutil.copytree(DEFAULT_CONFIG.parent, config_dir)
    raw = yaml.safe_load((config_dir / 'roam_air.yaml').read_text())
    raw['/**']['ros__parameters']['gross_mass_kg'] = 300.0
    raw['motor']['ros__parameters']['coulomb_friction_nm'] = 3.0
    (config_dir / 'roam_air.yaml').write_text(yaml.safe_dump(raw))
    default = run_json(capsys, ['coastdown', *paths])
    heavy = run_json(capsys, ['coastdown', *paths, '--config', str(config_dir / 'roam_air.yaml')])
    assert default['tau_f_nm'] == 2.17 and heavy['tau_f_nm'] == 3.0
    assert heavy['cd'] == pytest.approx(default['cd'] * loaded_j(300.0) / loaded_j(229.2),
                                        rel=1e-6)  # eq. 53: C_d proportional to J
    flagged = run_json(capsys, ['coastdown', *paths, '--config', str(config_dir / 'roam_air.yaml'),
                                '--mass-kg', '229.2', '--tau-f-nm', '2.17'])
    assert flagged['cd'] == pytest.approx(default['cd'], rel=1e-9)
    assert flagged['crr'] == pytest.approx(default['crr'], rel=1e-9)


def loaded_j(mass_kg: float) -> float:
    return mass_kg * (0.2953 / 4.0) ** 2 + 0.03  # config/roam_air.yaml geometry


@pytest.mark.parametrize('argv', [[], ['hppc'], ['coastdown'], ['motor'], ['regen']])
def test_help(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(['characterise', *argv, '--help'])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith('usage: dtwin characterise')
    if not argv:
        assert all(name in text for name in ('hppc', 'coastdown', 'motor', 'regen'))
    if argv == ['coastdown']:
        assert '--config' in text and 'vehicle.gross_mass_kg' in text
    if argv == ['regen']:
        assert 'BAG' in text and '--config' in text and '--mass-kg' in text


@pytest.mark.slow
def test_motor_fit_updates_the_controllers_model_too(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    from dtwin_ros.params import build_models, config_layers, load_config
    path = write(tmp_path, readings(np.random.default_rng(4)))
    out = tmp_path / 'o'
    assert main(['characterise', 'motor', str(path), '--out', str(out)]) == 0
    assert "controller's own model of the motor" in capsys.readouterr().out
    fragment = yaml.safe_load((out / 'motor.yaml').read_text())
    assert fragment['motor']['ros__parameters'] == fragment['controller']['ros__parameters']
    # laid over the defaults, both nodes take the fit; the controller's MTPA tables follow
    fitted = load_config(*config_layers([out / 'motor.yaml']))
    for node in ('motor', 'controller'):
        assert fitted.node(node)['l_q_h'] == pytest.approx(
            fragment['motor']['ros__parameters']['l_q_h'])
    base = build_models(load_config())
    assert build_models(fitted).controller.lambda_pm_wb != base.controller.lambda_pm_wb

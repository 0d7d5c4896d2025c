"""`dtwin component motor CSV`: a dynamometer log (speed imposed, voltages in) drives the motor
model; its currents and shaft torque are scored. The log (test/data/motor_dyno.csv) comes from
an independent reference: tools/make_dyno_log.py integrates eq. 34-35 with scipy's DOP853,
standstill to 3000 rpm (omega_e dt up to 0.79 rad per 0.5 ms sample)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.cli.main import main

DYNO = Path(__file__).resolve().parents[1] / 'data' / 'motor_dyno.csv'


def columns(path: Path, keep: list[str], out: Path, edit=None) -> Path:
    """A copy of the log with only the `keep` columns (optionally edited)."""
    header = DYNO.read_text().splitlines()[0].split(',')
    data = np.loadtxt(DYNO, delimiter=',', skiprows=1)
    picked = data[:, [header.index(name) for name in keep]]
    if edit is not None:
        edit(picked)
    np.savetxt(out, picked, delimiter=',', header=','.join(keep), comments='', fmt='%.10g')
    return out


def run_json(capsys, argv: list[str]) -> dict:
    assert main(['component', 'motor', *argv, '--json']) == 0
    return json.loads(capsys.readouterr().out)


def test_rotor_frame_voltages_reproduce_the_reference(capsys, tmp_path):
    result = run_json(capsys, [str(DYNO), '--out', str(tmp_path)])
    assert result['steps'] == 2000
    assert result['max_omega_e_dt'] == pytest.approx(0.785, abs=0.01)
    assert result['i_d_rmse_a'] < 1e-3 and result['i_q_rmse_a'] < 1e-3  # of a 200 A range
    assert result['torque_rmse_nm'] < 1e-3
    assert result['i_q']['r'] > 0.999999
    assert {p.name for p in tmp_path.iterdir()} == {'predicted.csv', 'component_motor.png',
                                                    'score.json'}


def test_phase_voltages_and_currents_with_the_rotor_angle(capsys, tmp_path):
    keep = ['time_s', 'speed_rpm', 'theta_e_rad', 'v_a_v', 'v_b_v', 'v_c_v', 'i_a_a', 'i_b_a',
            'i_c_a']
    path = columns(DYNO, keep, tmp_path / 'abc.csv')
    result = run_json(capsys, [str(path)])
    assert result['i_d_rmse_a'] < 1e-3 and result['i_q_rmse_a'] < 1e-3
    assert result['torque_rmse_nm'] is None  # not logged


def test_their_column_names_and_a_wrong_motor_show_in_the_score(capsys, tmp_path):
    """--map renames; a motor with twice the inductance is visibly off (the score can fail)."""
    path = columns(DYNO, ['time_s', 'speed_rpm', 'v_d_v', 'v_q_v', 'i_d_a', 'i_q_a'],
                   tmp_path / 'log.csv')
    text = path.read_text().replace('speed_rpm', 'Speed [rpm]', 1)
    path.write_text(text)
    config = tmp_path / 'motor.yaml'
    config.write_text('motor:\n  ros__parameters:\n    l_d_h: 0.0001574\n    l_q_h: 0.000158\n')
    result = run_json(capsys, [str(path), '--map', 'Speed [rpm]=speed_rpm', '--config',
                               str(config)])
    assert result['i_q_rmse_a'] > 5.0


@pytest.mark.parametrize(('keep', 'edit', 'argv', 'message'), [
    (['time_s', 'speed_rpm', 'i_d_a'], None, [], 'missing the voltages: v_d_v and v_q_v'),
    (['time_s', 'speed_rpm', 'v_a_v', 'v_b_v', 'v_c_v'], None, [],
     'phase voltages need the rotor angle'),
    (['time_s', 'v_d_v', 'v_q_v'], None, [], "missing required column 'speed_rpm'"),
    (['time_s', 'speed_rpm', 'v_d_v', 'v_q_v'], 'nan', [],
     'column v_q_v: 1 blank, NaN or non-numeric value(s)'),
    (['time_s', 'speed_rpm', 'v_d_v', 'v_q_v'], None, ['--engine', 'composed'],
     'runs the motor model alone'),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, keep, edit, argv, message):
    def nan(a):
        a[7, 3] = np.nan
    path = columns(DYNO, keep, tmp_path / 'bad.csv', nan if edit == 'nan' else None)
    assert main(['component', 'motor', str(path), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith('dtwin: error: ') and message in err, err
    assert err.count('\n') == 1

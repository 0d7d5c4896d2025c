"""`dtwin age`: bad input is one line and exit 2; --help lists the cell models."""

from __future__ import annotations

import pytest

from dtwin_ros.cli.main import main

CYCLE = 'cycles/wmtc_part1.csv'


@pytest.mark.parametrize('args, message', [
    (['--years', '0', '--rides-per-day', '2', '--ambient-c', '25'], '--years 0: must be > 0'),
    (['--years', '-1', '--rides-per-day', '2', '--ambient-c', '25'], '--years -1: must be > 0'),
    (['--years', '5', '--rides-per-day', '0', '--ambient-c', '25'], '--rides-per-day 0'),
    (['--years', '5', '--rides-per-day', '2', '--ambient-c', '90'], '--ambient-c 90'),
    (['--years', '5', '--rides-per-day', '2', '--ambient-c', '25', '--model', 'Nope'],
     '--model Nope: unknown BLAST-Lite cell model'),
])
def test_bad_input_is_one_line_exit_2(capsys, args, message):
    assert main(['age', CYCLE, *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err


def test_a_missing_ride_is_one_line(capsys, tmp_path):
    missing = str(tmp_path / 'none.csv')
    assert main(['age', missing, '--years', '5', '--rides-per-day', '2', '--ambient-c', '25']) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'none.csv' in err


def test_help_lists_the_models_and_the_defaults(capsys):
    with pytest.raises(SystemExit):
        main(['age', '--help'])
    out = capsys.readouterr().out
    assert 'Nmc111_Gr_Sanyo2Ah_Battery' in out and 'Lfp_Gr_SonyMurata3Ah_Battery' in out
    assert 'nmc:' in out

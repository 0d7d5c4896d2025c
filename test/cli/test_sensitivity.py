"""`dtwin sensitivity SPEC.yaml`: a Morris design on the twin, and bad specs (one line, exit 2)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from dtwin_ros.cli.main import main

ROOT = Path(__file__).resolve().parents[2]


def short_cycle(path: Path, seconds: int = 40) -> Path:
    """The first seconds of WMTC part 1: a launch from rest (cheap to ride)."""
    lines = [ln for ln in (ROOT / 'cycles' / 'wmtc_part1.csv').read_text().splitlines()
             if ln and not ln.startswith('#')]
    path.write_text('\n'.join(lines[:seconds + 2]) + '\n')
    return path


def write_spec(tmp_path: Path, vary: str, sample: str = '{method: morris, n: 2, levels: 4, '
               'seed: 1, outputs: [wh_per_km, t_0_50_s]}') -> Path:
    ride = short_cycle(tmp_path / 'launch.csv')
    spec = tmp_path / 'spec.yaml'
    spec.write_text(f'config: [config/roam_air.yaml]\nrides: [{ride.name}]\n'
                    f'vary:\n{vary}\nsample: {sample}\nto_cutoff: false\n')
    return spec


TWO = ('  /**.sprocket_ratio: {from: 3.5, to: 4.5}\n'
       '  vehicle.drag_coefficient: {from: 0.54, to: 0.82}\n')


def test_morris_on_the_twin_gives_finite_indices_and_a_tornado(tmp_path, capsys):
    spec = write_spec(tmp_path, TWO)
    out = tmp_path / 'out'
    assert main(['sensitivity', str(spec), '--out', str(out), '--workers', '0']) == 0
    rows = list(csv.DictReader((out / 'sensitivity.csv').open()))
    assert len(rows) == 2 * 2  # 2 outputs x 2 parameters
    assert all(math.isfinite(float(r['mu_star'])) and float(r['mu_star']) > 0 for r in rows)
    launch = {r['parameter']: r for r in rows if r['output'] == 't_0_50_s'}
    # a higher sprocket ratio launches quicker (more wheel torque): the gear leads 0-50 km/h
    assert launch['/**.sprocket_ratio']['rank'] == '1'
    assert float(launch['/**.sprocket_ratio']['mu']) < 0
    assert (out / 'tornado.png').read_bytes()[:4] == b'\x89PNG'
    meta = json.loads((out / 'sensitivity.json').read_text())['design']
    assert meta['runs'] == 2 * (2 + 1) and meta['method'] == 'morris'
    runs = list(csv.DictReader((out / 'results.csv').open()))
    assert len(runs) == 6 and {'/**.sprocket_ratio', 'wh_per_km'} <= set(runs[0])
    assert 'sprocket_ratio' in capsys.readouterr().out


@pytest.mark.parametrize(('vary', 'message'), [
    ('  vehicle.drag_coef: {from: 0.5, to: 0.8}\n', 'vehicle.drag_coef: unknown parameter'),
    ('  motorr.pole_pairs: {from: 4, to: 6}\n', 'motorr.pole_pairs: unknown parameter'),
    ('  /**.sprocket_ratio: {from: 4.5, to: 3.5}\n', '/**.sprocket_ratio: empty range'),
    ('  battery.capacity_ah: {from: 40, to: 40}\n', 'battery.capacity_ah: empty range'),
    ('  battery.capacity_ah: {from: -10, to: 40}\n', 'battery.capacity_ah'),
    ('  battery.capacity_ah: [40, 50]\n', 'battery.capacity_ah: a sampled design needs'),
])
def test_a_bad_spec_is_one_line_and_exit_2(tmp_path, capsys, vary, message):
    spec = write_spec(tmp_path, vary)
    assert main(['sensitivity', str(spec), '--out', str(tmp_path / 'out'), '--workers',
                 '0']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and message in err and 'Traceback' not in err
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize(('sample', 'message'), [
    ('{method: lhs, n: 4}', "method 'lhs': dtwin sensitivity needs morris"),
    ('{method: morris, n: 2, outputs: [wh_per_kmm]}', "outputs: 'wh_per_kmm' unknown"),
    ('{method: morris, n: 2, level: 3}', "'level': not an option of morris"),
    ('{method: sobol, n: 12}', 'Sobol needs a power of 2'),
    ('{method: morris, n: 2, outputs: [range_km]}', 'range_km needs to_cutoff: true'),
])
def test_a_bad_sample_block_is_one_line(tmp_path, capsys, sample, message):
    spec = write_spec(tmp_path, TWO, sample)
    assert main(['sensitivity', str(spec), '--workers', '0']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and message in err


def test_a_missing_ride_or_spec_is_one_line(tmp_path, capsys):
    spec = write_spec(tmp_path, TWO)
    spec.write_text(spec.read_text().replace('launch.csv', 'nope.csv'))
    assert main(['sensitivity', str(spec)]) == 2
    assert main(['sensitivity', str(tmp_path / 'none.yaml')]) == 2
    err = capsys.readouterr().err.splitlines()
    assert 'nope.csv: ride file not found' in err[0] and 'spec file not found' in err[1]


def test_dtwin_sweep_samples_the_sensitivity_designs(tmp_path, capsys):
    """The designs register when the CLI is built, so `dtwin sweep` runs an OAT spec too."""
    spec = write_spec(tmp_path, '  /**.sprocket_ratio: {from: 3.5, to: 4.5}\n',
                      '{method: oat, n: 1}')
    out = tmp_path / 'sweep'
    assert main(['sweep', str(spec), '--out', str(out), '--workers', '0']) == 0
    rows = list(csv.DictReader((out / 'results.csv').open()))
    assert [float(r['/**.sprocket_ratio']) for r in rows] == [4.0, 3.5, 4.5]
    launch_s = [float(r['t_0_50_s']) for r in rows]
    assert launch_s[2] < launch_s[0] < launch_s[1]  # a higher ratio, a quicker 0-50 km/h


def test_figure18_command_needs_an_existing_bag(tmp_path, capsys):
    """(the study itself: test/studies/test_figure18.py)"""
    assert main(['sensitivity', 'figure18', str(tmp_path / 'none.mcap'), '--workers', '0']) == 2
    assert capsys.readouterr().err.count('\n') == 1

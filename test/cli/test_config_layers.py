"""--config on every command: repeatable, layered over config/roam_air.yaml, later files win;
a fragment alone and a copied parameter file both work (maps resolve from the naming file)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from support.from_run import synthetic_trip_record

from dtwin_ros.cli.main import main
from dtwin_ros.io.bag import write_trip_bag
from dtwin_ros.params import DEFAULT_CONFIG

WMTC1 = Path(__file__).resolve().parents[1] / 'data' / 'wmtc_part1.csv'


def fragment(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


@pytest.fixture
def heavy(tmp_path: Path) -> Path:
    return fragment(tmp_path / 'fit' / 'mass.yaml', '/**:\n  ros__parameters:\n'
                    '    gross_mass_kg: 313.2\n')


def cycle_energy(tmp_path: Path, csv: Path, *configs: Path) -> float:
    out = tmp_path / f'out{len(configs)}_{configs[-1].stem if configs else ""}'
    argv = ['cycle', str(csv), '--engine', 'fused', '--out', str(out)]
    for config in configs:
        argv += ['--config', str(config)]
    assert main(argv) == 0
    return json.loads((out / 'report.json').read_text())['energy']['predicted_wh']


def test_cycle_takes_fragments_in_order_and_a_copied_file(tmp_path, heavy, capsys):
    csv = tmp_path / 'wmtc60.csv'
    csv.write_text(''.join(WMTC1.read_text().splitlines(keepends=True)[:62]))
    base = cycle_energy(tmp_path, csv)
    heavier = cycle_energy(tmp_path, csv, heavy)
    assert heavier > base * 1.05  # 313.2 kg instead of 229.2 kg
    light = fragment(tmp_path / 'light.yaml', '/**:\n  ros__parameters:\n'
                     '    gross_mass_kg: 229.2\n')
    assert cycle_energy(tmp_path, csv, heavy, light) == pytest.approx(base, rel=1e-12)
    assert cycle_energy(tmp_path, csv, light, heavy) == pytest.approx(heavier, rel=1e-12)
    copy = tmp_path / 'elsewhere' / 'roam_air.yaml'  # without its maps next to it
    copy.parent.mkdir()
    shutil.copy(DEFAULT_CONFIG, copy)
    assert cycle_energy(tmp_path, csv, copy) == pytest.approx(base, rel=1e-12)


def test_replay_and_validate_take_a_fragment(tmp_path, heavy, capsys):
    bag = write_trip_bag(tmp_path / 'trip.mcap', synthetic_trip_record(8.0, noise=0.5))
    for command in ('replay', 'validate'):
        out = tmp_path / command
        assert main([command, str(bag), '--engine', 'fused', '--duration', '5', '--out',
                     str(out), '--config', str(heavy)]) == 0
    capsys.readouterr()
    bad = fragment(tmp_path / 'bad.yaml', 'motor:\n  ros__parameters:\n    r_s_ohm: -1\n')
    assert main(['replay', str(bag), '--engine', 'fused', '--config', str(heavy), '--config',
                 str(bad), '--out', str(tmp_path / 'x')]) == 2
    err = capsys.readouterr().err
    assert 'bad.yaml: motor.r_s_ohm: must be > 0' in err and err.count('\n') == 1

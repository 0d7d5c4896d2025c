"""`dtwin vehicle new`: writes a parameter file other commands take with --config; one-line
errors with exit code 2; --help lists the kinds and the cells."""

import json
from pathlib import Path

from dtwin_ros.cli.main import main
from dtwin_ros.params import DEFAULT_CONFIG, config_layers, load_config
from dtwin_ros.vehicles.cells import cell_names
from dtwin_ros.vehicles.spec import KINDS

WMTC1 = Path(__file__).resolve().parents[1] / 'data' / 'wmtc_part1.csv'  # see test/data/README.md
SCOOTER = ['--kind', 'scooter', '--pack-series', '10', '--capacity-ah', '12.8',
           '--wheel-diameter-in', '8.5', '--motor-peak-power-w', '600', '--top-speed-kmh', '25',
           '--mass-kg', '90']


def test_new_writes_a_config_the_cycle_command_rides(tmp_path, capsys):
    out = tmp_path / 'scooter.yaml'
    assert main(['vehicle', 'new', str(out), *SCOOTER]) == 0
    assert 'wrote' in capsys.readouterr().out
    assert '--top-speed-kmh 25' in out.read_text().splitlines()[1]
    config = load_config(*config_layers([out]))  # layered over the Roam Air defaults
    assert config.node('vehicle')['gross_mass_kg'] == 90.0
    assert main(['cycle', str(WMTC1), '--config', str(out), '--out', str(tmp_path / 'c')]) == 0
    report = json.loads((tmp_path / 'c' / 'report.json').read_text())
    # WMTC asks up to 50 km/h of a 25 km/h scooter: it rides, governed at its top speed
    assert report['distance_km'] > 0.5


def test_impossible_sheet_is_one_line_exit_2(tmp_path, capsys):
    args = [a if a != '25' else '90' for a in SCOOTER]
    assert main(['vehicle', 'new', str(tmp_path / 'x.yaml'), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count('\n') == 0 and 'cannot hold --top-speed-kmh 90' in err
    assert not (tmp_path / 'x.yaml').exists()


def test_bundled_defaults_are_never_overwritten(capsys):
    target = DEFAULT_CONFIG.parent / 'roam_air.yaml'
    before = target.read_text()
    assert main(['vehicle', 'new', str(target), *SCOOTER]) == 2
    assert 'Roam Air defaults' in capsys.readouterr().err
    assert target.read_text() == before


def test_help_lists_kinds_and_cells(capsys):
    try:
        main(['vehicle', 'new', '--help'])
    except SystemExit as exc:
        assert exc.code == 0
    text = ' '.join(capsys.readouterr().out.split())
    for name in (*KINDS, *cell_names()):
        assert name in text

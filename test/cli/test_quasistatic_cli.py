"""`--engine quasistatic` where it is offered (cycle, route, sweep, compare) and where it is
refused (replay, validate): one line, exit 2."""

import json
import math
from pathlib import Path

import pytest
import yaml

from dtwin_ros.cli.main import main
from dtwin_ros.errors import DtwinError
from dtwin_ros.studies.spec import load_spec

ROOT = Path(__file__).resolve().parents[2]
WMTC1 = ROOT / 'cycles' / 'wmtc_part1.csv'


def test_cycle_on_the_quasistatic_engine_with_the_range_to_the_cutoff(tmp_path):
    assert main(['cycle', str(WMTC1), '--engine', 'quasistatic', '--to-cutoff',
                 '--out', str(tmp_path / 'q')]) == 0
    assert main(['cycle', str(WMTC1), '--out', str(tmp_path / 'f')]) == 0
    quasi = json.loads((tmp_path / 'q' / 'report.json').read_text())
    fused = json.loads((tmp_path / 'f' / 'report.json').read_text())
    assert quasi['engine'] == 'quasistatic' and quasi['complete']
    assert quasi['sim']['steps'] == 600
    assert set(quasi['breakdown']) == set(fused['breakdown'])
    assert quasi['energy']['predicted_wh_per_km'] == pytest.approx(
        fused['energy']['predicted_wh_per_km'], rel=0.01)
    assert quasi['range']['stop'] in ('cut-off voltage', 'SoC floor')
    # the range to the cut-off sits below the usable-energy estimate (voltage sag) but near it
    assert 0.8 * quasi['range_km'] < quasi['range']['to_cutoff_km'] <= quasi['range_km']


def test_sweep_spec_engine_and_flag(tmp_path):
    spec = tmp_path / 'pack.yaml'
    spec.write_text(yaml.safe_dump({'rides': [str(WMTC1)], 'engine': 'quasistatic',
                                    'vary': {'battery.capacity_ah': [30.0, 60.0]}}))
    assert load_spec(spec).engine == 'quasistatic'
    out = tmp_path / 'out'
    assert main(['sweep', str(spec), '--workers', '0', '--out', str(out)]) == 0
    rows = [line.split(',') for line in (out / 'results.csv').read_text().splitlines()]
    header = rows[0]
    ranges = [float(r[header.index('range_km')]) for r in rows[1:]]
    assert len(ranges) == 2 and all(math.isfinite(x) for x in ranges)
    assert ranges[1] == pytest.approx(2 * ranges[0], rel=0.1)  # twice the pack, no mass added
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump({'rides': [str(WMTC1)], 'engine': 'composed',
                                   'vary': {'battery.capacity_ah': [30.0]}}))
    with pytest.raises(DtwinError, match='engine'):
        load_spec(bad)


def test_route_on_the_quasistatic_engine(capsys):
    trip = ROOT / 'data' / 'real' / 'dualemobility' / 'e-bike' / 'trip_2.csv'
    assert main(['route', str(trip), '--json']) == 0
    fused = json.loads(capsys.readouterr().out)
    assert main(['route', str(trip), '--engine', 'quasistatic', '--json']) == 0
    quasi = json.loads(capsys.readouterr().out)
    assert quasi['engine'] == 'quasistatic' and fused['engine'] == 'fused'
    assert quasi['wh_per_km'] == pytest.approx(fused['wh_per_km'], rel=0.01)


TRIP2 = str(ROOT / 'bags' / 'trip2_flat_low_speed.mcap')


@pytest.mark.parametrize('command', [['replay'], ['validate', TRIP2]])
def test_replay_and_validate_refuse_it_in_one_line(command, capsys):
    assert main([*command, '--engine', 'quasistatic']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '1 kHz' in err[0]

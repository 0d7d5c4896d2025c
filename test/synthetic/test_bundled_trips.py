"""The six bundled trips (bags/, synthetic, Table 10): each replays through the twin with
Pearson r above 0.9 for battery power and motor speed, as the paper reached on real rides, and
the replay writes a report.json with every stable key."""

import json
from pathlib import Path

import pytest

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.params import build_models, load_config, rates
from dtwin_ros.replay.pipeline import replay_prepared
from dtwin_ros.replay.prepare import prepare_trip
from dtwin_ros.replay.scoring import REPORT_KEYS, score_run

BAGS = sorted((Path(__file__).resolve().parents[2] / 'bags').glob('*.mcap'))


def test_six_trips_are_bundled():
    assert [b.name.split('_')[0] for b in BAGS] == [f'trip{i}' for i in range(1, 7)]


@pytest.mark.parametrize('bag', BAGS, ids=lambda b: b.stem)
def test_bundled_trip_replays_with_r_above_0_9(bag):
    prepared = prepare_trip(bag, load_config())
    dt_s, spr = rates(prepared.config)
    result = run_fused(build_models(prepared.config), prepared.drive, dt_s, spr, record_every=10)
    report = score_run(prepared, result)
    assert report['battery_power']['r'] > 0.9
    assert report['motor_speed']['r'] > 0.9
    assert abs(report['energy']['error_pct']) < 5.0
    assert report['complete'] is True


def test_replaying_a_bundled_trip_writes_every_report_key(tmp_path):
    prepared = prepare_trip(BAGS[1], load_config())
    replay_prepared(prepared, 'fused', tmp_path, write_outputs=False)
    report = json.loads((tmp_path / 'report.json').read_text())
    for key, inner in REPORT_KEYS.items():
        assert key in report
        for sub in inner or ():
            assert sub in report[key], f'{key}.{sub}'

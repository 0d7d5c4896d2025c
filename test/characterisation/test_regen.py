"""Regen characterisation recovers the twin's own Section 4.3 behaviour from its telemetry bags:
-17 N m from 10 km/h up, no regeneration above 95 % SoC, none while coasting."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from twin_runs import BRAKING_RIDE, BRAKING_START_KMH, write_bag

from dtwin_ros.characterisation import regen
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.bag import TYPESTORE, read_trip_bag, write_trip_bag
from dtwin_ros.params import load_config

TRUE_TORQUE_NM = -17.0  # config/torque_envelope_regen.csv
TRUE_MIN_SPEED_KMH = 10.0  # controller.regen_min_speed_kmh
TRUE_SOC_THRESHOLD = 0.95  # controller.soc_threshold


@pytest.fixture(scope='module')
def result(regen_bags: dict[float, Path]) -> regen.RegenResult:
    return regen.characterise(list(regen_bags.values()))


def test_torque_envelope_within_10_percent(result: regen.RegenResult) -> None:
    assert len(result.speed_kmh) >= 3 and result.speed_kmh == sorted(result.speed_kmh)
    assert len(result.torque_nm) == len(result.speed_kmh)
    for speed, torque in zip(result.speed_kmh, result.torque_nm, strict=True):
        assert torque == pytest.approx(TRUE_TORQUE_NM, rel=0.10), speed
    assert float(np.mean(result.torque_nm)) == pytest.approx(TRUE_TORQUE_NM, rel=0.03)


def test_min_speed_of_regeneration(result: regen.RegenResult) -> None:
    assert result.min_speed_kmh == pytest.approx(TRUE_MIN_SPEED_KMH, abs=1.0)
    low, high = result.min_speed_bracket_kmh
    assert low <= result.min_speed_kmh <= high


def test_soc_thresholds(result: regen.RegenResult) -> None:
    low, high = result.soc_threshold_bracket
    assert low < TRUE_SOC_THRESHOLD <= high and high - low < 0.03
    assert result.soc_threshold == pytest.approx(TRUE_SOC_THRESHOLD, abs=0.01)
    measured = [e for e in result.braking if math.isfinite(e.torque_nm)]
    assert not any(e.regen for e in measured if e.soc > TRUE_SOC_THRESHOLD)
    assert all(e.regen for e in measured if e.soc < 0.93)
    assert 0.85 <= result.full_regen_below_soc <= result.soc_threshold


def test_coasting_does_not_regenerate(result: regen.RegenResult) -> None:
    assert len(result.coasting) >= 12 and not result.coasting_regen
    torques = [e.torque_nm for e in result.coasting if math.isfinite(e.torque_nm)]
    assert len(torques) >= 6 and max(abs(t) for t in torques) < 0.5  # eq. 38 balances


def test_coasting_regeneration_is_detected(regen_bags: dict[float, Path], tmp_path: Path) -> None:
    """The same bag with the brake signal erased: its braking now counts as coasting."""
    trip = read_trip_bag(regen_bags[0.7])
    trip.rider.brake[:] = trip.rider.brake & (trip.rider.t_s > 40.0)  # first two events erased
    path = write_trip_bag(tmp_path / 'no_brake_signal', trip)
    res = regen.characterise([path])
    assert res.coasting_regen
    assert res.as_dict()['coasting_max_charge_current_a'] > 10.0


def test_soc_by_coulomb_counting_when_not_logged(tmp_path: Path) -> None:
    path = write_bag(tmp_path / 'no_soc', load_config(), BRAKING_RIDE, 0.7, BRAKING_START_KMH,
                     np.random.default_rng(3), soc_logged=False)
    res = regen.characterise([path])
    socs = [e.soc for e in res.braking]
    assert socs == pytest.approx([0.7] * len(socs), abs=0.005) and socs[-1] < socs[0]
    assert res.soc_threshold is None  # no braking above the threshold in this bag
    assert res.torque_nm == pytest.approx([TRUE_TORQUE_NM] * len(res.torque_nm), rel=0.1)


def test_envelope_csv_loads_as_a_twin_map(result: regen.RegenResult, tmp_path: Path) -> None:
    config_dir = tmp_path / 'config'
    shutil.copytree(load_config().path.parent, config_dir)
    regen.write_envelope_csv(result, config_dir / 'torque_envelope_regen.csv', 'test')
    text = (config_dir / 'torque_envelope_regen.csv').read_text().splitlines()
    assert text[0].startswith('# provenance: ') and text[1] == 'speed_rpm,torque_nm'
    controller = load_config(config_dir / 'roam_air.yaml').node('controller')
    assert controller['regen_envelope_file'] == 'torque_envelope_regen.csv'
    rows = np.loadtxt(config_dir / 'torque_envelope_regen.csv', delimiter=',', skiprows=2)
    assert rows[0, 0] == 0.0 and rows[-1, 0] >= 6000.0 and np.all(rows[:, 1] < 0)


# ------------------------------------------------------------------ degenerate data


def copy_bag(src: Path, dst: Path, rename: dict[str, str | None]) -> Path:
    """A copy of a trip bag with topics renamed (to None: dropped)."""
    writer = Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP)
    with AnyReader([src / f'{src.name}.mcap'], default_typestore=TYPESTORE) as reader, writer:
        out = {}
        for c in reader.connections:
            topic = rename.get(c.topic, c.topic)
            if topic is not None:
                out[c.id] = writer.add_connection(topic, c.msgtype, typestore=TYPESTORE)
        for c, ns, raw in reader.messages():
            if c.id in out:
                writer.write(out[c.id], ns, raw)
    return dst


def test_no_braking_events_is_one_error(regen_bags: dict[float, Path], tmp_path: Path) -> None:
    trip = read_trip_bag(regen_bags[0.7])
    trip.rider.brake[:] = False
    path = write_trip_bag(tmp_path / 'coasts_only', trip)
    with pytest.raises(DtwinError, match=r'coasts_only: no braking events \(/telemetry/rider'):
        regen.characterise([path])


def test_no_regeneration_at_all_is_one_error(regen_bags: dict[float, Path]) -> None:
    with pytest.raises(DtwinError, match='brake_soc098: no braking event regenerates'):
        regen.characterise([regen_bags[0.98]])


@pytest.mark.parametrize(('rename', 'message'), [
    ({'/telemetry/rider': None}, r'/telemetry/rider \(throttle\)'),
    ({'/telemetry/rider': '/rider'}, r'/telemetry/rider \(throttle\)'),
    ({'/telemetry/battery': '/telemetry/motor_battery'}, 'missing required topic /telemetry/batt'),
])
def test_missing_or_wrong_topics_are_one_error(regen_bags: dict[float, Path], tmp_path: Path,
                                               rename: dict, message: str) -> None:
    path = copy_bag(regen_bags[0.7], tmp_path / 'bad', rename)
    with pytest.raises(DtwinError, match=message) as info:
        regen.characterise([regen_bags[0.8], path])
    assert str(path) in str(info.value) and '\n' not in str(info.value)


def test_no_bags_and_missing_bag_are_errors(tmp_path: Path) -> None:
    with pytest.raises(DtwinError, match='no bags'):
        regen.characterise([])
    with pytest.raises(DtwinError, match='nope: no such bag'):
        regen.characterise([tmp_path / 'nope'])
    with pytest.raises(DtwinError, match='--mass-kg must be > 0'):
        regen.characterise([tmp_path / 'nope'], mass_kg=0.0)

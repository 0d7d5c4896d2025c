"""The three engines agree to the bit on a ride with propulsion, braking and regeneration."""

from __future__ import annotations

import numpy as np
import pytest

from dtwin_ros.engines.composed import run_composed
from dtwin_ros.engines.distributed import run_distributed
from dtwin_ros.engines.fused import run_fused
from dtwin_ros.models.run import CHANNELS
from dtwin_ros.params import build_models, load_config, rates

from .conftest import brake_test_ride

pytestmark = pytest.mark.slow  # composed and distributed runs of a whole ride


@pytest.fixture(scope='module')
def ride_runs():
    config = load_config()
    dt_s, spr = rates(config)
    drive = brake_test_ride(22)
    fused = run_fused(build_models(config), drive, dt_s, spr)
    composed = run_composed(config, drive, dt_s, spr)
    distributed = run_distributed(config, drive, dt_s, spr)
    return fused, composed, distributed


def test_ride_exercises_throttle_braking_and_regen(ride_runs) -> None:
    fused, _, _ = ride_runs
    assert fused['time_s'][-1] == pytest.approx(22.0)
    assert fused['throttle'].max() == 1.0 and fused['brake'].max() == 1.0
    assert fused['battery_current_a'].min() < -5.0  # regeneration charges the pack
    assert fused['torque_cmd_nm'].min() < -10.0
    assert fused['battery_current_a'].max() > 60.0


@pytest.mark.parametrize('which', [1, 2], ids=['composed', 'distributed'])
def test_graph_engine_equals_fused_bit_for_bit(ride_runs, which: int) -> None:
    fused, other = ride_runs[0], ride_runs[which]
    assert other.channels.shape == fused.channels.shape
    for i, name in enumerate(CHANNELS):
        assert np.array_equal(other.channels[i], fused.channels[i]), name
    assert other.energy_j == fused.energy_j  # one energy kernel (models/recording.py)
    assert other.steps == fused.steps


def test_graph_engines_count_no_stamp_problems(ride_runs) -> None:
    _, composed, _ = ride_runs
    for name, counts in composed.nodes.items():
        assert counts.get('duplicates', 0) == 0 and counts.get('out_of_order', 0) == 0, name
    assert composed.nodes['controller']['steps'] == composed.steps
    assert composed.nodes['vehicle']['steps'] == 22


def test_distributed_collects_each_childs_counters_from_diagnostics(ride_runs) -> None:
    _, _, distributed = ride_runs
    for role in ('battery', 'controller', 'motor', 'vehicle'):
        counts = distributed.nodes[role]
        assert counts['exit_code'] == 0 and counts['duplicates'] == 0, (role, counts)
    assert distributed.nodes['controller']['steps'] == distributed.steps
    assert distributed.nodes['vehicle']['steps'] == 22


def test_record_every_matches_fused(brake_ride) -> None:
    config = load_config()
    dt_s, spr = rates(config)
    drive = brake_ride(3)
    fused = run_fused(build_models(config), drive, dt_s, spr, record_every=100)
    composed = run_composed(build_models(config), drive, dt_s, spr, record_every=100)
    assert composed.channels.shape == (len(CHANNELS), 31)
    assert np.array_equal(composed.channels, fused.channels)

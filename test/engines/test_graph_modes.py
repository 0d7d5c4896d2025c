"""External nodes and real-time mode (failures: test_graph_robustness.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.engines.composed import run_composed
from dtwin_ros.engines.graph import RunAbortedError
from dtwin_ros.params import load_config, rates

from .conftest import brake_test_ride

pytestmark = pytest.mark.slow  # real-time and external-process graph runs

PACK = Path(__file__).resolve().parents[1] / 'nodes' / 'constant_pack.py'


def test_graph_runs_against_an_external_battery_process() -> None:
    config = load_config()
    dt_s, spr = rates(config)
    drive = brake_test_ride(3)
    pack = subprocess.Popen([sys.executable, str(PACK), '--voltage-v', '72', '--soc', '0.7',
                             '--n-steps', '3000', '--max-wall-s', '60'])
    try:
        result = run_composed(config, drive, dt_s, spr, external=('battery',))
        assert pack.wait(timeout=10) == 0
    finally:
        if pack.poll() is None:
            pack.kill()
            pack.wait(timeout=5)
    assert result.steps == 3000
    assert np.all(result['battery_voltage_v'] == 72.0)
    assert np.all(result['soc'] == np.float32(0.7))
    assert result['battery_current_a'].max() > 20.0  # the controller drew from the stand-in
    assert result['motor_speed_rad_s'][-1] > 10.0
    assert 'battery' not in result.nodes


def test_realtime_mode_keeps_wall_clock_and_counts_overruns() -> None:
    config = load_config()
    dt_s, spr = rates(config)
    result = run_composed(config, brake_test_ride(2), dt_s, spr, realtime=True)
    assert result.wall_s == pytest.approx(2.0, abs=0.3)
    for name in ('battery', 'controller', 'motor'):
        counts = result.nodes[name]
        assert 1500 <= counts['steps'] <= 2000, (name, counts)
        assert 0 <= counts['overruns'] < counts['steps'], (name, counts)
    assert result['motor_speed_rad_s'][-1] > 10.0


def test_a_stalled_run_aborts_on_no_progress_not_on_a_total_limit() -> None:
    from dtwin_ros.nodes.harness.source import DriveSource

    config = load_config()
    dt_s, spr = rates(config)
    drive = brake_test_ride(5)

    def two_samples_only(spec, context):  # a source that stops after t = 1 s
        source = DriveSource(drive.throttle, drive.brake, drive.grade_rad, drive.headwind_mps,
                             spec.options, context=context)
        source.n_samples = 2
        return source

    with pytest.raises(RunAbortedError) as info:
        run_composed(config, drive, dt_s, spr, input_timeout_s=60.0, stall_timeout_s=1.0,
                     source_factory=two_samples_only)
    assert str(info.value).startswith('composed: no progress for 1 s (recorder at step 2000)')
    assert info.value.partial is not None and info.value.partial.steps >= 1900

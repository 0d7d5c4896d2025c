"""The contract an external node keeps (docs/HARDWARE.md), kept by the battery executable: a
composed run with `external=('battery',)` and the battery started as its own process with the
run's parameter file (`battery --ros-args --params-file params.yaml`, the file the engine
writes and names) gives the composed run's outputs bit for bit. The node may exit at its last
step (the engine lets it leave before its own teardown, engines/departure.py) or run on until
stopped; the run's temporary folder goes when the run ends unless kept."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.engines.composed import run_composed
from dtwin_ros.engines.graph import prepare, write_params_file
from dtwin_ros.engines.request import RunRequest
from dtwin_ros.params import load_config, rates

from .conftest import brake_test_ride

pytestmark = pytest.mark.slow  # two processes, a composed graph each way


@pytest.fixture(scope='module')
def ride() -> tuple:
    config = load_config()
    dt_s, spr = rates(config)
    drive = brake_test_ride(3)
    return config, drive, dt_s, spr, run_composed(config, drive, dt_s, spr)


def start_battery(ride: tuple, folder: Path, *extra: str) -> tuple[subprocess.Popen, Path]:
    """The external battery, started first from the file the engine will write."""
    config, drive, dt_s, spr, _ = ride
    folder.mkdir()
    pre = write_params_file(prepare(RunRequest(config, drive, dt_s, spr,
                                               external=('battery',))), folder / 'params.yaml')
    battery = subprocess.Popen([sys.executable, '-X', 'faulthandler', '-m',
                                'dtwin_ros.nodes.twin.battery', '--ros-args', '--params-file',
                                str(pre), *extra], stderr=subprocess.PIPE, text=True)
    return battery, pre


def written_file(err: str) -> Path:
    return Path(re.search(r'battery --ros-args --params-file (\S+)`', err).group(1))


def test_an_external_node_that_exits_at_its_last_step_leaves_before_the_teardown(
        ride, tmp_path, capfd) -> None:
    config, drive, dt_s, spr, baseline = ride
    battery, pre = start_battery(ride, tmp_path / 'pre')  # n_steps from the file: 3000
    try:
        result = run_composed(config, drive, dt_s, spr, external=('battery',))
        # the engine returned after the node had left the graph: its process is ending
        assert battery.wait(timeout=10) == 0
    finally:
        if battery.poll() is None:
            battery.kill()
        battery.communicate(timeout=10)
    assert result.steps == baseline.steps == 3000
    assert np.array_equal(result.channels, baseline.channels)
    assert result['battery_current_a'].max() > 20.0
    written = written_file(capfd.readouterr().err)
    assert written.name == 'params.yaml' and written.parent.name.startswith('dtwin_external_')
    assert not written.parent.exists()  # the temporary folder went with the run


def test_an_external_node_that_runs_on_matches_and_keep_temp_keeps_the_file(
        ride, tmp_path, capfd) -> None:
    config, drive, dt_s, spr, baseline = ride
    battery, pre = start_battery(ride, tmp_path / 'pre', '-p', 'n_steps:=0')
    try:
        result = run_composed(config, drive, dt_s, spr, external=('battery',), keep_temp=True)
        assert battery.poll() is None  # still serving: stopped below, as a user stops it
        battery.terminate()
        assert battery.wait(timeout=30) == 130  # EXIT_INTERRUPTED (nodes/twin/runner.py)
    finally:
        if battery.poll() is None:
            battery.kill()
        battery.communicate(timeout=10)
    written = written_file(capfd.readouterr().err)
    try:
        assert written.read_text() == pre.read_text()  # kept, as asked
    finally:
        shutil.rmtree(written.parent, ignore_errors=True)
    assert np.array_equal(result.channels, baseline.channels)

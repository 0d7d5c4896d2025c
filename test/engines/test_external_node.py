"""The contract an external node keeps (docs/HARDWARE.md), kept by the battery executable: a
composed run with `external=('battery',)` and the battery started as its own process with the
run's parameter file (`battery --ros-args --params-file params.yaml`, the file the engine
writes and names) gives the composed run's outputs bit for bit."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from dtwin_ros.engines.composed import run_composed
from dtwin_ros.engines.graph import prepare, write_params_file
from dtwin_ros.engines.request import RunRequest
from dtwin_ros.params import load_config, rates

from .conftest import brake_test_ride


def test_battery_executable_as_external_role_matches_composed_bit_for_bit(tmp_path,
                                                                          capfd) -> None:
    config = load_config()
    dt_s, spr = rates(config)
    drive = brake_test_ride(3)
    baseline = run_composed(config, drive, dt_s, spr)
    # the file the engine will write, written beforehand so the node can start first
    (tmp_path / 'pre').mkdir()
    pre = write_params_file(prepare(RunRequest(config, drive, dt_s, spr,
                                               external=('battery',))),
                            tmp_path / 'pre' / 'params.yaml')
    # n_steps 0: the node runs until stopped, so it does not leave the graph while the engine
    # tears its own nodes down (a participant leaving during rcl_node_fini has deadlocked
    # Fast DDS here once: docs/HARDWARE.md "The contract", known issues)
    battery = subprocess.Popen([sys.executable, '-m', 'dtwin_ros.nodes.twin.battery',
                                '--ros-args', '--params-file', str(pre), '-p', 'n_steps:=0'],
                               stderr=subprocess.PIPE, text=True)
    try:
        result = run_composed(config, drive, dt_s, spr, external=('battery',),
                              log_dir=tmp_path / 'run')
        assert battery.poll() is None  # still serving: stopped below, as a user stops it
        battery.terminate()
        assert battery.wait(timeout=30) == 130  # EXIT_INTERRUPTED (nodes/twin/runner.py)
    finally:
        if battery.poll() is None:
            battery.kill()
        battery.communicate(timeout=10)
    written = tmp_path / 'run' / 'params.yaml'
    assert written.read_text() == pre.read_text()
    hint = capfd.readouterr().err
    assert f'battery --ros-args --params-file {written}' in hint
    assert result.steps == baseline.steps == 3000
    assert np.array_equal(result.channels, baseline.channels)
    assert result['battery_current_a'].max() > 20.0

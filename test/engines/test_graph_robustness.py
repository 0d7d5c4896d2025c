"""Distributed runs under Ctrl-C and a killed child; the cause named; children's counters."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.engines.distributed import run_distributed
from dtwin_ros.engines.graph import RunAbortedError
from dtwin_ros.engines.launcher import ProcessGroup
from dtwin_ros.params import load_config, rates

from .conftest import brake_test_ride

pytestmark = pytest.mark.slow  # distributed runs, Ctrl-C and killed children

RIDE = Path(__file__).with_name('ride_distributed.py')


def children_of(pid: int) -> list[int]:
    found = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / 'stat').read_text().rsplit(')', 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return False
    return state != 'Z'


def cmdline(pid: int) -> str:
    try:
        return Path(f'/proc/{pid}/cmdline').read_bytes().replace(b'\0', b' ').decode()
    except OSError:
        return ''


def test_ctrl_c_stops_every_child_exits_130_and_keeps_partial_outputs(tmp_path) -> None:
    launcher = subprocess.Popen([sys.executable, str(RIDE), str(tmp_path), '60'],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert launcher.stdout.readline().strip() == 'running'  # the graph is stepping
        nodes = [p for p in children_of(launcher.pid) if 'dtwin_ros.nodes.twin.' in cmdline(p)]
        assert len(nodes) == 4
        launcher.send_signal(signal.SIGINT)
        assert launcher.wait(timeout=15) == 130, launcher.stderr.read()
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
    deadline = time.monotonic() + 5.0
    while any(alive(p) for p in nodes) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(alive(p) for p in nodes)
    partial = np.load(tmp_path / 'partial_outputs.npz')
    assert partial['channels'].shape[1] > 500  # what was recorded before Ctrl-C
    assert (tmp_path / 'motor.log').exists()


def test_a_killed_child_stops_the_run_within_2_s_naming_it_and_its_exit_code(
        monkeypatch) -> None:
    """Within 2 s of the kill the engine begins to stop the other children (how long their
    clean exit takes depends on the machine's load, and is not what is measured)."""
    config = load_config()
    dt_s, spr = rates(config)
    killed_at: list[float] = []
    stopping_at: list[float] = []
    stop = ProcessGroup.stop

    def timed_stop(self, *args, **kwargs):
        stopping_at.append(time.monotonic())
        return stop(self, *args, **kwargs)

    monkeypatch.setattr(ProcessGroup, 'stop', timed_stop)

    def progress(done: int, total: int) -> None:
        if done >= 1000 and not killed_at:
            motor = [p for p in children_of(os.getpid())
                     if 'dtwin_ros.nodes.twin.motor' in cmdline(p)]
            os.kill(motor[0], signal.SIGKILL)
            killed_at.append(time.monotonic())

    with pytest.raises(RunAbortedError) as info:
        run_distributed(config, brake_test_ride(20), dt_s, spr, progress=progress)
    assert killed_at and stopping_at[0] - killed_at[0] < 2.0
    assert str(info.value).startswith('distributed: node motor died of SIGKILL (signal 9)')
    assert info.value.partial is not None and info.value.partial.steps >= 1000


def test_the_node_that_failed_first_is_named_not_the_ones_starving_after_it() -> None:
    config = load_config()
    dt_s, spr = rates(config)
    with pytest.raises(RunAbortedError) as info:  # no battery: nobody reads /controller/dc_bus
        run_distributed(config, brake_test_ride(3), dt_s, spr, external=('battery',),
                        input_timeout_s=1.0, startup_timeout_s=8.0)
    message = str(info.value)
    assert message.startswith('distributed: node controller'), message
    assert '/controller/dc_bus has 0 of 1 subscribers' in message
    assert 'exit codes:' in message

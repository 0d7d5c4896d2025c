"""The distributed graph on a busy machine: CPU hogs beside it make it slower, never kill it;
a node process stopped (SIGSTOP) for longer than the input timeout, the extreme of a starved
process, delays the run and leaves its outputs unchanged.

Two busy-loop processes (one per core of a 2-core machine, each stopping on its own after
HOG_S) run beside every distributed run; each run must complete with the fused engine's
channels, bit for bit. Repeated RUNS times: a lost start message or a too-tight timeout showed
up in one run of two before the start handshake (nodes/twin/handshake.py).
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from dtwin_ros.engines.distributed import run_distributed
from dtwin_ros.engines.fused import run_fused
from dtwin_ros.params import build_models, load_config, rates

from .conftest import brake_test_ride

pytestmark = pytest.mark.slow  # distributed runs beside CPU load

RUNS = 4
HOGS = 2
HOG_S = 90.0  # a hog's own limit, should the test die before it stops them
PAUSE = ('import os, signal, time\nos.kill({pid}, signal.SIGSTOP)\ntry:\n    time.sleep(3.0)\n'
         'finally:\n    os.kill({pid}, signal.SIGCONT)\n')
HOG = 'import time\nend = time.monotonic() + {s}\nwhile time.monotonic() < end:\n    pass\n'


@contextmanager
def cpu_hogs(n: int = HOGS) -> Iterator[list[subprocess.Popen]]:
    hogs = [subprocess.Popen([sys.executable, '-c', HOG.format(s=HOG_S)]) for _ in range(n)]
    try:
        yield hogs
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait(timeout=10)


def test_distributed_under_cpu_load_always_completes_with_the_fused_outputs() -> None:
    config = load_config()
    dt_s, spr = rates(config)
    drive = brake_test_ride(4)
    fused = run_fused(build_models(config), drive, dt_s, spr, record_every=10)
    completed = 0
    for _ in range(RUNS):
        with cpu_hogs() as hogs:
            result = run_distributed(config, drive, dt_s, spr, record_every=10)
            assert all(h.poll() is None for h in hogs)  # the load lasted the whole run
        assert result.steps == fused.steps
        np.testing.assert_array_equal(result.channels, fused.channels)
        assert all(result.nodes[n]['exit_code'] == 0
                   for n in ('battery', 'controller', 'motor', 'vehicle'))
        completed += 1
    assert completed == RUNS


def child_pid(module: str) -> int:
    """The pid of this process's child running `python -m module`."""
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat') as f:
                ppid = int(f.read().rsplit(')', 1)[1].split()[1])
            with open(f'/proc/{entry}/cmdline', 'rb') as f:
                argv = f.read().split(b'\0')
        except OSError:
            continue
        if ppid == os.getpid() and module.encode() in argv:
            return int(entry)
    raise LookupError(module)


def test_a_node_stopped_longer_than_the_input_timeout_delays_the_run_only() -> None:
    config = load_config()
    dt_s, spr = rates(config)
    drive = brake_test_ride(3)
    fused = run_fused(build_models(config), drive, dt_s, spr, record_every=10)
    stopped: list[int] = []
    pausers: list[subprocess.Popen] = []

    def pause_motor(done: int, total: int) -> None:
        if done >= 1000 and not stopped:
            pid = child_pid('dtwin_ros.nodes.twin.motor')
            stopped.append(pid)  # stopped, and continued 3 s (3 input timeouts) later
            pausers.append(subprocess.Popen([sys.executable, '-c', PAUSE.format(pid=pid)]))

    try:
        result = run_distributed(config, drive, dt_s, spr, record_every=10,
                                 input_timeout_s=1.0, progress=pause_motor)
    finally:
        for pauser in pausers:
            assert pauser.wait(timeout=30) == 0
    assert stopped
    np.testing.assert_array_equal(result.channels, fused.channels)
    assert result.wall_s > 3.0

"""The distributed graph on a busy machine: CPU hogs beside it make it slower, never kill it.

Two busy-loop processes (one per core of a 2-core machine, each stopping on its own after
HOG_S) run beside every distributed run; each run must complete with the fused engine's
channels, bit for bit. Repeated RUNS times: a lost start message or a too-tight timeout showed
up in one run of two before the start handshake (nodes/handshake.py).
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from dtwin_ros.engines.distributed import run_distributed
from dtwin_ros.engines.fused import run_fused
from dtwin_ros.params import build_models, load_config, rates

from .conftest import brake_test_ride

RUNS = 4
HOGS = 2
HOG_S = 90.0  # a hog's own limit, should the test die before it stops them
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

"""The fused engine behind the RunRequest interface (engines/request.py): `run_fused` with the
request's models and rates. Compiling the loop (or loading numba's cache) happens in a one-step
warm-up before the run and is reported as `compile_s`, outside `wall_s`."""

from __future__ import annotations

import time

import numpy as np

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.engines.request import RunRequest
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.run import DriveInputs, RunResult


def compile_fused(request: RunRequest) -> float:
    """Compile (or load) the fused loop for these argument types with a one-step run; seconds
    (about a millisecond when this process has it already). Calls run_fused only, so it holds
    whatever the loop inside looks like."""
    start_s = time.perf_counter()
    one = DriveInputs(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1),
                      request.drive.initial_soc, name='warm-up')
    run_fused(request.built_models(), one, request.dt_s, request.steps_per_rider,
              duration_s=request.dt_s)
    return time.perf_counter() - start_s


class FusedEngine:
    name = 'fused'
    graph = False

    def run(self, request: RunRequest) -> RunResult:
        unsupported = request.graph_only()
        if unsupported:
            raise DtwinError(f'{", ".join(unsupported)}: need a graph engine (composed or '
                             'distributed), not the fused engine')
        request.n_steps()  # the shared duration rule, before compiling anything
        compile_s = compile_fused(request)
        rider = {} if request.rider is None else {'rider': request.rider}  # else run_fused's
        result = run_fused(request.built_models(), request.drive, request.dt_s,
                           request.steps_per_rider, duration_s=request.duration_s,
                           record_every=request.record_every, **rider)
        result.compile_s = compile_s
        return result


FUSED = FusedEngine()

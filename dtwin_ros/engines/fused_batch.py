"""Batch entry of the fused engine: many variants (parameter sets) on one ride in one compiled
call, the variants spread over numba's threads (prange).

`run_fused_batch(models_list, request, threads=None, drives=None) -> list[RunResult]`: variant
i's result is bit for bit `run_fused(models_list[i], drives[i] or request.drive, ...)` with the
request's rates, duration, record_every and rider; each variant runs the same `_fused_loop`
(engines/fused.py), so there is no second copy of any equation. `request.models` is not used.
What may differ between variants: any parameter, map values and map sizes, the ride's initial
state. What may not (DtwinError naming it; batch such variants apart): the numba types of the
parameter tuples (a scalar in one variant and an array in another, another dimension) and the
ride's input series (throttle, brake, grade, wind, target speed).
Memory: one (variants x len(CHANNELS) x records) float64 block; pick `record_every` for sweeps
(a 10-minute ride at 1 kHz is 77 MB a variant with every step, 77 kB at record_every=1000).
Each RunResult's wall_s is the batch's wall time shared equally among its variants.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from dtwin_ros.engines.fused import _fused_loop, drive_arguments, fused_steps, initial_states
from dtwin_ros.engines.request import RunRequest
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.jit import JIT_ENABLED, njit, prange
from dtwin_ros.models.recording import ENERGY_KEYS
from dtwin_ros.models.rider import DEFAULT_RIDER
from dtwin_ros.models.run import CHANNELS, DriveInputs, RunResult
from dtwin_ros.params import TwinModels

SERIES = ('throttle', 'brake', 'grade_rad', 'headwind_mps', 'target_speed_mps')

if JIT_ENABLED:
    import numba
    from numba.typed import List as _List
else:  # pragma: no cover - exercised only without numba
    numba = None
    _List = list


@njit(nrt=True, parallel=True)
def _batch_loop(variants, rp, throttle, brake, grade, wind, target, use_rider, n_steps, dt_s,
                steps_per_rider, record_every, out, energy, records):
    for k in prange(len(variants)):
        i = np.int64(k)  # prange counts unsigned; the typed list takes a signed index
        v = variants[i]  # (battery, controller, motor, vehicle params, then their states)
        records[i] = _fused_loop(v[0], v[1], v[2], v[3], rp, throttle, brake, grade, wind,
                                 target, use_rider, v[4], v[5], v[6], v[7], n_steps, dt_s,
                                 steps_per_rider, record_every, out[i], energy[i])


def check_same_types(models_list: Sequence[TwinModels]) -> None:
    """DtwinError naming the first parameter whose numba type differs between variants."""
    if numba is None:
        return
    first = models_list[0]
    for k, models in enumerate(models_list[1:], start=1):
        for part, a, b in zip(TwinModels._fields, first, models, strict=True):
            for name, x, y in zip(type(a)._fields, a, b, strict=True):
                if numba.typeof(x) != numba.typeof(y):
                    raise DtwinError(f'batch variant {k}: {part}.{name} is '
                                     f'{numba.typeof(y)}, variant 0 has {numba.typeof(x)}; '
                                     'run them in separate batches')


def check_same_series(drives: Sequence[DriveInputs]) -> None:
    """DtwinError naming the first input series that differs between the variants' rides."""
    first = drives[0]
    for k, drive in enumerate(drives[1:], start=1):
        for name in SERIES:
            a, b = getattr(first, name), getattr(drive, name)
            if (a is None) != (b is None) or (a is not None and not np.array_equal(a, b)):
                raise DtwinError(f'batch variant {k}: ride input {name} differs from variant '
                                 "0's; batch only variants that share the ride's inputs")


def run_fused_batch(models_list: Sequence[TwinModels], request: RunRequest,
                    threads: int | None = None,
                    drives: Sequence[DriveInputs] | None = None) -> list[RunResult]:
    """One result per variant, as run_fused on each (see the module docstring). threads: numba
    threads to use (None: numba's default, all cores). drives: one ride per variant, when the
    initial state (SoC, V_p, speed) differs between them; their series must be equal
    (check_same_series). None: request.drive for every variant."""
    if not models_list:
        raise DtwinError('batch: no variants to run')
    unsupported = request.graph_only()
    if unsupported:
        raise DtwinError(f'{", ".join(unsupported)}: need a graph engine, not the fused batch')
    check_same_types(models_list)
    drives = [request.drive] * len(models_list) if drives is None else list(drives)
    if len(drives) != len(models_list):
        raise DtwinError(f'batch: {len(drives)} rides for {len(models_list)} variants')
    check_same_series(drives)
    drive = drives[0]
    n_steps = fused_steps(drive, request.dt_s, request.steps_per_rider, request.duration_s,
                          request.record_every)
    n = len(models_list)
    out = np.empty((n, len(CHANNELS), n_steps // request.record_every + 1))
    energy = np.zeros((n, len(ENERGY_KEYS)))
    records = np.zeros(n, dtype=np.int64)
    # one typed list of one item type: numba compiles its methods once per process
    variants = _List((*m, *initial_states(m, d)) for m, d in zip(models_list, drives,
                                                                  strict=True))
    rider = DEFAULT_RIDER if request.rider is None else request.rider
    previous = numba.get_num_threads() if numba is not None else 1
    if numba is not None and threads is not None:
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    try:
        start = time.perf_counter()
        _batch_loop(variants, rider, *drive_arguments(drive), n_steps, float(request.dt_s),
                    int(request.steps_per_rider), int(request.record_every), out, energy,
                    records)
        wall_s = (time.perf_counter() - start) / n
    finally:
        if numba is not None:
            numba.set_num_threads(previous)
    return [RunResult(out[i, :, :records[i]], dict(zip(ENERGY_KEYS, energy[i].tolist(),
                                                       strict=True)),
                      n_steps, wall_s, 'fused_batch') for i in range(n)]

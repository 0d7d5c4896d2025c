"""Run independent tasks through Dask distributed (or in this process) and hand back results.

`run_tasks(tasks, scheduler=None, workers=None, on_result=...)`:
  scheduler 'tcp://host:8786'  a running cluster (`dask scheduler` + `dask worker`s; every worker
                               needs dtwin_ros installed and the same files at the same paths);
  workers N (default: the CPU count) an embedded LocalCluster of N single-threaded worker
                               processes, every port on 127.0.0.1 (the scheduler's HTTP
                               endpoint on a free one), closed at the end;
  workers 0                    this process, in task order (tests, debugging).
A task is (key, fn, args, kwargs): fn must be importable (a module-level function) and its
arguments picklable. Results come back in task order; `on_result(task, result)` is called in
this process as each one completes (write rows then, so a Ctrl-C keeps them). A task whose worker
dies is run again on another (or the restarted) worker: Dask reschedules it, up to the
scheduler's allowed-failures (3); a task raising an exception is retried `retries` times, except
DtwinError (bad input: one line, at once). Progress: done/total and the ETA (progress.py).

Worker start-up: each worker process loads the compiled kernels once (`warm_up`, a WorkerPlugin
also run by workers that join or restart later) from numba's on-disk cache (models/jit.py).
Before a LocalCluster starts, this process warms up first, so a stale cache (kernels edited) is
compiled once, not by every worker at the same time; on a remote cluster the first worker of
each machine compiles. `RunStats` reports the cluster start and each worker's warm-up seconds.
"""

from __future__ import annotations

import logging
import os
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from dtwin_ros.errors import DtwinError

RETRIES = 1  # re-runs of a task that raised (not DtwinError); a dead worker is separate


@dataclass(frozen=True)
class Task:
    key: str  # unique within a run, e.g. 'variant|ride'
    fn: Callable[..., Any]
    args: tuple[Any, ...] = ()
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    priority: int = 0  # higher first


@dataclass
class RunStats:
    workers: int = 0  # 0: in this process
    cluster_start_s: float = 0.0  # LocalCluster + client (0 for --workers 0 / a scheduler)
    warm_up_s: dict[str, float] = field(default_factory=dict)  # per worker address
    local_warm_up_s: float = 0.0  # LocalCluster: this process compiles/loads first
    wall_s: float = 0.0  # from the first submit to the last result
    done: int = 0


def warm_up() -> float:
    """Load (or compile) the study engines' kernels (fused, quasistatic): tiny rides; returns the
    seconds taken."""
    import numpy as np

    from dtwin_ros.engines.fused import run_fused
    from dtwin_ros.engines.quasistatic import compile_quasistatic
    from dtwin_ros.models.run import DriveInputs
    from dtwin_ros.params import build_models, load_config, rates
    start = time.perf_counter()
    config = load_config()
    dt_s, spr = rates(config)
    for target in (None, np.full(3, 1.0)):  # open loop and rider-model specialisations
        drive = DriveInputs(name='warm-up', throttle=np.full(3, 0.5), brake=np.zeros(3),
                            grade_rad=np.zeros(3), headwind_mps=np.zeros(3),
                            initial_soc=0.8, target_speed_mps=target)
        run_fused(build_models(config), drive, dt_s, spr, duration_s=2 * spr * dt_s,
                  record_every=10)
    compile_quasistatic(build_models(config))
    return time.perf_counter() - start


def _worker_plugin() -> Any:
    from distributed.diagnostics.plugin import WorkerPlugin

    class WarmUp(WorkerPlugin):
        """Runs warm_up() once in each worker process as it starts."""

        name = 'dtwin-warm-up'

        def setup(self, worker: Any) -> None:
            worker.dtwin_warm_up_s = warm_up()

    return WarmUp()


def _warm_up_of(dask_worker: Any) -> float:
    return float(getattr(dask_worker, 'dtwin_warm_up_s', float('nan')))


def _call(fn_pickle: bytes, *args: Any, **kwargs: Any) -> Any:
    """Run a task's function shipped as cloudpickle bytes (so functions registered with
    cloudpickle.register_pickle_by_value, e.g. a test's, travel by value)."""
    import cloudpickle
    return cloudpickle.loads(fn_pickle)(*args, **kwargs)


def _describe(exc: BaseException) -> str:
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


def run_tasks(tasks: Sequence[Task], *, scheduler: str | None = None, workers: int | None = None,
              progress: Any = None, on_result: Callable[[Task, Any], None] | None = None,
              retries: int = RETRIES, stats: RunStats | None = None) -> list[Any]:
    """Every task's result, in task order (see the module docstring)."""
    keys = [t.key for t in tasks]
    if len(set(keys)) != len(keys):
        raise DtwinError('run_tasks: task keys must be unique')
    stats = stats if stats is not None else RunStats()
    if workers is not None and workers < 0:
        raise DtwinError(f'--workers {workers}: must be >= 0')
    if scheduler is not None and workers is not None:
        raise DtwinError(f'--workers {workers} with --scheduler {scheduler}: the cluster has its '
                         'own workers; give one or the other')
    if scheduler is None and workers == 0:
        return _run_here(tasks, progress, on_result, stats)
    return _run_dask(tasks, scheduler, workers, progress, on_result, retries, stats)


def _run_here(tasks: Sequence[Task], progress: Any, on_result: Any,
              stats: RunStats) -> list[Any]:
    stats.warm_up_s = {'local': warm_up()}
    start = time.perf_counter()
    results = []
    try:
        for task in sorted(tasks, key=lambda t: -t.priority):
            result = task.fn(*task.args, **task.kwargs)
            results.append((task.key, result))
            stats.done += 1
            if on_result is not None:
                on_result(task, result)
            if progress is not None:
                progress.update(stats.done, len(tasks))
    finally:
        stats.wall_s = time.perf_counter() - start
    by_key = dict(results)
    return [by_key[t.key] for t in tasks]


def _client(scheduler: str | None, workers: int | None, stats: RunStats) -> tuple[Any, Any]:
    from distributed import Client, LocalCluster
    start = time.perf_counter()
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout='10s')
        except (OSError, TimeoutError, ValueError) as exc:
            raise DtwinError(f'--scheduler {scheduler}: cannot connect ({_describe(exc)})') \
                from None
        return client, None
    n = workers if workers is not None else (os.cpu_count() or 1)
    stats.local_warm_up_s = warm_up()  # a stale cache compiles here once, not in every worker
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host='127.0.0.1',
                           dashboard_address='127.0.0.1:0', silence_logs=logging.ERROR)
    client = Client(cluster)
    stats.cluster_start_s = time.perf_counter() - start
    return client, cluster


def _run_dask(tasks: Sequence[Task], scheduler: str | None, workers: int | None, progress: Any,
              on_result: Any, retries: int, stats: RunStats) -> list[Any]:
    import cloudpickle
    from distributed import as_completed
    client, cluster = _client(scheduler, workers, stats)
    futures: dict[Any, Task] = {}
    start = time.perf_counter()
    try:
        client.register_plugin(_worker_plugin())
        stats.warm_up_s = client.run(_warm_up_of)
        stats.workers = len(stats.warm_up_s)
        start = time.perf_counter()
        run = uuid.uuid4().hex[:8]
        shipped: dict[Any, bytes] = {}
        for task in tasks:
            if task.fn not in shipped:
                shipped[task.fn] = cloudpickle.dumps(task.fn)
            future = client.submit(_call, shipped[task.fn], *task.args,
                                   key=f'dtwin-{task.key}-{run}',
                                   retries=retries, priority=task.priority, pure=False,
                                   **task.kwargs)
            futures[future] = task
        results: dict[str, Any] = {}
        for future in as_completed(list(futures)):
            task = futures[future]
            if future.status != 'finished':
                _raise_failure(task, future)
            result = future.result()
            results[task.key] = result
            future.release()
            stats.done += 1
            if on_result is not None:
                on_result(task, result)
            if progress is not None:
                progress.update(stats.done, len(tasks))
        return [results[t.key] for t in tasks]
    finally:
        stats.wall_s = time.perf_counter() - start
        try:
            client.cancel(list(futures))
        except Exception:  # noqa: BLE001 - the client may be gone already (Ctrl-C, lost link)
            pass
        client.close()
        if cluster is not None:
            cluster.close()


def _raise_failure(task: Task, future: Any) -> None:
    from distributed import KilledWorker
    exc = future.exception()
    if isinstance(exc, DtwinError):
        raise DtwinError(f'{task.key}: {exc}') from None
    if isinstance(exc, KilledWorker):
        raise DtwinError(f'{task.key}: its worker died on every try ({_describe(exc)})') \
            from None
    raise exc

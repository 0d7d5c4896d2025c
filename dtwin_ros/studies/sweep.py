"""Run a design study: every variant on every ride, plus one full-throttle run per variant, as
Dask tasks (studies/runner.py), into the results table (studies/table.py).

`run_study(spec, out_dir, scheduler=None, workers=None)`:
  tasks    per variant: `rides.performance_metrics(config)` (top_speed_kmh, t_0_50_s; submitted
           first) and per ride `rides.ride_metrics(config, ride, to_cutoff=...)`;
  rows     one per (variant, ride): variant, ride, the varied parameters, the ride's metrics and
           the variant's performance figures (repeated on each of its rows). A row is written as
           soon as both its ride and its variant's performance run are done;
  Ctrl-C   the rows finished so far are kept (rows still waiting for their performance run are
           written with those cells empty), results.parquet is written, KeyboardInterrupt goes
           on up (`dtwin sweep` exits 130);
  OUT/run.json  workers, cluster start, worker warm-up, wall time, variant-rides per second.
Results are the same to the bit whichever way the tasks ran (`--workers 0`, a LocalCluster, a
remote scheduler): each task is a deterministic function of its picklable arguments.
"""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dtwin_ros.errors import DtwinError
from dtwin_ros.studies.runner import RunStats, Task, run_tasks
from dtwin_ros.studies.spec import StudySpec
from dtwin_ros.studies.table import ResultsTable

__all__ = ['run_study', 'run_tasks', 'study_tasks', 'ride_names']

PERFORMANCE_KEYS = ('top_speed_kmh', 't_0_50_s')


def ride_names(rides: Sequence[Any]) -> list[str]:
    """The rides' names, made unique with _2, _3 ... where two share one."""
    names: list[str] = []
    for ride in rides:
        name = str(ride.name)
        names.append(name if name not in names else f'{name}_{len(names) + 1}')
    return names


def study_tasks(spec: StudySpec, batch: int = 0) -> tuple[list[Task], dict[str, tuple[Any, Any]]]:
    """The tasks of a study and, per task, (variant name, ride name or None for performance).
    batch N > 0: each ride's variants N at a time in one task (studies/batch.py
    ride_metrics_batch, the same rows), tagged (variant names, ride name), and their
    performance runs N at a time too (performance_metrics_batch), tagged (variant names, None)."""
    from dtwin_ros.studies.ageing import aged_ride_metrics
    from dtwin_ros.studies.batch import performance_metrics_batch, ride_metrics_batch
    from dtwin_ros.studies.rides import performance_metrics, ride_metrics
    from dtwin_ros.studies.variants import ageing_of
    names = ride_names(spec.rides)
    tasks, tags = [], {}
    configs = list(spec.configs())
    aged = {v.name: ageing_of(v.values) for v, _ in configs}
    if batch > 0 and any(a is not None for a in aged.values()):
        raise DtwinError('--batch: ageing.* variants run one ride per task; leave --batch out')
    for variant, config in configs if batch <= 0 else ():
        perf = Task(f'{variant.name}|performance', performance_metrics, (config,),
                    {'engine': spec.engine}, priority=1)
        tasks.append(perf)
        tags[perf.key] = (variant.name, None)
        for ride, name in zip(spec.rides, names, strict=True) if batch <= 0 else ():
            use = aged[variant.name]
            task = Task(f'{variant.name}|{name}', ride_metrics, (config, ride),
                        {'to_cutoff': spec.to_cutoff, 'engine': spec.engine}) if use is None else \
                Task(f'{variant.name}|{name}', aged_ride_metrics, (config, ride, use),
                     {'to_cutoff': spec.to_cutoff, 'engine': spec.engine})
            tasks.append(task)
            tags[task.key] = (variant.name, name)
    for start in range(0, len(configs), batch) if batch > 0 else ():
        chunk = configs[start:start + batch]
        perf = Task(f'{chunk[0][0].name}..{chunk[-1][0].name}|performance',
                    performance_metrics_batch, ([c for _, c in chunk],),
                    {'engine': spec.engine}, priority=1)
        tasks.append(perf)
        tags[perf.key] = (tuple(v.name for v, _ in chunk), None)
        for ride, name in zip(spec.rides, names, strict=True):
            task = Task(f'{chunk[0][0].name}..{chunk[-1][0].name}|{name}', ride_metrics_batch,
                        ([c for _, c in chunk], ride),
                        {'to_cutoff': spec.to_cutoff, 'engine': spec.engine})
            tasks.append(task)
            tags[task.key] = (tuple(v.name for v, _ in chunk), name)
    return tasks, tags


class _Rows:
    """Joins ride results with their variant's performance run and writes the rows."""

    def __init__(self, spec: StudySpec, table: ResultsTable,
                 tags: dict[str, tuple[str, str | None]]) -> None:
        self.values = {v.name: dict(v.values) for v in spec.variants}
        self.table = table
        self.tags = tags
        self.performance: dict[str, dict[str, Any]] = {}
        self.waiting: dict[str, list[tuple[str, dict[str, Any]]]] = defaultdict(list)

    def row(self, variant: str, ride: str, metrics: dict[str, Any],
            performance: dict[str, Any] | None) -> dict[str, Any]:
        perf = performance if performance is not None else dict.fromkeys(PERFORMANCE_KEYS)
        return {**metrics, **perf, 'variant': variant, 'ride': ride, **self.values[variant]}

    def __call__(self, task: Task, result: Any) -> None:
        variant, ride = self.tags[task.key]
        if isinstance(variant, tuple):  # a batch task: one result a variant
            for name, item in zip(variant, result, strict=True):
                if ride is None:
                    self.performance_row(name, item)
                else:
                    self.ride_row(name, ride, item)
        elif ride is None:
            self.performance_row(variant, result)
        else:
            self.ride_row(variant, ride, result)

    def performance_row(self, variant: str, result: Any) -> None:
        self.performance[variant] = dict(result)
        for name, metrics in self.waiting.pop(variant, []):
            self.table.add(self.row(variant, name, metrics, result))

    def ride_row(self, variant: str, ride: str, result: Any) -> None:
        if variant in self.performance:
            self.table.add(self.row(variant, ride, dict(result), self.performance[variant]))
        else:
            self.waiting[variant].append((ride, dict(result)))

    def flush(self) -> None:
        """Rows still waiting for their performance run (an interrupted study)."""
        for variant, waiting in self.waiting.items():
            for name, metrics in waiting:
                self.table.add(self.row(variant, name, metrics, None))
        self.waiting.clear()


def run_study(spec: StudySpec, out_dir: str | Path, *, scheduler: str | None = None,
              workers: int | None = None, progress: Any = None,
              stats: RunStats | None = None, batch: int = 0) -> list[dict[str, Any]]:
    """Run the study into out_dir (results.csv, results.parquet, run.json); returns the rows in
    variant, ride order. batch: variants per ride task (study_tasks)."""
    out = Path(out_dir)
    tasks, tags = study_tasks(spec, batch)
    order = [(v.name, r) for v in spec.variants for r in ride_names(spec.rides)]
    table = ResultsTable(out, spec.parameters,
                         {'spec': str(spec.path) if spec.path else None,
                          'layers': [str(p) for p in spec.layers]})
    rows = _Rows(spec, table, tags)
    stats = stats if stats is not None else RunStats()
    complete = False
    try:
        run_tasks(tasks, scheduler=scheduler, workers=workers, progress=progress,
                  on_result=rows, stats=stats)
        complete = True
    finally:
        rows.flush()
        table.close(order)
        write_run_json(out, stats, len(tasks), len(order), complete)
    rank = {key: i for i, key in enumerate(order)}
    return sorted(table.rows, key=lambda r: rank[(r['variant'], r['ride'])])


def write_run_json(out: Path, stats: RunStats, n_tasks: int, n_rows: int,
                   complete: bool) -> None:
    rate = stats.done / stats.wall_s if stats.wall_s > 0 else None
    (out / 'run.json').write_text(json.dumps({
        'complete': complete, 'tasks': n_tasks, 'rows': n_rows, 'tasks_done': stats.done,
        'workers': stats.workers, 'cluster_start_s': stats.cluster_start_s,
        'worker_warm_up_s': stats.warm_up_s, 'wall_s': stats.wall_s,
        'tasks_per_s': rate}, indent=2) + '\n')

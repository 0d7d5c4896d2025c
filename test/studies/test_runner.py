"""The Dask runner: results in task order from a LocalCluster and in-process, a task whose worker
dies is run again, DtwinError in a task is one line, warm-up measured per worker."""

import os
import sys
from pathlib import Path

import cloudpickle
import pytest

from dtwin_ros.errors import DtwinError
from dtwin_ros.studies.runner import RunStats, Task, run_tasks

cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers cannot import test files


def square(x: float) -> dict:
    return {'x': x, 'y': x * x, 'pid': os.getpid()}


def die_once(marker: str, x: float) -> dict:
    """Kills its own worker process on the first attempt (the marker file tells)."""
    path = Path(marker)
    if not path.exists():
        path.write_text('died once\n')
        os._exit(3)
    return {'x': x, 'pid': os.getpid()}


def bad_input(x: float) -> None:
    raise DtwinError(f'ride {x}: not found')


@pytest.mark.slow
def test_local_cluster_and_in_process_agree_in_task_order():
    tasks = [Task(f't{i}', square, (0.1 * i,)) for i in range(6)]
    seen = []
    stats = RunStats()
    here = run_tasks(tasks, workers=0)
    there = run_tasks(tasks, workers=2, stats=stats,
                      on_result=lambda task, result: seen.append(task.key))
    assert [r['y'] for r in here] == [r['y'] for r in there] == [(0.1 * i) ** 2 for i in range(6)]
    assert sorted(seen) == sorted(t.key for t in tasks)
    assert {r['pid'] for r in there} != {os.getpid()}  # ran in the workers
    assert stats.workers == 2 and stats.done == 6
    assert len(stats.warm_up_s) == 2 and all(s > 0 for s in stats.warm_up_s.values())


@pytest.mark.slow
def test_a_task_whose_worker_dies_is_retried_and_the_run_finishes(tmp_path):
    marker = tmp_path / 'died'
    tasks = [Task('dies', die_once, (str(marker), 1.0)), Task('fine', square, (2.0,))]
    results = run_tasks(tasks, workers=1)
    assert marker.exists()  # the first attempt killed its worker
    assert results[0]['x'] == 1.0 and results[1]['y'] == 4.0


def test_dtwin_error_in_a_task_is_one_line_naming_the_task():
    with pytest.raises(DtwinError, match=r'^bad\|ride: ride 1: not found$'):
        run_tasks([Task('bad|ride', bad_input, (1,))], workers=1)
    with pytest.raises(DtwinError, match='unique'):
        run_tasks([Task('a', square, (1,)), Task('a', square, (2,))], workers=0)

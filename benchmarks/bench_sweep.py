"""Variant-rides per second of a parameter sweep: one process, Dask with 1 and 2 workers, and the
fused batch entry (engines/fused_batch.py) with 1 and 2 threads; and the projected time of
10 000 variants x the 6 bundled trips.

A variant-ride is one fused run of trip 6 (the bag replayed open loop, 439 s at 1 kHz) on one
variant (sprocket ratio and pack capacity), recorded every 100 steps as a sweep's metrics need,
the variant's models built from its config inside the task (as a sweep task does). The Dask
runs go through the sweep's runner (dtwin_ros.studies.runner.run_tasks, an embedded
LocalCluster of single-threaded workers; its start-up and the workers' warm-up are printed apart
and not counted); without it (branch h/sweep not merged) a multiprocessing pool of 1 and 2
processes stands in and the output says so. The projection scales each rate by the trips'
simulated seconds. The machine is shared: rates are the best of --repeat.

Run: .venv/bin/python benchmarks/bench_sweep.py [--variants 8] [--repeat 2]
"""

from __future__ import annotations

import argparse
import multiprocessing
import time
from pathlib import Path

import numpy as np

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.engines.fused_batch import run_fused_batch
from dtwin_ros.engines.request import RunRequest
from dtwin_ros.params import build_models, load_config, rates
from dtwin_ros.replay.prepare import prepare_trip

ROOT = Path(__file__).resolve().parents[1]
TRIPS = sorted((ROOT / 'bags').glob('trip*.mcap'))
RIDE = ROOT / 'bags' / 'trip6_flat_rider_and_passenger.mcap'
RECORD_EVERY = 100
PROJECT_VARIANTS = 10_000
MEAN_TRIP_OVER_RIDE = [1.0]  # mean bundled trip length / the benchmark ride's (set in main)


def variant_overrides(k: int, n: int) -> dict:
    fraction = k / max(n - 1, 1)
    return {'*': {'sprocket_ratio': 3.5 + fraction},
            'battery': {'capacity_ah': 30.0 + 30.0 * fraction}}


def ride_variant(config, overrides, drive) -> float:
    """One variant-ride: build the variant's models, run the ride; battery energy in J."""
    dt_s, spr = rates(config)
    result = run_fused(build_models(config.with_overrides(overrides)), drive, dt_s, spr,
                       record_every=RECORD_EVERY)
    return result.energy_j['battery']


def _ride_star(args) -> float:
    return ride_variant(*args)


def serial(config, drive, n) -> tuple[float, float]:
    """(variant-rides per wall s, per CPU s of this process)."""
    start, cpu = time.perf_counter(), time.process_time()
    for k in range(n):
        ride_variant(config, variant_overrides(k, n), drive)
    return n / (time.perf_counter() - start), n / (time.process_time() - cpu)


def batch(config, drive, n, threads) -> tuple[float, float]:
    dt_s, spr = rates(config)
    start, cpu = time.perf_counter(), time.process_time()
    models = [build_models(config.with_overrides(variant_overrides(k, n))) for k in range(n)]
    run_fused_batch(models, RunRequest(None, drive, dt_s, spr, record_every=RECORD_EVERY),
                    threads=threads)
    return n / (time.perf_counter() - start), n / (time.process_time() - cpu)


def best(runs) -> tuple[float, str]:
    """Best wall rate, and a note with the best CPU rate and the core-hours it projects."""
    runs = list(runs)
    cpu_rate = max(r[1] for r in runs)
    core_h = PROJECT_VARIANTS * len(TRIPS) / cpu_rate / 3600 * MEAN_TRIP_OVER_RIDE[0]
    return max(r[0] for r in runs), f'(per CPU-s: {cpu_rate:.2f}, 10k x 6: {core_h:.2f} core-h)'


def dask_rates(config, drive, n, workers, repeat) -> tuple[str, float, str]:
    try:
        from dtwin_ros.studies.runner import RunStats, Task, run_tasks
    except ImportError:
        return pool_rates(config, drive, n, workers, repeat)
    tasks = [Task(f'v{k}', ride_variant, (config, variant_overrides(k % n, n), drive))
             for k in range(n * repeat)]
    stats = RunStats()
    run_tasks(tasks, workers=workers, stats=stats)
    warm = max(stats.warm_up_s.values(), default=float('nan'))
    return ('Dask LocalCluster', len(tasks) / stats.wall_s,
            f'(+ cluster start {stats.cluster_start_s:.1f} s, worker warm-up {warm:.1f} s)')


def batch_task(config, overrides_list, drive) -> list[float]:
    """A chunk of variant-rides through the batch entry in one task (one thread a worker)."""
    dt_s, spr = rates(config)
    models = [build_models(config.with_overrides(o)) for o in overrides_list]
    results = run_fused_batch(models, RunRequest(None, drive, dt_s, spr,
                                                 record_every=RECORD_EVERY), threads=1)
    return [r.energy_j['battery'] for r in results]


def dask_batch_rate(config, drive, n, workers, repeat) -> tuple[str, float, str]:
    """Batch tasks of n / workers variants. A worker's first batch task also builds numba's
    typed list of the parameter tuples (compiled in each process, 1-2 s): the rate counts
    the tasks done after each worker's first."""
    from dtwin_ros.studies.runner import RunStats, Task, run_tasks
    chunk = max(1, n // workers)
    tasks = [Task(f'b{i}', batch_task,
                  (config, [variant_overrides(k % n, n) for k in range(i, i + chunk)], drive))
             for i in range(0, n * (repeat + 1), chunk)]
    done_s: list[float] = []
    run_tasks(tasks, workers=workers, stats=RunStats(),
              on_result=lambda task, result: done_s.append(time.perf_counter()))
    later = len(done_s) - workers
    rate = later * chunk / (done_s[-1] - done_s[workers - 1]) if later > 0 else float('nan')
    return (f'Dask, batch tasks of {chunk}', rate,
            "(counted after each worker's first task)")


def pool_rates(config, drive, n, workers, repeat) -> tuple[str, float, str]:
    ctx = multiprocessing.get_context('fork')
    with ctx.Pool(workers) as pool:
        pool.map(_ride_star, [(config, variant_overrides(0, n), drive)] * workers)  # warm up
        best_rate = 0.0
        for _ in range(repeat):
            start = time.perf_counter()
            pool.map(_ride_star, [(config, variant_overrides(k, n), drive) for k in range(n)],
                     chunksize=1)
            best_rate = max(best_rate, n / (time.perf_counter() - start))
    return 'process pool', best_rate, '(no Dask runner: h/sweep not merged)'


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--variants', type=int, default=8)
    parser.add_argument('--repeat', type=int, default=2)
    args = parser.parse_args()
    trip = prepare_trip(RIDE, load_config())
    config, drive, n = trip.config, trip.drive, args.variants
    trip_s = [prepare_trip(p, load_config()).duration_s for p in TRIPS]
    MEAN_TRIP_OVER_RIDE[0] = float(np.mean(trip_s)) / trip.duration_s
    print(f'ride: {RIDE.name}, {trip.duration_s:g} s at 1 kHz; {n} variants '
          f'(sprocket_ratio 3.5-4.5, capacity_ah 30-60), record every {RECORD_EVERY} steps')
    ride_variant(config, variant_overrides(0, n), drive)  # compile / load the cache
    batch(config, drive, 2, 1)
    rows = [('one process, serial', *best(serial(config, drive, n) for _ in range(args.repeat)))]
    for threads in (1, 2):
        rows.append((f'batch entry, {threads} thread(s)',
                     *best(batch(config, drive, n, threads) for _ in range(args.repeat))))
    for workers in (1, 2):
        label, rate, note = dask_rates(config, drive, n, workers, args.repeat)
        rows.append((f'{label}, {workers} worker(s)', rate, note))
    if label.startswith('Dask'):
        label, rate, note = dask_batch_rate(config, drive, n, 2, args.repeat)
        rows.append((f'{label}, 2 worker(s)', rate, note))
    total_sim_s = PROJECT_VARIANTS * sum(trip_s)
    print(f'projection: {PROJECT_VARIANTS} variants x {len(trip_s)} trips = '
          f'{total_sim_s / 3600:,.0f} h simulated ({sum(trip_s):g} s a variant)')
    for label, rate, note in rows:
        sim_rate = rate * trip.duration_s  # simulated s per wall s
        hours = total_sim_s / sim_rate / 3600
        print(f'  {label:40s} {rate:6.2f} variant-rides/s  {sim_rate:6,.0f}x real time  '
              f'10k x 6 trips: {hours:5.2f} h {note}')
    print(f'  (steps/s of the serial run: {rows[0][1] * trip.duration_s * 1000:,.0f}; '
          f'{np.round(trip_s).astype(int).tolist()} s trips)')


if __name__ == '__main__':
    main()

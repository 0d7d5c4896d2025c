"""Benchmark the fused engine: a 10-minute synthetic ride at 1 kHz.

Prints steps/s, real-time factor and peak memory. Memory is measured with tracemalloc around the
run (numpy output arrays included), for 10- and 20-minute rides with decimated output, to show that
it does not grow with ride length beyond the output arrays.

Then the cost of the current loop's rate (controller.current_loop_hz, models/current_loop.py):
the same ride with the current loop and the exact motor step sub-stepped at each rate given.

Run: .venv/bin/python benchmarks/bench_fused.py [--minutes 10] [--repeat 3]
         [--current-loop-hz 10000,20000]
"""

from __future__ import annotations

import argparse
import resource
import time
import tracemalloc

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.params import build_models, load_config, rates
from dtwin_ros.synthetic.demo_ride import synthetic_ride


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=10.0)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--current-loop-hz', default='10000,20000',
                        help='comma-separated current-loop rates to time after the default')
    args = parser.parse_args()
    config = load_config()
    models = build_models(config)
    dt_s, spr = rates(config)

    start = time.perf_counter()
    run_fused(models, synthetic_ride(2.0), dt_s, spr)  # compile or load the numba cache
    print(f'warm-up (compile / cache load): {time.perf_counter() - start:.2f} s')

    duration_s = args.minutes * 60.0
    drive = synthetic_ride(duration_s)
    best = None
    best_cpu_s = float('inf')  # process CPU time: robust to other jobs sharing the cores
    for _ in range(args.repeat):
        cpu_s = time.process_time()
        result = run_fused(models, drive, dt_s, spr)
        best_cpu_s = min(best_cpu_s, time.process_time() - cpu_s)
        best = result if best is None or result.wall_s < best.wall_s else best
    print(f'fused, {args.minutes:g}-minute ride at 1 kHz, every step recorded:')
    print(f'  steps          {best.steps}')
    print(f'  wall time      {best.wall_s:.3f} s (best of {args.repeat})')
    print(f'  steps/s        {best.steps / best.wall_s:,.0f}')
    print(f'  real-time x    {best.realtime_factor:,.0f}')
    print(f'  CPU time       {best_cpu_s:.3f} s: {best.steps / best_cpu_s:,.0f} steps/s, '
          f'{duration_s / best_cpu_s:,.0f}x real time per core')
    print(f'  output arrays  {best.channels.nbytes / 1e6:.1f} MB')

    for minutes in (args.minutes, 2 * args.minutes):
        ride = synthetic_ride(minutes * 60.0)
        tracemalloc.start()
        result = run_fused(models, ride, dt_s, spr, record_every=1000)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        print(f'  {minutes:g}-minute ride, 1 Hz output: peak traced memory {peak / 1e3:.1f} kB '
              f'(outputs {result.channels.nbytes / 1e3:.1f} kB)')
    loop_rates = [float(x) for x in args.current_loop_hz.split(',') if x.strip()]
    if loop_rates:
        print('current loop and motor sub-stepped inside each 1 kHz step (CPU time, best of '
              f'{args.repeat}):')
        print(f'  {"current_loop_hz":>15s} {"steps/s":>12s} {"x real time":>12s}')
        print(f'  {1.0 / dt_s:15.0f} {best.steps / best_cpu_s:12,.0f} '
              f'{duration_s / best_cpu_s:12,.0f}')
    for loop_hz in loop_rates:
        fast = build_models(config.with_overrides({'controller': {'current_loop_hz': loop_hz}}))
        run_fused(fast, synthetic_ride(2.0), dt_s, spr)  # compile: an int field changed value
        cpu_best = float('inf')
        for _ in range(args.repeat):
            cpu_s = time.process_time()
            result = run_fused(fast, drive, dt_s, spr)
            cpu_best = min(cpu_best, time.process_time() - cpu_s)
        print(f'  {loop_hz:15.0f} {result.steps / cpu_best:12,.0f} '
              f'{duration_s / cpu_best:12,.0f}')
    print(f'  process max RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3:.0f} MB')


if __name__ == '__main__':
    main()

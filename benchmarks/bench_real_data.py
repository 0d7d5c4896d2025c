"""Benchmark the real-data tools, one section each (all by default):
- `hppc`: fit time per SoC step on the real Nissan Leaf cell, per temperature
  (benchmarks/bench_hppc_real.py);
- `component`: `dtwin component battery` on a 1 h drive cycle (10 Hz current/voltage log of the
  default pack, uneven stamps; target under 30 s end to end on this machine), the fused loop's
  steps/s, the node graph's steps/s (--engine composed, on a short slice) and peak memory;
- `route`: `dtwin route` wall time per ride hour on the real e-bike and e-scooter rides
  (benchmarks/bench_route.py).

Run: .venv/bin/python benchmarks/bench_real_data.py [--section hppc|component|route]...
     [--minutes 60] [--composed-seconds 10] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dtwin_ros.models.battery_alone import run_on_current
from dtwin_ros.params import build_models, load_config, rates

DTWIN = Path(sys.executable).with_name('dtwin')


def drive_cycle_log(path: Path, minutes: float) -> int:
    """A drive-cycle-like pack log: 10 Hz with jitter, 1 min rest, then bursts of discharge
    (up to 80 A) and regen (-30 A); voltage = the twin's battery + 5 mV noise."""
    rng = np.random.default_rng(7)
    n = int(minutes * 600)
    time_s = np.cumsum(rng.uniform(0.05, 0.15, n))
    time_s -= time_s[0]
    phase = np.sin(time_s / 23.0) + 0.6 * np.sin(time_s / 5.3)
    current_a = np.clip(25.0 + 35.0 * phase + 8.0 * rng.standard_normal(n), -30.0, 80.0)
    current_a[time_s < 60.0] = 0.0
    config = load_config()
    dt_s, _ = rates(config)
    run = run_on_current(build_models(config).battery, time_s, current_a, 0.9, dt_s=dt_s)
    voltage_v = run.voltage_v + 0.005 * rng.standard_normal(n)
    np.savetxt(path, np.column_stack([time_s, current_a, voltage_v]), delimiter=',',
               header='time_s,current_a,voltage_v', comments='', fmt='%.4f')
    return run.steps


def component(args: argparse.Namespace) -> None:
    config = load_config()
    params = build_models(config).battery
    dt_s, _ = rates(config)
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / 'drive_cycle.csv'
        steps = drive_cycle_log(csv, args.minutes)  # also compiles / loads the numba cache
        size_mb = csv.stat().st_size / 1e6
        print(f'component battery, {args.minutes:g}-minute drive cycle log ({size_mb:.1f} MB CSV, '
              f'10 Hz), {steps:,} steps at {dt_s * 1e3:g} ms:')
        data = np.loadtxt(csv, delimiter=',', skiprows=1)
        best = float('inf')
        for _ in range(args.repeat):
            start = time.perf_counter()
            run_on_current(params, data[:, 0], data[:, 1], 0.9, dt_s=dt_s)
            best = min(best, time.perf_counter() - start)
        print(f'  fused loop     {best:.3f} s (best of {args.repeat}), {steps / best:,.0f} '
              f'steps/s, {steps * dt_s / best:,.0f}x real time')
        tracemalloc.start()
        run_on_current(params, data[:, 0], data[:, 1], 0.9, dt_s=dt_s)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        print(f'  fused loop peak traced memory {peak / 1e6:.2f} MB (O(samples), not O(steps))')
        env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
        start = time.perf_counter()
        subprocess.run([str(DTWIN), 'component', 'battery', str(csv), '--json', '--out',
                        str(Path(tmp) / 'out')], check=True, env=env, capture_output=True)
        wall = time.perf_counter() - start
        rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1e3
        verdict = 'under' if wall < 30.0 else 'OVER'
        print(f'  dtwin component battery --json --out (end to end, a new process): {wall:.2f} s '
              f'({verdict} the 30 s target), max RSS {rss:.0f} MB')
        short = Path(tmp) / 'short.csv'
        keep = data[:, 0] <= args.composed_seconds
        np.savetxt(short, data[keep], delimiter=',', header='time_s,current_a,voltage_v',
                   comments='', fmt='%.4f')
        start = time.perf_counter()
        subprocess.run([str(DTWIN), 'component', 'battery', str(short), '--json', '--engine',
                        'composed', '--initial-soc', '0.9'], check=True, env=env,
                       capture_output=True)
        wall = time.perf_counter() - start
        n_short = int(data[keep][-1, 0] / dt_s)
        print(f'  --engine composed on {args.composed_seconds:g} s ({n_short:,} steps): {wall:.2f} '
              f's end to end, {n_short / wall:,.0f} steps/s incl. start-up')


def script(name: str) -> Callable[[argparse.Namespace], None]:
    """A section that is its own script beside this one, run in a fresh process."""
    def run(args: argparse.Namespace) -> None:
        print(f'== {name}', flush=True)
        subprocess.run([sys.executable, str(Path(__file__).with_name(name))], check=True)
    return run


SECTIONS = {'hppc': script('bench_hppc_real.py'), 'component': component,
            'route': script('bench_route.py')}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--section', choices=tuple(SECTIONS), action='append')
    parser.add_argument('--minutes', type=float, default=60.0)
    parser.add_argument('--composed-seconds', type=float, default=10.0)
    parser.add_argument('--repeat', type=int, default=3)
    args = parser.parse_args()
    for name in args.section or SECTIONS:
        SECTIONS[name](args)


if __name__ == '__main__':
    main()

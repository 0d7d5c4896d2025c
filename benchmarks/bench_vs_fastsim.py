"""The quasistatic engine beside NREL FASTSim on the same UDDS, and design-study throughput.

1. One UDDS (1369 s): FASTSim 3's `SimDrive.walk()` on its bundled UDDS with one of its bundled
   vehicles (--vehicle; its cost hardly depends on the vehicle), timed around walk() alone, with
   its default history (save_interval 1) and without it (None); the quasistatic engine on
   cycles/udds.csv (the same trace, cycles/README.md) by its own wall_s; the fused engine once,
   for scale. Best of --repeat each. Target: quasistatic <= 1/10 of FASTSim.
2. Sweeps through Dask as `dtwin sweep` runs them (studies/sweep.py run_study, an embedded
   LocalCluster of 1 and 2 single-threaded workers, and in this process, whose CPU time gives
   the rate an idle core would; cluster start and warm-up not counted): N
   variants of battery.capacity_ah on WMTC part 1, with and without the range to the cut-off,
   on the quasistatic engine; variant-rides/s (rows, each with its variant's full-throttle run)
   and the time 10 000 variants would take. Target: 10 000 variants to the cut-off < 10 min.
The machine is shared: the load average is printed beside the figures.

FASTSim is an optional benchmark dependency, not a requirement of dtwin_ros:
  .venv/bin/python -m pip install fastsim==3.1.0
Run: .venv/bin/python benchmarks/bench_vs_fastsim.py [--variants 200] [--repeat 20] [--no-sweep]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import yaml

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.engines.quasistatic import compile_quasistatic, run_quasistatic
from dtwin_ros.io.cycle import cycle_drive, read_cycle
from dtwin_ros.params import build_models, load_config, rates
from dtwin_ros.studies.runner import RunStats
from dtwin_ros.studies.spec import load_spec
from dtwin_ros.studies.sweep import run_study

ROOT = Path(__file__).resolve().parents[1]
UDDS = ROOT / 'cycles' / 'udds.csv'
WMTC1 = ROOT / 'cycles' / 'wmtc_part1.csv'
PROJECT_VARIANTS = 10_000


def load() -> str:
    return ', '.join(f'{x:.2f}' for x in os.getloadavg())


def time_fastsim(vehicle: str, repeat: int) -> dict[str, float] | None:
    """Best walk() seconds with the default history and without; None without FASTSim."""
    try:
        import fastsim
    except ImportError:
        print('FASTSim is not installed: `.venv/bin/python -m pip install fastsim==3.1.0` '
              '(an optional benchmark dependency); skipping its timing', file=sys.stderr)
        return None
    warnings.filterwarnings('ignore', category=DeprecationWarning)
    cyc = fastsim.Cycle.from_resource('udds.csv')
    out = {}
    for label, interval in (('history', 1), ('no history', None)):
        veh = fastsim.Vehicle.from_resource(vehicle)
        veh.set_save_interval(interval)
        best = float('inf')
        for _ in range(repeat):
            sd = fastsim.SimDrive(veh, cyc)
            start = time.perf_counter()
            sd.walk()
            best = min(best, time.perf_counter() - start)
        out[label] = best
    return out


def time_engines(repeat: int) -> dict[str, float]:
    config = load_config()
    models = build_models(config)
    dt_s, spr = rates(config)
    drive, _ = cycle_drive(*read_cycle(UDDS), dt_s * spr, 0.8, 'udds')
    compile_quasistatic(models)
    best = min(run_quasistatic(models, drive, dt_s * spr).wall_s for _ in range(repeat))
    run_fused(models, drive, dt_s, spr, duration_s=dt_s * spr, record_every=spr)  # compile
    fused = run_fused(models, drive, dt_s, spr, record_every=spr).wall_s
    return {'quasistatic': best, 'fused': fused, 'steps': drive.rider_steps}


def sweep_rate(variants: int, workers: int, to_cutoff: bool, batch: int) -> tuple[float, float]:
    """(rows per wall second, rows per CPU second of this process) of a quasistatic sweep on
    WMTC part 1 (the CPU rate means something with workers 0 only: the rows run here)."""
    with tempfile.TemporaryDirectory() as tmp:
        spec_path = Path(tmp) / 'pack.yaml'
        spec_path.write_text(yaml.safe_dump({
            'rides': [str(WMTC1)], 'engine': 'quasistatic', 'to_cutoff': to_cutoff,
            'vary': {'battery.capacity_ah': {'from': 30.0, 'to': 60.0, 'steps': variants}}}))
        stats = RunStats()
        cpu_s = time.process_time()
        rows = run_study(load_spec(spec_path), Path(tmp) / 'out', workers=workers, stats=stats,
                         batch=batch)
        cpu_s = time.process_time() - cpu_s
        assert len(rows) == variants
        return variants / stats.wall_s, variants / cpu_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--vehicle', default='2022_Renault_Zoe_ZE50_R135.yaml',
                        help="a FASTSim vehicle resource (fastsim.Vehicle.list_resources())")
    parser.add_argument('--repeat', type=int, default=20)
    parser.add_argument('--variants', type=int, default=200)
    parser.add_argument('--batch', type=int, default=25,
                        help='variants per Dask task (dtwin sweep --batch)')
    parser.add_argument('--no-sweep', action='store_true')
    args = parser.parse_args()
    print(f'load average (1, 5, 15 min) before: {load()}  (2 cores, shared)')
    engines = time_engines(args.repeat)
    fastsim_s = time_fastsim(args.vehicle, args.repeat)
    print(f'UDDS, {engines["steps"]} s: quasistatic {1000 * engines["quasistatic"]:.2f} ms '
          f'(wall_s, best of {args.repeat}); fused 1 kHz {engines["fused"]:.3f} s')
    if fastsim_s is not None:
        for label, seconds in fastsim_s.items():
            print(f'  FASTSim 3.1 SimDrive.walk() {args.vehicle} ({label}): '
                  f'{1000 * seconds:.2f} ms -> quasistatic takes '
                  f'{engines["quasistatic"] / seconds:.3f} of it '
                  f'({seconds / engines["quasistatic"]:.0f}x faster)')
    print(f'load average after the UDDS timings: {load()}')
    if args.no_sweep:
        return
    for to_cutoff in (False, True):
        for workers in (0, 1, 2):
            rate, cpu_rate = sweep_rate(args.variants, workers, to_cutoff, args.batch)
            extra = (f'; {cpu_rate:.1f} per CPU s of this process, 2 cores -> '
                     f'{PROJECT_VARIANTS / (2 * cpu_rate) / 60:.1f} min' if workers == 0 else '')
            print(f'sweep WMTC part 1, {args.variants} variants, '
                  f'{"to the cut-off" if to_cutoff else "one ride"}, {workers} worker(s), '
                  f'batch {args.batch}: {rate:.1f} variant-rides/s -> {PROJECT_VARIANTS} '
                  f'variants in {PROJECT_VARIANTS / rate / 60:.1f} min{extra}  (load {load()})',
                  flush=True)


if __name__ == '__main__':
    main()

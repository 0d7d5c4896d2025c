"""Benchmark the real-data tools, one section each (all by default):
- `hppc`: fit time per SoC step on the real Nissan Leaf cell, per temperature
  (benchmarks/bench_hppc_real.py);
- `component`: `dtwin component battery` on a 1 h drive cycle (10 Hz current/voltage log of the
  default pack, uneven stamps; target under 30 s end to end on this machine), the fused loop's
  steps/s, the node graph's steps/s (--engine composed, on a short slice) and peak memory;
- `route`: `dtwin route` wall time per ride hour on the real e-bike and e-scooter rides
  (benchmarks/bench_route.py);
- `ride`: `dtwin import`, `dtwin characterise ride` and `dtwin replay --engine fused` of a
  40-minute ride log (target: < 30 s in all). The log is the real WheelLog ride
  (data/real/euc_wheellog, 334 s) concatenated end to end until --ride-minutes: real samples,
  repeated, with a speed step at each join; the CSV says so in a '#' line. The vehicle is the
  README's KS-16S-like unicycle from `dtwin vehicle new` (not timed), replayed with the
  fitted fragment layered over it (fitted and scored on the same ride: a timing, not a
  validation). The bag is a rosbag2
  directory and the replay runs with --no-outputs; the cost of outputs.mcap is measured
  per record and printed beside.

Run: .venv/bin/python benchmarks/bench_real_data.py [--section hppc|component|route|ride]...
     [--minutes 60] [--composed-seconds 10] [--repeat 3] [--ride-minutes 40]
"""

from __future__ import annotations

import argparse
import json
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


EUC_LOG = Path(__file__).resolve().parents[1] / 'data/real/euc_wheellog/2020_05_16_08_02_06.csv'
EUC_VEHICLE = ['--kind', 'unicycle', '--pack-series', '16', '--pack-parallel', '4', '--cell',
               'panasonic_18650pf', '--capacity-ah', '14', '--wheel-diameter-in', '16',
               '--motor-peak-power-w', '2000', '--top-speed-kmh', '35', '--mass-kg', '95']


def long_ride_csv(path: Path, minutes: float) -> tuple[int, int]:
    """The real WheelLog ride repeated end to end to `minutes` (module doc); (rows, laps)."""
    lines = EUC_LOG.read_text().splitlines()
    header, rows = lines[0], [r.split(',') for r in lines[1:]]
    stamps = np.array([f'{r[0]}T{r[1]}' for r in rows], dtype='datetime64[ms]')
    lap_ms = int((stamps[-1] - stamps[0]).astype(np.int64)) + 200
    trip_m = float(rows[-1][7]) - float(rows[0][7])
    out, laps = [], 0
    while len(out) * 0.2 < minutes * 60.0:  # ~5 Hz
        for k, cells in enumerate(rows):
            stamp = stamps[k] + np.timedelta64(laps * lap_ms, 'ms')
            date, time_of_day = str(stamp).split('T')
            cells = [date, time_of_day, *cells[2:]]
            cells[7] = f'{float(cells[7]) + laps * trip_m:.0f}'
            cells[8] = f'{float(cells[8]) + laps * trip_m:.0f}'
            out.append(','.join(cells))
        laps += 1
    keep = int(round(minutes * 60.0 / 0.2))
    out = out[:keep]
    path.write_text(f'# SYNTHETIC CONCATENATION: {EUC_LOG.name} (real samples) repeated '
                    f'{laps} times end to end, cut at {minutes:g} min; speed steps at the '
                    f'joins\n{header}\n' + '\n'.join(out) + '\n')
    return len(out), laps


def ride(args: argparse.Namespace) -> None:
    from dtwin_ros.cli.main import main as dtwin
    print(f'== ride: import, fit and replay of a {args.ride_minutes:g}-minute ride', flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        csv = work / 'euc_long.csv'
        rows, laps = long_ride_csv(csv, args.ride_minutes)
        print(f'  log: {rows:,} rows ({laps} laps of the real 334 s WheelLog ride, '
              f'{csv.stat().st_size / 1e6:.1f} MB)')
        with open(os.devnull, 'w') as null:
            saved, sys.stdout = sys.stdout, null
            try:
                assert dtwin(['vehicle', 'new', str(work / 'euc.yaml'), *EUC_VEHICLE]) == 0
                timings = {}
                bag = work / 'ride_bag'  # a rosbag2 directory: no single-file zstd-19 repack
                for name, argv in (
                        ('import', ['import', str(csv), '--out', str(bag)]),
                        ('fit', ['characterise', 'ride', str(csv), '--config',
                                 str(work / 'euc.yaml'), '--out', str(work / 'fit')]),
                        ('replay', ['replay', str(bag), '--engine', 'fused', '--no-outputs',
                                    '--config', str(work / 'euc.yaml'), '--config',
                                    str(work / 'fit' / 'vehicle.yaml'), '--out',
                                    str(work / 'replay')])):
                    start = time.perf_counter()
                    code = dtwin(argv)
                    timings[name] = time.perf_counter() - start
                    if code != 0:
                        raise SystemExit(f'dtwin {" ".join(argv[:2])} failed ({code})')
            finally:
                sys.stdout = saved
        report = json.loads((work / 'replay' / 'report.json').read_text())
        sim = report['sim']
        for name, wall_s in timings.items():
            print(f'  {name:7s} {wall_s:6.2f} s')
        total = sum(timings.values())
        print(f'  total   {total:6.2f} s (target < 30 s: {"met" if total < 30 else "MISSED"})')
        print(f'  replay: {sim["steps"]:,} fused steps in {sim["wall_s"]:.2f} s '
              f'({sim["realtime_factor"]:,.0f}x real time; compile/cache load '
              f'{sim["compile_s"]:.2f} s); battery power r {report["battery_power"]["r"]:.3f}, '
              f'energy error {report["energy"]["error_pct"]:+.1f} %')
        records = 5000
        from dtwin_ros.io.outputs import OutputsWriter
        with OutputsWriter(work / 'probe.mcap') as writer:
            start = time.perf_counter()
            for k in range(records):
                writer.write_step(0.01 * k, 65.0, 5.0, 0.9, 50.0, 1.0, 2.0, 0.0, 3.0, 5.0, 1.0)
            per_record_s = (time.perf_counter() - start) / records
        n_records = sim['steps'] // 10
        print(f'  not timed: outputs.mcap (--no-outputs): {per_record_s * 1e3:.2f} ms per record '
              f'(3 messages) here, so ~{n_records * per_record_s:.0f} s more for this ride\'s '
              f'{n_records:,} records; a single-file .mcap import adds its zstd-19 repack')
        peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(f'  peak resident memory of this process: {peak_mb:.0f} MB')


def script(name: str) -> Callable[[argparse.Namespace], None]:
    """A section that is its own script beside this one, run in a fresh process."""
    def run(args: argparse.Namespace) -> None:
        print(f'== {name}', flush=True)
        subprocess.run([sys.executable, str(Path(__file__).with_name(name))], check=True)
    return run


SECTIONS = {'hppc': script('bench_hppc_real.py'), 'component': component,
            'route': script('bench_route.py'), 'ride': ride}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--section', choices=tuple(SECTIONS), action='append')
    parser.add_argument('--minutes', type=float, default=60.0)
    parser.add_argument('--composed-seconds', type=float, default=10.0)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--ride-minutes', type=float, default=40.0)
    args = parser.parse_args()
    for name in args.section or SECTIONS:
        SECTIONS[name](args)


if __name__ == '__main__':
    main()

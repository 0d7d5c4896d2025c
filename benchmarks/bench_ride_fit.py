"""Benchmark `dtwin vehicle new` and `dtwin characterise ride` on a 40-minute ride.

The ride: a unicycle twin from a spec sheet rides WMTC part 1 at 55 % speed over and over (the
fused engine, its rider model following the trace), logged at 5 Hz as a WheelLog CSV with noise
on speed, voltage and current. Prints the wall time of each command (the fit trains on the first
half and scores the second, the whole twin included) and the fit's held-out figures.

Run: .venv/bin/python benchmarks/bench_ride_fit.py [--minutes 40]
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.io.cycle import cycle_drive, read_cycle
from dtwin_ros.params import build_models, load_config, rates

DTWIN = Path(sys.executable).with_name('dtwin')
REPO = Path(__file__).resolve().parents[1]
SPEC = ['--kind', 'unicycle', '--pack-series', '16', '--pack-parallel', '4', '--cell',
        'panasonic_18650pf', '--capacity-ah', '14', '--wheel-diameter-in', '16',
        '--motor-peak-power-w', '2000', '--top-speed-kmh', '35', '--mass-kg', '95']


def wheellog_ride(config_path: Path, out: Path, minutes: float) -> int:
    config = load_config(config_path)
    dt_s, spr = rates(config)
    t, v, _ = read_cycle(REPO / 'test' / 'data' / 'wmtc_part1.csv')
    laps = int(np.ceil(minutes * 60.0 / t[-1]))
    time_s = np.concatenate([t + k * (t[-1] + 1.0) for k in range(laps)])
    speed = np.tile(0.55 * v, laps)
    drive, _ = cycle_drive(time_s, speed, np.zeros_like(speed), dt_s * spr, 0.95, 'bench')
    r = run_fused(build_models(config), drive, dt_s, spr, record_every=int(round(0.2 / dt_s)))
    rng = np.random.default_rng(11)
    n = r['time_s'].size
    start = dt.datetime(2024, 5, 1, 8, 0, 0)
    lines = ['date,time,speed,voltage,current,power,battery_level,distance']
    kmh = r['vehicle_speed_mps'] * 3.6 + rng.normal(0, 0.2, n)
    volts = r['battery_voltage_v'] + rng.normal(0, 0.02, n)
    amps = r['battery_current_a'] + rng.normal(0, 0.05, n)
    for k in range(n):
        stamp = start + dt.timedelta(seconds=float(r['time_s'][k]))
        lines.append(f'{stamp:%Y-%m-%d},{stamp:%H:%M:%S.%f}'[:-3] + f',{kmh[k]:.2f},'
                     f'{volts[k]:.2f},{amps[k]:.2f},{volts[k] * amps[k]:.2f},90,'
                     f'{r["distance_m"][k]:.0f}')
    out.write_text('\n'.join(lines) + '\n')
    return n


def timed(args: list[str]) -> tuple[float, str]:
    start = time.perf_counter()
    done = subprocess.run([str(DTWIN), *args], capture_output=True, text=True, check=True)
    return time.perf_counter() - start, done.stdout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=40.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(tmp_dir)
        vehicle = tmp / 'euc.yaml'
        t_new, _ = timed(['vehicle', 'new', str(vehicle), *SPEC])
        log = tmp / 'ride.csv'
        rows = wheellog_ride(vehicle, log, args.minutes)
        half = args.minutes * 30.0
        t_fit, _ = timed(['characterise', 'ride', str(log), '--config', str(vehicle), '--out',
                          str(tmp / 'fit'), '--train-s', f'0:{half:g}'])
        fit = json.loads((tmp / 'fit' / 'fit.json').read_text())
    print(f'ride: {args.minutes:g} min, {rows} rows at 5 Hz')
    print(f'vehicle new:        {t_new:6.1f} s')
    print(f'characterise ride:  {t_fit:6.1f} s (fit on the first half, both halves scored, '
          'the whole twin on the second)')
    held = fit['held_out']
    for name in ('physics', 'twin', 'baseline'):
        s = held[name]
        print(f'  {name:8s} power r {s["battery_power"]["r"]:.3f}, energy error '
              f'{s["energy"]["error_pct"]:+.1f} %, voltage RMSE '
              f'{s["terminal_voltage"]["rmse"]:.3f} V')


if __name__ == '__main__':
    main()

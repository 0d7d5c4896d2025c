"""Benchmark `dtwin route`: wall time per ride hour, by stage, on the real rides.

Rides: DualEMobilityData (Dublin City University, MIT licence; data/real/dualemobility):
the 18 e-bike trips (1 Hz) and the 30 e-scooter trips (~0.5 Hz), plus one synthetic 1-hour
ride at 1 Hz. Stages: read (CSV parse), preprocess (GPS faults, Table 2, grade), engine (the
fused twin at 1 kHz with the rider model), report (report.html, route.csv). Prints seconds per
ride hour for each stage and in total, and the peak memory of the process.

Run: .venv/bin/python benchmarks/bench_route.py [--data DIR] [--repeat 1]
"""

from __future__ import annotations

import argparse
import math
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from dtwin_ros.io.route_input import parse_map, read_route
from dtwin_ros.params import build_models, load_config, rates
from dtwin_ros.replay.reports.route_html import profile_csv, render_route_html
from dtwin_ros.replay.route import predict_route, profile_route

REPO = Path(__file__).resolve().parents[1]
STAGES = ('read', 'preprocess', 'engine', 'report')


def synthetic_hour(path: Path) -> Path:
    """A 1-hour 1 Hz ride: a 2 km loop at 20-45 km/h, rolling hills, 3 m GPS noise."""
    rng = np.random.default_rng(7)
    t = np.arange(3601.0)
    speed_kmh = 32.0 + 12.0 * np.sin(2 * np.pi * t / 240.0)
    s = np.cumsum(speed_kmh / 3.6)
    angle = 2 * np.pi * s / 2000.0
    radius_m = 2000.0 / (2 * np.pi)
    lat = 53.38 + (radius_m * np.sin(angle) + rng.normal(0, 3, t.size)) / 111_195.0
    lon = -6.25 + (radius_m * np.cos(angle) + rng.normal(0, 3, t.size)) / (
        111_195.0 * math.cos(math.radians(53.38)))
    alt = 50.0 + 8.0 * np.sin(angle * 3)
    rows = ['time,lat_deg,lon_deg,alt_m,speed_kmh'] + [
        f'{a:.0f},{b:.8f},{c:.8f},{d:.2f},{e:.3f}'
        for a, b, c, d, e in zip(t, lat, lon, alt, speed_kmh, strict=True)]
    path.write_text('\n'.join(rows) + '\n')
    return path


def time_ride(path: Path, column_map: dict[str, str], models, config, dt_s, spr,
              out: Path) -> tuple[float, dict[str, float]]:
    walls = {}
    start = time.perf_counter()
    fixes = read_route(path, column_map)
    walls['read'] = time.perf_counter() - start
    start = time.perf_counter()
    profile = profile_route(fixes)
    walls['preprocess'] = time.perf_counter() - start
    start = time.perf_counter()
    soc0 = config.node('battery')['initial_soc']
    result = predict_route(models, profile, dt_s, spr, soc0, path.stem)
    walls['engine'] = time.perf_counter() - start
    start = time.perf_counter()
    report = {'trip': path.stem, 'source': str(path), 'speed_source': profile.speed_source,
              'wind': 'n/a', 'notes': []}
    (out / 'report.html').write_text(render_route_html(report, profile, result))
    (out / 'route.csv').write_text(profile_csv(profile, result))
    walls['report'] = time.perf_counter() - start
    return float(profile.time_s[-1]), walls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--data', type=Path, default=REPO / 'data' / 'real' / 'dualemobility',
                        help='the DualEMobilityData folder (default: the copy in data/real)')
    parser.add_argument('--repeat', type=int, default=1)
    args = parser.parse_args()
    real = args.data
    config = load_config()
    models = build_models(config)
    dt_s, spr = rates(config)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        start = time.perf_counter()
        time_ride(real / 'e-bike' / 'trip_3.csv', {}, models, config, dt_s, spr, out)
        print(f'warm-up (compile / cache load, shortest ride): {time.perf_counter() - start:.2f} s')
        sets = {
            'e-bike (18 trips, 1 Hz)': (sorted((real / 'e-bike').glob('trip_*.csv')),
                                        parse_map(['Wind speed=wind_speed_kmh'])),
            'e-scooter (30 trips, ~0.5 Hz)': (sorted((real / 'e-scooter').glob('trip_*.csv')),
                                              parse_map(['Wind_speed=wind_speed_mps'])),
            'synthetic 1 h ride (1 Hz)': ([synthetic_hour(out / 'hour.csv')], {}),
        }
        print(f'{"rides":32s} {"ride h":>7s} ' + ' '.join(f'{s:>10s}' for s in STAGES)
              + f' {"total":>8s}   (wall s per ride hour; best of {args.repeat})')
        for label, (paths, column_map) in sets.items():
            best: dict[str, float] | None = None
            ride_s = 0.0
            for _ in range(args.repeat):
                walls = dict.fromkeys(STAGES, 0.0)
                ride_s = 0.0
                for path in paths:
                    seconds, w = time_ride(path, column_map, models, config, dt_s, spr, out)
                    ride_s += seconds
                    for k in STAGES:
                        walls[k] += w[k]
                if best is None or sum(walls.values()) < sum(best.values()):
                    best = walls
            hours = ride_s / 3600.0
            per_h = {k: v / hours for k, v in best.items()}
            print(f'{label:32s} {hours:7.2f} ' + ' '.join(f'{per_h[s]:10.2f}' for s in STAGES)
                  + f' {sum(per_h.values()):8.2f}')
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f'process max RSS {peak_mb:.0f} MB')


if __name__ == '__main__':
    main()

"""Steps/s and real-time factor of the fused, composed and distributed engines on the same ride,
and the real-time mode's deadline overruns.

    .venv/bin/python benchmarks/bench_engines.py [--duration-s 60] [--skip-distributed]
"""

from __future__ import annotations

import argparse
import os

from dtwin_ros.rosenv import apply_ros_env_defaults


def main() -> None:
    apply_ros_env_defaults()
    os.environ.setdefault('ROS_DOMAIN_ID', '97')
    p = argparse.ArgumentParser()
    p.add_argument('--duration-s', type=float, default=60.0)
    p.add_argument('--realtime-s', type=float, default=60.0)
    p.add_argument('--skip-distributed', action='store_true')
    args = p.parse_args()
    from dtwin_ros.engines.composed import run_composed
    from dtwin_ros.engines.distributed import run_distributed
    from dtwin_ros.engines.fused import run_fused
    from dtwin_ros.params import build_models, load_config, rates
    from dtwin_ros.trips.synthetic import synthetic_ride

    config = load_config()
    dt_s, spr = rates(config)
    drive = synthetic_ride(args.duration_s)
    models = build_models(config)
    run_fused(models, synthetic_ride(2), dt_s, spr)  # compile / load the numba cache
    runs = [('fused', lambda: run_fused(models, drive, dt_s, spr)),
            ('composed', lambda: run_composed(config, drive, dt_s, spr))]
    if not args.skip_distributed:
        runs.append(('distributed', lambda: run_distributed(config, drive, dt_s, spr)))
    print(f'{"engine":12s} {"steps":>8s} {"wall s":>8s} {"steps/s":>10s} {"x real time":>11s}')
    for name, run in runs:
        r = run()
        print(f'{name:12s} {r.steps:8d} {r.wall_s:8.2f} {r.steps / r.wall_s:10.0f} '
              f'{r.realtime_factor:11.1f}')
    rt = run_composed(config, synthetic_ride(args.realtime_s), dt_s, spr, realtime=True)
    print(f'real time (composed, {args.realtime_s:g} s at {1 / dt_s:g} Hz):')
    for node, counts in rt.nodes.items():
        if 'overruns' in counts and counts['steps']:
            pct = 100.0 * counts['overruns'] / counts['steps']
            print(f'  {node:12s} steps {counts["steps"]:7d} overruns {counts["overruns"]:6d} '
                  f'({pct:.2f} %)')


if __name__ == '__main__':
    main()

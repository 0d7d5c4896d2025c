"""Steps/s and real-time factor of the fused, composed and distributed engines on the same ride,
and the real-time mode's deadline overruns (a step that starts more than one period after its
release, nodes/twin/realtime.py).

    .venv/bin/python benchmarks/bench_engines.py [--duration-s 60] [--realtime-s 60]
        [--skip-distributed] [--realtime-engines composed,distributed] [--floor-s 60]
        [--profile]

Where the composed engine's time goes (cProfile, 20 s ride, --profile):
- 25 % in rclpy's EventsExecutor loop itself (C++: waking, taking ~9 messages per step, dispatch).
- 15 % publishing 8 messages per step: publish_raw 0.5 s, plus 0.3 s of rclpy's Python wrapper
  (isinstance checks, enum look-ups, iscoroutine per callback: ~0.4 s of pure overhead).
- ~30 % node step logic (controller 1.1 s cumulative, motor 0.66, battery 0.43, incl. publishing);
  the numba kernels proper are only ~0.15 s (call overhead dominates).
- ~15 % the recorder (5 subscriptions per step, energy bookkeeping in step order).
- ~10 % the CDR codec (struct pack/unpack, stamps); next win: in-process hand-over in lockstep.

Where the real-time mode's time goes (py-spy, composed, 1 kHz): the main thread is busy ~34 % of
the wall time (0.2 ms per step at the median, mostly the controller's step, then the motor's and
the battery's; the executor ~2 %). Its overruns come from stalls of the whole machine: the bare
sleep loop (--floor-s) shows the floor, 0.3-0.6 % of 1 ms steps late on this 2-core VM. Before
the ticker waited in spin_once, a 1 kHz rclpy timer on its own phase made 1-20 % of steps late.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import time

import numpy as np

from dtwin_ros.rosenv import apply_ros_env_defaults


def main() -> None:
    apply_ros_env_defaults()
    from dtwin_ros.engines.domains import isolated_domain
    with isolated_domain() as domain_id:  # a private ROS domain (engines/domains.py)
        os.environ['ROS_DOMAIN_ID'] = str(domain_id)
        print(f'ROS domain {domain_id}')
        bench()


def bench() -> None:
    p = argparse.ArgumentParser()
    p.add_argument('--duration-s', type=float, default=60.0)
    p.add_argument('--realtime-s', type=float, default=60.0)
    p.add_argument('--skip-distributed', action='store_true')
    p.add_argument('--realtime-engines', default='composed',
                   help='comma-separated: composed, distributed')
    p.add_argument('--floor-s', type=float, default=0.0,
                   help='also time a bare sleep loop this long: the machine\'s own jitter')
    p.add_argument('--profile', action='store_true', help='cProfile a composed run instead')
    args = p.parse_args()
    from dtwin_ros.engines.composed import run_composed
    from dtwin_ros.engines.distributed import run_distributed
    from dtwin_ros.engines.request import RunRequest, engine
    from dtwin_ros.params import build_models, load_config, rates
    from dtwin_ros.synthetic.demo_ride import synthetic_ride

    config = load_config()
    dt_s, spr = rates(config)
    models = build_models(config)
    if args.profile:
        profiler = cProfile.Profile()
        profiler.runcall(run_composed, config, synthetic_ride(20), dt_s, spr)
        out = io.StringIO()
        pstats.Stats(profiler, stream=out).sort_stats('tottime').print_stats(25)
        print(out.getvalue())
        return
    drive = synthetic_ride(args.duration_s)
    names = ['fused', 'composed'] + ([] if args.skip_distributed else ['distributed'])
    print(f'{args.duration_s:g} s ride, {1 / dt_s:g} Hz; compile s: numba compile or cache load '
          'before the run, not in wall s')
    print(f'{"engine":12s} {"steps":>8s} {"compile s":>9s} {"wall s":>8s} {"steps/s":>10s} '
          f'{"x real time":>11s}')
    for name in names:  # one RunRequest, every engine (engines/request.py)
        r = engine(name).run(RunRequest(models if name == 'fused' else config, drive, dt_s,
                                        spr))
        print(f'{name:12s} {r.steps:8d} {r.compile_s:9.2f} {r.wall_s:8.2f} '
              f'{r.steps / r.wall_s:10.0f} {r.realtime_factor:11.1f}')
    engines = {'composed': run_composed, 'distributed': run_distributed}
    for name in args.realtime_engines.split(','):
        rt = engines[name](config, synthetic_ride(args.realtime_s), dt_s, spr, realtime=True)
        nodes = [c for c in rt.nodes.values() if 'overruns' in c]  # per node; composed: one
        steps = max(c['steps'] for c in nodes)  # ticker, distributed: one per process
        overruns = max(c['overruns'] for c in nodes)  # the worst process
        late = (f', latest start {rt.nodes["ticker"]["max_late_ms"]:.1f} ms late'
                if 'ticker' in rt.nodes else '')
        print(f'real time ({name}, {args.realtime_s:g} s at {1 / dt_s:g} Hz): steps {steps} '
              f'overruns {overruns} ({100.0 * overruns / max(steps, 1):.2f} %){late}; '
              f'wall {rt.wall_s:.2f} s')
    if args.floor_s > 0:
        late = sleep_loop_lateness_s(args.floor_s, dt_s)
        print(f'this machine, a bare Python sleep loop at {1 / dt_s:g} Hz for {args.floor_s:g} s: '
              f'{100.0 * np.mean(late > dt_s):.2f} % of steps start > 1 period late, median '
              f'{1e3 * np.median(late):.3f} ms, latest {1e3 * late.max():.1f} ms')


def sleep_loop_lateness_s(duration_s: float, dt_s: float, work_s: float = 1e-4) -> np.ndarray:
    """The floor under the real-time figures: how late a loop that sleeps until each release
    and then works work_s starts its steps on this machine (scheduler and VM hiccups)."""
    n = int(round(duration_s / dt_s))
    late = np.empty(n)
    t0 = time.monotonic() + 0.01
    for k in range(n):
        release = t0 + (k + 1) * dt_s
        wait = release - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        late[k] = time.monotonic() - release
        end = time.monotonic() + work_s
        while time.monotonic() < end:
            pass
    return late

if __name__ == '__main__':
    main()

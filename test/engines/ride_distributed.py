"""A launcher process for the Ctrl-C test: a distributed ride; prints `running` once the graph
is stepping. Exit 0 finished, 130 interrupted (partial outputs in LOG_DIR), 3 aborted.

    python ride_distributed.py LOG_DIR [DURATION_S]
"""

from __future__ import annotations

import sys

from dtwin_ros.rosenv import apply_ros_env_defaults


def main() -> int:
    apply_ros_env_defaults()
    from dtwin_ros.engines.distributed import run_distributed
    from dtwin_ros.engines.graph import RunAbortedError
    from dtwin_ros.params import load_config, rates
    from dtwin_ros.synthetic.demo_ride import synthetic_ride

    config = load_config()
    dt_s, spr = rates(config)
    said = []

    def progress(done: int, total: int) -> None:
        if done >= 500 and not said:
            said.append(True)
            print('running', flush=True)

    duration_s = float(sys.argv[2]) if len(sys.argv) > 2 else 60.0
    try:
        run_distributed(config, synthetic_ride(duration_s), dt_s, spr, log_dir=sys.argv[1],
                        progress=progress)
    except KeyboardInterrupt:
        return 130
    except RunAbortedError as exc:
        print(exc, file=sys.stderr)
        return 3
    return 0


if __name__ == '__main__':
    sys.exit(main())

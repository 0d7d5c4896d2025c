"""Run one twin node as its own process: `python -m dtwin_ros.nodes.<role> --params-file ...`.

The parameter file is loaded through dtwin_ros.params (so map files are validated) and becomes the
node's ROS parameters. The process exits 0 when the run is finished (after its last messages are
acknowledged), 3 with a one-line error on stderr when the node fails (a missing input, ...),
2 on bad arguments or parameters, 130 when stopped early (Ctrl-C, SIGTERM).
"""

from __future__ import annotations

import argparse
import os
import pickle
import sys
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from dtwin_ros.errors import DtwinError
from dtwin_ros.rosenv import apply_ros_env_defaults

EXIT_NODE_FAILED = 3
EXIT_INTERRUPTED = 130  # stopped before its last step (Ctrl-C, SIGTERM)


def node_values(config: Any, role: str) -> dict[str, Any]:
    """The node's parameter values with map files as absolute paths."""
    from dtwin_ros.params import SCHEMA
    values = dict(config.node(role))
    for key, spec in SCHEMA[role].items():
        if spec.check == 'file':
            values[key] = str(config.map_path(role, key))
    return values


def build_parser(role: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f'python -m dtwin_ros.nodes.twin.{role}',
                                description=f'dtwin_ros {role} node')
    p.add_argument('--params-file', type=Path, default=None,
                   help='ROS 2 parameter file (default: the bundled config/roam_air.yaml)')
    p.add_argument('--n-steps', type=int, default=0, help='last step to run (0 = until stopped)')
    p.add_argument('--realtime', action='store_true', help='step on the wall clock')
    p.add_argument('--present', default='', help='comma-separated roles taking part in the run')
    p.add_argument('--input-timeout-s', type=float, default=5.0)
    p.add_argument('--startup-timeout-s', type=float, default=30.0,
                   help='wait for subscribers and for the inputs of the first step, s')
    p.add_argument('--t0-ns', type=int, default=0,
                   help='real time: steady-clock (CLOCK_MONOTONIC) ns of step 0 (0 = on start)')
    p.add_argument('--peers', default='',
                   help='lockstep: comma-separated roles of the start handshake (none: no wait)')
    p.add_argument('--domain-id', type=int, default=None)
    p.add_argument('--initial-v-p-v', type=float, default=0.0, help='battery: initial V_p, V')
    p.add_argument('--initial-speed-rad-s', type=float, default=None,
                   help='motor: initial speed (default: initial_speed_rpm parameter)')
    p.add_argument('--models-file', type=Path, default=None,
                   help='pickled model parameter tuple to use instead of the built one')
    return p


def node_main(cls: Any, argv: list[str] | None = None) -> int:
    apply_ros_env_defaults()
    role = cls.ROLE
    args = build_parser(role).parse_args(argv)
    if args.domain_id is not None:
        os.environ['ROS_DOMAIN_ID'] = str(args.domain_id)
    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    from dtwin_ros.nodes.contract import ROLES
    from dtwin_ros.nodes.twin.base import RunOptions
    from dtwin_ros.params import DEFAULT_CONFIG, load_config, rates

    try:
        config = load_config(args.params_file or DEFAULT_CONFIG)
        dt_s, spr = rates(config)
        model = None
        if args.models_file is not None:
            model = pickle.loads(args.models_file.read_bytes())
        present = tuple(r for r in args.present.split(',') if r) or ROLES
        peers = tuple(r for r in args.peers.split(',') if r)
        options = RunOptions(dt_s, spr, args.n_steps, args.realtime, present,
                             args.input_timeout_s, args.startup_timeout_s, args.t0_ns, peers)
        # load every kernel from numba's cache now, before the start handshake: loaded at the
        # first steps instead, it stalled the graph for seconds on a busy machine
        from dtwin_ros.nodes.twin.warmup import compile_kernels
        from dtwin_ros.params import build_models
        compile_kernels(build_models(config))
        extra: dict[str, Any] = {}
        if role == 'battery':
            extra['initial_v_p_v'] = args.initial_v_p_v
        if role == 'motor':
            extra['initial_speed_rad_s'] = args.initial_speed_rad_s
    except DtwinError as exc:
        print(f'dtwin {role}: error: {exc}', file=sys.stderr)
        return 2
    node = None
    try:
        with rclpy.init(args=['--ros-args']):
            node = cls(node_values(config, role), options, model=model, **extra)
            executor = EventsExecutor()
            executor.add_node(node)
            cleanup = ExitStack()
            ticker = None
            if options.realtime:
                from dtwin_ros.nodes.twin.realtime import Ticker, frozen_gc
                ticker = Ticker([node])
                cleanup.enter_context(frozen_gc())
            with cleanup:
                while not node.done.done():  # slices, so signals are handled promptly
                    if ticker is not None:
                        ticker.spin(executor, 0.1)
                    else:
                        executor.spin_until_future_complete(node.done, timeout_sec=0.1)
            if node.error is None:
                for pub in node.output_publishers():
                    pub.wait_for_all_acked(Duration(seconds=2.0))
            node.status_publisher().wait_for_all_acked(Duration(seconds=1.0))  # report, error
            executor.shutdown()
    except (KeyboardInterrupt, ExternalShutdownException):
        return EXIT_INTERRUPTED
    except DtwinError as exc:
        print(f'dtwin {role}: error: {exc}', file=sys.stderr)
        return 2
    if node is not None and node.error is not None:
        print(f'dtwin {role}: error: {node.error}', file=sys.stderr)
        return EXIT_NODE_FAILED
    return 0

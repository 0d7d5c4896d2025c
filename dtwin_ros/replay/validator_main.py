"""`validator [--bag BAG]` (python -m dtwin_ros.replay.validator_main): the validator node
(nodes/validation/) as its own process, scoring a graph and a player running elsewhere; prints the
final values as JSON. Every option is also a ROS parameter of the `validator` node
(PARAMETERS), which overrides it."""

from __future__ import annotations

from dtwin_ros.nodes.parameters import Param
from dtwin_ros.nodes.validation.validator import Validator

PARAMETERS = {
    'bag': Param('', 'the trip being played: Wh/km over its smoothed GPS path'),
    'config': Param([], 'parameter files layered over config/roam_air.yaml'),
    'start_offset_s': Param(0.0, "the player's start_offset_s (with bag)"),
    'record_every': Param(10, 'score every N-th fast step of the predicted topics'),
}


def main(argv: list[str] | None = None) -> int:
    """Validate a graph and a player (or hardware) running elsewhere until Ctrl-C, then print the
    final values as JSON."""
    import argparse
    import json
    import sys
    from pathlib import Path

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    from dtwin_ros.errors import DtwinError
    from dtwin_ros.nodes.parameters import declare_values, read_parameters
    from dtwin_ros.params import battery_params, config_layers, load_config, rates
    from dtwin_ros.rosenv import ROS_ARGS_HELP, apply_ros_env_defaults, split_ros_args

    p = argparse.ArgumentParser(prog='python -m dtwin_ros.replay.validator_main',
                                description='Running validation metrics on /validation/metrics.',
                                epilog=ROS_ARGS_HELP)
    p.add_argument('--bag', type=Path, help='the trip being played: Wh/km over its smoothed '
                   'GPS path (default: the raw /gps/fix path)')
    p.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                   help='the player\'s --start-offset (with --bag)')
    p.add_argument('--config', type=Path, action='append', default=[], metavar='YAML',
                   help='parameter file layered over config/roam_air.yaml (repeatable)')
    p.add_argument('--record-every', type=int, default=10, metavar='N',
                   help='score every N-th fast step of the predicted topics (default 10)')
    apply_ros_env_defaults()
    try:  # standard ROS 2 arguments too: --ros-args -r from:=to -r __node:=NAME --log-level
        rest, ros_argv = split_ros_args('validator', argv)
    except DtwinError as exc:
        print(f'dtwin validator: error: {exc}', file=sys.stderr)
        return 2
    args = p.parse_args(rest)
    rclpy.init(args=ros_argv)
    try:
        values = read_parameters(None, 'validator', PARAMETERS, {
            'bag': str(args.bag or ''), 'config': [str(c) for c in args.config],
            'start_offset_s': float(args.start_offset), 'record_every': int(args.record_every)})
        if values['record_every'] < 1:
            raise DtwinError(f'record_every must be >= 1, got {values["record_every"]}')
        distance = None
        layers = config_layers(values['config'])
        if values['bag']:
            from dtwin_ros.nodes.harness.player import played_span
            from dtwin_ros.replay.live import trip_distance
            from dtwin_ros.replay.prepare import prepare_trip
            prepared = prepare_trip(Path(values['bag']), load_config(*layers))
            config, battery = prepared.config, prepared.models.battery
            first, _ = played_span(prepared, values['start_offset_s'])
            distance = trip_distance(prepared, first * prepared.rider_period_s)
        else:
            config = load_config(*layers)
            battery = battery_params(config)
        dt_s, _ = rates(config)
    except DtwinError as exc:
        rclpy.try_shutdown()
        print(f'dtwin validator: error: {exc}', file=sys.stderr)
        return 2
    node = Validator(dt_s, record_every=values['record_every'], battery=battery,
                     distance_m_at=distance)
    declare_values(node, PARAMETERS, values)
    executor = EventsExecutor()
    executor.add_node(node)
    try:  # in slices: an EventsExecutor blocked in spin() does not wake on Ctrl-C
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    print(json.dumps(node.snapshot(), indent=1))
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

"""`validator [--bag BAG]` (python -m dtwin_ros.replay.validator_main): the validator node
(nodes/validation/) as its own process, scoring a graph and a player running elsewhere until
Ctrl-C; then it prints the final values as JSON. Every option is also a ROS parameter of the
`validator` node (PARAMETERS), which overrides it. Started by run_node (nodes/run.py)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import rclpy

from dtwin_ros.errors import DtwinError
from dtwin_ros.nodes.parameters import Param, declare_values, read_parameters
from dtwin_ros.nodes.run import run_node
from dtwin_ros.nodes.validation.validator import Validator
from dtwin_ros.params import battery_params, config_layers, load_config, rates
from dtwin_ros.rosenv import ROS_ARGS_HELP

PARAMETERS = {
    'bag': Param('', 'the trip being played: Wh/km over its smoothed GPS path'),
    'config': Param([], 'parameter files layered over config/roam_air.yaml'),
    'start_offset_s': Param(0.0, "the player's start_offset_s (with bag)"),
    'record_every': Param(10, 'score every N-th fast step of the predicted topics'),
}


class ValidatorProcess(Validator):
    """The validator as run_node runs it: its flags and ROS parameters, the played trip's
    distance, the JSON at the end."""

    EXECUTABLE = 'validator'

    @classmethod
    def argument_parser(cls) -> argparse.ArgumentParser:
        p = argparse.ArgumentParser(prog='validator', epilog=ROS_ARGS_HELP,
                                    description='Running validation metrics on '
                                    '/validation/metrics.')
        p.add_argument('--bag', type=Path, help='the trip being played: Wh/km over its smoothed '
                       'GPS path (default: the raw /gps/fix path)')
        p.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                       help='the player\'s --start-offset (with --bag)')
        p.add_argument('--config', type=Path, action='append', default=[], metavar='YAML',
                       help='parameter file layered over config/roam_air.yaml (repeatable)')
        p.add_argument('--record-every', type=int, default=10, metavar='N',
                       help='score every N-th fast step of the predicted topics (default 10)')
        return p

    @classmethod
    def from_arguments(cls, args: argparse.Namespace, ros_argv: list[str]) -> ValidatorProcess:
        values = read_parameters(None, 'validator', PARAMETERS, {
            'bag': str(args.bag or ''), 'config': [str(c) for c in args.config],
            'start_offset_s': float(args.start_offset), 'record_every': int(args.record_every)})
        if values['record_every'] < 1:
            raise DtwinError(f'record_every must be >= 1, got {values["record_every"]}')
        config = load_config(*config_layers(values['config']))
        distance = None
        if values['bag']:
            from dtwin_ros.nodes.harness.player import played_span
            from dtwin_ros.replay.live import trip_distance
            from dtwin_ros.replay.prepare import prepare_trip
            prepared = prepare_trip(Path(values['bag']), config)
            config, battery = prepared.config, prepared.models.battery
            first, _ = played_span(prepared, values['start_offset_s'])
            distance = trip_distance(prepared, first * prepared.rider_period_s)
        else:
            battery = battery_params(config)
        dt_s, _ = rates(config)
        node = cls(dt_s, record_every=values['record_every'], battery=battery,
                   distance_m_at=distance)
        declare_values(node, PARAMETERS, values)
        return node

    def spin_until_done(self, executor: Any) -> None:
        while rclpy.ok():  # in slices: an EventsExecutor in spin() does not wake on Ctrl-C
            executor.spin_once(timeout_sec=0.1)

    def finish(self, interrupted: bool) -> tuple[int, str | None]:
        print(json.dumps(self.snapshot(), indent=1))
        return 0, None


def main(argv: list[str] | None = None) -> int:
    return run_node(ValidatorProcess, argv)


if __name__ == '__main__':
    sys.exit(main())

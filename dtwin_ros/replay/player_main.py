"""`trip_player BAG [options]` (python -m dtwin_ros.replay.player_main): the trip player as its own
process, feeding a graph started elsewhere (another process, another machine that opted in to
wider discovery, or hardware). Options follow `ros2 bag play` where they mean the same; see
nodes/harness/player.py for the pacing rules. Every option is also a ROS parameter of the
`trip_player` node (PARAMETERS; `--ros-args -p rate:=2.0 --params-file config/harness.yaml`),
which overrides the option. Started by run_node (nodes/run.py). Exit codes: 0 played to the end,
2 bad arguments or bag, 3 the player failed (no subscribers within --wait-timeout), 130 stopped
early (Ctrl-C).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from rclpy.duration import Duration

from dtwin_ros.errors import DtwinError
from dtwin_ros.nodes.contract import ROLES
from dtwin_ros.nodes.harness.player import TripPlayer, initial_state_at, played_span
from dtwin_ros.nodes.parameters import Param, declare_values, read_parameters
from dtwin_ros.nodes.run import EXIT_INTERRUPTED, run_node
from dtwin_ros.nodes.twin.base import RunOptions
from dtwin_ros.params import config_layers, load_config, rates
from dtwin_ros.progress import Progress
from dtwin_ros.replay.prepare import prepare_trip
from dtwin_ros.rosenv import ROS_ARGS_HELP

EXIT_FAILED = 3
DEFAULT_WAIT_FOR = 'controller,vehicle'
FLUSH_S = 2.0
PARAMETERS = {
    'bag': Param('', 'trip bag (.mcap or rosbag2 directory)'),
    'config': Param([], 'parameter files layered over config/roam_air.yaml'),
    'rate': Param(0.0, 'pace at R x real time (0: lockstep as fast as the graph goes, '
                       'free-running at 1)'),
    'free_running': Param(False, 'publish on the wall clock without waiting for the graph'),
    'start_offset_s': Param(0.0, 'start this far into the trip, s'),
    'duration_s': Param(0.0, 'play this long, s (0: to the end)'),
    'loop': Param(False, 'play the span again and again'),
    'start_paused': Param(False, 'start paused (resume on /trip_player/control)'),
    'window': Param(5, 'lockstep: rider periods published ahead of the graph'),
    'wait_for': Param(DEFAULT_WAIT_FOR, 'roles whose subscriptions to wait for ("none")'),
    'wait_timeout_s': Param(60.0, 'fail when the subscribers are not there after this, s'),
    'remap': Param([], 'topic remapping rules FROM:=TO'),
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='python -m dtwin_ros.replay.player_main',
                                description='Play a trip bag as the twin\'s inputs (/rider/input, '
                                '/road/grade, /environment/wind, /clock) and its measured '
                                'telemetry (/telemetry/battery, /telemetry/motor, '
                                '/telemetry/rider, /gps/fix), stamped in sim time.',
                                epilog=ROS_ARGS_HELP)
    p.add_argument('bag', type=Path, nargs='?',
                   help='trip bag (.mcap or rosbag2 directory; or the ROS parameter bag)')
    p.add_argument('--config', type=Path, action='append', default=[], metavar='YAML',
                   help='parameter file layered over config/roam_air.yaml (repeatable: later '
                   'files override earlier ones)')
    pace = p.add_mutually_exclusive_group()
    pace.add_argument('--rate', type=float, metavar='R',
                      help='pace at R x real time (lockstep: a cap on the graph\'s pace; '
                           'free-running: the pace, default 1)')
    pace.add_argument('--as-fast-as-possible', action='store_true',
                      help='lockstep, paced only by the graph\'s progress (the default)')
    p.add_argument('--free-running', action='store_true',
                   help='publish on the wall clock (x --rate) without waiting for the graph')
    p.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                   help='start S seconds into the trip (rounded down to whole rider periods)')
    p.add_argument('--duration', type=float, metavar='S', help='play S seconds only')
    p.add_argument('--loop', action='store_true',
                   help='play the span again and again; stamps keep running on')
    p.add_argument('--remap', action='append', default=[], metavar='FROM:=TO',
                   help='topic remapping rule (repeatable), e.g. /gps/fix:=/bike/gps')
    p.add_argument('--start-paused', action='store_true',
                   help='start paused; resume with "resume" or "step" on /trip_player/control')
    p.add_argument('--window', type=int, default=5, metavar='N',
                   help='lockstep: rider periods published ahead of the graph (default 5)')
    p.add_argument('--wait-for', default=DEFAULT_WAIT_FOR, metavar='ROLES',
                   help='roles whose subscriptions to wait for before publishing, comma-separated '
                        f'(default {DEFAULT_WAIT_FOR}; "none": publish at once)')
    p.add_argument('--wait-timeout', type=float, default=60.0, metavar='S',
                   help='fail when the subscribers are not there after S seconds (default 60)')
    p.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID for this process')
    return p


class TripPlayerProcess(TripPlayer):
    """The trip player as run_node runs it (nodes/run.py): options and ROS parameters, the
    prepared trip, the flush at the end."""

    EXECUTABLE = 'trip_player'

    @classmethod
    def argument_parser(cls) -> argparse.ArgumentParser:
        return build_parser()

    @classmethod
    def prepare_process(cls, args: argparse.Namespace) -> dict[str, Any]:
        return {'domain_id': args.domain_id}  # rclpy.init's domain (None: ROS_DOMAIN_ID)

    @classmethod
    def from_arguments(cls, args: argparse.Namespace, ros_argv: list[str]) -> TripPlayerProcess:
        values = read_parameters(None, 'trip_player', PARAMETERS, option_values(args))
        if not values['bag']:
            raise DtwinError('no trip bag: give BAG or the ROS parameter bag')
        if values['window'] < 1:
            raise DtwinError(f'window must be >= 1, got {values["window"]}')
        duration = values['duration_s'] or None
        prepared = prepare_trip(Path(values['bag']),
                                load_config(*config_layers(values['config'])))
        dt_s, spr = rates(prepared.config)
        _, span_s = played_span(prepared, values['start_offset_s'], duration)
        n_steps = 0 if values['loop'] else int(round(span_s / dt_s))
        present = tuple(r for r in values['wait_for'].split(',') if r and r != 'none')
        unknown = [r for r in present if r not in ROLES]
        if unknown:
            raise DtwinError(f'wait_for: unknown role {unknown[0]!r} (expected any of '
                             + ', '.join(ROLES) + ' or none)')
        options = RunOptions(dt_s, spr, n_steps, values['free_running'], present,
                             startup_timeout_s=values['wait_timeout_s'])
        progress = Progress(total_steps=n_steps, dt_s=dt_s, label=prepared.name)
        player = cls(prepared, options, start_offset_s=values['start_offset_s'],
                     duration_s=duration, rate=values['rate'] or None, loop=values['loop'],
                     remap=values['remap'], start_paused=values['start_paused'],
                     window=values['window'], progress=lambda done, _total: progress.update(done))
        player.progress_line = progress
        declare_values(player, PARAMETERS, values)
        state = initial_state_at(prepared, player.start_offset_s)
        player.get_logger().info(
            f'{prepared.name}: {span_s:g} s from {player.start_offset_s:g} s'
            f'{" (looped)" if values["loop"] else ""}; the graph starts from initial_soc='
            f'{state["initial_soc"]:.4f}, initial_speed_rpm={state["initial_speed_rpm"]:.1f}')
        return player

    def spin_until_done(self, executor: Any) -> None:
        while not self.finished and self.error is None:
            executor.spin_once(timeout_sec=0.1)

    def finish(self, interrupted: bool) -> tuple[int, str | None]:
        """Everything published acknowledged (or FLUSH_S passed); the exit code."""
        self.progress_line.finish()
        if interrupted:
            return EXIT_INTERRUPTED, None
        if self.error is not None:
            return EXIT_FAILED, self.error
        for pub in (self.rider_pub, self.grade_pub, self.wind_pub, self.clock_pub,
                    *self.telemetry_publishers()):
            pub.wait_for_all_acked(Duration(seconds=FLUSH_S))
        return 0, None


def option_values(args: argparse.Namespace) -> dict[str, object]:
    """The command-line options as the defaults of PARAMETERS."""
    return {'bag': str(args.bag or ''), 'config': [str(c) for c in args.config],
            'rate': float(args.rate or 0.0), 'free_running': bool(args.free_running),
            'start_offset_s': float(args.start_offset), 'duration_s': float(args.duration or 0.0),
            'loop': bool(args.loop), 'start_paused': bool(args.start_paused),
            'window': int(args.window), 'wait_for': args.wait_for,
            'wait_timeout_s': float(args.wait_timeout), 'remap': list(args.remap)}


def main(argv: list[str] | None = None) -> int:
    return run_node(TripPlayerProcess, argv)


if __name__ == '__main__':
    sys.exit(main())

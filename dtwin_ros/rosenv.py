"""Environment defaults for every entry point: ROS 2 discovery stays on this machine
(docs/DESIGN.md §5).

A user who spreads the graph over several machines sets ROS_AUTOMATIC_DISCOVERY_RANGE themselves
(for example to SUBNET); we never override a value that is already set.
"""

from __future__ import annotations

import os

ROS_ARGS_HELP = ('ROS 2 arguments after --ros-args go to the node: -r from:=to, -r __node:=NAME, '
                 '-r __ns:=NS, --log-level LEVEL.')


def apply_ros_env_defaults(environ: dict[str, str] | None = None) -> dict[str, str]:
    env = os.environ if environ is None else environ
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return env


def split_ros_args(prog: str, argv: list[str] | None = None) -> tuple[list[str], list[str]]:
    """(the arguments outside `--ros-args ... [--]`, for argparse; the whole command line with
    `prog` first, for rclpy.init(args=...)). `argv` defaults to sys.argv[1:]. A malformed ROS
    section raises DtwinError (one line, without rcl's source locations)."""
    import sys

    from dtwin_ros.errors import DtwinError
    args = [prog, *(sys.argv[1:] if argv is None else argv)]
    from rclpy.utilities import remove_ros_args
    try:
        rest = remove_ros_args(args)[1:]
    except Exception as exc:  # rcl's parse error (_rclpy.RCLError)
        raise DtwinError(f'bad ROS arguments: {ros_error_line(exc)}') from None
    return rest, args


def ros_error_line(exc: BaseException) -> str:
    """rcl's error text on one line, without the source locations it appends."""
    return (str(exc).splitlines() or [''])[0].split(', at /')[0]

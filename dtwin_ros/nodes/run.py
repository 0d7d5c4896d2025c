"""The one entry of the dtwin_ros ROS executables (`ros2 run dtwin_ros NAME`), as ros2/examples
start a node:

    def main(argv: list[str] | None = None) -> int:
        return run_node(BatteryNode, argv)

`run_node(cls, argv)`: the standard ROS 2 arguments (`--ros-args ...`) are split off, the
executable's own flags parsed (`cls.argument_parser()`, which answers --help before any ROS),
`cls.prepare_process(args)` run if it has one (what must come before rclpy; it may return
rclpy.init keywords such as domain_id), rclpy initialised
with the ROS arguments (default context: Ctrl-C and SIGTERM shut it down), the node made
(`cls.from_arguments(args, ros_argv)`), spun (`node.spin_until_done(executor)`, in slices so
signals are handled promptly) and ended with `node.finish(interrupted)`, which flushes what it
must and returns (exit code, error line or None).
Exit codes: 0 done; 2 with one line on stderr for bad arguments or parameters (DtwinError, a ROS
argument rcl refuses); what finish() returns (3: the node failed); 130 stopped early.
`cls.EXECUTABLE` names the process (the default node name, the messages' prefix);
`cls.EXECUTOR` picks the executor (default EventsExecutor).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

from dtwin_ros.errors import DtwinError
from dtwin_ros.rosenv import apply_ros_env_defaults, ros_error_line, split_ros_args

EXIT_BAD_ARGS = 2
EXIT_NODE_FAILED = 3
EXIT_INTERRUPTED = 130  # stopped before its last step (Ctrl-C, SIGTERM)


def print_error(name: str, message: str, code: int = EXIT_BAD_ARGS) -> int:
    print(f'dtwin {name}: error: {message}', file=sys.stderr)
    return code


def run_node(cls: Any, argv: list[str] | None = None, *, raise_errors: bool = False,
             on_ready: Callable[[Any], None] | None = None) -> int:
    """Run the executable `cls` (module doc); returns the exit code. `raise_errors`: a
    DtwinError propagates (a `dtwin` sub-command prints it as its own); `on_ready(node)` is
    called once the node is made, before it spins (tests, embedding)."""
    try:
        return _run(cls, argv, raise_errors, on_ready)
    except KeyboardInterrupt:  # a second Ctrl-C / SIGINT while shutting down
        return EXIT_INTERRUPTED


def _run(cls: Any, argv: list[str] | None, raise_errors: bool,
         on_ready: Callable[[Any], None] | None) -> int:
    apply_ros_env_defaults()
    name = cls.EXECUTABLE

    def fail(message: str, code: int = EXIT_BAD_ARGS) -> int:
        if raise_errors and code == EXIT_BAD_ARGS:
            raise DtwinError(message)
        return print_error(name, message, code)

    try:
        rest, ros_argv = split_ros_args(name, argv)
    except DtwinError as exc:
        return fail(str(exc))
    args = cls.argument_parser().parse_args(rest)  # --help; anything unknown: exit 2
    try:  # what must come before rclpy; it may give rclpy.init keywords (domain_id)
        init = (cls.prepare_process(args) if hasattr(cls, 'prepare_process') else None) or {}
    except DtwinError as exc:
        return fail(str(exc))
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    try:
        rclpy.init(args=ros_argv, **init)  # the default context, which Ctrl-C shuts down
    except Exception as exc:  # e.g. a -p value rcl cannot parse, a missing --params-file
        return fail(f'bad ROS arguments: {ros_error_line(exc)}')
    node = None
    try:
        try:
            node = cls.from_arguments(args, ros_argv)
        except DtwinError as exc:
            return fail(str(exc))
        if on_ready is not None:
            on_ready(node)
        executor = getattr(cls, 'EXECUTOR', None) or EventsExecutor
        executor = executor()
        executor.add_node(node)
        interrupted = False
        try:
            node.spin_until_done(executor)
        except (KeyboardInterrupt, ExternalShutdownException):
            interrupted = True
        except RuntimeError:  # rcl's "context is not valid": SIGINT shut it under the spin
            if rclpy.ok():
                raise
            interrupted = True
        code, message = node.finish(interrupted)
        executor.shutdown()
    except (KeyboardInterrupt, ExternalShutdownException):
        return EXIT_INTERRUPTED
    except DtwinError as exc:
        return fail(str(exc))
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return print_error(name, message, code) if message is not None else code

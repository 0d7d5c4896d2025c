"""Run one CAN bridge in this process: standard ROS 2 arguments in, an exit code out.

    bridge_can --ros-args -p dbc:=FILE -p signals:=MAP.yaml -p interface:=slcan \
        -p channel:=/dev/ttyACM0 -p bitrate:=500000 -p autostart:=true

With autostart the node configures and activates itself, and a failure ends the process: a
configure failure (bad DBC or map, a bus that cannot open) raises DtwinError (one line, exit 2),
a failure while running (the watchdog with on_timeout=stop, a bus error) returns 1. Without, it
waits unconfigured for `ros2 lifecycle set /can_bridge configure` (and activate) and stays up
after a failure for the manager to configure it again. Finished (n_steps answered), Ctrl-C or
SIGTERM: 0, with the bus released.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Callable

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from dtwin_ros.errors import DtwinError
from dtwin_ros.nodes.bridge.can_bridge import CanBridge
from dtwin_ros.rosenv import apply_ros_env_defaults

SETTLE_S = 1.0  # after finishing or failing: let the last /diagnostics report go out


def _stop(*_: object) -> None:
    raise KeyboardInterrupt


def run_bridge(argv: list[str] | None = None,
               on_ready: Callable[[CanBridge], None] | None = None) -> int:
    apply_ros_env_defaults()
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _stop) if main else None  # as Ctrl-C
    context = Context()
    rclpy.init(args=argv, context=context)
    node = CanBridge(context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        if node.p['autostart']:
            node.trigger_configure()
            if node.state_label != 'inactive':
                raise DtwinError((node.error or 'configure failed').split(': ', 1)[-1])
            node.trigger_activate()
        if on_ready is not None:
            on_ready(node)
        managed = not node.p['autostart']  # a lifecycle manager may configure it again
        while context.ok() and not node.finished and (managed or node.error is None):
            executor.spin_once(timeout_sec=0.1)
        end_s = time.monotonic() + SETTLE_S
        while context.ok() and time.monotonic() < end_s:
            executor.spin_once(timeout_sec=0.1)
        return 1 if node.error else 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        if node.state_label == 'active':
            node.trigger_deactivate()
        if node.state_label == 'inactive':
            node.trigger_cleanup()
        executor.shutdown()
        node.destroy_node()
        if context.ok():
            rclpy.shutdown(context=context)
        if main:
            signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


def bridge_main(argv: list[str] | None = None) -> int:
    """Console script `bridge_can` (lib/dtwin_ros): DtwinError -> one line, exit 2."""
    try:
        return run_bridge(sys.argv if argv is None else argv)
    except DtwinError as exc:
        print(f'bridge_can: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(bridge_main())

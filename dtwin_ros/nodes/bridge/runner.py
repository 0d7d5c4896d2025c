"""The CAN bridge as its own process (started by nodes/run.py run_node): standard ROS 2 arguments
in, an exit code out.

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

import argparse
import time
from typing import Any

from rclpy.executors import SingleThreadedExecutor

from dtwin_ros.errors import DtwinError
from dtwin_ros.nodes.bridge.can_bridge import CanBridge
from dtwin_ros.nodes.run import run_node
from dtwin_ros.rosenv import ROS_ARGS_HELP

SETTLE_S = 1.0  # after finishing or failing: let the last /diagnostics report go out


class BridgeExecutable(CanBridge):
    """The bridge as run_node runs it: `bridge_can`, `dtwin bridge can` (module doc)."""

    EXECUTABLE = 'bridge_can'
    EXECUTOR = SingleThreadedExecutor

    @classmethod
    def argument_parser(cls) -> argparse.ArgumentParser:
        return argparse.ArgumentParser(
            prog='bridge_can', epilog=ROS_ARGS_HELP,
            description='CAN bridge between a BMS or motor controller and the twin\'s topics; '
            'parameters (dbc, signals, interface, channel, bitrate, autostart, ...) as ROS '
            'parameters (docs/HARDWARE.md).')

    @classmethod
    def from_arguments(cls, args: argparse.Namespace, ros_argv: list[str]) -> BridgeExecutable:
        node = cls()
        if node.p['autostart']:
            node.trigger_configure()
            if node.state_label != 'inactive':
                error = (node.error or 'configure failed').split(': ', 1)[-1]
                node.destroy_node()
                raise DtwinError(error)
            node.trigger_activate()
        return node

    def spin_until_done(self, executor: Any) -> None:
        managed = not self.p['autostart']  # a lifecycle manager may configure it again
        while self.context.ok() and not self.finished and (managed or self.error is None):
            executor.spin_once(timeout_sec=0.1)
        end_s = time.monotonic() + SETTLE_S
        while self.context.ok() and time.monotonic() < end_s:
            executor.spin_once(timeout_sec=0.1)

    def finish(self, interrupted: bool) -> tuple[int, str | None]:
        """The lifecycle walked back (destroy_node releases the bus in any state); 1 after a
        failure while running (the node reported it), else 0."""
        if self.context.ok():
            if self.state_label == 'active':
                self.trigger_deactivate()
            if self.state_label == 'inactive':
                self.trigger_cleanup()
        return (1 if self.error and not interrupted else 0), None


def main(argv: list[str] | None = None) -> int:
    return run_node(BridgeExecutable, argv)


if __name__ == '__main__':
    raise SystemExit(main())

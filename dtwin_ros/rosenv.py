"""Environment defaults for every entry point: ROS 2 discovery stays on this machine (DESIGN.md §5).

A user who spreads the graph over several machines sets ROS_AUTOMATIC_DISCOVERY_RANGE themselves
(for example to SUBNET); we never override a value that is already set.
"""

from __future__ import annotations

import os


def apply_ros_env_defaults(environ: dict[str, str] | None = None) -> dict[str, str]:
    env = os.environ if environ is None else environ
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return env

"""Shared fixtures for rclpy tests: a private Context per test, an executor spun with a deadline.

Every ROS test process holds its own ROS_DOMAIN_ID for its lifetime (engines/domains.py: a lock no
other live run or test process on this machine holds; child processes inherit it), and discovery
stays on this machine.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from dtwin_ros.engines.domains import acquire_domain
from dtwin_ros.rosenv import apply_ros_env_defaults

sys.path.insert(0, str(Path(__file__).resolve().parent))  # test/support, --import-mode=importlib
apply_ros_env_defaults()
TEST_DOMAIN_ID, _DOMAIN_LOCK = acquire_domain()  # held until this process exits
os.environ['ROS_DOMAIN_ID'] = str(TEST_DOMAIN_ID)  # never the user's graph, nor another run's


@pytest.fixture(scope='session')
def numba_kernels() -> float:
    """Compile (or load) the node kernels once per session, before any node or child process
    needs them; test/engines and test/nodes use it automatically. Returns the seconds it took."""
    from dtwin_ros.nodes.twin.warmup import compile_kernels

    return compile_kernels()


@pytest.fixture
def ros_context() -> Iterator[object]:
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.shutdown(context=context)


class Spinner:
    """An EventsExecutor over the test's nodes, spun until a condition holds or a deadline."""

    def __init__(self, context: object) -> None:
        from rclpy.experimental import EventsExecutor

        self.executor = EventsExecutor(context=context)
        self.nodes: list[object] = []

    def add(self, node: object) -> object:
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def until(self, condition: Callable[[], bool], timeout_s: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.05)
        return True

    def close(self) -> None:
        self.executor.shutdown()
        for node in self.nodes:
            node.destroy_node()


@pytest.fixture
def spinner(ros_context: object) -> Iterator[Spinner]:
    s = Spinner(ros_context)
    try:
        yield s
    finally:
        s.close()

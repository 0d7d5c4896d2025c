"""The nodes as ROS 2 executables (setup.py console scripts, installed in lib/dtwin_ros where
`ros2 run dtwin_ros NAME` looks): each answers --help naming --ros-args, and refuses a
malformed ROS section with one line and exit 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # every executable as a process

EXECUTABLES = ('battery', 'controller', 'motor', 'vehicle', 'trip_player', 'validator',
               'dashboard')
LIB = Path(sys.prefix) / 'lib' / 'dtwin_ros'


def run(name: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(LIB / name), *args], capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize('name', EXECUTABLES)
def test_executable_is_installed_and_answers_help(name: str) -> None:
    assert (LIB / name).is_file(), f'{LIB / name} missing (re-run tools/bootstrap.sh)'
    done = run(name, '--help')
    assert done.returncode == 0, done.stderr
    assert '--ros-args' in done.stdout


@pytest.mark.parametrize('name', EXECUTABLES)
def test_malformed_ros_arguments_are_one_line_and_exit_2(name: str) -> None:
    done = run(name, '--ros-args', '-r', 'no_rule_here')
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1 and 'bad ROS arguments' in lines[0], done.stderr


def test_validator_takes_its_node_name_from_ros_arguments(spinner, ros_context) -> None:
    import signal

    from rclpy.node import Node

    probe = spinner.add(Node('probe', context=ros_context))
    child = subprocess.Popen([str(LIB / 'validator'), '--ros-args', '-r',
                              '__node:=bench_validator', '--log-level', 'warn'],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        def ready() -> bool:  # renamed, and constructed to its last subscription
            if 'bench_validator' not in probe.get_node_names():
                return False
            topics = probe.get_subscriber_names_and_types_by_node('bench_validator', '/')
            return any(name == '/gps/fix' for name, _ in topics)

        seen = spinner.until(ready, timeout_s=30.0)
    finally:
        child.send_signal(signal.SIGINT)
        try:
            out, err = child.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            child.kill()
            out, err = child.communicate(timeout=10)
    assert seen, err
    assert child.returncode == 0 and out.lstrip().startswith('{'), err

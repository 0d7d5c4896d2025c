"""The nodes as ROS 2 executables (setup.py console scripts, installed in lib/dtwin_ros where
`ros2 run dtwin_ros NAME` looks): each answers --help naming --ros-args, and refuses a
malformed ROS section with one line and exit 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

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

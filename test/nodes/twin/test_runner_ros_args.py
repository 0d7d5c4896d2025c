"""A twin node started alone takes the standard ROS 2 arguments (nodes/twin/runner.py):
`--params-file` (layered, `/**` and per-node blocks), `-p`, `-r` remaps, `-r __node:=`; a bad
value is one line and exit 2; `--help` works."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from rcl_interfaces.srv import GetParameters
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from sensor_msgs.msg import BatteryState

from dtwin_ros.nodes.contract import STREAM_QOS
from dtwin_ros.params import DEFAULT_CONFIG

pytestmark = pytest.mark.slow  # node executables as processes

EXIT_WAIT_S = 20.0


def node_cmd(role: str, *args: str) -> list[str]:
    return [sys.executable, '-m', f'dtwin_ros.nodes.twin.{role}', *args]


def run_quick(role: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(node_cmd(role, *args), capture_output=True, text=True,
                          timeout=EXIT_WAIT_S)


def test_help_lists_ros_arguments_and_parameters() -> None:
    done = run_quick('battery', '--help')
    assert done.returncode == 0
    assert '--ros-args' in done.stdout and '--params-file' in done.stdout
    assert 'capacity_ah' in done.stdout and 'n_steps' in done.stdout


@pytest.mark.parametrize('args, names', [
    (['-p', 'capacity_ah:=abc'], 'battery.capacity_ah'),
    (['-p', 'initial_soc:=1.5'], 'battery.initial_soc'),
    (['-p', 'capcity_ah:=30'], "'capcity_ah'"),
    (['-p', 'present:=battery,bms'], 'battery.present'),
    (['-p', 'capacity_ah'], 'capacity_ah'),
    (['--params-file', '/no/such/params.yaml'], '/no/such/params.yaml'),
])
def test_bad_ros_argument_is_one_line_and_exit_2(args: list[str], names: str) -> None:
    done = run_quick('battery', '--ros-args', *args)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1 and 'error:' in lines[0] and names in lines[0], done.stderr
    assert 'Traceback' not in done.stderr


def test_non_ros_argument_is_refused() -> None:
    done = run_quick('motor', '--n-steps', '10')
    assert done.returncode == 2 and 'unrecognized arguments' in done.stderr


def test_params_file_p_and_remaps_set_the_node(tmp_path: Path, spinner, ros_context) -> None:
    """Later --params-file over earlier, the node's own block over `/**` (-p values are `/**`
    values in ROS 2); the node renamed by __node (its block then applies, not `battery`'s) and
    its output remapped."""
    layer = tmp_path / 'bench.yaml'
    layer.write_text('/**:\n  ros__parameters:\n    gross_mass_kg: 250.0\n'
                     'battery:\n  ros__parameters:\n    initial_soc: 0.5\n'
                     'bms1:\n  ros__parameters:\n    initial_soc: 0.625\n')
    probe = spinner.add(Node('probe', context=ros_context))
    states: list[BatteryState] = []
    probe.create_subscription(BatteryState, '/bench/state', states.append, STREAM_QOS)
    child = subprocess.Popen(node_cmd(
        'battery', '--ros-args', '--params-file', str(DEFAULT_CONFIG), '--params-file',
        str(layer), '-p', 'capacity_ah:=30', '-r', '/battery/state:=/bench/state',
        '-r', '__node:=bms1', '-p', 'present:=battery,controller',
        '-p', 'startup_timeout_s:=60', '--log-level', 'warn'),
        stderr=subprocess.PIPE, text=True)
    try:
        # controller is present: the node publishes step 0 once this one reader has matched
        assert spinner.until(lambda: len(states) > 0, timeout_s=30.0), 'no step 0 on remap'
        client = probe.create_client(GetParameters, '/bms1/get_parameters')
        assert client.wait_for_service(timeout_sec=10.0)
        names = ['capacity_ah', 'initial_soc', 'gross_mass_kg', 'ecm_map_file', 'present']
        future = client.call_async(GetParameters.Request(names=names))
        assert spinner.until(future.done, timeout_s=10.0)
        got = dict(zip(names, (parameter_value_to_python(v) for v in future.result().values),
                       strict=True))
    finally:
        child.terminate()
        try:
            _, err = child.communicate(timeout=EXIT_WAIT_S)
        except subprocess.TimeoutExpired:
            child.kill()
            _, err = child.communicate(timeout=EXIT_WAIT_S)
    assert got['capacity_ah'] == 30 and got['initial_soc'] == 0.625, err
    assert got['gross_mass_kg'] == 250.0 and got['present'] == 'battery,controller'
    assert Path(got['ecm_map_file']).name == 'battery_ecm.csv'
    step0 = states[0]
    assert (step0.header.stamp.sec, step0.header.stamp.nanosec) == (0, 0)
    assert step0.capacity == pytest.approx(30.0)  # -p over the default (no block has it)
    assert step0.percentage == pytest.approx(0.625)  # the bms1 block, not battery's
    assert step0.current == 0.0 and 60.0 < step0.voltage < 90.0


def test_a_remapped_input_nobody_publishes_is_named_as_remapped() -> None:
    done = run_quick('battery', '--ros-args', '-r', '/controller/dc_bus:=/bench/bus',
                     '-p', 'present:=battery', '-p', 'startup_timeout_s:=0.5')
    assert done.returncode == 3, done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith('dtwin battery: error: battery: no /bench/bus message for step 1')
    assert 'nobody publishes /bench/bus: start the controller role' in last

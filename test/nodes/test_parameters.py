"""The harness executables' ROS parameters: parameter files, -p overrides, type errors."""

from __future__ import annotations

from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.context import Context

from dtwin_ros.errors import DtwinError
from dtwin_ros.nodes.dashboard.node import PARAMETERS as DASHBOARD
from dtwin_ros.nodes.parameters import declare_values, read_parameters
from dtwin_ros.replay.player_main import PARAMETERS as PLAYER
from dtwin_ros.replay.validator_main import PARAMETERS as VALIDATOR

REPO = Path(__file__).resolve().parents[2]
HARNESS = REPO / 'config' / 'harness.yaml'
SPECS = {'trip_player': PLAYER, 'validator': VALIDATOR, 'dashboard': DASHBOARD}


def context_with(*ros_args: str) -> Context:
    context = Context()
    rclpy.init(context=context, args=['test', '--ros-args', *ros_args])
    return context


def test_config_harness_yaml_holds_every_parameter_at_its_default() -> None:
    blocks = yaml.safe_load(HARNESS.read_text())
    assert set(blocks) == set(SPECS)
    for node, specs in SPECS.items():
        values = blocks[node]['ros__parameters']
        assert set(values) == set(specs), node
        for key, spec in specs.items():
            written = [v for v in values[key] if v] if isinstance(spec.default, list) \
                else values[key]
            assert written == spec.default, f'{node}.{key}'


@pytest.mark.parametrize('node', sorted(SPECS))
def test_parameter_file_then_overrides_win_over_the_defaults(node: str) -> None:
    context = context_with('--params-file', str(HARNESS))
    try:
        assert read_parameters(context, node, SPECS[node]) == \
            {k: p.default for k, p in SPECS[node].items()}
    finally:
        rclpy.shutdown(context=context)


def test_ros_parameters_override_the_options() -> None:
    context = context_with('--params-file', str(HARNESS), '-p', 'window:=3', '-p',
                           'config:=[a.yaml, b.yaml]', '-p', 'rate:=2')
    try:
        values = read_parameters(context, 'trip_player', PLAYER,
                                 {'window': 7, 'wait_for': 'none', 'rate': 5.0})
        assert values['window'] == 3  # -p beats the option
        assert values['wait_for'] == 'controller,vehicle'  # so does the file
        assert values['config'] == ['a.yaml', 'b.yaml']
        assert values['rate'] == 2.0 and isinstance(values['rate'], float)  # an int is a number
        node = rclpy.create_node('trip_player', context=context)
        try:
            declare_values(node, PLAYER, values)
            assert node.get_parameter('window').value == 3
            assert list(node.get_parameter('config').value) == ['a.yaml', 'b.yaml']
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.parametrize('arg, message', [
    ('window:=2.5', 'trip_player.window: expected an integer, got 2.5'),
    ('loop:=1', 'trip_player.loop: expected true or false, got 1'),
    ('rate:=fast', "trip_player.rate: expected a number, got 'fast'"),
    ('bag:=3', 'trip_player.bag: expected a string, got 3'),
])
def test_a_wrong_type_is_one_line_naming_node_and_parameter(arg: str, message: str) -> None:
    context = context_with('-p', arg)
    try:
        with pytest.raises(DtwinError) as err:
            read_parameters(context, 'trip_player', PLAYER)
        assert str(err.value) == message
    finally:
        rclpy.shutdown(context=context)

"""ROS parameters of the harness executables (trip_player, validator, dashboard).

`read_parameters(context, node_name, specs)` declares `specs` (name -> Param: default and
description) on a short-lived node of that name in an initialised `context`, so rcl applies the
context's `-p name:=value` and `--params-file FILE` (its `/**` and `node_name` blocks) exactly as
for any node, checks each value's type and returns them; a wrong type is a DtwinError naming
`node_name.name`. The executable then builds its node from the values and `declare_values` puts
them on it, where `ros2 param get` finds them. A list default is a string array
(a parameter file writes none as `['']`). rclpy is
imported only when called (a --help needs no ROS).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from dtwin_ros.errors import DtwinError

if TYPE_CHECKING:
    from rclpy.node import Node


@dataclass(frozen=True)
class Param:
    default: Any
    doc: str


def _checked(where: str, default: Any, value: Any) -> Any:
    if isinstance(default, list):
        if value is None:
            return list(default)
        if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
            raise DtwinError(f'{where}: expected a list of strings, got {value!r}')
        return [v for v in value if v]  # [''] stands for none (rcl cannot read `[]`)
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise DtwinError(f'{where}: expected true or false, got {value!r}')
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise DtwinError(f'{where}: expected a number, got {value!r}')
        return float(value)
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise DtwinError(f'{where}: expected an integer, got {value!r}')
        return value
    if not isinstance(value, str):
        raise DtwinError(f'{where}: expected a string, got {value!r}')
    return value


def _declare(node: Node, name: str, param: Param, value: Any) -> Any:
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.parameter import Parameter

    if isinstance(param.default, list):
        desc = ParameterDescriptor(description=param.doc)
        got = node.declare_parameter(name, Parameter.Type.STRING_ARRAY, desc).value
        if got is None and value:
            node.set_parameters([Parameter(name, Parameter.Type.STRING_ARRAY, list(value))])
            got = list(value)
        return got
    desc = ParameterDescriptor(description=param.doc, dynamic_typing=True)
    return node.declare_parameter(name, value, desc).value


def read_parameters(context: Any, node_name: str, specs: dict[str, Param],
                    defaults: dict[str, Any] | None = None) -> dict[str, Any]:
    """The parameters' values: `defaults` (e.g. from command-line options) or the specs'
    defaults, overridden by the context's ROS arguments."""
    from rclpy.node import Node

    defaults = defaults or {}
    probe = Node(node_name, context=context, enable_rosout=False,
                 start_parameter_services=False)
    try:
        name = probe.get_name()
        return {key: _checked(f'{name}.{key}', p.default,
                              _declare(probe, key, p, defaults.get(key, p.default)))
                for key, p in specs.items()}
    finally:
        probe.destroy_node()


def declare_values(node: Node, specs: dict[str, Param], values: dict[str, Any]) -> None:
    """Declare the parameters on the executable's node with the values it runs with."""
    for key, p in specs.items():
        if not node.has_parameter(key):
            _declare(node, key, p, values[key])

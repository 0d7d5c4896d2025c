"""A twin node's run options as ROS parameters, for a node started as its own executable.

In-process engines hand each node a RunOptions; a node started alone (`battery --ros-args -p
n_steps:=3000 --params-file FILE`, or by the distributed engine) declares these parameters
instead and builds its RunOptions from them, with dt_s and steps_per_rider from its own rate
parameters (fast_rate_hz, rider_rate_hz). Every value is checked here: a bad one raises
DtwinError naming the node and the parameter.

Parameters are declared with dynamic typing, so `-p n_steps:=3000` and `-p capacity_ah:=30`
(integers on the command line) are accepted and coerced as dtwin_ros.params checks them.
"""

from __future__ import annotations

import math
import pickle
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from dtwin_ros.errors import DtwinError
from dtwin_ros.nodes.contract import ROLES
from dtwin_ros.params import SCHEMA, SHARED, Spec, check_value, rates_of

# name -> (default, description); the kinds are checked by _checked()
RUN_PARAMETERS: dict[str, tuple[Any, str]] = {
    'n_steps': (0, 'last step to run (0 = until stopped)'),
    'realtime': (False, 'step on the wall clock (else lockstep: each step waits for its inputs)'),
    'present': ('', 'comma-separated roles taking part in the run (empty: all of '
                + ','.join(ROLES) + ')'),
    'peers': ('', 'lockstep: comma-separated roles of the start handshake on /twin/ready '
              '(empty: no handshake)'),
    'input_timeout_s': (5.0, 'wall-clock wait for a missing input once running, s'),
    'startup_timeout_s': (30.0, 'wait for subscribers and for the inputs of the first step, s'),
    't0_ns': (0, 'real time: steady-clock (CLOCK_MONOTONIC) ns of step 0 (0 = on start)'),
    'models_file': ('', 'pickled model parameter tuple to use instead of the one built from '
                    'the parameters (the distributed engine passes its prebuilt models)'),
}
ROLE_PARAMETERS: dict[str, dict[str, tuple[Any, str]]] = {
    'battery': {'initial_v_p_v': (0.0, 'initial RC-branch voltage V_p, V')},
    'motor': {'initial_speed_rad_s': (math.nan, 'initial motor speed, rad/s (NaN: from '
                                      'initial_speed_rpm)')},
}
# parameters rclpy declares itself, and ROS 2 QoS overrides: never reported as unknown
ROS_OWN = ('use_sim_time', 'start_type_description_service')


def run_parameters(role: str) -> dict[str, tuple[Any, str]]:
    return {**RUN_PARAMETERS, **ROLE_PARAMETERS.get(role, {})}


def declare_dynamic(node: Node, name: str, default: Any, doc: str) -> Any:
    """Declare `name` (any type accepted; the caller checks) and return its value."""
    desc = ParameterDescriptor(description=doc, dynamic_typing=True)
    return node.declare_parameter(name, default, desc).value


def _roles(where: str, text: Any) -> tuple[str, ...]:
    if not isinstance(text, str):
        raise DtwinError(f'{where}: expected comma-separated roles, got {text!r}')
    roles = tuple(r.strip() for r in text.split(',') if r.strip())
    for r in roles:
        if r not in ROLES:
            raise DtwinError(f'{where}: unknown role {r!r} (expected ' + ', '.join(ROLES) + ')')
    return roles


def _checked(where: str, name: str, value: Any, default: Any) -> Any:
    if name in ('present', 'peers'):
        return _roles(where, value)
    if name == 'models_file':
        if not isinstance(value, str):
            raise DtwinError(f'{where}: expected a file name, got {value!r}')
        return value
    if name == 'realtime':
        if not isinstance(value, bool):
            raise DtwinError(f'{where}: expected true or false, got {value!r}')
        return value
    if isinstance(default, int) and not isinstance(default, bool):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise DtwinError(f'{where}: expected a whole number >= 0, got {value!r}')
        return value
    if name == 'initial_speed_rad_s' and isinstance(value, float) and math.isnan(value):
        return None
    check = 'positive' if name.endswith('timeout_s') else 'any'
    return check_value(where, Spec(float, check, ''), value)


def declare_run_options(node: Node, role: str, values: dict[str, Any]
                        ) -> tuple[dict[str, Any], dict[str, Any]]:
    """Declare the run parameters on `node`; returns (the RunOptions fields, role extras such
    as initial_v_p_v), with the model of `models_file`, when set, as extras['model']."""
    name = node.get_name()
    got = {key: _checked(f'{name}.{key}', key, declare_dynamic(node, key, default, doc), default)
           for key, (default, doc) in run_parameters(role).items()}
    dt_s, spr = rates_of(values, name)
    fields = {'dt_s': dt_s, 'steps_per_rider': spr, 'present': got['present'] or ROLES,
              **{k: got[k] for k in ('n_steps', 'realtime', 'input_timeout_s',
                                     'startup_timeout_s', 't0_ns', 'peers')}}
    extras = {k: got[k] for k in ROLE_PARAMETERS.get(role, {})}
    if got['models_file']:
        path = Path(got['models_file'])
        try:
            extras['model'] = pickle.loads(path.read_bytes())
        except (OSError, pickle.UnpicklingError) as exc:
            raise DtwinError(f'{name}.models_file: {path}: cannot be read ({exc})') from None
    return fields, extras


def check_unknown_overrides(node: Node, declared: set[str]) -> None:
    """A `-p` or parameter-file value this node does not have is a typo: raise naming it.
    Values meant for the other twin nodes (a shared `/**` block) are left alone."""
    others = set(SHARED).union(*SCHEMA.values(), *ROLE_PARAMETERS.values())
    for name in getattr(node, '_parameter_overrides', {}):  # rclpy: the overrides for this node
        if name in declared or name in others or name in ROS_OWN or name.startswith('qos_'):
            continue
        raise DtwinError(f'{node.get_name()}: unknown parameter {name!r} (from -p or '
                         '--params-file; `--help` lists the parameters)')

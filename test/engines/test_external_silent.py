"""A run whose external role never starts names the topic nobody publishes and what to start
(engines/graph.py silent_external), in the composed and the distributed engine."""

from __future__ import annotations

import pytest

from dtwin_ros.engines.composed import run_composed
from dtwin_ros.engines.distributed import run_distributed
from dtwin_ros.engines.graph import RunAbortedError
from dtwin_ros.params import load_config, rates

from .conftest import brake_test_ride

pytestmark = pytest.mark.slow  # graph runs waiting out a startup timeout


@pytest.mark.parametrize('run, role, topic', [
    (run_composed, 'battery', '/battery/state'),
    (run_distributed, 'battery', '/battery/state'),
    (run_composed, 'vehicle', '/vehicle/load'),
])
def test_silent_external_role_names_its_topic_and_what_to_start(run, role: str, topic: str,
                                                                 tmp_path) -> None:
    config = load_config()
    dt_s, spr = rates(config)
    with pytest.raises(RunAbortedError) as info:
        run(config, brake_test_ride(2), dt_s, spr, external=(role,), startup_timeout_s=2.0,
            input_timeout_s=1.0, stall_timeout_s=2.0, log_dir=tmp_path)
    message = str(info.value)
    assert f'nobody publishes {topic} (the external {role} role)' in message, message
    params = tmp_path / 'params.yaml'  # the run's parameters, written for the external role
    assert f'`{role} --ros-args --params-file {params}`' in message
    assert f'{role}:\n  ros__parameters:' in params.read_text()
    assert 'dtwin bridge can' in message
    assert len(message.splitlines()) == 1


def test_a_present_external_role_is_not_blamed() -> None:
    """The stall of test_graph_modes (a source that stops) names no external role."""
    from dtwin_ros.engines.graph import silent_external, start_hint

    class Graph:  # every topic has a publisher
        def count_publishers(self, topic: str) -> int:
            return 1

    assert silent_external(Graph(), ('battery', 'controller')) is None
    assert 'FILE' in start_hint('motor')  # no run file: the user's parameter file

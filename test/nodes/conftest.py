"""Node tests: the numba kernels are compiled (or loaded) once, before the first node steps."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True, scope='session')
def _warm_kernels(numba_kernels: float) -> None:
    pass


# ---- trip player / validator tests -------------------------------------------------------------

TRIP_S = 12.0  # synthetic trip length, s (the player and validator tests)


@pytest.fixture(scope='session')
def trip_bag(tmp_path_factory: pytest.TempPathFactory) -> object:
    """A 12 s synthetic trip (fused twin + noise) written as an MCAP trip bag."""
    from support.from_run import synthetic_trip_record

    from dtwin_ros.io.bag import write_trip_bag

    return write_trip_bag(tmp_path_factory.mktemp('trip') / 'trip.mcap',
                          synthetic_trip_record(TRIP_S, noise=0.5, seed=3))


@pytest.fixture(scope='session')
def prepared_trip(trip_bag: object) -> object:
    from dtwin_ros.params import load_config
    from dtwin_ros.replay.prepare import prepare_trip

    return prepare_trip(trip_bag, load_config())


@pytest.fixture
def collector(ros_context: object) -> object:
    """`collector(spinner, {topic: msg_type})` -> a node keeping every message in `.got[topic]`."""
    from rclpy.node import Node

    from dtwin_ros.nodes.contract import STREAM_QOS

    class Collector(Node):
        def __init__(self, topics: dict[str, type]) -> None:
            super().__init__('collector', context=ros_context)
            self.got: dict[str, list] = {topic: [] for topic in topics}
            for topic, msg_type in topics.items():
                self.create_subscription(msg_type, topic, self.got[topic].append, STREAM_QOS)

    def make(spinner: object, topics: dict[str, type]) -> Collector:
        return spinner.add(Collector(topics))

    return make

"""One way to call an engine: RunRequest, the registry, the shared duration rule."""

from __future__ import annotations

import numpy as np
import pytest

from dtwin_ros.engines.request import ENGINES, RunRequest, engine
from dtwin_ros.errors import DtwinError
from dtwin_ros.params import build_models, load_config, rates

from .conftest import brake_test_ride


def request(**options) -> RunRequest:
    return RunRequest.for_config(load_config(), brake_test_ride(3), **options)


def test_registry_names_the_four_engines_and_rejects_others() -> None:
    assert tuple(ENGINES) == ('fused', 'composed', 'distributed', 'quasistatic')
    assert [engine(name).name for name in ENGINES] == list(ENGINES)
    assert [engine(name).graph for name in ENGINES] == [False, True, True, False]
    with pytest.raises(DtwinError, match="unknown engine 'turbo'"):
        engine('turbo')


def test_duration_rule_is_shared() -> None:
    assert request().n_steps() == 3000
    assert request(duration_s=1.5).n_steps() == 1500
    for bad in (0.0, -1.0, 3.5):
        with pytest.raises(DtwinError, match='outside the ride'):
            request(duration_s=bad).n_steps()
    with pytest.raises(DtwinError, match='record_every'):
        request(record_every=0).n_steps()


def test_initial_speed_follows_the_ride() -> None:
    config = load_config()
    drive = brake_test_ride(3)
    drive.initial_speed_mps = 5.0
    vp = build_models(config).vehicle
    r = RunRequest.for_config(config, drive)
    assert r.initial_speed_rad_s() == 5.0 * vp.sprocket_ratio / vp.wheel_radius_m
    assert (r.dt_s, r.steps_per_rider) == rates(config)


def test_fused_engine_takes_a_config_or_models_alike_and_refuses_graph_options() -> None:
    config = load_config()
    fused = engine('fused')
    by_config = fused.run(request(record_every=10))
    by_models = fused.run(request(record_every=10).with_(models=build_models(config)))
    np.testing.assert_array_equal(by_config.channels, by_models.channels)
    assert by_config.compile_s >= 0.0 and by_config.wall_s > 0.0
    for options in ({'realtime': True}, {'external': ('battery',)}):
        with pytest.raises(DtwinError, match='need a graph engine'):
            fused.run(request(**options))

"""The warm-up compiles exactly the specialisations the node graph uses."""

from __future__ import annotations

import importlib

import pytest

from dtwin_ros.engines.composed import run_composed
from dtwin_ros.models.jit import JIT_ENABLED
from dtwin_ros.nodes.twin.warmup import compile_kernels, kernels
from dtwin_ros.params import load_config, rates

from .conftest import brake_test_ride

NODE_MODULES = ('twin.battery', 'twin.controller', 'twin.motor', 'twin.vehicle', 'harness.recorder')

pytestmark = [pytest.mark.skipif(not JIT_ENABLED, reason='numba disabled'),
              pytest.mark.slow]  # a graph run after the compile


def test_warmup_covers_every_kernel_the_nodes_import() -> None:
    warmed = set(kernels().values())
    for name in NODE_MODULES:
        module = importlib.import_module(f'dtwin_ros.nodes.{name}')
        for attr, value in vars(module).items():
            if hasattr(value, 'signatures') and hasattr(value, 'py_func'):  # a numba dispatcher
                assert value in warmed, f'nodes.{name} calls {attr}, not warmed up'


def test_a_graph_run_after_the_warmup_compiles_nothing_new() -> None:
    compile_kernels()
    before = {name: list(k.signatures) for name, k in kernels().items()}
    assert all(before.values()), before
    config = load_config()
    dt_s, spr = rates(config)
    run_composed(config, brake_test_ride(2), dt_s, spr)  # throttle, brake, regen, grade, wind
    after = {name: list(k.signatures) for name, k in kernels().items()}
    assert after == before  # the nodes found the warmed-up specialisation every time

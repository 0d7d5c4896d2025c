"""Fixtures of the node-graph engine tests: a short ride with braking and regeneration."""

from __future__ import annotations

import numpy as np
import pytest

from dtwin_ros.models.run import DriveInputs


def brake_test_ride(seconds: int = 22) -> DriveInputs:
    """Full-throttle launch, part throttle, an uphill, braking (regeneration first, the friction
    brake for the rest; a full then a half demand), coast."""
    t = np.arange(seconds)
    throttle = np.select([t < 9, t < 13], [1.0, 0.35], default=0.0)
    brake = np.select([(t >= 13) & (t < 17), (t >= 17) & (t < 19)], [1.0, 0.5], default=0.0)
    grade_rad = np.where((t >= 9) & (t < 13), 0.03, 0.0)
    headwind_mps = 2.0 - 0.1 * t
    return DriveInputs(throttle, brake, grade_rad, headwind_mps, initial_soc=0.8,
                       name='brake_test')


@pytest.fixture(autouse=True, scope='session')
def _warm_kernels(numba_kernels: float) -> None:
    """Compile (or load) the node kernels before any engine runs or spawns children."""


@pytest.fixture
def brake_ride():
    return brake_test_ride

"""A recorded battery run (the composed graph) for the bridge tests to replay as BMS frames."""

from __future__ import annotations

import numpy as np
import pytest

from dtwin_ros.models.run import DriveInputs

RIDE_S = 2


def launch_ride(seconds: int = RIDE_S) -> DriveInputs:
    """Full throttle from rest: the pack current rises to tens of amperes within a second."""
    t = np.arange(seconds)
    return DriveInputs(np.ones_like(t, dtype=float), np.zeros(seconds), np.zeros(seconds),
                       np.zeros(seconds), initial_soc=0.8, name='launch')


@pytest.fixture(scope='session')
def recorded_run():
    from dtwin_ros.engines.composed import run_composed
    from dtwin_ros.params import load_config, rates

    config = load_config()
    dt_s, spr = rates(config)
    return run_composed(config, launch_ride(), dt_s, spr)

"""Fixtures for the pure-model tests: the Roam Air defaults and simple analytic parameter sets."""

import numpy as np
import pytest

from dtwin_ros.models.battery import BatteryParams
from dtwin_ros.params import build_models, load_config


@pytest.fixture(scope='session')
def roam_air():
    return build_models(load_config())


@pytest.fixture
def flat_battery() -> BatteryParams:
    """Constant R_s, R_p, tau_p and a linear OCV, so the Thevenin response is analytic."""
    soc = np.array([0.0, 1.0])
    ones = np.ones(2)
    return BatteryParams(45.0, soc, np.array([63.0, 84.0]), 0.06 * ones, 0.03 * ones,
                         15.0 * ones, 0.05 * ones, 0.02 * ones, 10.0 * ones)

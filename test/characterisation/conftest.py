"""Shared fixtures: braking/coasting trip bags made with the twin (twin_runs.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # --import-mode=importlib
from twin_runs import BRAKING_RIDE, BRAKING_START_KMH, write_bag  # noqa: E402

from dtwin_ros.params import load_config  # noqa: E402

# Below, near and above the twin's SoC_th = 0.95 (config/roam_air.yaml, Section 4.3).
REGEN_SOCS = (0.70, 0.80, 0.90, 0.94, 0.96, 0.98)


@pytest.fixture(scope='session')
def regen_bags(tmp_path_factory: pytest.TempPathFactory) -> dict[float, Path]:
    """One trip bag per initial SoC: four braking events (21-54 km/h) and five coasts each."""
    config = load_config()
    rng = np.random.default_rng(7)
    out = tmp_path_factory.mktemp('regen_bags')
    return {soc: write_bag(out / f'brake_soc{round(soc * 100):03d}', config, BRAKING_RIDE, soc,
                           BRAKING_START_KMH, rng) for soc in REGEN_SOCS}

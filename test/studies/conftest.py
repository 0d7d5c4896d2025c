"""Short rides for the study tests: slices of the bundled WMTC cycles and trip bags."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.io.cycle import read_cycle

ROOT = Path(__file__).resolve().parents[2]
CYCLES = ROOT / 'cycles'
BAGS = ROOT / 'bags'


def cycle_slice(path: Path, source: Path, seconds: int, grade: float = 0.0) -> Path:
    """The first `seconds` of a bundled cycle as a FASTSim CSV (optionally on a constant grade)."""
    t, v, _ = read_cycle(source)
    keep = slice(0, seconds + 1)
    rows = [f'{a:g},{float(b)!r},{grade!r},0' for a, b in zip(t[keep], v[keep], strict=True)]
    path.write_text('cycSecs,cycMps,cycGrade,cycRoadType\n' + '\n'.join(rows) + '\n')
    return path


@pytest.fixture
def short_cycle(tmp_path: Path) -> Path:
    """WMTC part 1, 0-120 s: a launch to 50 km/h, a stop, a second launch."""
    return cycle_slice(tmp_path / 'wmtc1_120s.csv', CYCLES / 'wmtc_part1.csv', 120)


@pytest.fixture(scope='session')
def wmtc_speed() -> np.ndarray:
    return read_cycle(CYCLES / 'wmtc_part1.csv')[1]

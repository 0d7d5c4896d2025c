"""Node tests: the numba kernels are compiled (or loaded) once, before the first node steps."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True, scope='session')
def _warm_kernels(numba_kernels: float) -> None:
    pass

"""The allocation-free lookups are np.interp / np.searchsorted to the bit (models/lookup.py)."""

import numpy as np
import pytest

from dtwin_ros.models.jit import njit
from dtwin_ros.models.lookup import bracket, interp


@njit(nrt=True)  # numba's np.interp allocates
def _numba_interp_all(xs, xp, fp, out):
    for k in range(xs.size):
        out[k] = np.interp(xs[k], xp, fp)


def _probes(xp: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    span = xp[-1] - xp[0] if xp.size > 1 else 1.0
    inside = rng.uniform(xp[0] - 0.2 * span, xp[-1] + 0.2 * span, 400)
    return np.concatenate([inside, xp, [xp[0] - 1.0, xp[-1] + 1.0, -0.0]])


@pytest.mark.parametrize('n', [1, 2, 3, 4, 5, 11, 201])
def test_interp_matches_numpy_and_numba_np_interp(n):
    rng = np.random.default_rng(n)
    xp = np.sort(rng.uniform(-3.0, 5.0, n))
    fp = rng.normal(0.0, 10.0, n)
    xs = _probes(xp, rng)
    ours = np.array([interp(x, xp, fp) for x in xs])
    numba_np = np.empty_like(xs)
    _numba_interp_all(xs, xp, fp, numba_np)
    assert np.array_equal(ours, np.interp(xs, xp, fp))
    assert np.array_equal(ours, numba_np)


def test_interp_edge_cases_as_numpy():
    xp = np.array([0.0, 1.0, 1.0, 2.0, 3.0, 3.0])  # repeated breakpoints
    fp = np.array([1.0, 2.0, 5.0, np.inf, np.inf, 7.0])  # infinite and flat-infinite segments
    for x in (-1.0, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0):
        assert np.array_equal(interp(x, xp, fp), np.interp(x, xp, fp)), x
    assert np.isnan(interp(np.nan, xp, fp))
    with pytest.raises(ValueError):
        interp(0.0, np.zeros(0), np.zeros(0))


def test_bracket_is_clamped_searchsorted():
    rng = np.random.default_rng(3)
    for n in (2, 3, 15):
        axis = np.sort(rng.uniform(0.0, 100.0, n))
        xs = np.concatenate([np.clip(rng.uniform(-10, 110, 200), axis[0], axis[-1]), axis])
        expected = np.clip(np.searchsorted(axis, xs) - 1, 0, n - 2)
        assert [bracket(x, axis) for x in xs] == expected.tolist()

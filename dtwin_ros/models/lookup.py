"""Table lookups for the kernels, without allocation.

`interp(x, xp, fp)`: np.interp for a scalar x, bit for bit (numpy's arr_interp: clamped to
fp[0] / fp[-1] outside xp, fp[j] on a breakpoint, slope (fp[j+1] - fp[j]) / (xp[j+1] - xp[j])
times (x - xp[j]) plus fp[j] inside, the same NaN fallbacks, NaN for a NaN x). numba's np.interp
for a scalar allocates three arrays per call (np.asarray(x), the result, an empty slope table),
which made the table lookups most of a fused step (benchmarks/profile_fused.py).
`bracket(x, axis)`: the lower index of the cell holding x, clamped to [0, size - 2], as
np.searchsorted(axis, x) - 1 clamped (the bilinear inverter map).
xp / axis ascending.
"""

from __future__ import annotations

import math

import numpy as np

from dtwin_ros.models.jit import njit


@njit
def _last_at_or_below(x: float, xp: np.ndarray) -> int:
    """The largest j with xp[j] <= x, for xp[0] <= x <= xp[-1] (bisection)."""
    lo = 0
    hi = xp.shape[0]
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if x >= xp[mid]:
            lo = mid
        else:
            hi = mid
    return lo


@njit
def interp(x: float, xp: np.ndarray, fp: np.ndarray) -> float:
    """np.interp(x, xp, fp) for a scalar x (see the module docstring)."""
    n = xp.shape[0]
    if n == 0:
        raise ValueError('array of sample points is empty')
    if n != fp.shape[0]:
        raise ValueError('fp and xp are not of the same size.')
    if n == 1:
        return fp[0]
    if math.isnan(x):
        return x
    if x > xp[n - 1]:
        return fp[n - 1]
    if x < xp[0]:
        return fp[0]
    j = _last_at_or_below(x, xp)
    if j == n - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    y = slope * (x - xp[j]) + fp[j]
    if math.isnan(y):  # numpy: try from the other end, then a flat segment
        y = slope * (x - xp[j + 1]) + fp[j + 1]
        if math.isnan(y) and fp[j] == fp[j + 1]:
            y = fp[j]
    return y


@njit
def bracket(x: float, axis: np.ndarray) -> int:
    """min(max(np.searchsorted(axis, x) - 1, 0), axis.size - 2) for a clamped, non-NaN x."""
    n = axis.shape[0]
    lo = 0  # first index with axis[index] >= x is in [lo, hi]
    hi = n
    while lo < hi:
        mid = (lo + hi) >> 1
        if axis[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return min(max(lo - 1, 0), n - 2)

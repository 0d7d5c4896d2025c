"""What the ride fits share: a ride as plain arrays on a uniform grid (`Ride`, `uniform_ride`),
a fitted parameter with its standard error (`Estimate`), the covariance of a least-squares
solution (`covariance`) and the verdict on an ill-posed one (`IllPosedError`).

Ride arrays: t_s (s, from 0), speed_mps, voltage_v (pack terminal), current_a (paper sign: + =
discharge); all finite, t_s strictly increasing. The grid step is the log's median step clipped
to GRID_S; a gap longer than MAX_GAP_S is refused (split the log into rides first).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from dtwin_ros.errors import DtwinError

GRID_S = (0.1, 1.0)
MAX_GAP_S = 60.0  # the ride-log reader splits rides at longer gaps
MAX_REL_STDERR = 0.5  # a parameter known worse than +-50 % is not determined by the ride
MAX_CORRELATION = 0.995  # two parameters this correlated are not separated by the ride


class Ride(NamedTuple):
    t_s: np.ndarray
    speed_mps: np.ndarray
    voltage_v: np.ndarray
    current_a: np.ndarray
    name: str = 'ride'


class Estimate(NamedTuple):
    value: float
    stderr: float
    unit: str

    def as_dict(self) -> dict[str, float | str]:
        rel = self.stderr / abs(self.value) if self.value else math.inf
        return {'value': self.value, 'stderr': self.stderr, 'rel_stderr': rel, 'unit': self.unit}


class IllPosedError(Exception):
    """The ride does not determine the fit; the message says why in one line."""


def uniform_ride(ride: Ride) -> Ride:
    """`ride` linearly interpolated onto a uniform grid (the median step, clipped to GRID_S)."""
    t = np.asarray(ride.t_s, dtype=float)
    arrays = [np.asarray(a, dtype=float) for a in ride[1:4]]
    if t.size < 10:
        raise DtwinError(f'{ride.name}: {t.size} samples: too short to fit')
    if any(a.shape != t.shape for a in arrays):
        raise DtwinError(f'{ride.name}: the columns differ in length')
    for label, a in zip(('t_s', 'speed_mps', 'voltage_v', 'current_a'), (t, *arrays),
                        strict=True):
        if not np.all(np.isfinite(a)):
            raise DtwinError(f'{ride.name}: {label}: NaN or infinite value')
    steps = np.diff(t)
    if np.any(steps <= 0):
        raise DtwinError(f'{ride.name}: t_s must increase strictly')
    if steps.max() > MAX_GAP_S:
        k = int(np.argmax(steps))
        raise DtwinError(f'{ride.name}: a {steps[k]:.0f} s gap at t = {t[k]:.0f} s (more than '
                         f'{MAX_GAP_S:g} s): split the log into rides')
    dt = float(np.clip(np.median(steps), *GRID_S))
    grid = t[0] + np.arange(int(math.floor((t[-1] - t[0]) / dt)) + 1) * dt
    return Ride(grid - t[0], *(np.interp(grid, t, a) for a in arrays), ride.name)


def window(ride: Ride, mask: np.ndarray) -> Ride:
    return Ride(ride.t_s[mask], ride.speed_mps[mask], ride.voltage_v[mask], ride.current_a[mask],
                ride.name)


def covariance(jac: np.ndarray, residual: np.ndarray) -> tuple[np.ndarray, float]:
    """(covariance of the parameters, condition number of the column-scaled Jacobian) of a
    least-squares solution: s^2 (J^T J)^-1 with s^2 = RSS / (n - p)."""
    n, p = jac.shape
    scale = np.linalg.norm(jac, axis=0)
    scale[scale == 0] = 1.0
    js = jac / scale
    sv = np.linalg.svd(js, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    s2 = float(residual @ residual) / max(n - p, 1)
    cov_s = np.linalg.pinv(js.T @ js) * s2
    return cov_s / np.outer(scale, scale), cond


def worst_pair(cov: np.ndarray) -> tuple[int, int, float]:
    """(i, j, |corr|) of the most correlated pair of parameters."""
    sd = np.sqrt(np.maximum(np.diag(cov), 1e-300))
    corr = np.abs(cov / np.outer(sd, sd))
    np.fill_diagonal(corr, 0.0)
    i, j = np.unravel_index(int(np.argmax(corr)), corr.shape)
    return int(i), int(j), float(corr[i, j])

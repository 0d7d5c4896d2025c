"""What an HPPC fit produces, shared by the per-SoC fit (hppc.py) and the continuous-test fit
(hppc_continuous.py): one pulse's fit, the ECM arrays per direction, the whole result, and the
median/MAD outlier rule for repeats."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

DIRECTIONS = ('discharge', 'charge')
MIN_PULSE_S = 2.0
PRE_PULSE_REST_S = 1.0  # rest window before a pulse that gives its V_oc
MAD_OUTLIER_K = 3.0  # reject repeats further than K robust sigmas from the median


@dataclass
class PulseFit:
    """The fit of one pulse; t/v arrays are the (filtered) window, for plots and residuals."""

    source: str
    soc: float
    direction: str
    current_a: float
    r_s_ohm: float
    r_p_ohm: float
    tau_p_s: float
    rmse_v: float
    time_s: np.ndarray = field(repr=False)
    v_filtered_v: np.ndarray = field(repr=False)
    v_model_v: np.ndarray = field(repr=False)
    outlier: bool = False


@dataclass
class EcmArrays:
    r_s_ohm: np.ndarray
    r_p_ohm: np.ndarray
    tau_p_s: np.ndarray


@dataclass
class HppcResult:
    soc: np.ndarray  # fraction 0-1, ascending
    ocv_v: np.ndarray
    ecm: dict[str, EcmArrays]  # keyed by 'discharge' / 'charge'
    pulses: list[PulseFit]
    notes: list[str] = field(default_factory=list)  # what was handled, said plainly

    def __getitem__(self, direction: str) -> EcmArrays:
        return self.ecm[direction]


def reject_outliers(fits: Sequence[PulseFit]) -> list[PulseFit]:
    """Mark repeats with any parameter beyond MAD_OUTLIER_K robust sigmas; return the kept ones."""
    if len(fits) < 3:
        return list(fits)
    params = np.array([[f.r_s_ohm, f.r_p_ohm, f.tau_p_s] for f in fits])
    median = np.median(params, axis=0)
    sigma = 1.4826 * np.median(np.abs(params - median), axis=0)
    sigma = np.maximum(sigma, 1e-3 * np.abs(median))  # identical repeats: no division by 0
    bad = np.any(np.abs(params - median) > MAD_OUTLIER_K * sigma, axis=1)
    for f, b in zip(fits, bad, strict=True):
        f.outlier = bool(b)
    return [f for f, b in zip(fits, bad, strict=True) if not b]

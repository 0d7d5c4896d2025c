"""How closely a ride followed its target speed trace, and when it counts as missed.

Errors: bike speed at t_j+1 minus trace[j+1] (km/h) for every rider period j the run covered
(`trace_errors_kmh`; the records must fall on the rider grid, every `per_rider` records).
A trace is MISSED when the bike is slower than the trace by more than MISS_KMH for at least
MISS_S seconds in total: the powertrain could not keep up (pack power, current limit, torque
envelope). Being faster than the trace does not count: the twin has no mechanical brake (paper
Section 5.1) and coasts below the 10 km/h regeneration cut-in, so it overshoots every stop a
little whatever the design. Why these numbers: docs/STUDIES.md.
"""

from __future__ import annotations

import numpy as np

from dtwin_ros.models.run import RunResult

BAND_KMH = 2.0  # time_outside_2kmh_s, as `dtwin cycle` has always reported
MISS_KMH = 10.0  # shortfall that counts, km/h (trace_shortfall_kmh gives the largest one)
MISS_S = 30.0  # total time beyond MISS_KMH that makes the trace missed, s


def trace_errors_kmh(result: RunResult, trace_mps: np.ndarray, per_rider: int) -> np.ndarray:
    """Bike speed at t_j (j = 1..) minus trace[j], km/h, over the rider periods recorded."""
    speed_mps = result['vehicle_speed_mps'][per_rider::per_rider]
    steps = min(speed_mps.size, trace_mps.size - 1)
    return 3.6 * (speed_mps[:steps] - trace_mps[1:steps + 1])


def trace_verdict(error_kmh: np.ndarray, period_s: float) -> dict[str, float | bool]:
    """trace_rms_kmh, trace_max_kmh (|error|), time_outside_2kmh_s, trace_shortfall_kmh (the
    largest shortfall), trace_shortfall_s (time beyond MISS_KMH slower) and trace_missed."""
    if error_kmh.size == 0:
        return {'trace_rms_kmh': 0.0, 'trace_max_kmh': 0.0, 'time_outside_2kmh_s': 0.0,
                'trace_shortfall_kmh': 0.0, 'trace_shortfall_s': 0.0, 'trace_missed': False}
    shortfall_s = float(np.sum(error_kmh < -MISS_KMH) * period_s)
    return {
        'trace_rms_kmh': float(np.sqrt(np.mean(error_kmh ** 2))),
        'trace_max_kmh': float(np.max(np.abs(error_kmh))),
        'time_outside_2kmh_s': float(np.sum(np.abs(error_kmh) > BAND_KMH) * period_s),
        'trace_shortfall_kmh': float(max(0.0, -np.min(error_kmh))),
        'trace_shortfall_s': shortfall_s,
        'trace_missed': bool(shortfall_s >= MISS_S),
    }

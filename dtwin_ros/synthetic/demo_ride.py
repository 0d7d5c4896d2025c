"""A built-in synthetic ride for demos and benchmarks (no telemetry needed).

Repeating 120 s pattern at the rider rate: full-throttle launch, part-throttle cruise, an uphill
and a downhill stretch, electrical braking to a stop and a short stand-still, with a light
headwind. It exercises propulsion, current limiting, regeneration and the stop logic.
"""

from __future__ import annotations

import math

import numpy as np

from dtwin_ros.models.run import DriveInputs

PATTERN_S = 120


def synthetic_ride(duration_s: float = 600.0, rider_rate_hz: float = 1.0,
                   initial_soc: float = 0.8) -> DriveInputs:
    n = int(math.ceil(duration_s * rider_rate_hz))
    t = (np.arange(n) / rider_rate_hz) % PATTERN_S
    throttle = np.select(
        [t < 35, t < 60, t < 80, t < 95, t < 108],
        [1.0, 0.45, 0.7, 0.3, 0.0],
        default=0.0,
    )
    brake = ((t >= 95) & (t < 108)).astype(float)
    grade_rad = np.select([(t >= 60) & (t < 80), (t >= 80) & (t < 95)],
                          [math.atan(0.04), -math.atan(0.03)], default=0.0)
    headwind_mps = 1.5 + 0.5 * np.sin(2 * math.pi * np.arange(n) / (300 * rider_rate_hz))
    return DriveInputs(throttle, brake, grade_rad, headwind_mps, initial_soc, name='synthetic')

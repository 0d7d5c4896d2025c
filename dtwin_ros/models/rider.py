"""Rider model for drive cycles and trip generation: follows a target speed.

A PI controller on the speed error produces the throttle (0-1); the electrical brake (logical, as
the Roam Air's brake signal in Algorithm 1) is pressed when the bike is faster than the target by
more than a margin. Not from the paper (its twin replays recorded rider inputs); the forward-facing
models it cites [7-9] use the same PI driver.
"""

from __future__ import annotations

from typing import NamedTuple

from dtwin_ros.models.jit import njit


class RiderParams(NamedTuple):
    kp_per_mps: float  # throttle per m/s of speed error
    ki_per_m: float  # throttle per m of integrated speed error
    integral_limit_m: float  # anti-windup clamp on the integral, m
    brake_margin_mps: float  # brake when faster than the target by more than this, m/s


# Tuned on WMTC part 1 (`dtwin cycle`): kp 0.25 -> 0.4 and brake margin 1.5 -> 0.5 m/s take the
# trace's RMS speed error from 2.9 to 1.8 km/h (most of the rest is the coast from 10 km/h, where
# regeneration ends, to a stop: no mechanical brake in the twin, paper Section 5.1).
DEFAULT_RIDER = RiderParams(kp_per_mps=0.4, ki_per_m=0.04, integral_limit_m=20.0,
                            brake_margin_mps=0.5)


@njit
def rider_step(
    p: RiderParams, integral_m: float, target_mps: float, speed_mps: float, dt_s: float
) -> tuple[float, float, float]:
    """Returns (throttle 0-1, brake 0/1, new integral) for one rider period."""
    error = target_mps - speed_mps
    if error < -p.brake_margin_mps:
        return 0.0, 1.0, min(integral_m, 0.0)
    integral_m = min(max(integral_m + error * dt_s, -p.integral_limit_m), p.integral_limit_m)
    u = p.kp_per_mps * error + p.ki_per_m * integral_m
    return min(max(u, 0.0), 1.0), 0.0, integral_m

"""Rider model for drive cycles and trip generation: follows a target speed.

A PI controller on the speed error produces the throttle (0-1). When the bike is faster than the
target by more than a margin the rider brakes: the brake demand (0-1 of the vehicle's full-brake
deceleration, models/vehicle.py) grows with the excess speed; any demand presses the brake lever,
the Roam Air's logical brake signal of Algorithm 1 (regeneration first, friction for the rest).
Where the target is a stop, or the bike stands and the rider gives no throttle yet, the rider
holds the brake fully, so the bike stays put. Not from the
paper (its twin replays recorded rider inputs); the forward-facing models it cites [7-9] use the
same PI driver.
"""

from __future__ import annotations

from typing import NamedTuple

from dtwin_ros.models.jit import njit


class RiderParams(NamedTuple):
    kp_per_mps: float  # throttle per m/s of speed error
    ki_per_m: float  # throttle per m of integrated speed error
    integral_limit_m: float  # anti-windup clamp on the integral, m
    brake_margin_mps: float  # brake when faster than the target by more than this, m/s
    brake_gain_per_mps: float = 0.5  # brake demand per m/s faster than the target (estimate)
    stop_speed_mps: float = 0.3  # a target at or below this is a stop: the brake is held


# Tuned on WMTC part 1 (`dtwin cycle`): kp 0.25 -> 0.4 and brake margin 1.5 -> 0.5 m/s take the
# trace's RMS speed error from 2.9 to 1.8 km/h. Brake gain 0.5 per m/s: full demand 2 m/s over
# the target, a first-order speed loop of ~1 s at the full-brake deceleration of 2 m/s^2.
DEFAULT_RIDER = RiderParams(kp_per_mps=0.4, ki_per_m=0.04, integral_limit_m=20.0,
                            brake_margin_mps=0.5)


@njit
def rider_step(
    p: RiderParams, integral_m: float, target_mps: float, speed_mps: float, dt_s: float
) -> tuple[float, float, float]:
    """Returns (throttle 0-1, brake demand 0-1, new integral) for one rider period."""
    error = target_mps - speed_mps
    if target_mps <= p.stop_speed_mps and error >= -p.brake_margin_mps:
        return 0.0, 1.0, 0.0  # at a stop: hold the brake
    if error < -p.brake_margin_mps:
        return 0.0, min(1.0, -error * p.brake_gain_per_mps), min(integral_m, 0.0)
    integral_m = min(max(integral_m + error * dt_s, -p.integral_limit_m), p.integral_limit_m)
    u = p.kp_per_mps * error + p.ki_per_m * integral_m
    if u <= 0.0 and speed_mps <= p.stop_speed_mps:
        return 0.0, 1.0, integral_m  # stopped, no throttle yet: the brake stays on
    return min(max(u, 0.0), 1.0), 0.0, integral_m

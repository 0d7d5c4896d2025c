"""Closed-form solutions over a step for a current that follows the current loop's first-order lag
(eq. 18: i = a + b e, e = exp(-t / T_i)) and the shaft it drives (eq. 38 with a held load and
Coulomb friction that sticks at rest, as motor.shaft_acceleration): the engine that steps once a
rider period (engines/quasistatic.py) integrates with these. The friction brake (docs/BRAKES.md)
splits a step where its blend with regeneration changes form (brake_breaks); on each piece the
net torque is again of that form (piece_torque).

Net torque at the shaft: k + c1 e + c2 e^2 (torque eq. 37 is quadratic in the currents, so in e;
k = c0 - the held load, friction and viscous torque). Times in s from the step's start, speeds in
rad/s, inv_j = 1 / J (eq. 38). Every function is exact for that torque; the stop time is found
by bisection on the closed-form speed.
"""

from __future__ import annotations

import math

from dtwin_ros.models.jit import njit
from dtwin_ros.models.motor import friction_brake_nm

BISECTIONS = 40  # the stop time to h / 2^40


@njit
def quadratic_in_lag(f0: float, f_half: float, f1: float) -> tuple[float, float, float]:
    """(c0, c1, c2) of c0 + c1 e + c2 e^2 through f(e=0), f(1/2), f(1): a quantity quadratic in
    the currents i = a + b e (torque eq. 37, copper loss eq. 39) is quadratic in e."""
    c2 = 2.0 * (f1 - 2.0 * f_half + f0)
    return f0, f1 - f0 - c2, c2


@njit
def lag_integral(c0: float, c1: float, c2: float, lag_s: float, h_s: float) -> float:
    """Integral over [0, h] of c0 + c1 e + c2 e^2, e = exp(-t / lag)."""
    e_h = math.exp(-h_s / lag_s)
    return c0 * h_s + c1 * lag_s * (1.0 - e_h) + 0.5 * c2 * lag_s * (1.0 - e_h * e_h)


@njit
def speed_gain(k: float, c1: float, c2: float, lag_s: float, t_a: float, t: float,
                inv_j: float) -> float:
    """omega(t) - omega(t_a) while moving, net torque k + c1 e + c2 e^2 (k = c0 - resistance)."""
    ea = math.exp(-t_a / lag_s)
    et = math.exp(-t / lag_s)
    return (k * (t - t_a) + c1 * lag_s * (ea - et) + 0.5 * c2 * lag_s * (ea * ea - et * et)) \
        * inv_j


@njit
def angle_gain(w_a: float, k: float, c1: float, c2: float, lag_s: float, t_a: float, t: float,
                inv_j: float) -> float:
    """theta(t) - theta(t_a) while moving from speed w_a at t_a."""
    d = t - t_a
    ea = math.exp(-t_a / lag_s)
    et = math.exp(-t / lag_s)
    return w_a * d + (0.5 * k * d * d + c1 * lag_s * (ea * d - lag_s * (ea - et))
                      + 0.5 * c2 * lag_s * (ea * ea * d - 0.5 * lag_s * (ea * ea - et * et))) \
        * inv_j


@njit
def net_torque(k: float, c1: float, c2: float, lag_s: float, t: float) -> float:
    e = math.exp(-t / lag_s)
    return k + c1 * e + c2 * e * e


@njit
def sign_changes(k: float, c1: float, c2: float, lag_s: float, h_s: float) -> tuple[float, float]:
    """The times in (0, h) where the net torque k + c1 e + c2 e^2 changes sign, ascending; an
    absent one is 0 (first) or the first (second), so the pieces [0, z1], [z1, z2], [z2, h] are
    each monotone in speed."""
    r1 = math.nan
    r2 = math.nan
    if c2 == 0.0:
        if c1 != 0.0:
            r1 = -k / c1
    else:
        disc = c1 * c1 - 4.0 * c2 * k
        if disc >= 0.0:
            q = -0.5 * (c1 + math.copysign(math.sqrt(disc), c1))
            r1 = q / c2
            r2 = k / q if q != 0.0 else math.nan
    e_h = math.exp(-h_s / lag_s)
    z1 = -lag_s * math.log(r1) if e_h < r1 < 1.0 else math.nan
    z2 = -lag_s * math.log(r2) if e_h < r2 < 1.0 else math.nan
    if math.isnan(z1) or (not math.isnan(z2) and z2 < z1):
        z1, z2 = z2, z1
    if math.isnan(z1):
        return 0.0, 0.0
    if math.isnan(z2):
        return z1, z1
    return z1, z2


@njit
def shaft_motion(k: float, c1: float, c2: float, lag_s: float, w0: float, h_s: float,
            inv_j: float) -> tuple[float, float]:
    """(t_stop, t_go): the shaft moves from w0 over [0, t_stop], stands still (Coulomb friction,
    eq. 38) over [t_stop, t_go] and moves from rest over [t_go, h]; h, h: it never stops."""
    z1, z2 = sign_changes(k, c1, c2, lag_s, h_s)
    t_stop = h_s
    if w0 <= 0.0:
        t_stop = 0.0
    else:
        lo = 0.0
        for piece in range(3):
            hi = z1 if piece == 0 else (z2 if piece == 1 else h_s)
            if hi > lo and w0 + speed_gain(k, c1, c2, lag_s, 0.0, hi, inv_j) < 0.0:
                a, b = lo, hi
                for _ in range(BISECTIONS):
                    mid = 0.5 * (a + b)
                    if w0 + speed_gain(k, c1, c2, lag_s, 0.0, mid, inv_j) < 0.0:
                        b = mid
                    else:
                        a = mid
                t_stop = a
                break
            lo = max(lo, hi)
    if t_stop >= h_s:
        return h_s, h_s
    if net_torque(k, c1, c2, lag_s, t_stop) > 0.0:
        return t_stop, t_stop
    for z in (z1, z2):
        if z > t_stop and net_torque(k, c1, c2, lag_s, min(h_s, z + 1e-9)) > 0.0:
            return t_stop, z
    return t_stop, h_s


@njit
def speed_at(t: float, w0: float, t_stop: float, t_go: float, k: float, c1: float, c2: float,
              lag_s: float, inv_j: float) -> float:
    if t <= t_stop:
        return max(0.0, w0 + speed_gain(k, c1, c2, lag_s, 0.0, t, inv_j))
    if t < t_go:
        return 0.0
    return max(0.0, speed_gain(k, c1, c2, lag_s, t_go, t, inv_j))


@njit
def brake_breaks(c0: float, c1: float, c2: float, lag_s: float, brake_nm: float,
                 h_s: float) -> tuple[float, float, float, float]:
    """The times in (0, h) where the blend of the friction brake (motor.friction_brake_nm:
    regeneration first, friction for the rest) changes form: tau_e = c0 + c1 e + c2 e^2 crosses
    0 or -brake_nm; ascending, padded with h. Between them the net torque is again quadratic in
    e (piece_torque), so every closed form above holds piecewise."""
    if brake_nm <= 0.0:
        return h_s, h_s, h_s, h_s
    a1, a2 = sign_changes(c0, c1, c2, lag_s, h_s)
    b1, b2 = sign_changes(c0 + brake_nm, c1, c2, lag_s, h_s)
    z = (a1 if 0.0 < a1 < h_s else h_s, a2 if 0.0 < a2 < h_s else h_s,
         b1 if 0.0 < b1 < h_s else h_s, b2 if 0.0 < b2 < h_s else h_s)
    lo_a, hi_a = min(z[0], z[1]), max(z[0], z[1])
    lo_b, hi_b = min(z[2], z[3]), max(z[2], z[3])
    first, last = min(lo_a, lo_b), max(hi_a, hi_b)
    mid_1, mid_2 = max(lo_a, lo_b), min(hi_a, hi_b)
    return first, min(mid_1, mid_2), max(mid_1, mid_2), last


@njit
def piece_torque(c0: float, c1: float, c2: float, lag_s: float, resist_nm: float,
                 brake_nm: float, t_a: float, t_b: float) -> tuple[float, float, float]:
    """(k, c1', c2') of the net torque on [t_a, t_b] in the piece's own time t - t_a
    (e' = exp(-(t - t_a) / lag)): tau_e - resistance - the blended brake, whose form on a
    piece is fixed (motor.friction_brake_nm at its middle): the whole demand (tau_e >= 0),
    what regeneration leaves (demand + tau_e, so the net is -demand - resistance) or none."""
    e_a = math.exp(-t_a / lag_s)
    d1 = c1 * e_a
    d2 = c2 * e_a * e_a
    if brake_nm <= 0.0:
        return c0 - resist_nm, d1, d2
    mid = 0.5 * (t_b - t_a)
    tau_mid = net_torque(c0, d1, d2, lag_s, mid)
    b_mid = friction_brake_nm(brake_nm, 1.0, tau_mid)
    if b_mid >= brake_nm:
        return c0 - resist_nm - brake_nm, d1, d2
    if b_mid <= 0.0:
        return c0 - resist_nm, d1, d2
    return -brake_nm - resist_nm, 0.0, 0.0

"""Clarke and Park transforms (paper eq. 6-14), amplitude-invariant form.

Eq. 12 as printed, i_beta = sqrt(3)/2 (i_b - i_c), lacks the 2/3 factor that eq. 11 carries; the
amplitude-invariant pair that inverts eq. 8-10 is i_beta = (i_b - i_c) / sqrt(3), used here.
"""

from __future__ import annotations

import math

from dtwin_ros.models.jit import njit

SQRT3_2 = math.sqrt(3.0) / 2.0
INV_SQRT3 = 1.0 / math.sqrt(3.0)


@njit
def inverse_park(v_d: float, v_q: float, theta_e_rad: float) -> tuple[float, float]:
    """dq -> alpha-beta (eq. 6-7)."""
    c = math.cos(theta_e_rad)
    s = math.sin(theta_e_rad)
    return v_d * c - v_q * s, v_d * s + v_q * c


@njit
def inverse_clarke(x_alpha: float, x_beta: float) -> tuple[float, float, float]:
    """alpha-beta -> abc (eq. 8-10)."""
    return (
        x_alpha,
        -0.5 * x_alpha + SQRT3_2 * x_beta,
        -0.5 * x_alpha - SQRT3_2 * x_beta,
    )


@njit
def clarke(x_a: float, x_b: float, x_c: float) -> tuple[float, float]:
    """abc -> alpha-beta (eq. 11-12)."""
    return (2.0 / 3.0) * x_a - (1.0 / 3.0) * x_b - (1.0 / 3.0) * x_c, INV_SQRT3 * (x_b - x_c)


@njit
def park(x_alpha: float, x_beta: float, theta_e_rad: float) -> tuple[float, float]:
    """alpha-beta -> dq (eq. 13-14)."""
    c = math.cos(theta_e_rad)
    s = math.sin(theta_e_rad)
    return x_alpha * c + x_beta * s, -x_alpha * s + x_beta * c


@njit
def dq_to_abc(x_d: float, x_q: float, theta_e_rad: float) -> tuple[float, float, float]:
    """Inverse Park then inverse Clarke (eq. 6-10)."""
    x_alpha, x_beta = inverse_park(x_d, x_q, theta_e_rad)
    return inverse_clarke(x_alpha, x_beta)


@njit
def abc_to_dq(x_a: float, x_b: float, x_c: float, theta_e_rad: float) -> tuple[float, float]:
    """Clarke then Park (eq. 11-14)."""
    x_alpha, x_beta = clarke(x_a, x_b, x_c)
    return park(x_alpha, x_beta, theta_e_rad)

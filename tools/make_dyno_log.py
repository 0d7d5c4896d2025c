"""Write test/data/motor_dyno.csv: a synthetic dynamometer log of the Roam Air motor, computed by
an independent reference (scipy's DOP853 on eq. 34-35), for `dtwin component motor` tests.

The dynamometer ramps the shaft from standstill to 3000 rpm (omega_e = 1571 rad/s, the top speed)
over 1 s while the voltages step between the steady-state voltages of three operating points;
voltage and speed are held over each 0.5 ms log period (the convention `component motor`
documents). Logged: time_s, speed_rpm, v_d_v, v_q_v, phase voltages and currents with
theta_e_rad, i_d_a, i_q_a and the shaft torque torque_nm = tau_e (eq. 37) - tau_f (eq. 38).

    .venv/bin/python tools/make_dyno_log.py [OUT.csv]
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import yaml
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
PERIOD_S = 0.5e-3
DURATION_S = 1.0
TOP_RPM = 3000.0
POINTS_A = ((0.0, 60.0), (-20.0, 100.0), (-40.0, 160.0))  # (i_d, i_q) targets, one per third


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / 'test' / 'data' / 'motor_dyno.csv'
    m = yaml.safe_load((ROOT / 'config' / 'roam_air.yaml').read_text())['motor'][
        'ros__parameters']
    r, ld, lq, lam, pp = (m[k] for k in ('r_s_ohm', 'l_d_h', 'l_q_h', 'lambda_pm_wb',
                                         'pole_pairs'))
    n = int(round(DURATION_S / PERIOD_S)) + 1
    t = PERIOD_S * np.arange(n)
    rpm = TOP_RPM * t / DURATION_S
    omega_e = pp * rpm * math.pi / 30.0
    theta_e = np.concatenate(([0.0], np.cumsum(omega_e[:-1] * PERIOD_S)))
    target = np.array([POINTS_A[min(int(3 * x / DURATION_S), 2)] for x in t])
    v_d = r * target[:, 0] - omega_e * lq * target[:, 1]  # eq. 34-35 at di/dt = 0
    v_q = r * target[:, 1] + omega_e * (lam + ld * target[:, 0])
    i = np.zeros((n, 2))
    for k in range(n - 1):
        def rhs(_t, x, k=k):
            return [(v_d[k] - r * x[0] + omega_e[k] * lq * x[1]) / ld,
                    (v_q[k] - r * x[1] - omega_e[k] * ld * x[0] - omega_e[k] * lam) / lq]
        sol = solve_ivp(rhs, (0.0, PERIOD_S), i[k], method='DOP853', rtol=1e-11, atol=1e-9)
        i[k + 1] = sol.y[:, -1]
    torque = 1.5 * pp * (lam * i[:, 1] + (ld - lq) * i[:, 0] * i[:, 1])  # eq. 37
    omega_m = rpm * math.pi / 30.0
    torque -= m['coulomb_friction_nm'] * np.sign(rpm) + m['viscous_friction_nms'] * omega_m
    columns = {'time_s': t, 'speed_rpm': rpm, 'v_d_v': v_d, 'v_q_v': v_q, 'theta_e_rad': theta_e}
    for prefix, unit, x_d, x_q in (('v', 'v', v_d, v_q), ('i', 'a', i[:, 0], i[:, 1])):
        for phase, x in zip('abc', to_abc(x_d, x_q, theta_e), strict=True):
            columns[f'{prefix}_{phase}_{unit}'] = x
    columns.update({'i_d_a': i[:, 0], 'i_q_a': i[:, 1], 'torque_nm': torque})
    np.savetxt(out, np.column_stack(list(columns.values())), delimiter=',',
               header=','.join(columns), comments='', fmt='%.10g')
    print(f'wrote {out}: {n} samples')


def to_abc(x_d: np.ndarray, x_q: np.ndarray, theta_e: np.ndarray) -> tuple[np.ndarray, ...]:
    """Inverse Park and Clarke, amplitude-invariant (eq. 6-10)."""
    x_alpha = x_d * np.cos(theta_e) - x_q * np.sin(theta_e)
    x_beta = x_d * np.sin(theta_e) + x_q * np.cos(theta_e)
    half = math.sqrt(3.0) / 2.0
    return x_alpha, -0.5 * x_alpha + half * x_beta, -0.5 * x_alpha - half * x_beta


if __name__ == '__main__':
    main()

"""The motor's dq electrical model alone on a dynamometer log, speed imposed (paper eq. 34-37):
the engine of `dtwin component motor`.

    run_motor_only(params, time_s, v_d_v, v_q_v, speed_rpm, i_d0_a=0, i_q0_a=0) -> dict

Sample i's rotor-frame voltage and shaft speed (mechanical rpm) are held over [t_i, t_i+1), the
way a controller's command and a dynamometer's speed log apply; the currents are integrated
exactly over each interval (models/motor.py `electrical_step`, any sample rate). Returns per
sample 'i_d_a', 'i_q_a' (A), 'torque_e_nm' (eq. 37) and 'shaft_torque_nm' (tau_e less the
friction of eq. 38 at that speed: what a dynamometer's torque flange reads at steady speed).
"""

from __future__ import annotations

import math

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.motor import MotorParams, drive_currents


def run_motor_only(params: MotorParams, time_s: np.ndarray, v_d_v: np.ndarray,
                   v_q_v: np.ndarray, speed_rpm: np.ndarray, i_d0_a: float = 0.0,
                   i_q0_a: float = 0.0) -> dict[str, np.ndarray]:
    time_s = np.asarray(time_s, dtype=np.float64)
    series = {'v_d_v': v_d_v, 'v_q_v': v_q_v, 'speed_rpm': speed_rpm}
    for name, values in series.items():
        if np.shape(values) != time_s.shape:
            raise DtwinError(f'component motor: {name} has {np.size(values)} samples, time_s '
                             f'{time_s.size}')
        if not np.all(np.isfinite(values)):
            raise DtwinError(f'component motor: {name} has NaN or infinite samples')
    if time_s.size < 2 or np.any(np.diff(time_s) <= 0):
        raise DtwinError('component motor: time_s must be ascending with at least 2 samples')
    omega_m = np.asarray(speed_rpm, dtype=np.float64) * math.pi / 30.0
    i_d = np.empty(time_s.size)
    i_q = np.empty(time_s.size)
    torque = np.empty(time_s.size)
    i_d[0], i_q[0] = float(i_d0_a), float(i_q0_a)
    drive_currents(params, np.diff(time_s), np.asarray(v_d_v, dtype=np.float64),
                   np.asarray(v_q_v, dtype=np.float64), params.pole_pairs * omega_m, i_d, i_q,
                   torque)
    friction = params.coulomb_friction_nm * np.sign(omega_m) + params.viscous_friction_nms * omega_m
    return {'i_d_a': i_d, 'i_q_a': i_q, 'torque_e_nm': torque,
            'shaft_torque_nm': torque - friction}

"""`dtwin component motor CSV`: the motor's dq model (eq. 34-37) alone on a dynamometer log.

Inputs per sample: the shaft speed (speed_rpm, imposed: the dynamometer holds it) and the
voltages, rotor-frame (v_d_v, v_q_v) or phase (v_a_v, v_b_v, v_c_v) with the rotor angle
(theta_e_rad electrical, or theta_m_rad at the shaft), amplitude-invariant Park (eq. 11-14).
Sample i's voltage and speed hold over [t_i, t_i+1); the currents are integrated exactly over
each interval (engines/motor_only.py), from the first measured currents (else zero). Scored when
logged: i_d_a, i_q_a (or phase currents, turned to dq at the logged angle) and torque_nm (the
shaft torque: tau_e less the friction of eq. 38), MAE, RMSE, max, NRMSE, r.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.cli.common import fmt_r, pyplot, thin
from dtwin_ros.cli.component.output import report, write_outputs
from dtwin_ros.engines.motor_only import run_motor_only
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.measured import read_measured, score
from dtwin_ros.models.transforms import abc_to_dq
from dtwin_ros.params import TwinConfig, motor_params


def run(args: argparse.Namespace, config: TwinConfig, column_map: dict[str, str]) -> int:
    if args.engine != 'fused':
        raise DtwinError('component motor: runs the motor model alone (--engine fused); the '
                         'motor node integrates its own speed, a dynamometer imposes it')
    measured = read_measured(args.csv, 'motor', column_map, start_s=args.start_s,
                             duration_s=args.duration_s)
    mp = motor_params(config)
    cols, t_s = measured.columns, measured.time_s
    notes = list(measured.notes)
    theta_e = rotor_angle(cols, mp.pole_pairs)
    if 'v_d_v' in cols and 'v_q_v' in cols:
        v_d, v_q = cols['v_d_v'], cols['v_q_v']
    else:
        v_d, v_q = to_dq(cols['v_a_v'], cols['v_b_v'], cols['v_c_v'], theta_e)
        notes.append('phase voltages turned to dq at the logged rotor angle')
    measured_dq = None
    if 'i_d_a' in cols and 'i_q_a' in cols:
        measured_dq = cols['i_d_a'], cols['i_q_a']
    elif all(c in cols for c in ('i_a_a', 'i_b_a', 'i_c_a')) and theta_e is not None:
        measured_dq = to_dq(cols['i_a_a'], cols['i_b_a'], cols['i_c_a'], theta_e)
        notes.append('phase currents turned to dq at the logged rotor angle')
    i0 = (float(measured_dq[0][0]), float(measured_dq[1][0])) if measured_dq else (0.0, 0.0)
    out = run_motor_only(mp, t_s, v_d, v_q, cols['speed_rpm'], *i0)
    result: dict[str, Any] = {
        'component': 'motor', 'engine': args.engine, 'csv': str(args.csv),
        'steps': int(t_s.size - 1), 'samples': int(t_s.size),
        'duration_s': float(t_s[-1] - t_s[0]),
        'max_omega_e_dt': float(np.max(np.abs(cols['speed_rpm'][:-1]) * np.pi / 30.0
                                       * mp.pole_pairs * np.diff(t_s))),
        'i_d_rmse_a': None, 'i_q_rmse_a': None, 'torque_rmse_nm': None,
    }
    series = {'time_s': t_s, 'speed_rpm': cols['speed_rpm'], 'v_d_v': v_d, 'v_q_v': v_q,
              'predicted_i_d_a': out['i_d_a'], 'predicted_i_q_a': out['i_q_a'],
              'predicted_torque_nm': out['shaft_torque_nm']}
    parts = []
    if measured_dq is not None:
        for axis, values in zip(('d', 'q'), measured_dq, strict=True):
            s = score(out[f'i_{axis}_a'], values, 1.0, 'a')
            result[f'i_{axis}'] = s
            result[f'i_{axis}_rmse_a'] = s['rmse_a']
            series[f'measured_i_{axis}_a'] = values
            parts.append(f"i_{axis}: MAE {s['mae_a']:.2f} A, RMSE {s['rmse_a']:.2f} A, max "
                         f"{s['max_a']:.2f} A, r {fmt_r(s['r'])}")
    if 'torque_nm' in cols:
        s = score(out['shaft_torque_nm'], cols['torque_nm'], 1.0, 'nm')
        result['torque'] = s
        result['torque_rmse_nm'] = s['rmse_nm']
        series['measured_torque_nm'] = cols['torque_nm']
        parts.append(f"torque: RMSE {s['rmse_nm']:.2f} N m, r {fmt_r(s['r'])}")
    if not parts:
        notes.append('no measured currents or torque: not scored')
    if args.out:
        files = write_outputs(args.out, result, series, motor_plot)
        notes += [f'wrote {f}' for f in files]
    report(args, result, notes, '; '.join(parts + [
        f"{result['steps']:,} steps, omega_e dt up to {result['max_omega_e_dt']:.2f} rad"]))
    return 0


def rotor_angle(cols: dict[str, np.ndarray], pole_pairs: float) -> np.ndarray | None:
    """The electrical rotor angle from theta_e_rad or theta_m_rad (P theta_m), if logged."""
    if 'theta_e_rad' in cols:
        return cols['theta_e_rad']
    if 'theta_m_rad' in cols:
        return pole_pairs * cols['theta_m_rad']
    return None


def to_dq(x_a: np.ndarray, x_b: np.ndarray, x_c: np.ndarray, theta_e: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray]:
    """Clarke and Park (eq. 11-14) of each sample."""
    dq = np.array([abc_to_dq(float(a), float(b), float(c), float(th))
                   for a, b, c, th in zip(x_a, x_b, x_c, theta_e, strict=True)])
    return dq[:, 0], dq[:, 1]


def motor_plot(png: Path, series: dict[str, np.ndarray], result: dict[str, Any]) -> None:
    plt = pyplot()
    s = thin(series)
    t = s['time_s'] - s['time_s'][0]
    fig, (ax_i, ax_t, ax_w) = plt.subplots(3, 1, figsize=(10, 7), sharex=True,
                                           gridspec_kw={'height_ratios': [3, 2, 1.4]})
    for axis, color in (('d', 'tab:blue'), ('q', 'tab:red')):
        if f'measured_i_{axis}_a' in s:
            ax_i.plot(t, s[f'measured_i_{axis}_a'], color='0.4', lw=1)
        ax_i.plot(t, s[f'predicted_i_{axis}_a'], color=color, lw=1, label=f'i_{axis} predicted')
    ax_i.set_ylabel('current A (grey: measured)')
    ax_i.legend(fontsize=8)
    title = Path(result['csv']).name
    if result['i_q_rmse_a'] is not None:
        title += f": RMSE i_d {result['i_d_rmse_a']:.2f} A, i_q {result['i_q_rmse_a']:.2f} A"
    ax_i.set_title(title, fontsize=9)
    if 'measured_torque_nm' in s:
        ax_t.plot(t, s['measured_torque_nm'], color='0.4', lw=1, label='measured')
    ax_t.plot(t, s['predicted_torque_nm'], color='tab:green', lw=1, label='predicted')
    ax_t.set_ylabel('shaft torque N m')
    ax_t.legend(fontsize=8)
    ax_w.plot(t, s['speed_rpm'], color='0.3', lw=0.8)
    ax_w.set_ylabel('speed rpm')
    ax_w.set_xlabel('time s')
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)

"""Where the paper's 1 kHz current loop holds: the twin's FOC closed around the exact motor
plant at a held speed, run at 1 kHz (one current-loop step per fast step, the paper's setting)
and at 20 kHz (a real inverter's rate), for a torque step from standstill to top speed.

Prints, per electrical speed omega_e (and omega_e dt at 1 kHz) and current-loop lag T_i, the
largest difference of the dq currents between the two rates during the step (% of the step and
A), and writes docs/img/current_loop_rate.png. Numbers go to docs/MOTOR.md.

    .venv/bin/python tools/current_loop_study.py [--torque-nm 30] [--lags-s 0.5,0.02,0.005]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dtwin_ros.models import controller, motor
from dtwin_ros.models.current_loop import current_loop_step
from dtwin_ros.models.motor import MotorState
from dtwin_ros.models.recording import ENERGY_KEYS
from dtwin_ros.params import build_models, load_config

ROOT = Path(__file__).resolve().parents[1]
DT_S = 1e-3
STEPS = 1500  # 1.5 s: three lags T_i of the loop


def currents(models, omega_e: float, n: int, torque_nm: float) -> np.ndarray:
    cp = models.controller._replace(current_loop_steps=n)
    mp = models.motor._replace(inertia_kgm2=1e15, coulomb_friction_nm=0.0)  # a dynamometer
    cs = controller.initial_state(cp)._replace(torque_ref_nm=torque_nm)
    ms = MotorState(0.0, 0.0, omega_e / mp.pole_pairs, 0.0, 0.0, 0.0)
    mo = motor.output(mp, ms)
    energy = np.zeros(len(ENERGY_KEYS))
    out = np.empty((STEPS, 2))
    for k in range(STEPS):
        cs, _, ms, mo, _ = current_loop_step(cp, mp, models.vehicle, cs, ms, mo, 78.0, 0.0, 0.8,
                                             25.0, 0.0, DT_S, energy)
        out[k] = ms.i_d_a, ms.i_q_a
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--torque-nm', type=float, default=30.0)
    parser.add_argument('--lags-s', default='0.5,0.02,0.005',
                        help='current-loop lags T_i to study (0.5 s: Table 4)')
    parser.add_argument('--out', type=Path, default=ROOT / 'docs' / 'img' / 'current_loop_rate.png')
    args = parser.parse_args()
    base = build_models(load_config())
    speeds = np.arange(0.0, 1601.0, 200.0)
    lags = [float(x) for x in args.lags_s.split(',')]
    print(f'torque step 0 -> {args.torque_nm:g} N m at a held speed: max |i(1 kHz) - i(20 kHz)|'
          ' over the step, % of the step (A)')
    print(f'{"omega_e rad/s":>13s} {"omega_e dt":>10s} '
          + ' '.join(f'{"T_i " + format(lag, "g") + " s":>17s}' for lag in lags))
    table = {lag: [] for lag in lags}
    top = {}
    for omega_e in speeds:
        cells = []
        for lag in lags:
            models = base._replace(controller=base.controller._replace(current_lag_s=lag))
            paper = currents(models, omega_e, 1, args.torque_nm)
            real = currents(models, omega_e, 20, args.torque_nm)
            diff = float(np.hypot(*(paper - real).T).max())
            pct = 100.0 * diff / float(np.hypot(*real[-1]))
            table[lag].append(pct)
            cells.append(f'{pct:8.2f} ({diff:5.1f} A)')
            top[lag] = paper, real
        print(f'{omega_e:13.0f} {omega_e * DT_S:10.2f} ' + ' '.join(f'{c:>17s}' for c in cells))
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, (ax_e, ax_t) = plt.subplots(1, 2, figsize=(11, 4))
    for lag in lags:
        ax_e.plot(speeds * DT_S, table[lag], 'o-', label=f'T_i = {lag:g} s')
    ax_e.set_xlabel('omega_e dt at 1 kHz (rad per step)')
    ax_e.set_ylabel('max |i_1kHz - i_20kHz|, % of the step')
    ax_e.set_title(f'1 kHz vs 20 kHz current loop, exact plant, {args.torque_nm:g} N m step',
                   fontsize=9)
    ax_e.legend(fontsize=8)
    ax_e.grid(alpha=0.3)
    fast = lags[-1]
    paper, real = top[fast]
    t_s = DT_S * np.arange(1, STEPS + 1)
    for label, data, style in (('1 kHz', paper, '-'), ('20 kHz', real, '--')):
        ax_t.plot(t_s, data[:, 1], style, color='tab:red', label=f'i_q {label}')
        ax_t.plot(t_s, data[:, 0], style, color='tab:blue', label=f'i_d {label}')
    ax_t.set_xlim(0.0, min(1.5, 20 * fast))
    ax_t.set_xlabel('time s')
    ax_t.set_ylabel('current A')
    ax_t.set_title(f'T_i = {fast:g} s at omega_e = {speeds[-1]:.0f} rad/s (top speed)',
                   fontsize=9)
    ax_t.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=90)
    print(f'wrote {args.out}')


if __name__ == '__main__':
    main()

"""`dtwin component vehicle CSV`: the road-load model (eq. 41-46) alone on a measured speed.

Inputs per sample: speed (speed_mps, speed_kmh or motor_rpm), optional grade_rad and headwind_mps,
held onto the rider steps (1 s by default) as the node graph holds them. Predicted per rider step:
the load force at the wheel F_l (rolling + slope + aerodynamic, eq. 41-44) and the load torque at
the motor (eq. 46). Scored (N) against a measured force: the load_force_n column (dynamometer,
force logger), or with --coastdown the road load a coast-down shows,
F = -m_eff dv/dt - tau_f N / r_wheel (m_eff = J_motor (N / r_wheel)^2 with J_motor of eq. 51's
loaded drivetrain, tau_f the motor's Coulomb friction), on the samples where the bike moves.
Also reported: distance, road-load work (Wh, acceleration excluded) and Wh/km.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.cli.common import fmt_r, pyplot, thin
from dtwin_ros.cli.component.output import report, write_outputs
from dtwin_ros.engines.component import hold_at, run_component
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.measured import read_measured, score
from dtwin_ros.params import TwinConfig, build_models, rates


def run(args: argparse.Namespace, config: TwinConfig, column_map: dict[str, str]) -> int:
    if args.mass_kg is not None:
        config = config.with_overrides({'*': {'gross_mass_kg': args.mass_kg}})
    measured = read_measured(args.csv, 'vehicle', column_map, start_s=args.start_s,
                             duration_s=args.duration_s)
    models = build_models(config)
    vp = models.vehicle
    dt_s, spr = rates(config)
    shaft_per_mps = vp.sprocket_ratio / vp.wheel_radius_m
    cols, t_s = measured.columns, measured.time_s
    if 'motor_rpm' in cols:
        name, omega = 'motor_rpm', cols['motor_rpm'] * math.pi / 30.0
    else:
        name = 'speed_mps' if 'speed_mps' in cols else 'speed_kmh'
        omega = cols[name] * (1.0 if name == 'speed_mps' else 1.0 / 3.6) * shaft_per_mps
    if np.any(omega < 0):
        raise DtwinError(f'{args.csv}: column {name}: negative speed (first at t='
                         f'{t_s[np.flatnonzero(omega < 0)[0]]:.3f} s)')
    signals = {'motor_speed_rad_s': omega}
    signals.update({k: cols[k] for k in ('grade_rad', 'headwind_mps') if k in cols})
    out = run_component('vehicle', config, signals, t_s, engine=args.engine)
    rider_dt_s = dt_s * spr
    at_s = t_s[0] + rider_dt_s * np.arange(out['load_force_n'].size)
    speed_mps = hold_at(t_s, omega, at_s) / shaft_per_mps
    force_n = out['load_force_n']
    moving = speed_mps > 0
    distance_m = float(np.sum(speed_mps) * rider_dt_s)
    work_wh = float(np.sum(np.where(moving, force_n * speed_mps, 0.0)) * rider_dt_s / 3600.0)
    result: dict[str, Any] = {
        'component': 'vehicle', 'engine': args.engine, 'csv': str(args.csv),
        'steps': int(force_n.size), 'samples': int(t_s.size), 'duration_s': float(t_s[-1] - t_s[0]),
        'distance_m': distance_m, 'road_load_work_wh': work_wh,
        'wh_per_km': work_wh / (distance_m / 1000.0) if distance_m > 0 else None,
        'mean_load_force_n': float(np.mean(force_n[moving])) if np.any(moving) else 0.0,
        'gross_mass_kg': vp.mass_kg, 'reference': None,
    }
    series = {'time_s': out['time_s'], 'speed_mps': speed_mps,
              'predicted_load_force_n': force_n, 'predicted_load_torque_nm': out['load_torque_nm']}
    reference = measured_force(args, cols, t_s, omega / shaft_per_mps, models, at_s)
    notes = list(measured.notes)
    if reference is not None:
        label, ref_n, use = reference
        if np.count_nonzero(use) < 2:
            raise DtwinError(f'{args.csv}: fewer than 2 rider steps to score ({label})')
        result.update(score(force_n[use], ref_n[use], 1.0, 'n'), reference=label,
                      scored_steps=int(np.count_nonzero(use)))
        series['measured_load_force_n'] = np.where(use, ref_n, np.nan)
        line = (f"F_l: MAE {result['mae_n']:.1f} N, RMSE {result['rmse_n']:.1f} N, max "
                f"{result['max_n']:.1f} N, r {fmt_r(result['r'])} against {label}; ")
    else:
        notes.append('no measured force (load_force_n column or --coastdown): not scored')
        line = ''
    line += (f"{distance_m / 1000:.2f} km, road-load work {work_wh:.1f} Wh "
             f"({result['steps']} rider steps, {args.engine})")
    if args.out:
        files = write_outputs(args.out, result, series, vehicle_plot)
        notes += [f'wrote {f}' for f in files]
    report(args, result, notes, line)
    return 0


def measured_force(args: argparse.Namespace, cols: dict[str, np.ndarray], t_s: np.ndarray,
                   speed_mps: np.ndarray, models: Any, at_s: np.ndarray
                   ) -> tuple[str, np.ndarray, np.ndarray] | None:
    """(label, measured F_l per rider step, steps to score) or None (module doc)."""
    moving = hold_at(t_s, speed_mps, at_s) > 0
    if 'load_force_n' in cols:
        return 'load_force_n column', hold_at(t_s, cols['load_force_n'], at_s), moving
    if not args.coastdown:
        return None
    vp, mp = models.vehicle, models.motor
    gear_m = vp.wheel_radius_m / vp.sprocket_ratio
    m_eff_kg = mp.inertia_kgm2 / gear_m ** 2
    accel = np.gradient(speed_mps, t_s)
    force_n = -m_eff_kg * accel - mp.coulomb_friction_nm / gear_m
    return (f'coast-down -m_eff dv/dt - tau_f N/r (m_eff {m_eff_kg:.1f} kg)',
            hold_at(t_s, force_n, at_s), moving)


def vehicle_plot(png: Path, series: dict[str, np.ndarray], result: dict[str, Any]) -> None:
    plt = pyplot()
    s = thin(series)
    t_min = (s['time_s'] - s['time_s'][0]) / 60.0
    fig, (ax_f, ax_v) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    if 'measured_load_force_n' in s:
        ax_f.plot(t_min, s['measured_load_force_n'], color='0.4', lw=1,
                  label=f"measured ({result['reference']})")
    ax_f.plot(t_min, s['predicted_load_force_n'], color='tab:red', lw=1, label='predicted')
    ax_f.set_ylabel('road load F_l N (eq. 44)')
    ax_f.legend(fontsize=8)
    title = f"{Path(result['csv']).name}: {result['distance_m'] / 1000:.2f} km"
    if result['reference']:
        title += f", RMSE {result['rmse_n']:.1f} N, r {fmt_r(result['r'])}"
    ax_f.set_title(title, fontsize=9)
    ax_v.plot(t_min, s['speed_mps'] * 3.6, color='0.3', lw=0.8)
    ax_v.set_ylabel('measured speed km/h')
    ax_v.set_xlabel('time min')
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)

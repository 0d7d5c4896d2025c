"""`dtwin component {battery,vehicle,motor} CSV`: one twin component alone on measured data
(Table 11).

battery: the measured current drives the battery (zero-order hold of each logged sample onto the
fast step, 1 ms by default, uneven sampling and repeated stamps handled); the
predicted terminal voltage is scored against the measured one at every logged sample: MAE, RMSE,
largest |error| (mV), NRMSE, Pearson r, and the SoC it ends at. Initial SoC: --initial-soc, else
the OCV map inverted at the last sample of the rest the log starts with (the paper initialises
from the first measured voltage, Section 5.2). Engines: fused (one compiled loop of the battery
kernel) or composed (the battery node with a component player); both give the same V_t up to
the float32 of the ROS message.

vehicle: the measured speed drives the vehicle's road-load model (eq. 41-46) at the rider rate;
it predicts the load force at the wheel and the torque at the motor, the road-load energy and
distance. With a measured load_force_n column (a dynamometer, a coast-down: m dv/dt) the force is
scored the same way (N).

motor: a dynamometer log (speed imposed, voltages in) drives the motor's dq model; the
currents and the shaft torque are scored (A, N m) when logged (docs/MOTOR.md).

Code: reading in io/measured.py, the fused loop in engines/battery_only.py, the node graph in
engines/component.py, outputs in cli/component_output.py.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.cli.component_output import fmt_r, note, pyplot, report, thin, write_outputs
from dtwin_ros.cli.import_csv import _pairs
from dtwin_ros.engines.battery_only import rest_soc, run_battery_only
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.measured import read_measured, score
from dtwin_ros.models.battery import BatteryParams
from dtwin_ros.params import TwinConfig, battery_params, config_layers, load_config, rates
from dtwin_ros.progress import Progress

REST_C_RATE = 0.01  # |I| <= C/100 counts as rest for the initial SoC
ENGINES = ('fused', 'composed')


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'component', help='run one component (battery, vehicle, motor) alone on measured data '
        'and score it (paper Table 11)', description=__doc__.split('\n\n')[0] if __doc__ else None)
    sub = parser.add_subparsers(dest='role', metavar='COMPONENT')
    sub.required = True

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument('csv', type=Path, metavar='CSV', help='measured signals (.csv or .csv.gz)')
        p.add_argument('--config', type=Path, action='append', default=[], metavar='YAML',
                       help='parameter file layered over config/roam_air.yaml (repeatable: '
                       'later files override earlier ones)')
        p.add_argument('--map', action='append', default=[], metavar='THEIRS=OURS',
                       help="rename a CSV column to one of ours, e.g. --map 'Time(s)=time_s' "
                       '(repeatable)')
        p.add_argument('--start-s', type=float, help='use samples from this time (file time, s)')
        p.add_argument('--duration-s', type=float, help='use this many seconds from the start')
        p.add_argument('--engine', choices=ENGINES, default='fused',
                       help='fused: one compiled loop (default, fast); composed: the ROS node '
                       'with a component player (slow)')
        p.add_argument('--out', type=Path, metavar='DIR',
                       help='write predicted.csv, the plot (PNG) and score.json here')
        p.add_argument('--json', action='store_true', help='print the score as JSON')
        p.set_defaults(func=run)

    p = sub.add_parser(
        'battery', help='measured current in, terminal voltage scored',
        description='Drive the battery with a measured current and score the terminal voltage. '
        'CSV columns: time_s (s), current_a (A, + = discharge), voltage_v (V), optional soc '
        '(0-1); other names through --map.', epilog=__doc__.split('\n\n')[1] if __doc__ else None)
    common(p)
    p.add_argument('--capacity-ah', type=float, help='capacity, A h (default: from --config)')
    p.add_argument('--initial-soc', type=float,
                   help='initial SoC 0-1 (default: from the first rested voltage via the OCV map)')
    p.add_argument('--current-positive', choices=('discharge', 'charge'), default='discharge',
                   help='which direction the CSV counts positive (cyclers: charge)')
    p.add_argument('--current-unit', choices=('A', 'mA'), default='A')
    p.add_argument('--voltage-unit', choices=('V', 'mV'), default='V')

    p = sub.add_parser(
        'vehicle', help='measured speed in, road load (force, torque, energy) out',
        description='Drive the vehicle road-load model with a measured speed. CSV columns: '
        'time_s (s), speed_mps, speed_kmh or motor_rpm; optional grade_rad, headwind_mps, '
        'load_force_n (a measured load force to score against, N).',
        epilog=__doc__.split('\n\n')[2] if __doc__ else None)
    common(p)
    p.add_argument('--mass-kg', type=float, help='gross mass, kg (default: from --config)')
    p.add_argument('--coastdown', action='store_true',
                   help='the log is a coast-down (no drive, no brake): score the road load '
                   'against the measured one, -m_eff dv/dt - tau_f N / r_wheel')

    p = sub.add_parser(
        'motor', help='dynamometer log in (speed, voltages), currents and torque scored',
        description='Drive the motor dq model with logged voltages at an imposed shaft speed. '
        'CSV columns: time_s (s), speed_rpm (shaft), v_d_v and v_q_v (V) or v_a_v, v_b_v, '
        'v_c_v with theta_e_rad (or theta_m_rad); optional i_d_a, i_q_a (or i_a_a, i_b_a, '
        'i_c_a) and torque_nm (shaft, N m) to score.',
        epilog=__doc__.split('\n\n')[3] if __doc__ else None)
    common(p)


def run(args: argparse.Namespace) -> int:
    config = load_config(*config_layers(args.config))
    column_map = _pairs(args.map, '--map')
    if args.role == 'battery':
        return _battery(args, config, column_map)
    if args.role == 'motor':
        from dtwin_ros.cli.component_motor import motor
        return motor(args, config, column_map)
    from dtwin_ros.cli.component_vehicle import vehicle
    return vehicle(args, config, column_map)


def _battery(args: argparse.Namespace, config: TwinConfig, column_map: dict[str, str]) -> int:
    if args.capacity_ah is not None:
        config = config.with_overrides({'battery': {'capacity_ah': args.capacity_ah}})
    if args.initial_soc is not None and not 0.0 <= args.initial_soc <= 1.0:
        raise DtwinError(f'--initial-soc {args.initial_soc:g}: must be within 0-1')
    measured = read_measured(
        args.csv, 'battery', column_map,
        current_sign=-1.0 if args.current_positive == 'charge' else 1.0,
        current_scale=1e-3 if args.current_unit == 'mA' else 1.0,
        voltage_scale=1e-3 if args.voltage_unit == 'mV' else 1.0,
        start_s=args.start_s, duration_s=args.duration_s)
    params = battery_params(config)
    dt_s, _ = rates(config)
    t_s, i_a, v_meas = (measured.time_s, measured.columns['current_a'],
                        measured.columns['voltage_v'])
    notes = list(measured.notes)
    notes.append(f'current held over each sample (zero-order hold) onto the {dt_s * 1e3:g} ms '
                 'step')
    if args.initial_soc is not None:
        soc0, soc_from = args.initial_soc, '--initial-soc'
    else:
        soc0, v_rest, t_rest = rest_soc(params, t_s, i_a, v_meas,
                                        REST_C_RATE * params.capacity_ah)
        soc_from = f'OCV map at the rested voltage {v_rest:.4f} V (t={t_rest:.1f} s)'
    notes.append(f'initial SoC {soc0:.4f} from {soc_from}')
    for text in notes:  # before a run that may take a while
        note(text)
    notes = []
    record = np.minimum(np.round((t_s - t_s[0]) / dt_s), np.floor((t_s[-1] - t_s[0]) / dt_s
                                                                  + 1e-9)).astype(np.int64)
    progress = Progress(dt_s=dt_s, label=f'component battery {args.csv.name}')
    if args.engine == 'fused':
        run_ = run_battery_only(params, t_s, i_a, dt_s, soc0, record_steps=record,
                                progress=lambda done, total: progress.update(done, total))
        v_pred, soc_pred, steps = run_.voltage_v, run_.soc, run_.steps
    else:
        from dtwin_ros.engines.component import run_component
        out = run_component('battery', config, {'current_a': i_a}, t_s, initial_soc=soc0)
        v_pred, soc_pred = out['voltage_v'][record], out['soc'][record]
        steps = out['voltage_v'].size - 1
    progress.finish()
    result: dict[str, Any] = {
        'component': 'battery', 'engine': args.engine, 'csv': str(args.csv),
        **score(v_pred, v_meas, 1e3, 'mv'),
        'soc_start': soc0, 'soc_end': float(soc_pred[-1]),
        'soc_change_pct': 100.0 * (float(soc_pred[-1]) - soc0),
        'steps': int(steps), 'samples': int(t_s.size), 'duration_s': float(t_s[-1] - t_s[0]),
        'capacity_ah': params.capacity_ah, 'initial_soc_from': soc_from,
    }
    result.update(map_coverage(params, soc_pred, v_pred, v_meas))
    if result['samples_outside_map']:
        notes.append(f"{result['samples_outside_map']} samples with the SoC outside the OCV "
                     f"map ({params.soc_axis[0]:.2f}-{params.soc_axis[-1]:.2f}), where V_oc is "
                     f"held at the map's end; inside it: RMSE {result['rmse_in_map_mv']:.1f} mV, "
                     f"max {result['max_in_map_mv']:.1f} mV")
    if 'soc' in measured.columns:
        soc_m = measured.columns['soc'][np.isfinite(measured.columns['soc'])]
        result['measured_soc_change_pct'] = 100.0 * float(soc_m[-1] - soc_m[0])
    series = {'time_s': t_s, 'current_a': i_a, 'measured_voltage_v': v_meas,
              'predicted_voltage_v': v_pred, 'error_mv': (v_pred - v_meas) * 1e3,
              'predicted_soc': soc_pred}
    if args.out:
        files = write_outputs(args.out, result, series, battery_plot)
        notes += [f'wrote {f}' for f in files]
    report(args, result, notes, f"V_t: MAE {result['mae_mv']:.1f} mV, RMSE "
           f"{result['rmse_mv']:.1f} mV, max {result['max_mv']:.1f} mV, r {fmt_r(result['r'])}; "
           f"SoC {soc0:.3f} -> {result['soc_end']:.3f} ({result['steps']:,} steps, "
           f"{args.engine})")
    return 0


def map_coverage(params: BatteryParams, soc: np.ndarray, v_pred: np.ndarray,
                 v_meas: np.ndarray) -> dict[str, Any]:
    """How many scored samples lie outside the SoC range of the OCV map (eq. 26 holds V_oc at its
    ends there), and the error over the samples inside it (mV)."""
    inside = (soc >= params.soc_axis[0] - 1e-9) & (soc <= params.soc_axis[-1] + 1e-9)
    err_mv = (v_pred[inside] - v_meas[inside]) * 1e3
    return {'samples_outside_map': int(np.count_nonzero(~inside)),
            'rmse_in_map_mv': float(np.sqrt(np.mean(err_mv ** 2))) if err_mv.size else None,
            'max_in_map_mv': float(np.max(np.abs(err_mv))) if err_mv.size else None}


def battery_plot(png: Path, series: dict[str, np.ndarray], result: dict[str, Any]) -> None:
    plt = pyplot()
    s = thin(series)
    t_h = (s['time_s'] - s['time_s'][0]) / 3600.0
    fig, (ax_v, ax_e, ax_i) = plt.subplots(3, 1, figsize=(10, 7), sharex=True,
                                           gridspec_kw={'height_ratios': [3, 2, 1.4]})
    ax_v.plot(t_h, s['measured_voltage_v'], color='0.4', lw=1, label='measured')
    ax_v.plot(t_h, s['predicted_voltage_v'], color='tab:red', lw=1, label='predicted')
    ax_v.set_ylabel('terminal voltage V')
    ax_v.legend(fontsize=8)
    ax_v.set_title(f"{Path(result['csv']).name}: RMSE {result['rmse_mv']:.1f} mV, MAE "
                   f"{result['mae_mv']:.1f} mV, max {result['max_mv']:.1f} mV, r "
                   f"{fmt_r(result['r'])} ({result['engine']})", fontsize=9)
    ax_e.plot(t_h, s['error_mv'], color='tab:blue', lw=0.8)
    ax_e.axhline(0.0, color='0.6', lw=0.6)
    ax_e.set_ylabel('predicted - measured mV')
    ax_i.plot(t_h, s['current_a'], color='0.3', lw=0.8)
    ax_i.set_ylabel('current A (+ discharge)')
    ax_i.set_xlabel('time h')
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)


"""`dtwin component battery CSV`: the measured current drives the battery, the predicted
terminal voltage is scored against the measured one (the sub-command's doc: __init__.py)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.cli.common import fmt_r, pyplot, thin
from dtwin_ros.cli.component.output import note, report, write_outputs
from dtwin_ros.engines.component import run_component
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.measured import read_measured, score
from dtwin_ros.models.battery import BatteryParams
from dtwin_ros.models.battery_alone import rest_soc
from dtwin_ros.params import TwinConfig, battery_params, rates
from dtwin_ros.progress import Progress

REST_C_RATE = 0.01  # |I| <= C/100 counts as rest for the initial SoC


def run(args: argparse.Namespace, config: TwinConfig, column_map: dict[str, str]) -> int:
    if args.capacity_ah is not None:
        config = config.with_overrides({'battery': {'capacity_ah': args.capacity_ah}})
    if args.initial_soc is not None and not 0.0 <= args.initial_soc <= 1.0:
        raise DtwinError(f'--initial-soc {args.initial_soc:g}: must be within 0-1')
    measured = read_measured(
        args.csv, 'battery', column_map,
        current_sign=args.current_sign,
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
    out = run_component('battery', config, {'current_a': i_a}, t_s, engine=args.engine,
                        initial_soc=soc0, record_steps=record,
                        progress=lambda done, total: progress.update(done, total))
    v_pred, soc_pred, steps = out['voltage_v'], out['soc'], int(record[-1])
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


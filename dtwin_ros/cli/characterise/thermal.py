"""`dtwin characterise thermal LOG --config CELL.yaml --ambient-c T`: the battery's heat capacity
and h A from a log of current, voltage and surface temperature (characterisation/thermal.py).

LOG columns: time_s (s), current_a (A, + = discharge), voltage_v (V), temperature_c (deg C);
other names through --map. The ECM of --config gives the heat; the initial SoC comes from the
rest the log starts with (OCV map) unless --initial-soc. Writes battery_thermal.yaml
(heat_capacity_j_per_k, heat_transfer_w_per_k, ambient_temperature_c) for --config, and the fit
plot; reports the residual (RMSE, max, peak error, K) and the fitted voltage RMSE (mV).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.characterisation.thermal import fit_thermal
from dtwin_ros.cli.common import pairs
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.measured import read_measured, temperature_score
from dtwin_ros.models.battery_alone import rest_soc
from dtwin_ros.params import battery_params, config_layers, load_config

REST_C_RATE = 0.01  # |I| <= C/100 counts as rest for the initial SoC (as component battery)
CP_LITERATURE_J_PER_GK = (0.8, 1.3)  # Li-ion cells, c_p 0.8-1.3 J/(g K) (sanity range)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('log', type=Path, metavar='LOG', help='CSV (.csv or .csv.gz): time_s, '
                   'current_a, voltage_v, temperature_c')
    p.add_argument('--config', type=Path, action='append', default=[], metavar='YAML',
                   help='the cell (or pack) parameter file, layered over config/roam_air.yaml '
                   '(repeatable)')
    p.add_argument('--ambient-c', type=float, required=True,
                   help='ambient (chamber) temperature during the log, deg C')
    p.add_argument('--map', action='append', default=[], metavar='THEIRS=OURS',
                   help='rename a CSV column to one of ours (repeatable)')
    p.add_argument('--initial-soc', type=float,
                   help='initial SoC 0-1 (default: from the rest the log starts with)')
    p.add_argument('--mass-kg', type=float,
                   help='cell (or pack) mass, kg: the fitted C is also given as c_p J/(g K)')


def fit(args: argparse.Namespace) -> tuple[dict[str, Any], list[str], dict[str, float],
                                           Any]:
    """(results JSON, summary lines, fragment parameters, plot(png, plt))."""
    if not np.isfinite(args.ambient_c) or not -60.0 <= args.ambient_c <= 100.0:
        raise DtwinError(f'--ambient-c {args.ambient_c:g}: outside -60..100 deg C')
    if args.mass_kg is not None and not args.mass_kg > 0:
        raise DtwinError(f'--mass-kg {args.mass_kg:g}: must be > 0')
    if args.initial_soc is not None and not 0.0 <= args.initial_soc <= 1.0:
        raise DtwinError(f'--initial-soc {args.initial_soc:g}: must be within 0-1')
    config = load_config(*config_layers(args.config))
    params = battery_params(config)
    measured = read_measured(args.log, 'battery', pairs(args.map, '--map'))
    if 'temperature_c' not in measured.columns:
        raise DtwinError(f'{args.log}: missing column temperature_c (a log of the cell\'s '
                         'surface temperature; rename with --map THEIRS=temperature_c)')
    t_s, i_a = measured.time_s, measured.columns['current_a']
    temp_c, v_meas = measured.columns['temperature_c'], measured.columns['voltage_v']
    if args.initial_soc is not None:
        soc0 = args.initial_soc
    else:
        soc0 = rest_soc(params, t_s, i_a, v_meas, REST_C_RATE * params.capacity_ah)[0]
    res = fit_thermal(params, t_s, i_a, temp_c, args.ambient_c, soc0)
    v_err_mv = (res.voltage_v - v_meas)[1:] * 1e3
    results: dict[str, Any] = {
        'log': str(args.log), 'ambient_c': args.ambient_c, 'initial_soc': soc0,
        'heat_capacity_j_per_k': res.heat_capacity_j_per_k,
        'heat_capacity_se_j_per_k': res.heat_capacity_se_j_per_k,
        'heat_transfer_w_per_k': res.heat_transfer_w_per_k,
        'heat_transfer_se_w_per_k': res.heat_transfer_se_w_per_k,
        'time_constant_s': res.time_constant_s, 'mean_heat_w': res.heat_w,
        **temperature_score(res.predicted_c, temp_c, i_a, REST_C_RATE * params.capacity_ah),
        'voltage_rmse_mv': float(np.sqrt(np.mean(v_err_mv ** 2))),
        'samples': int(t_s.size), 'duration_s': float(t_s[-1] - t_s[0]),
        'notes': measured.notes,
    }
    summary = [f'C = {res.heat_capacity_j_per_k:.4g} +- {res.heat_capacity_se_j_per_k:.2g} J/K, '
               f'h A = {res.heat_transfer_w_per_k:.4g} +- {res.heat_transfer_se_w_per_k:.2g} '
               f'W/K (time constant {res.time_constant_s:.0f} s), mean heat {res.heat_w:.3g} W',
               f'temperature: RMSE {res.rmse_c:.3f} K, max {res.max_error_c:.3f} K, peak '
               f'{results["temperature_peak_error_c"]:+.3f} K (measured peak '
               f'{results["temperature_peak_measured_c"]:.2f} C); V_t RMSE '
               f'{results["voltage_rmse_mv"]:.1f} mV']
    if args.mass_kg is not None:
        cp = res.heat_capacity_j_per_k / (args.mass_kg * 1e3)
        results['specific_heat_j_per_gk'] = cp
        lo, hi = CP_LITERATURE_J_PER_GK
        verdict = 'within' if lo <= cp <= hi else 'OUTSIDE'
        summary.append(f'c_p = {cp:.3f} J/(g K) for {args.mass_kg * 1e3:g} g: {verdict} the '
                       f'Li-ion range {lo:g}-{hi:g} J/(g K)')
    fragment = {'heat_capacity_j_per_k': res.heat_capacity_j_per_k,
                'heat_transfer_w_per_k': res.heat_transfer_w_per_k,
                'ambient_temperature_c': args.ambient_c}

    def plot(png: Path, plt: Any) -> None:
        th = (t_s - t_s[0]) / 3600.0
        fig, (ax_t, ax_e) = plt.subplots(2, 1, figsize=(10, 6), sharex=True,
                                         gridspec_kw={'height_ratios': [3, 1.5]})
        ax_t.plot(th, temp_c, color='0.4', lw=1, label='measured (surface)')
        ax_t.plot(th, res.predicted_c, color='tab:red', lw=1, label='lumped model, fitted')
        ax_t.axhline(args.ambient_c, color='0.7', lw=0.6, ls='--', label='ambient')
        ax_t.set_ylabel('temperature deg C')
        ax_t.legend(fontsize=8)
        ax_t.set_title(f'{args.log.name}: C {res.heat_capacity_j_per_k:.3g} J/K, hA '
                       f'{res.heat_transfer_w_per_k:.3g} W/K, RMSE {res.rmse_c:.2f} K',
                       fontsize=9)
        ax_e.plot(th, res.predicted_c - temp_c, color='tab:blue', lw=0.8)
        ax_e.axhline(0.0, color='0.6', lw=0.6)
        ax_e.set_ylabel('model - measured K')
        ax_e.set_xlabel('time h')
        fig.tight_layout()
        fig.savefig(png, dpi=90)
        plt.close(fig)

    return results, summary, fragment, plot

"""`dtwin characterise {hppc,coastdown,motor}`: paper Section 4 fits from lab data.

Each sub-command prints a residual summary (or, with --json, the results as JSON on stdout
and the summary on stderr); with --out DIR it writes a ROS 2 parameter-file YAML fragment,
CSV tables and a PNG of fit vs data there (--plot FILE puts the PNG elsewhere).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from dtwin_ros.characterisation import coastdown, hppc, motor_tests


@dataclass
class Outcome:
    results: dict  # the --json output
    summary: list[str]  # residual summary lines
    node: str  # YAML top key, as in config/roam_air.yaml
    params: dict[str, float | str]  # its ros__parameters
    provenance: str
    plot: Callable[[Path], None]  # draws fit vs data into a PNG
    yaml_name: str = ''  # default: <node>.yaml

OVERRIDE_FLAGS = {  # CLI flag -> coastdown.VEHICLE_DEFAULTS key
    'mass_kg': 'mass_kg', 'frontal_area_m2': 'frontal_area_m2',
    'air_density': 'air_density_kgpm3', 'wheel_radius_m': 'wheel_radius_m',
    'sprocket_ratio': 'sprocket_ratio', 'inertia_kgm2': 'drivetrain_inertia_kgm2',
    'tau_f_nm': 'coulomb_friction_nm',
}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser('characterise', help='fit battery, coast-down and motor '
                                   'parameters from test data (paper Section 4)')
    sub = parser.add_subparsers(dest='what', metavar='TEST')
    sub.required = True

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument('--out', type=Path, help='write YAML fragment, CSVs and PNG here')
        p.add_argument('--plot', type=Path, help='PNG of fit vs data (default: in --out)')
        p.add_argument('--json', action='store_true', help='print the results as JSON')
        p.set_defaults(func=run)

    p = sub.add_parser('hppc', help='OCV map and Thevenin ECM from hppc_socNNN.csv[.gz] files')
    p.add_argument('dir', type=Path, help='directory of HPPC files')
    common(p)
    d = coastdown.VEHICLE_DEFAULTS
    p = sub.add_parser('coastdown', help='tau_f (--unloaded) or C_d and C_rr from coast-downs')
    p.add_argument('files', type=Path, nargs='+', help='runs: time_s,speed_mps|motor_rpm CSVs')
    p.add_argument('--unloaded', action='store_true', help='rear wheel lifted: fit tau_f')
    p.add_argument('--mass-kg', type=float, help=f'gross mass (default {d["mass_kg"]})')
    p.add_argument('--frontal-area-m2', type=float,
                   help=f'frontal area (default {d["frontal_area_m2"]})')
    p.add_argument('--air-density', type=float,
                   help=f'air density kg/m^3 (default {d["air_density_kgpm3"]})')
    p.add_argument('--wheel-radius-m', type=float, help=f'default {d["wheel_radius_m"]}')
    p.add_argument('--sprocket-ratio', type=float, help=f'default {d["sprocket_ratio"]}')
    p.add_argument('--inertia-kgm2', type=float,
                   help='drivetrain inertia at the motor (eq. 51; loaded J = m (r/N)^2 + this; '
                   f'default {d["drivetrain_inertia_kgm2"]})')
    p.add_argument('--tau-f-nm', type=float,
                   help=f'Coulomb friction for eq. 54 (default {d["coulomb_friction_nm"]})')
    common(p)
    p = sub.add_parser('motor', help='R_s, L_d, L_q, lambda_pm from DC/locked-rotor/back-EMF CSV')
    p.add_argument('file', type=Path, help='motor test CSV (see characterisation/motor_tests)')
    common(p)


def run(args: argparse.Namespace) -> int:
    out = {'hppc': _hppc, 'coastdown': _coastdown, 'motor': _motor}[args.what](args)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        path = args.out / (out.yaml_name or f'{out.node}.yaml')
        path.write_text(yaml_fragment(out.node, out.params, out.provenance))
        out.summary.append(f'wrote {path}')
    png = args.plot or (args.out / f'{args.what}_fit.png' if args.out else None)
    if png:
        out.plot(png)
        out.summary.append(f'wrote {png}')
    if args.json:
        print(json.dumps(out.results, indent=2))
    print('\n'.join(out.summary), file=sys.stderr if args.json else sys.stdout)
    return 0


def yaml_fragment(node: str, params: dict, provenance: str) -> str:
    """`node: ros__parameters: key: value` with flat keys (numbers or plain strings)."""
    lines = [f'# provenance: {provenance}', f'{node}:', '  ros__parameters:']
    for key, value in params.items():
        text = value if isinstance(value, str) else f'{float(value):.7g}'
        lines.append(f'    {key}: {text}')
    return '\n'.join(lines) + '\n'


def _agg_pyplot() -> ModuleType:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _hppc(args: argparse.Namespace) -> Outcome:
    res = hppc.fit_directory(args.dir)
    ecm = {d: {'r_s_ohm': res[d].r_s_ohm.tolist(), 'r_p_ohm': res[d].r_p_ohm.tolist(),
               'tau_p_s': res[d].tau_p_s.tolist()} for d in hppc.DIRECTIONS}
    results = {'soc': res.soc.tolist(), 'ocv_v': res.ocv_v.tolist(), **ecm}
    summary = ['  soc  ocv_v  dir        I_a   r_s_mohm r_p_mohm tau_p_s rmse_mv']
    for f in res.pulses:
        summary.append(f'{f.soc:5.2f} {float(np.interp(f.soc, res.soc, res.ocv_v)):6.2f}  '
                       f'{f.direction:9s} {f.current_a:6.1f} {f.r_s_ohm * 1e3:8.2f} '
                       f'{f.r_p_ohm * 1e3:8.2f} {f.tau_p_s:7.2f} {f.rmse_v * 1e3:7.2f}'
                       + ('  outlier' if f.outlier else ''))
    # as in config/roam_air.yaml: map files relative to the YAML file (both written to --out)
    params = {'ocv_map_file': 'battery_ocv.csv', 'ecm_map_file': 'battery_ecm.csv'}
    if args.out:
        for path in hppc.write_config_csvs(
                res, args.out, f'dtwin characterise hppc {args.dir} (paper Section 4.1 method, '
                'dtwin_ros.characterisation.hppc)'):
            summary.append(f'wrote {path}')

    def plot(png: Path) -> None:
        plt = _agg_pyplot()
        socs = sorted({f.soc for f in res.pulses})
        fig, axes = plt.subplots(len(socs), 2, figsize=(10, 1.8 * len(socs)), squeeze=False)
        for f in res.pulses:
            ax = axes[socs.index(f.soc), hppc.DIRECTIONS.index(f.direction)]
            step = max(1, len(f.time_s) // 400)
            ax.plot(f.time_s[::step], f.v_filtered_v[::step], '.', ms=2, color='0.5')
            ax.plot(f.time_s, f.v_model_v, 'r-', lw=1)
            ax.set_title(f'SoC {f.soc:.0%} {f.direction} {abs(f.current_a):.0f} A', fontsize=8)
        axes[-1, 0].set_xlabel('time_s')
        axes[-1, 1].set_xlabel('time_s')
        fig.supylabel('terminal voltage V (grey: filtered data, red: eq. 1 + eq. 47 fit)')
        fig.tight_layout()
        fig.savefig(png, dpi=80)
        plt.close(fig)

    return Outcome(results, summary, 'battery', params,
                   f'dtwin characterise hppc {args.dir} (paper Section 4.1)', plot)


def _coastdown(args: argparse.Namespace) -> Outcome:
    overrides = {key: getattr(args, flag) for flag, key in OVERRIDE_FLAGS.items()
                 if getattr(args, flag) is not None}
    res = coastdown.fit_runs(args.files, args.unloaded, overrides)
    results = res.as_dict()
    if res.unloaded:
        params = {'coulomb_friction_nm': res.tau_f_nm}
        summary = ['run  alpha_m_radps2  tau_f_nm  rmse_radps']
        summary += [f'{r.source}  {r.alpha_m_radps2:.3f}  {r.tau_f_nm:.4f}  {r.rmse:.3f}'
                    for r in res.runs]
        summary.append(f'tau_f_nm = {res.tau_f_nm:.4f} +- {res.tau_f_nm_std:.4f} (eq. 51)')
    else:
        params = {'drag_coefficient': res.cd, 'rolling_resistance_coefficient': res.crr}
        summary = ['run  A  B_radps2  cd  crr  rmse_radps2']
        summary += [f'{r.source}  {r.a_coef:.5f}  {r.b_coef_radps2:.4f}  {r.cd:.4f}  '
                    f'{r.crr:.5f}  {r.rmse:.3f}' for r in res.runs]
        summary.append(f'cd = {res.cd:.4f} +- {res.cd_std:.4f} (eq. 53), '
                       f'crr = {res.crr:.5f} +- {res.crr_std:.5f} (eq. 54)')
    if args.out:
        path = args.out / 'coastdown_runs.csv'
        args.out.mkdir(parents=True, exist_ok=True)
        with open(path, 'w') as fh:
            fh.write(f'# provenance: dtwin characterise coastdown, parameters {res.params}\n'
                     'file,alpha_m_radps2,a_coef,b_coef_radps2,tau_f_nm,cd,crr,rmse\n')
            for r in res.runs:
                fh.write(f'{r.source},{r.alpha_m_radps2},{r.a_coef},{r.b_coef_radps2},'
                         f'{r.tau_f_nm},{r.cd},{r.crr},{r.rmse}\n')
        summary.append(f'wrote {path}')

    def plot(png: Path) -> None:
        plt = _agg_pyplot()
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for r in res.runs:
            x = r.time_s if res.unloaded else r.v_bike_mps ** 2
            line, = ax.plot(x, r.measured, '.', ms=2, alpha=0.5)
            ax.plot(x, r.fitted, '-', color=line.get_color(), lw=1)
        ax.set_xlabel('time_s' if res.unloaded else 'v_bike^2 (m/s)^2')
        ax.set_ylabel('omega_m rad/s (eq. 51 line)' if res.unloaded
                      else '-alpha_m rad/s^2 (eq. 52 fit)')
        fig.tight_layout()
        fig.savefig(png, dpi=80)
        plt.close(fig)

    # node names as in config/roam_air.yaml: tau_f belongs to the motor, C_d and C_rr to vehicle
    provenance = (f'dtwin characterise coastdown{" --unloaded" if res.unloaded else ""} '
                  f'{" ".join(map(str, args.files))} (eq. {"51" if res.unloaded else "52-54"}, '
                  f'parameters {res.params})')
    if res.unloaded:
        return Outcome(results, summary, 'motor', params, provenance, plot, 'motor_friction.yaml')
    return Outcome(results, summary, 'vehicle', params, provenance, plot)


def _motor(args: argparse.Namespace) -> Outcome:
    res = motor_tests.fit_motor_tests(args.file)
    results = res.as_dict()
    estimates = {'r_s_ohm': res.r_s, 'l_d_h': res.l_d, 'l_q_h': res.l_q,
                 'lambda_pm_wb': res.lambda_pm}
    summary = ['parameter  mean  std  n  (spread of repeats)']
    summary += [f'{k}  {e.mean:.6g}  {e.std:.3g}  {len(e.values)}' for k, e in estimates.items()]
    if args.out:
        path = args.out / 'motor_params.csv'
        args.out.mkdir(parents=True, exist_ok=True)
        with open(path, 'w') as fh:
            fh.write(f'# provenance: dtwin characterise motor {args.file} (eq. 48-50)\n'
                     'parameter,mean,std,n\n')
            for k, e in estimates.items():
                std = '' if math.isnan(e.std) else repr(e.std)
                fh.write(f'{k},{e.mean!r},{std},{len(e.values)}\n')
        summary.append(f'wrote {path}')

    def plot(png: Path) -> None:
        plt = _agg_pyplot()
        fig, axes = plt.subplots(1, 4, figsize=(12, 3))
        for ax, (k, e) in zip(axes, estimates.items(), strict=True):
            ax.plot(range(1, len(e.values) + 1), e.values, 'o')
            ax.axhline(e.mean, color='r')
            ax.set_title(k, fontsize=9)
            ax.set_xlabel('repeat')
        fig.tight_layout()
        fig.savefig(png, dpi=80)
        plt.close(fig)

    return Outcome(results, summary, 'motor', dict(results),
                   f'dtwin characterise motor {args.file} (eq. 48-50)', plot)

"""`dtwin characterise {hppc,coastdown,motor,regen,ride}`: paper Section 4 fits from test data
and a twin fitted to ordinary ride logs (ride.py).

Each sub-command prints a residual summary (or, with --json, the results as JSON on stdout
and the summary on stderr); with --out DIR it writes a ROS 2 parameter-file YAML fragment,
CSV tables and a PNG of fit vs data there (--plot FILE puts the PNG elsewhere). coastdown and
regen take the vehicle parameters they need from --config (default config/roam_air.yaml).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from dtwin_ros.characterisation import coastdown, motor_tests, regen
from dtwin_ros.cli.characterise import hppc as characterise_hppc
from dtwin_ros.cli.characterise import ride as characterise_ride
from dtwin_ros.cli.common import pyplot
from dtwin_ros.errors import DtwinError
from dtwin_ros.params import config_layers, load_config, yaml_fragment


@dataclass
class Outcome:
    results: dict  # the --json output
    summary: list[str]  # residual summary lines
    node: str  # YAML top key, as in config/roam_air.yaml
    params: dict[str, float | str]  # its ros__parameters
    provenance: str
    plot: Callable[[Path], None]  # draws fit vs data into a PNG
    yaml_name: str = ''  # default: <node>.yaml
    more_nodes: dict | None = None  # further YAML blocks {node: ros__parameters}

MOTOR_CSV_HELP = """\
motor test CSV (one row per reading, repeats are rows, blank cells where a column does not
apply, '#' lines are comments):
  test,axis,v_rms_v,i_rms_a,r_line_ohm,freq_hz,v_emf_line_rms_v,speed_rpm,pole_pairs
  dc,,,,0.0078,,,,                   line-to-line DC resistance (eq. 48)
  locked_rotor,d,0.500,20.0,,50,,,   phase V and I RMS at the supply frequency (eq. 49)
  back_emf,,,,,,38.5,3000,5          open-circuit line-to-line V RMS at a speed (eq. 50)
"""

OVERRIDE_FLAGS = {  # CLI flag -> (coastdown.CONFIG_KEYS key, what it is)
    'mass_kg': ('mass_kg', 'gross mass, kg'),
    'frontal_area_m2': ('frontal_area_m2', 'frontal area, m^2'),
    'air_density': ('air_density_kgpm3', 'air density, kg/m^3'),
    'wheel_radius_m': ('wheel_radius_m', 'rear wheel radius, m'),
    'sprocket_ratio': ('sprocket_ratio', 'sprocket ratio N'),
    'inertia_kgm2': ('drivetrain_inertia_kgm2', 'drivetrain inertia at the motor, kg m^2 '
                     '(eq. 51; loaded J = m (r/N)^2 + this)'),
    'tau_f_nm': ('coulomb_friction_nm', 'Coulomb friction for eq. 54, N m'),
}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'characterise', help='fit battery, motor, coast-down and regenerative braking parameters '
        'from test data (paper Section 4)',
        description='Fit twin parameters from test data (paper Section 4); each TEST writes a '
        'YAML fragment for config/roam_air.yaml with --out.')
    sub = parser.add_subparsers(dest='what', metavar='TEST')
    sub.required = True

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument('--out', type=Path, help='write YAML fragment, CSVs and PNG here')
        p.add_argument('--plot', type=Path, help='PNG of fit vs data (default: in --out)')
        p.add_argument('--json', action='store_true', help='print the results as JSON')
        p.set_defaults(func=run)

    def config_flag(p: argparse.ArgumentParser) -> None:
        p.add_argument('--config', type=Path, action='append', default=[], metavar='YAML',
                       help='parameter file giving the vehicle parameters, layered over '
                       'config/roam_air.yaml (repeatable: later files override earlier ones)')

    p = sub.add_parser('hppc', help='OCV map and Thevenin ECM from hppc_socNNN.csv[.gz] files '
                       'or one continuous cycler test per temperature (Section 4.1)')
    characterise_hppc.add_arguments(p)
    common(p)
    p = sub.add_parser('coastdown', help='tau_f (--unloaded) or C_d and C_rr from coast-downs '
                       '(Section 4.4, eq. 51-54)',
                       description='Coast-down fits (Section 4.4). Vehicle parameters come from '
                       '--config; each flag below overrides one of them.')
    p.add_argument('files', type=Path, nargs='+', help='runs: time_s,speed_mps|motor_rpm CSVs')
    p.add_argument('--unloaded', action='store_true', help='rear wheel lifted: fit tau_f')
    config_flag(p)
    for flag, (key, what) in OVERRIDE_FLAGS.items():
        node, name = coastdown.CONFIG_KEYS[key]
        p.add_argument(f'--{flag.replace("_", "-")}', dest=flag, type=float,
                       help=f'{what} (default: {node}.{name} of --config)')
    common(p)
    p = sub.add_parser('motor', help='R_s, L_d, L_q, lambda_pm from DC/locked-rotor/back-EMF CSV '
                       '(Section 4.2)', epilog=MOTOR_CSV_HELP,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('file', type=Path, help='motor test CSV, one row per reading (below)')
    common(p)
    p = sub.add_parser('regen', help='regenerative torque envelope, SoC thresholds and minimum '
                       'speed from braking/coasting trip bags (Section 4.3, Figure 14)',
                       description='Regenerative braking from telemetry trip bags (Section 4.3): '
                       'torque by eq. 38 per braking event, binned by initial speed; SoC '
                       'threshold, SoC of full regeneration, minimum speed; coasting check. '
                       'Writes torque_envelope_regen.csv and controller_regen.yaml with --out.')
    p.add_argument('bags', type=Path, nargs='+', metavar='BAG',
                   help='trip bags (rosbag2 directory or .mcap) with braking and coasting runs')
    config_flag(p)
    p.add_argument('--mass-kg', type=float,
                   help='gross mass (default: the bag metadata gross_mass_kg, else --config)')
    p.add_argument('--events', action='store_true',
                   help='also print one line per braking and coasting event')
    common(p)
    p = sub.add_parser('ride', help='battery ECM, road load and drivetrain efficiency from '
                       'ordinary ride logs (least squares on V-I and the power balance)',
                       description='Fit a twin to ordinary rides (no bench): the pack\'s R_s, '
                       'one RC pair, the OCV offset and capacity where the rides allow, the '
                       'road load (C_rr, C_d A; mass from --config) and the drivetrain '
                       'efficiency in motoring and regen, with standard errors; an ill-posed fit '
                       'says why. With --train-s the rest of each ride is predicted and scored '
                       'beside a naive baseline.')
    characterise_ride.add_arguments(p)
    p.set_defaults(func=characterise_ride.run)


def run(args: argparse.Namespace) -> int:
    handlers = {'hppc': _hppc, 'coastdown': _coastdown, 'motor': _motor, 'regen': _regen}
    out = handlers[args.what](args)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        path = args.out / (out.yaml_name or f'{out.node}.yaml')
        text = yaml_fragment(out.node, out.params, out.provenance)
        for node, params in (out.more_nodes or {}).items():
            text += '\n'.join(yaml_fragment(node, params, '').splitlines()[1:]) + '\n'
        path.write_text(text)
        out.summary.append(f'wrote {path}')
    png = args.plot or (args.out / f'{args.what}_fit.png' if args.out else None)
    if png:
        out.plot(png)
        out.summary.append(f'wrote {png}')
    if args.json:
        print(json.dumps(out.results, indent=2))
    print('\n'.join(out.summary), file=sys.stderr if args.json else sys.stdout)
    return 0


def _layers(paths: list[Path]) -> str:
    return ' + '.join(str(p) for p in config_layers(paths))


def _hppc(args: argparse.Namespace) -> Outcome:
    fits = characterise_hppc.fit_paths(args)
    summary = characterise_hppc.summary_lines(fits)
    provenance = (f'dtwin characterise hppc {" ".join(map(str, args.paths))} (paper Section 4.1 '
                  'method, dtwin_ros.characterisation.hppc/hppc_continuous)')
    # as in config/roam_air.yaml: map files relative to the YAML file (both written to --out)
    params = characterise_hppc.fragment_params(fits[0])
    yaml_name = 'battery.yaml' if len(fits) > 1 else f'battery{fits[0].tag}.yaml'
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        written, params = characterise_hppc.write_outputs(fits, args.out, provenance)
        summary += [f'wrote {path}' for path in written]
    return Outcome(characterise_hppc.results_json(fits), summary, 'battery', params, provenance,
                   lambda png: characterise_hppc.plot(fits, png, pyplot()), yaml_name)


def _coastdown(args: argparse.Namespace) -> Outcome:
    overrides = {key: getattr(args, flag) for flag, (key, _) in OVERRIDE_FLAGS.items()
                 if getattr(args, flag) is not None}
    for flag, (key, _) in OVERRIDE_FLAGS.items():
        if key in overrides and not overrides[key] > 0:  # named by its flag, not its key
            raise DtwinError(f'--{flag.replace("_", "-")} must be > 0, got {overrides[key]:g}')
    config = load_config(*config_layers(args.config))
    res = coastdown.fit_runs(args.files, args.unloaded, overrides, config)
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
        plt = pyplot()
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
                  f'parameters {res.params} from {_layers(args.config)} and flags)')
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
    blocks = motor_tests.config_blocks(res)
    summary.append('updates the motor node and the controller\'s own model of the motor '
                   '(controller.' + ', '.join(blocks['controller']) + ') with the same values')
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
        plt = pyplot()
        fig, axes = plt.subplots(1, 4, figsize=(12, 3))
        for ax, (k, e) in zip(axes, estimates.items(), strict=True):
            ax.plot(range(1, len(e.values) + 1), e.values, 'o')
            ax.axhline(e.mean, color='r')
            ax.set_title(k, fontsize=9)
            ax.set_xlabel('repeat')
        fig.tight_layout()
        fig.savefig(png, dpi=80)
        plt.close(fig)

    return Outcome(results, summary, 'motor', blocks['motor'],
                   f'dtwin characterise motor {args.file} (eq. 48-50; motor and controller)', plot,
                   more_nodes={'controller': blocks['controller']})


def _value(x: float, fmt: str) -> str:
    return format(x, fmt) if math.isfinite(x) else '-'


def regen_event_table(res: regen.RegenResult) -> list[str]:
    """One line per event (--events), '-' where a value was not measured."""
    lines = ['bag  kind  onset_s  onset_kmh  soc_pct  window_kmh  torque_nm  charge_a  regen_pct  '
             'cutoff_kmh  note']
    for e in res.braking + res.coasting:
        window = (f'{e.start_kmh:.1f}-{e.end_kmh:.1f}' if math.isfinite(e.start_kmh) else '-')
        lines.append(f'{Path(e.source).name}  {e.kind}  {e.t_onset_s:.1f}  {e.onset_kmh:.1f}  '
                     f'{_value(100.0 * e.soc, ".1f")}  {window}  {_value(e.torque_nm, ".2f")}  '
                     f'{_value(e.charge_current_a, ".2f")}  {_value(e.regen_pct, ".0f")}  '
                     f'{_value(e.cutoff_kmh, ".1f")}  {e.note or "-"}')
    return lines


def regen_summary(res: regen.RegenResult, events: bool = False) -> list[str]:
    """What the bags showed and what they did not, in words (per-event table with --events)."""
    measured = [e for e in res.braking if math.isfinite(e.torque_nm)]
    regenerating = [e for e in measured if e.regen]
    bags = len({e.source for e in res.braking + res.coasting})
    lines = regen_event_table(res) + [''] if events else []
    lines.append(f'{len(res.braking)} braking events in {bags} bag(s): {len(measured)} slowed '
                 f'{regen.WINDOW_KMH:g} km/h with the brake held (measured), '
                 f'{len(regenerating)} of them regenerated; {len(res.coasting)} coasting events')
    lines.append('regenerative torque by initial speed (eq. 38, events with full regeneration):')
    lines += [f'  {v:4.0f} km/h  {t:7.2f} N m  ({n} event{"s" if n != 1 else ""})'
              for v, t, n in zip(res.speed_kmh, res.torque_nm, res.events_per_bin, strict=True)]
    known = [e.soc for e in regenerating if math.isfinite(e.soc)]
    if res.soc_threshold is not None and res.soc_threshold_bracket is not None:
        low, high = res.soc_threshold_bracket
        lines.append(f'SoC threshold: {100 * res.soc_threshold:.1f} % (regeneration up to '
                     f'{100 * low:.1f} %, none from {100 * high:.1f} %)')
    elif known:
        lines.append(f'SoC threshold: not observed; every measured braking event regenerated, '
                     f'up to SoC {100 * max(known):.1f} % (the threshold lies above)')
    else:
        lines.append('SoC threshold: not observed (no SoC known at the braking events)')
    if res.full_regen_below_soc is not None:
        lines.append(f'full regeneration: at and below SoC {100 * res.full_regen_below_soc:.1f} %')
    else:
        lines.append('full regeneration: not observed at any SoC')
    if res.min_speed_kmh is None:
        lines.append('minimum speed of regeneration: not observed (no event braked until '
                     'regeneration stopped)')
    elif res.min_speed_bracket_kmh is not None:
        low, high = res.min_speed_bracket_kmh
        lines.append(f'minimum speed of regeneration: {res.min_speed_kmh:.1f} km/h (stopped at '
                     f'{low:.1f} km/h, still on at {high:.1f} km/h one rider period before)')
    else:
        lines.append(f'minimum speed of regeneration: {res.min_speed_kmh:.1f} km/h (highest '
                     'cut-off speed)')
    coasts = [e for e in res.coasting if e.regen]
    if coasts:
        peak = max(e.peak_charge_current_a for e in res.coasting)
        lines.append(f'coasting: regeneration in {len(coasts)} of {len(res.coasting)} events '
                     f'(charging up to {peak:.1f} A); the paper saw none without the brake')
    else:
        lines.append(f'coasting: no regeneration in {len(res.coasting)} events (as in the paper)')
    skipped = Counter(e.note for e in res.braking if not math.isfinite(e.torque_nm) and e.note)
    if skipped:
        lines.append('not measured: ' + '; '.join(f'{n} braking events: {note}'
                                                  for note, n in skipped.most_common()))
    if not events:
        lines.append('per event: --events (or regen_events.csv with --out)')
    return lines


def _regen(args: argparse.Namespace) -> Outcome:
    res = regen.characterise(args.bags, load_config(*config_layers(args.config)), args.mass_kg)
    results = res.as_dict()
    summary = regen_summary(res, args.events)
    summary += [f'warning: {w}' for w in res.warnings]
    provenance = (f'dtwin characterise regen {" ".join(map(str, args.bags))} (Section 4.3, '
                  f'eq. 38, Figure 14; parameters from {_layers(args.config)}: {res.params})')
    params: dict[str, float | str] = {'regen_envelope_file': 'torque_envelope_regen.csv'}
    if res.soc_threshold is not None:
        params['soc_threshold'] = res.soc_threshold
    if res.min_speed_kmh is not None:
        params['regen_min_speed_kmh'] = res.min_speed_kmh
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        for path in (regen.write_envelope_csv(res, args.out / 'torque_envelope_regen.csv',
                                              provenance),
                     regen.write_events_csv(res, args.out / 'regen_events.csv')):
            summary.append(f'wrote {path}')

    def plot(png: Path) -> None:
        plt = pyplot()
        fig, (ax_v, ax_soc) = plt.subplots(1, 2, figsize=(11, 4.2))
        measured = [e for e in res.braking if math.isfinite(e.torque_nm)]
        ax_v.plot([e.start_kmh for e in measured], [e.torque_nm for e in measured], '.',
                  color='0.5', label='braking events')
        ax_v.plot(res.speed_kmh, res.torque_nm, 'ro-', label='bin mean (envelope)')
        coasts = [e for e in res.coasting if math.isfinite(e.torque_nm)]
        ax_v.plot([e.start_kmh for e in coasts], [e.torque_nm for e in coasts], 'x',
                  color='tab:blue', label='coasting events')
        ax_v.set_xlabel('initial speed km/h')
        ax_v.set_ylabel('eq. 38 torque N m')
        ax_v.legend(fontsize=8)
        ax_v.set_title('(a) regenerative torque vs speed (Figure 14a)', fontsize=9)
        ax_soc.plot([100 * e.soc for e in measured], [e.regen_pct for e in measured], 'o')
        for value, style in ((results['soc_threshold_pct'], 'r--'),
                             (results['full_regen_below_soc_pct'], 'g:')):
            if value is not None:
                ax_soc.axvline(value, color=style[0], ls=style[1:])
        ax_soc.set_xlabel('SoC %')
        ax_soc.set_ylabel('regen % of maximum at the same speed')
        ax_soc.set_title('(b) regeneration vs SoC (Figure 14b)', fontsize=9)
        fig.tight_layout()
        fig.savefig(png, dpi=80)
        plt.close(fig)

    return Outcome(results, summary, 'controller', params, provenance, plot,
                   'controller_regen.yaml')

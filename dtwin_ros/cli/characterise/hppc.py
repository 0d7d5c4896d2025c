"""`dtwin characterise hppc`: arguments, summary, outputs and plot (fits in characterisation/).

Each PATH is a directory of per-SoC files (hppc_socNNN.csv[.gz]) or one continuous cycler
test (any CSV/.csv.gz, vendor columns through --map). One map per PATH; with --temperature-c
(one per PATH) the files carry the temperature in their names (battery_ocv_25C.csv, ...),
each with its own battery_<T>C.yaml; with several temperatures battery_ocv.csv and
battery_ecm.csv hold all of them (a temperature_c column) and battery.yaml names them with the
capacity and temperature of the test nearest 25 C. Every fragment is a `battery:` /
`ros__parameters:` block that lays over a config as a --config layer.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dtwin_ros.characterisation import ecm_result, hppc
from dtwin_ros.characterisation.cycler import SIGNS, read_cycler_csv
from dtwin_ros.characterisation.hppc_continuous import ContinuousResult, Options, fit_continuous
from dtwin_ros.cli.common import pairs
from dtwin_ros.errors import DtwinError
from dtwin_ros.params import yaml_fragment


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('paths', type=Path, nargs='+', metavar='PATH',
                   help='directory of hppc_socNNN.csv[.gz] files, or one continuous cycler test '
                   'file (CSV or .csv.gz; Bitrode and headerless Bitrode exports are known)')
    p.add_argument('--temperature-c', type=float, action='append', default=[],
                   help='test temperature, deg C (once per PATH): one map per temperature')
    p.add_argument('--capacity-ah', type=float,
                   help='cell capacity for SoC, A h (default: measured in a continuous test)')
    p.add_argument('--map', action='append', default=[], metavar='THEIRS=OURS',
                   help='rename a column (ours: time_s, current_a, voltage_v, step, capacity_ah)')
    p.add_argument('--columns', help='comma-separated column names for a file without header')
    p.add_argument('--current-sign', choices=SIGNS, default='auto',
                   help='sign of a discharge current in the file (default: from the voltage)')
    p.add_argument('--time-unit', default='s', choices=('s', 'ms', 'min', 'h'))
    p.add_argument('--current-unit', default='A', choices=('A', 'mA'))
    p.add_argument('--voltage-unit', default='V', choices=('V', 'mV'))
    d = Options()
    p.add_argument('--ocv-rest-s', type=float, default=d.ocv_rest_s,
                   help=f'rest before an SoC step that gives its OCV, s (default {d.ocv_rest_s:g})')
    p.add_argument('--max-pulse-s', type=float, default=d.max_pulse_s,
                   help=f'longer current events move the SoC (default {d.max_pulse_s:g} s)')
    p.add_argument('--min-pulse-s', type=float, default=d.min_pulse_s,
                   help=f'shortest pulse to fit, s (default {d.min_pulse_s:g})')
    p.add_argument('--relax-s', type=float, default=d.relax_s,
                   help=f'rest after a pulse that is fitted, s (default {d.relax_s:g})')
    p.add_argument('--filter-s', type=float, default=d.filter_s,
                   help=f'moving-average window, s (default {d.filter_s:g}: the paper\'s 37 '
                   'samples at 1 kHz)')


@dataclass
class Fitted:
    path: Path
    temperature_c: float | None
    result: ecm_result.HppcResult
    continuous: ContinuousResult | None

    @property
    def tag(self) -> str:
        return '' if self.temperature_c is None else f'_{self.temperature_c:g}C'


def fit_paths(args: argparse.Namespace) -> list[Fitted]:
    temps = args.temperature_c
    if temps and len(temps) != len(args.paths):
        raise DtwinError(f'--temperature-c given {len(temps)} times for {len(args.paths)} '
                         'PATHs: give one per PATH, in the same order')
    if len(args.paths) > 1 and not temps:
        raise DtwinError('several PATHs need --temperature-c for each (one map per temperature)')
    if len(set(temps)) != len(temps):
        raise DtwinError(f'--temperature-c: repeated temperature ({temps})')
    for value, name in ((args.capacity_ah, '--capacity-ah'), (args.ocv_rest_s, '--ocv-rest-s'),
                        (args.max_pulse_s, '--max-pulse-s'), (args.min_pulse_s, '--min-pulse-s'),
                        (args.relax_s, '--relax-s')):
        if value is not None and not value > 0:
            raise DtwinError(f'{name} {value:g}: must be > 0')
    if not args.filter_s >= 0:
        raise DtwinError(f'--filter-s {args.filter_s:g}: must be >= 0')
    opts = Options(args.capacity_ah, args.ocv_rest_s, args.max_pulse_s, args.min_pulse_s,
                   args.relax_s, args.filter_s)
    columns = [c.strip() for c in args.columns.split(',')] if args.columns else None
    out = []
    for n, path in enumerate(args.paths):
        temp = temps[n] if temps else None
        path = _lone_test_file(path)
        if path.is_dir():
            out.append(Fitted(path, temp, hppc.fit_directory(path), None))
            continue
        if not path.is_file():
            raise DtwinError(f'{path}: no such file or directory')
        log = read_cycler_csv(path, pairs(args.map, '--map'), columns, args.current_sign,
                              args.time_unit, args.current_unit, args.voltage_unit)
        cont = fit_continuous(log, opts)
        cont.notes[:0] = log.notes
        out.append(Fitted(path, temp, cont.result, cont))
    return out


def _lone_test_file(path: Path) -> Path:
    """A folder with no hppc_socNNN files and exactly one CSV: that CSV, a continuous test."""
    if not path.is_dir():
        return path
    names = [p for p in sorted(path.iterdir()) if p.name.endswith(('.csv', '.csv.gz'))]
    if len(names) == 1 and not hppc.FILE_PATTERN.match(names[0].name):
        return names[0]
    return path


def ecm_dict(res: ecm_result.HppcResult) -> dict:
    return {d: {'r_s_ohm': res[d].r_s_ohm.tolist(), 'r_p_ohm': res[d].r_p_ohm.tolist(),
                'tau_p_s': res[d].tau_p_s.tolist()} for d in ecm_result.DIRECTIONS}


def results_json(fits: list[Fitted]) -> dict:
    """Today's keys for one per-SoC directory; per test with steps for anything else."""
    docs = []
    for f in fits:
        doc: dict = {'soc': f.result.soc.tolist(), 'ocv_v': f.result.ocv_v.tolist(),
                     **ecm_dict(f.result), 'notes': f.result.notes}
        if f.temperature_c is not None or f.continuous is not None:
            doc = {'file': str(f.path), 'temperature_c': f.temperature_c, **doc}
        if f.continuous is not None:
            c = f.continuous
            doc.update(capacity_ah=c.capacity_ah, charge_from_discharge=c.charge_from_discharge,
                       notes=c.notes + f.result.notes, rms_mv=float(np.sqrt(np.mean(
                           [s.rms_v ** 2 for s in c.steps]))) * 1e3,
                       steps=[{'soc': s.soc, 'ocv_v': s.ocv_v, 'rms_mv': s.rms_v * 1e3,
                               'fit_s': s.fit_s, 'pulses': [pulse_json(p) for p in s.fits]}
                              for s in c.steps])
        elif 'file' in doc:
            doc['pulses'] = [pulse_json(p) for p in f.result.pulses]
        docs.append(doc)
    return docs[0] if len(docs) == 1 else {'tests': docs}


def pulse_json(p: ecm_result.PulseFit) -> dict:
    return {'direction': p.direction, 'current_a': p.current_a, 'r_s_ohm': p.r_s_ohm,
            'r_p_ohm': p.r_p_ohm, 'tau_p_s': p.tau_p_s, 'rmse_mv': p.rmse_v * 1e3,
            'outlier': p.outlier}


def summary_lines(fits: list[Fitted]) -> list[str]:
    lines = []
    for f in fits:
        res = f.result
        title = f'{f.path}' + ('' if f.temperature_c is None else f' at {f.temperature_c:g} C')
        lines.append(f'== {title}')
        if f.continuous is not None:
            lines += [f'note: {n}' for n in f.continuous.notes]
            lines.append('  soc  ocv_v  step_rms_mv  fit_ms  | per pulse: dir  I_a  r_s_mohm '
                         'r_p_mohm tau_p_s rmse_mv')
            for s in f.continuous.steps:
                lines.append(f'{s.soc:5.3f} {s.ocv_v:6.3f} {s.rms_v * 1e3:8.2f} '
                             f'{s.fit_s * 1e3:9.1f}')
                lines += ['      ' + _pulse_line(p) for p in s.fits]
            rms = np.sqrt(np.mean([s.rms_v ** 2 for s in f.continuous.steps]))
            lines.append(f'RMS voltage residual over all steps: {rms * 1e3:.2f} mV; capacity '
                         f'{f.continuous.capacity_ah:.3f} A h')
        else:
            lines += [f'note: {n}' for n in res.notes]
            lines.append('  soc  ocv_v  dir        I_a   r_s_mohm r_p_mohm tau_p_s rmse_mv')
            for p in res.pulses:
                lines.append(f'{p.soc:5.2f} {float(np.interp(p.soc, res.soc, res.ocv_v)):6.2f}  '
                             + _pulse_line(p))
        lines.append(_rs_vs_current(res.pulses))
    return lines


def _pulse_line(p: ecm_result.PulseFit) -> str:
    return (f'{p.direction:9s} {p.current_a:6.1f} {p.r_s_ohm * 1e3:8.3f} '
            f'{p.r_p_ohm * 1e3:8.3f} {p.tau_p_s:7.2f} {p.rmse_v * 1e3:7.2f}'
            + ('  outlier' if p.outlier else ''))


def _rs_vs_current(pulses: list[ecm_result.PulseFit]) -> str:
    """Mean R_s per pulse current (rounded to 0.1 A): how R_s depends on current."""
    groups: dict[float, list[float]] = {}
    for p in pulses:
        groups.setdefault(round(p.current_a, 1), []).append(p.r_s_ohm)
    return 'R_s against current: ' + ', '.join(
        f'{i:g} A: {np.mean(r) * 1e3:.3f} mOhm (n={len(r)})' for i, r in sorted(groups.items()))


def write_outputs(fits: list[Fitted], out: Path, provenance: str) -> tuple[list[Path], dict]:
    """Map CSVs per test (and its fragment, battery<tag>.yaml); with several temperatures also
    battery_ocv.csv / battery_ecm.csv with a temperature_c column. Returns the params of the
    fragment that `characterise --out` writes as battery.yaml."""
    written = []
    for f in fits:
        ocv, ecm = hppc.write_config_csvs(f.result, out, f'{provenance} on {f.path}')
        if f.tag:
            ocv = ocv.rename(out / f'battery_ocv{f.tag}.csv')
            ecm = ecm.rename(out / f'battery_ecm{f.tag}.csv')
            path = out / f'battery{f.tag}.yaml'
            path.write_text(yaml_fragment('battery', fragment_params(f, ocv.name, ecm.name),
                                          f'{provenance} on {f.path}'))
            written += [ocv, ecm, path]
        else:
            written += [ocv, ecm]
    if len(fits) == 1:
        return written, fragment_params(fits[0])
    written += write_temperature_maps(fits, out, provenance)
    ref = reference(fits)
    params = {**fragment_params(ref), 'temperature_c': ref.temperature_c}
    return written, params


def reference(fits: list[Fitted]) -> Fitted:
    """The test nearest 25 deg C: its capacity and temperature go into battery.yaml."""
    return min(fits, key=lambda f: abs((f.temperature_c or 0.0) - 25.0))


def common_soc_axis(fits: list[Fitted]) -> np.ndarray:
    """One SoC axis for every temperature: the mean of the axes when they have the same length
    (else the first), clipped to the range every test covers."""
    axes = [f.result.soc for f in fits]
    axis = np.mean(axes, axis=0) if len({len(a) for a in axes}) == 1 else axes[0].copy()
    lo, hi = max(a[0] for a in axes), min(a[-1] for a in axes)
    return np.unique(np.round(np.clip(axis, lo, hi), 2))


def write_temperature_maps(fits: list[Fitted], out: Path, provenance: str) -> list[Path]:
    """battery_ocv.csv and battery_ecm.csv with a temperature_c column (config/params.py)."""
    axis = common_soc_axis(fits)
    order = sorted(fits, key=lambda f: f.temperature_c)
    head = (f'# provenance: {provenance}; each temperature resampled onto one SoC axis '
            f'({", ".join(f"{s:.2f}" for s in axis)})\n')
    ocv_lines, ecm_lines = ['temperature_c,soc,ocv_v'], [
        'temperature_c,soc,' + ','.join(f'{p}_{d}_{u}' for d in ecm_result.DIRECTIONS
                                        for p, u in (('r_s', 'ohm'), ('r_p', 'ohm'),
                                                     ('tau_p', 's')))]
    for f in order:
        r = f.result
        ocv = np.interp(axis, r.soc, r.ocv_v)
        ecm = [np.interp(axis, r.soc, getattr(r.ecm[d], k)) for d in ecm_result.DIRECTIONS
               for k in ('r_s_ohm', 'r_p_ohm', 'tau_p_s')]
        for i, soc in enumerate(axis):
            ocv_lines.append(f'{f.temperature_c:g},{soc:.2f},{ocv[i]:.4f}')
            ecm_lines.append(f'{f.temperature_c:g},{soc:.2f},'
                             + ','.join(f'{m[i]:.6g}' for m in ecm))
    paths = [out / 'battery_ocv.csv', out / 'battery_ecm.csv']
    for path, lines in zip(paths, (ocv_lines, ecm_lines), strict=True):
        path.write_text(head + '\n'.join(lines) + '\n')
    return paths


def fragment_params(f: Fitted, ocv_name: str = 'battery_ocv.csv',
                    ecm_name: str = 'battery_ecm.csv') -> dict:
    params: dict = {'ocv_map_file': ocv_name, 'ecm_map_file': ecm_name}
    if f.continuous is not None:  # the test's own capacity and what was rest in it
        params = {'capacity_ah': f.continuous.capacity_ah, **params,
                  'rest_current_a': f.continuous.rest_current_a}
    return params


def plot(fits: list[Fitted], png: Path, plt) -> None:  # noqa: ANN001 - a pyplot module
    """Per SoC step and test: filtered data (grey) and fit (red); last row R_s vs current."""
    cols = len(fits)
    rows = max(len({p.soc for p in f.result.pulses}) for f in fits)
    fig, axes = plt.subplots(rows + 1, cols, figsize=(4.5 * cols, 1.5 * (rows + 1)),
                             squeeze=False)
    for c, f in enumerate(fits):
        socs = sorted({p.soc for p in f.result.pulses}, reverse=True)
        rms = {s.soc: s.rms_v for s in f.continuous.steps} if f.continuous else {}
        for p in f.result.pulses:
            ax = axes[socs.index(p.soc), c]
            step = max(1, len(p.time_s) // 400)
            ax.plot(p.time_s[::step], p.v_filtered_v[::step], '.', ms=2, color='0.5')
            ax.plot(p.time_s, p.v_model_v, '-', lw=1,
                    color='r' if p.direction == 'discharge' else 'b')
            temp = '' if f.temperature_c is None else f' {f.temperature_c:g} C'
            step_rms = f', RMS {rms[p.soc] * 1e3:.2f} mV' if p.soc in rms else ''
            ax.set_title(f'{f.path.name[:28]}{temp} SoC {p.soc:.0%}{step_rms}', fontsize=7)
            ax.tick_params(labelsize=6)
        ax = axes[rows, c]
        for d, mark in (('discharge', 'r^'), ('charge', 'bv')):
            ps = [p for p in f.result.pulses if p.direction == d]
            ax.plot([abs(p.current_a) for p in ps], [p.r_s_ohm * 1e3 for p in ps], mark, ms=4,
                    label=d)
        ax.set_xlabel('|pulse current| A', fontsize=7)
        ax.set_ylabel('R_s mOhm', fontsize=7)
        ax.legend(fontsize=6)
        ax.tick_params(labelsize=6)
    fig.supylabel('terminal voltage V (grey: data; red/blue: discharge/charge fit, eq. 1 + 47)',
                  fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=80)
    plt.close(fig)

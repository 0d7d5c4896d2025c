"""`dtwin characterise ride LOG... --config VEHICLE.yaml --out DIR [--train-s A:B] [--json]`:
the pack's ECM, the road load and the drivetrain efficiency fitted to ordinary rides
(characterisation/ride_fit.py), scored on what lies outside --train-s beside a naive baseline.
Writes DIR/fit.json, DIR/vehicle.yaml (a --config fragment, with its maps) and DIR/fit.png.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from dtwin_ros.characterisation.ride_battery import BatteryFit, predict_voltage
from dtwin_ros.characterisation.ride_common import Ride, uniform_ride
from dtwin_ros.characterisation.ride_fit import RideFitResult, fit_rides, results_json
from dtwin_ros.characterisation.ride_fragment import write_fragment
from dtwin_ros.characterisation.ride_road import RoadFit, predict_power
from dtwin_ros.characterisation.ride_twin import twin_held_out
from dtwin_ros.cli.common import pairs, pyplot
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.ride_log import RideLog, read_ride_log
from dtwin_ros.params import config_layers, load_config


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('logs', type=Path, nargs='+', metavar='LOG',
                   help='ride logs: WheelLog / EUC World or VESC Tool CSV, a mapped CSV '
                   '(--map) or a rosbag2 (--topic)')
    p.add_argument('--config', type=Path, action='append', default=[], metavar='YAML',
                   help='the vehicle (e.g. from `dtwin vehicle new`), layered over '
                   'config/roam_air.yaml; gives the mass, the prior battery maps and the motor')
    p.add_argument('--out', type=Path, required=True, metavar='DIR',
                   help='write fit.json, vehicle.yaml (+ maps) and fit.png here')
    p.add_argument('--train-s', metavar='A:B',
                   help='fit on the samples A-B s after each ride\'s start; the rest is '
                   'predicted and scored (default: fit on everything)')
    p.add_argument('--map', action='append', default=[], metavar='THEIRS=OURS',
                   help='column map for a CSV of another format (see dtwin import --help)')
    p.add_argument('--topic', action='append', default=[], metavar='THEIRS=OURS',
                   help='topic map for a bag: battery, speed, gps')
    p.add_argument('--all-rides', action='store_true',
                   help='every ride of a log split at long gaps (default: the longest)')
    p.add_argument('--json', action='store_true', help='print fit.json on stdout')


def parse_window(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    a, sep, b = text.partition(':')
    try:
        lo, hi = float(a), float(b)
    except ValueError:
        raise DtwinError(f'--train-s {text}: expected A:B in seconds, e.g. 0:170') from None
    if not sep or not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo or lo < 0:
        raise DtwinError(f'--train-s {text}: expected 0 <= A < B')
    return lo, hi


def _ride(log: RideLog) -> Ride:
    name = Path(log.source).name + (f' ride {log.ride}' if log.n_rides > 1 else '')
    return uniform_ride(Ride(log.t_s, log.speed_mps, log.pack_voltage_v, log.pack_current_a,
                             name))


def _summary(result: RideFitResult) -> list[str]:
    lines = []
    for label, fit in (('battery', result.battery), ('road', result.road)):
        if isinstance(fit, str):
            lines.append(f'{label}: ill-posed: {fit}')
            continue
        est = ', '.join(f'{k} {e.value:.4g} +- {e.stderr:.2g}' for k, e in fit.estimates.items())
        rmse = (f'voltage RMSE {fit.rmse_v:.3f} V' if isinstance(fit, BatteryFit)
                else f'power RMSE {fit.rmse_w:.0f} W')
        lines.append(f'{label}: {est}; {rmse}, condition {fit.condition:.3g}')
        lines += [f'  {k} not fitted: {why}' for k, why in fit.not_fitted.items()]
        lines += [f'  {k} ended at its limit {b:g}: the power balance asks for more (grade or '
                  'wind the log does not have?)' for k, b in getattr(fit, 'at_bound', {}).items()]
    scores = result.scores
    if scores:
        lines.append(f'held out ({scores["held_out_s"]:.0f} s):  '
                     'power r / NRMSE / energy error / voltage RMSE')
        for name in ('physics', 'twin', 'baseline'):
            s = scores.get(name, {})
            p = s.get('battery_power')
            e = s.get('energy')
            v = s.get('terminal_voltage')
            lines.append(f'  {name:8s} ' + (f'{p["r"]:.3f} / {p["nrmse"]:.3f} / '
                                            f'{e["error_pct"]:+.1f} %' if p else '- / - / -')
                         + (f' / {v["rmse"]:.3f} V' if v else ' / -'))
    return lines


def _plot(path: Path, rides: list[Ride], result: RideFitResult,
          train_s: tuple[float, float] | None) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(2, len(rides), figsize=(9 * len(rides), 6), squeeze=False,
                             sharex='col')
    for k, (ride, soc0) in enumerate(zip(rides, result.ride_soc0, strict=True)):
        ax_p, ax_v = axes[0, k], axes[1, k]
        ax_p.plot(ride.t_s, ride.voltage_v * ride.current_a, lw=0.6, label='measured')
        if isinstance(result.road, RoadFit):
            ax_p.plot(ride.t_s, predict_power(result.road, result.vehicle, ride), lw=0.8,
                      label='power balance (fitted)')
        ax_v.plot(ride.t_s, ride.voltage_v, lw=0.6, label='measured')
        if isinstance(result.battery, BatteryFit):
            ax_v.plot(ride.t_s, predict_voltage(result.battery.params, ride, soc0)[0], lw=0.8,
                      label='ECM (fitted), fed the logged current')
        for ax in (ax_p, ax_v):
            if train_s:
                ax.axvspan(*train_s, color='0.9', label='training window')
            ax.legend(fontsize=8)
        ax_p.set(title=ride.name, ylabel='battery power, W')
        ax_v.set(xlabel='time, s', ylabel='terminal voltage, V')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    train_s = parse_window(args.train_s)
    config = load_config(*config_layers(args.config))
    column_map, topic_map = pairs(args.map, '--map'), pairs(args.topic, '--topic')
    logs: list[RideLog] = []
    for path in args.logs:
        got = read_ride_log(path, column_map, all_rides=args.all_rides, topic_map=topic_map)
        logs.extend(got if isinstance(got, list) else [got])
    info = [log.summary() for log in logs]
    rides = [_ride(log) for log in logs]
    soc0 = [float(log.soc[0]) if log.soc is not None and np.isfinite(log.soc[0]) and
            log.format == 'rosbag2' else None for log in logs]  # BMS SoC; CSV apps' is V-based
    result = fit_rides(rides, config, train_s, soc0 if all(s is not None for s in soc0)
                       else None)
    layers = ' + '.join(str(p) for p in config_layers(args.config))
    provenance = (f'dtwin characterise ride {" ".join(str(p) for p in args.logs)} on {layers}'
                  + (f', trained on {train_s[0]:g}-{train_s[1]:g} s' if train_s else ''))
    written = write_fragment(result, config, rides, args.out, provenance)
    if result.scores:  # the whole twin with the fitted fragment on the held-out stretches
        fitted = load_config(*config_layers([*args.config, written[0]]))
        in_train = [(r.t_s >= train_s[0]) & (r.t_s <= train_s[1]) for r in rides]
        result.scores['twin'] = twin_held_out(fitted, rides, in_train, result)
    report = {'logs': info, 'config': layers, 'train_s': list(train_s) if train_s else None,
              **results_json(result)}
    fit_json = args.out / 'fit.json'
    fit_json.write_text(json.dumps(_finite(report), indent=2, allow_nan=False))
    png = args.out / 'fit.png'
    _plot(png, rides, result, train_s)
    lines = [*info, *_summary(result), *(f'wrote {p}' for p in (fit_json, *written, png))]
    if args.json:
        print(fit_json.read_text())
    print('\n'.join(lines), file=sys.stderr if args.json else sys.stdout)
    fitted = isinstance(result.battery, BatteryFit) or isinstance(result.road, RoadFit)
    return 0 if fitted else 1


def _finite(value: object) -> object:
    """JSON-ready: NaN and infinities (an undefined score or error) become null."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value

"""`dtwin cycle CSV`: ride a speed-time drive cycle (e.g. WMTC) with the twin and its rider model.

The rider model (`models/rider.py`) follows the trace (timing: io/cycle.py); the twin reports
the energy drawn from the battery (Wh, Wh/km: the paper's Table 12 quantities), where it went
(the breakdown, models/breakdown.py), how closely the trace was followed and whether it was
MISSED (studies/trace.py: a warning in the terminal and `trace.missed` in the report, since a bike
that cannot keep up rides a slower, cheaper ride and its Wh/km is not comparable), and the range.
OUT: report.json, report.html (replay/reports/cycle_html.py), timeseries.csv, cycle.png
(replay/reports/cycle_outputs.py).

Range: `range_km` is the usable-energy estimate: usable pack energy over the cycle's consumption
at the OCV (E_usable = C * integral of OCV dSoC from SoC 0.1 to 1.0, Table 6 capacity, eq. 26 map;
range = distance * E_usable / the OCV-side energy the cycle used). --to-cutoff rides the cycle
again and again from a full pack down to the pack's cut-off instead (studies/cutoff.py:
voltage sag, current limit and SoC floor) and reports it under `range.to_cutoff_km`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.cli.common import USABLE_SOC, default_out, ride_config, ride_energy
from dtwin_ros.engines.domains import isolated_domain
from dtwin_ros.engines.request import ENGINES, RunRequest, engine
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.cycle import cycle_drive, read_cycle
from dtwin_ros.models.breakdown import energy_breakdown
from dtwin_ros.models.run import DriveInputs, RunResult
from dtwin_ros.params import TwinConfig, TwinModels, build_models, rates
from dtwin_ros.progress import Progress
from dtwin_ros.replay.reports.cycle_html import render_cycle_html
from dtwin_ros.replay.reports.cycle_outputs import (
    FIGURE_NAME,
    TIMESERIES_NAME,
    plot_cycle,
    write_timeseries,
)
from dtwin_ros.replay.reports.modelled import modelled_text, modelled_vehicle
from dtwin_ros.replay.reports.report import jsonable
from dtwin_ros.studies.cutoff import range_to_cutoff
from dtwin_ros.studies.metrics import record_every, run_metrics
from dtwin_ros.studies.rides import LoadedRide
from dtwin_ros.studies.trace import MISS_KMH, MISS_S

__all__ = ['make_report', 'read_cycle', 'register', 'run']

def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        'cycle', help='ride a speed-time drive cycle (WMTC, ...) and report Wh/km and range',
        description='Ride a speed-time drive cycle with the twin and its rider model; report '
        'energy (Wh, Wh/km), range and how closely the trace was followed.')
    p.add_argument('csv', type=Path, metavar='CSV',
                   help='cycle at ~1 Hz: cycSecs,cycMps[,cycGrade][,cycRoadType] (FASTSim) or '
                   'time_s,speed_kmh|speed_mps[,grade]; grade as rise/run')
    p.add_argument('--engine', choices=ENGINES, default='fused',
                   help='fused (default); composed/distributed replay the rider commands of a '
                   'fused run through the node graph')
    p.add_argument('--out', type=Path, help='output directory (default dtwin_out/cycle_<name>)')
    p.add_argument('--config', type=Path, action='append', default=[], metavar='YAML',
                   help='parameter file layered over config/roam_air.yaml (repeatable: later '
                        'files override earlier ones)')
    p.add_argument('--mass-kg', type=float, help='gross mass: bike + rider(s), kg')
    p.add_argument('--initial-soc', type=float, help='initial state of charge, 0-1 '
                   '(default: the parameter file)')
    p.add_argument('--to-cutoff', action='store_true',
                   help='also ride the cycle again and again from a full pack down to the '
                   "pack's cut-off (voltage, SoC floor) for the range (fused engine; slower)")
    p.set_defaults(func=run)


def _run_engine(engine_name: str, models: Any, drive: DriveInputs, dt_s: float,
                spr: int, every: int) -> RunResult:
    result = engine('fused').run(RunRequest(models, drive, dt_s, spr, record_every=every))
    if engine_name == 'fused':
        return result
    try:
        graph = engine(engine_name)
    except DtwinError:
        raise DtwinError(f'--engine {engine_name}: not available in this install; use --engine '
                         'fused') from None
    # The node graph has no rider node: replay the fused rider's commands (identical inputs,
    # and the engines agree to the bit). Its own private ROS domain, as `dtwin replay`.
    per = spr // every  # records per rider period: the commands of period j at record (j+1) per
    replay = DriveInputs(result['throttle'][per::per], result['brake'][per::per], drive.grade_rad,
                         drive.headwind_mps, drive.initial_soc, name=drive.name)
    with isolated_domain() as domain_id:
        return graph.run(RunRequest(models, replay, dt_s, spr, record_every=every,
                                    domain_id=domain_id))


def run(args: argparse.Namespace) -> int:
    time_s, speed_mps, grade = read_cycle(args.csv)
    config, soc0 = ride_config(args)
    models = build_models(config)
    dt_s, spr = rates(config)
    name = args.csv.stem
    drive, trace_mps = cycle_drive(time_s, speed_mps, grade, spr * dt_s, soc0, name)
    every = record_every(config)
    result = _run_engine(args.engine, models, drive, dt_s, spr, every)
    report = make_report(name, args.engine, result, trace_mps, models, config, every)
    if args.to_cutoff:
        report['range'].update(_to_cutoff(name, config, models, drive, trace_mps, report))
    out = args.out if args.out is not None else default_out('cycle', name)
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_timeseries(out / TIMESERIES_NAME, result, trace_mps, spr * dt_s)
        plot_cycle(out / FIGURE_NAME, name, result, trace_mps, spr * dt_s, MISS_KMH,
                   report['trace']['missed'])
        partial = out / 'report.json.partial'
        partial.write_text(json.dumps(jsonable(report), indent=2, allow_nan=False) + '\n')
        os.replace(partial, out / 'report.json')
        partial = out / 'report.html.partial'
        partial.write_text(render_cycle_html(report, result, trace_mps, spr * dt_s,
                                             modelled_text(report['vehicle'])),
                           encoding='utf-8')
        os.replace(partial, out / 'report.html')
    except OSError as exc:
        raise DtwinError(f'--out {out}: cannot write ({exc.strerror or exc})') from None
    e, tr = report['energy'], report['trace']
    range_text = 'n/a' if report['range_km'] is None else f'{report["range_km"]:.1f} km'
    if report['range'].get('to_cutoff_km') is not None:
        range_text += (f' (to the cut-off: {report["range"]["to_cutoff_km"]:.1f} km, '
                       f'{report["range"]["laps"]:.1f} laps, {report["range"]["stop"]})')
    print(f'{name}: {report["distance_km"]:.2f} km, {e["predicted_wh"]:.1f} Wh, '
          f'{e["predicted_wh_per_km"]:.1f} Wh/km, range {range_text}; trace rms '
          f'{tr["rms_error_kmh"]:.2f} km/h, max {tr["max_error_kmh"]:.2f} km/h, '
          f'{tr["time_outside_2kmh_s"]:.0f} s outside +-2 km/h'
          + ('; TRACE MISSED' if tr['missed'] else '') + f'; {out / "report.json"}')
    if tr['missed']:
        print(f'dtwin cycle: warning: {name}: TRACE MISSED: {tr["missed_reason"]}',
              file=sys.stderr)
    return 0


def _to_cutoff(name: str, config: TwinConfig, models: TwinModels, drive: DriveInputs,
               trace_mps: np.ndarray, report: dict[str, Any]) -> dict[str, Any]:
    loaded = LoadedRide(name, 'cycle', config, drive, trace_mps)
    with Progress(label=f'cycle {name} to the cut-off') as progress:
        progress.message(f'riding {name} from a full pack down to the cut-off (fused engine)')
        found = range_to_cutoff(loaded, models, lap_ocv_wh=report['energy']['ocv_side_wh'],
                                first_lap_missed=report['trace']['missed'])
    return {'to_cutoff_km': found['range_km'], 'pack_cutoff_km': found['range_cutoff_km'],
            'laps': found['range_laps'],
            'stop': found['range_stop'], 'to_cutoff_ocv_wh': found['range_ocv_wh'],
            'soc_at_stop': found['range_soc_end'],
            'voltage_at_stop_v': found['range_voltage_end_v']}


def make_report(name: str, engine: str, result: RunResult, trace_mps: np.ndarray,
                models: TwinModels, config: TwinConfig, every: int) -> dict[str, Any]:
    """report.json: energy (Table 12 quantities) and its breakdown, range, trace following,
    run statistics; `metrics` holds the study's per-ride metrics (studies/metrics.py)."""
    m = run_metrics(result, trace_mps, models, config, every)
    dt_s, spr = rates(config)
    steps = min(result['time_s'].size // (spr // every), trace_mps.size - 1)
    soc = result['soc']
    used_ocv_wh, usable_wh, range_km = ride_energy(models.battery, float(soc[0]),
                                                   float(soc[-1]), m['distance_km'])
    missed_reason = (f'{m["trace_shortfall_s"]:.0f} s more than {MISS_KMH:g} km/h slower than '
                     f'the trace (up to {m["trace_shortfall_kmh"]:.1f} km/h; missed from '
                     f'{MISS_S:g} s): Wh/km is not comparable with a ride that kept up')
    return {
        'trip': name,
        'engine': engine,
        'sim': {'steps': int(result.steps), 'wall_s': float(result.wall_s),
                'realtime_factor': float(result.realtime_factor)},
        'energy': {'predicted_wh': m['energy_wh'],
                   'predicted_wh_per_km': m['wh_per_km'] if m['distance_km'] > 0 else None,
                   'ocv_side_wh': used_ocv_wh, 'usable_pack_wh': usable_wh,
                   'usable_soc': list(USABLE_SOC)},
        'breakdown': energy_breakdown(result.energy_j, models.battery, float(soc[0]),
                                      float(soc[-1])),
        'range_km': range_km,
        'range': {'usable_estimate_km': range_km, 'to_cutoff_km': None},
        'distance_km': m['distance_km'],
        'gross_mass_kg': m['gross_mass_kg'],
        'vehicle': modelled_vehicle(config, models.battery),
        'soc': {'start': float(soc[0]), 'end': float(soc[-1])},
        'trace': {'rms_error_kmh': m['trace_rms_kmh'], 'max_error_kmh': m['trace_max_kmh'],
                  'time_outside_2kmh_s': m['time_outside_2kmh_s'],
                  'shortfall_kmh': m['trace_shortfall_kmh'],
                  'shortfall_s': m['trace_shortfall_s'], 'missed': m['trace_missed'],
                  'missed_reason': missed_reason if m['trace_missed'] else None,
                  'criterion': f'missed when more than {MISS_KMH:g} km/h slower than the trace '
                               f'for {MISS_S:g} s or more in total'},
        'metrics': m,
        'complete': bool(steps == trace_mps.size - 1),
    }


if __name__ == '__main__':  # pragma: no cover
    from dtwin_ros.cli.main import main
    sys.exit(main(['cycle', *sys.argv[1:]]))

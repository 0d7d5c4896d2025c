"""`dtwin cycle CSV`: ride a speed-time drive cycle (e.g. WMTC) with the twin and its rider model.

The rider model (`models/rider.py`) follows the trace; the twin reports the energy drawn from the
battery (Wh, Wh/km: the paper's Table 12 quantities), the range the pack gives at that consumption,
and how closely the trace was followed. OUT/report.json holds the numbers.

Trace timing: cycle speed v[i] is the speed due at time t[i]. During rider period [t_j, t_j+1) the
rider aims at v[j+1], the speed due at the end of the period (a driver reads the trace ahead, as on
a chassis dynamometer), and the bike's speed at t_j+1 is scored against v[j+1].

Range: usable pack energy E_usable = C * integral of OCV(SoC) dSoC from SoC 0.1 to 1.0 (Table 6
capacity, eq. 26 OCV map); the cycle's consumption on the same footing is C * integral of OCV dSoC
over the SoC the cycle used (charge drawn valued at the OCV, which includes the pack's internal
losses that terminal Wh leave out); range = distance * E_usable / that consumption.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.cli.ride import USABLE_SOC, ride_config, ride_energy
from dtwin_ros.engines.domains import isolated_domain
from dtwin_ros.engines.request import ENGINES, RunRequest, engine
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.battery import BatteryParams
from dtwin_ros.models.run import DriveInputs, RunResult
from dtwin_ros.params import build_models, rates
from dtwin_ros.trips.cycle import cycle_drive, read_cycle

TRACE_BAND_KMH = 2.0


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
    p.add_argument('--out', type=Path, help='output directory (default out/cycle_<name>)')
    p.add_argument('--config', type=Path, action='append', default=[], metavar='YAML',
                   help='parameter file layered over config/roam_air.yaml (repeatable: later '
                        'files override earlier ones)')
    p.add_argument('--mass-kg', type=float, help='gross mass: bike + rider(s), kg')
    p.add_argument('--initial-soc', type=float, help='initial state of charge, 0-1 '
                   '(default: the parameter file)')
    p.set_defaults(func=run)


def _run_engine(engine_name: str, models: Any, drive: DriveInputs, dt_s: float,
                spr: int) -> RunResult:
    result = engine('fused').run(RunRequest(models, drive, dt_s, spr, record_every=spr))
    if engine_name == 'fused':
        return result
    try:
        graph = engine(engine_name)
    except DtwinError:
        raise DtwinError(f'--engine {engine_name}: not available in this install; use --engine '
                         'fused') from None
    # The node graph has no rider node: replay the fused rider's commands (identical inputs,
    # and the engines agree to the bit). Its own private ROS domain, as `dtwin replay`.
    replay = DriveInputs(result['throttle'][1:], result['brake'][1:], drive.grade_rad,
                         drive.headwind_mps, drive.initial_soc, name=drive.name)
    with isolated_domain() as domain_id:
        return graph.run(RunRequest(models, replay, dt_s, spr, record_every=spr,
                                    domain_id=domain_id))


def run(args: argparse.Namespace) -> int:
    time_s, speed_mps, grade = read_cycle(args.csv)
    config, soc0 = ride_config(args)
    models = build_models(config)
    dt_s, spr = rates(config)
    name = args.csv.stem
    drive, trace_mps = cycle_drive(time_s, speed_mps, grade, spr * dt_s, soc0, name)
    result = _run_engine(args.engine, models, drive, dt_s, spr)
    report = make_report(name, args.engine, result, trace_mps, models.battery)
    out = args.out if args.out is not None else Path('out') / f'cycle_{name}'
    out.mkdir(parents=True, exist_ok=True)
    (out / 'report.json').write_text(json.dumps(report, indent=2) + '\n')
    e, tr = report['energy'], report['trace']
    range_text = 'n/a' if report['range_km'] is None else f'{report["range_km"]:.1f} km'
    print(f'{name}: {report["distance_km"]:.2f} km, {e["predicted_wh"]:.1f} Wh, '
          f'{e["predicted_wh_per_km"]:.1f} Wh/km, range {range_text}; trace rms '
          f'{tr["rms_error_kmh"]:.2f} km/h, max {tr["max_error_kmh"]:.2f} km/h, '
          f'{tr["time_outside_2kmh_s"]:.0f} s outside +-2 km/h; {out / "report.json"}')
    return 0


def make_report(name: str, engine: str, result: RunResult, trace_mps: np.ndarray,
                bp: BatteryParams) -> dict[str, Any]:
    """report.json: energy (Table 12 quantities), range, trace following, run statistics."""
    speed_kmh = result['vehicle_speed_mps'][1:] * 3.6
    steps = min(speed_kmh.size, trace_mps.size - 1)
    error_kmh = speed_kmh[:steps] - trace_mps[1:steps + 1] * 3.6
    period_s = float(result['time_s'][1] - result['time_s'][0])
    distance_km = float(result['distance_m'][-1]) / 1000.0
    energy_wh = result.energy_j['battery'] / 3600.0
    soc = result['soc']
    used_ocv_wh, usable_wh, range_km = ride_energy(bp, float(soc[0]), float(soc[-1]),
                                                   distance_km)
    return {
        'trip': name,
        'engine': engine,
        'sim': {'steps': int(result.steps), 'wall_s': float(result.wall_s),
                'realtime_factor': float(result.realtime_factor)},
        'energy': {'predicted_wh': energy_wh,
                   'predicted_wh_per_km': energy_wh / distance_km if distance_km > 0 else None,
                   'ocv_side_wh': used_ocv_wh, 'usable_pack_wh': usable_wh,
                   'usable_soc': list(USABLE_SOC)},
        'range_km': range_km,
        'distance_km': distance_km,
        'soc': {'start': float(soc[0]), 'end': float(soc[-1])},
        'trace': {'rms_error_kmh': float(np.sqrt(np.mean(error_kmh ** 2))),
                  'max_error_kmh': float(np.max(np.abs(error_kmh))),
                  'time_outside_2kmh_s': float(np.sum(np.abs(error_kmh) > TRACE_BAND_KMH)
                                               * period_s)},
        'complete': bool(steps == trace_mps.size - 1),
    }


if __name__ == '__main__':  # pragma: no cover
    from dtwin_ros.cli.main import main
    sys.exit(main(['cycle', *sys.argv[1:]]))

"""`dtwin route FILE`: predict a ride along a recorded or planned route (GPX 1.1 or CSV).

The route's GPS fixes go through the paper's preprocessing made robust to real GPS faults
(`replay/route.py`); the twin's rider model follows the recorded speed (or, without timestamps,
its cruise speed) on the fused engine, with the grade from the smoothed altitude and the headwind
from the wind columns. Prints distance, ascent, descent, duration, energy, Wh/km, SoC change and
the range the pack gives at that consumption (`--json`: those keys and more); `--out DIR` writes
report.html, report.json and route.csv (each written whole, then renamed into place).
Range as `dtwin cycle`: usable pack energy over the ride's OCV-side consumption. report.json also
holds the energy breakdown (models/breakdown.py) and the trace verdict (studies/trace.py; a missed
recorded speed is a note).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.cli.common import ride_config, ride_energy
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.route_input import OURS, RouteFixes, parse_map, read_route
from dtwin_ros.models.breakdown import energy_breakdown
from dtwin_ros.models.run import RunResult
from dtwin_ros.params import TwinConfig, build_models, rates
from dtwin_ros.progress import Progress
from dtwin_ros.replay.reports.modelled import modelled_vehicle
from dtwin_ros.replay.reports.route_html import profile_csv, render_route_html
from dtwin_ros.replay.route import CRUISE_KMH, RouteProfile, predict_route, profile_route
from dtwin_ros.studies.trace import MISS_KMH, trace_verdict


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        'route', help='predict a ride along a GPX or CSV route: energy, Wh/km, SoC, range',
        description='Predict a ride along a recorded or planned route (GPX 1.1 track, or CSV '
        'of GPS fixes): distance, ascent, descent, duration, energy, Wh/km, SoC change, range.',
        epilog='CSV columns (ours): ' + ', '.join(OURS) + '. Recognised without --map: '
        'time/timestamp, lat/latitude/position_lat, lon/longitude/position_long, '
        'alt/altitude/elevation/ele, speed (km/h), wind_direction, weather, distance '
        '(odometer, m), soc (%). A wind speed needs its unit: --map "Wind speed=wind_speed_kmh".')
    p.add_argument('file', type=Path, metavar='FILE', help='route: .gpx or .csv')
    p.add_argument('--map', action='append', default=[], metavar='THEIRS=OURS',
                   help='name a CSV column as one of ours (repeatable), e.g. '
                   '--map position_lat=lat_deg')
    p.add_argument('--config', type=Path, action='append', default=[], metavar='YAML',
                   help='parameter file layered over config/roam_air.yaml (repeatable: later '
                   'files override earlier ones)')
    p.add_argument('--mass-kg', type=float, metavar='M', help='gross mass: vehicle + rider(s), kg')
    p.add_argument('--initial-soc', type=float, metavar='S', help='initial state of charge, 0-1 '
                   '(default: the parameter file)')
    p.add_argument('--cruise-kmh', type=float, default=CRUISE_KMH, metavar='KMH',
                   help=f'rider speed on a route without timestamps (default {CRUISE_KMH:g})')
    p.add_argument('--out', type=Path, metavar='DIR',
                   help='write report.html, report.json, route.csv here')
    p.add_argument('--json', action='store_true', help='print the summary as JSON')
    p.set_defaults(func=run)


def make_report(name: str, fixes: RouteFixes, profile: RouteProfile, result: RunResult,
                config: TwinConfig) -> dict[str, Any]:
    bp = build_models(config).battery
    followed_m = float(result['distance_m'][-1])
    energy_wh = result.energy_j['battery'] / 3600.0
    soc = result['soc']
    ride = ride_energy(bp, float(soc[0]), float(soc[-1]), followed_m / 1000.0)
    speed_error_kmh = 3.6 * (result['vehicle_speed_mps'][1:] - np.interp(
        result['time_s'][1:], profile.time_s, profile.speed_mps))
    report: dict[str, Any] = {
        'distance_m': float(profile.distance_m[-1]),
        'ascent_m': profile.ascent_m,
        'descent_m': profile.descent_m,
        'duration_s': float(result['time_s'][-1] - result['time_s'][0]),
        'energy_wh': energy_wh,
        'wh_per_km': energy_wh / (followed_m / 1000.0) if followed_m > 0 else None,
        'soc_change_pct': 100.0 * float(soc[-1] - soc[0]),
        'range_km': ride.range_km,
        'max_grade_pct': 100.0 * math.tan(float(np.max(np.abs(profile.grade_rad)))),
        'trip': name,
        'source': str(fixes.source),
        'speed_source': profile.speed_source,
        'wind': 'from the file' if fixes.wind_speed_mps is not None else 'none',
        'weather': fixes.weather,
        'followed_distance_m': followed_m,
        'gps_distance_m': profile.gps_distance_m,
        'speed_rms_error_kmh': float(np.sqrt(np.mean(speed_error_kmh ** 2))),
        'soc_start': float(soc[0]), 'soc_end': float(soc[-1]),
        'usable_pack_wh': ride.usable_pack_wh,
        'gross_mass_kg': float(config.node('vehicle')['gross_mass_kg']),
        'vehicle': modelled_vehicle(config, bp),
        'engine': 'fused', 'steps': int(result.steps), 'wall_s': float(result.wall_s),
        'notes': [*fixes.notes, *profile.notes],
        'breakdown': energy_breakdown(result.energy_j, bp, float(soc[0]), float(soc[-1])),
        'trace': trace_verdict(speed_error_kmh, float(result['time_s'][1] - result['time_s'][0])),
    }
    if report['trace']['trace_missed']:
        report['notes'].append(f'the twin missed the recorded speed: '
                               f'{report["trace"]["trace_shortfall_s"]:.0f} s more than '
                               f'{MISS_KMH:g} km/h slower (up to '
                               f'{report["trace"]["trace_shortfall_kmh"]:.1f} km/h); its Wh/km '
                               'is for a slower ride')
    recorded: dict[str, float] = {}
    if fixes.odometer_m is not None:
        recorded['odometer_m'] = float(fixes.odometer_m[-1] - fixes.odometer_m[0])
    if fixes.soc_pct is not None:
        recorded['soc_change_pct'] = float(fixes.soc_pct[-1] - fixes.soc_pct[0])
        recorded['soc_start_pct'] = float(fixes.soc_pct[0])
        recorded['soc_end_pct'] = float(fixes.soc_pct[-1])
    if recorded:
        report['recorded'] = recorded  # the logging vehicle's own figures, for reference
    return report


def _write(path: Path, text: str) -> None:
    partial = path.with_name(path.name + '.partial')
    partial.write_text(text)
    os.replace(partial, path)


def run(args: argparse.Namespace) -> int:
    fixes = read_route(args.file, parse_map(args.map))
    if not 1.0 <= args.cruise_kmh <= 150.0:
        raise DtwinError(f'--cruise-kmh {args.cruise_kmh:g}: must be within 1-150')
    profile = profile_route(fixes, args.cruise_kmh)
    config, soc0 = ride_config(args)
    models = build_models(config)
    dt_s, spr = rates(config)
    name = args.file.stem
    total = int(round(profile.time_s[-1] / (dt_s * spr))) * spr
    with Progress(total_steps=total, dt_s=dt_s, label=f'route {name}') as progress:
        progress.message(f'riding {name}: {profile.distance_m[-1] / 1000:.2f} km, '
                         f'{profile.time_s[-1]:.0f} s (fused engine)')
        progress.update(0)
        result = predict_route(models, profile, dt_s, spr, soc0, name)
        progress.update(total)
    report = make_report(name, fixes, profile, result, config)
    if args.out is not None:
        try:
            args.out.mkdir(parents=True, exist_ok=True)
            _write(args.out / 'route.csv', profile_csv(profile, result))
            _write(args.out / 'report.json', json.dumps(report, indent=2) + '\n')
            _write(args.out / 'report.html', render_route_html(report, profile, result, fixes))
        except OSError as exc:
            raise DtwinError(f'--out {args.out}: cannot write ({exc.strerror or exc})') from None
    for note in report['notes']:
        print(f'dtwin route: note: {note}', file=sys.stderr)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    rng = report['range_km']
    whkm = report['wh_per_km']
    print(f'{name}: {report["distance_m"] / 1000:.2f} km, ascent {report["ascent_m"]:.0f} m, '
          f'descent {report["descent_m"]:.0f} m, {report["duration_s"] / 60:.1f} min; '
          f'{report["energy_wh"]:.1f} Wh, '
          + ('n/a Wh/km' if whkm is None else f'{whkm:.1f} Wh/km')
          + f', SoC {report["soc_change_pct"]:+.2f} %, range '
          + ('n/a' if rng is None else f'{rng:.0f} km')
          + f'; max grade {report["max_grade_pct"]:.1f} %; speed: {report["speed_source"]}'
          + (f'; {args.out / "report.html"}' if args.out is not None else ''))
    return 0


if __name__ == '__main__':  # pragma: no cover
    from dtwin_ros.cli.main import main
    sys.exit(main(['route', *sys.argv[1:]]))

"""`dtwin import CSV --out BAG`: a telemetry logger's CSV export -> trip bag (MCAP).

Column names, units and the fill policy: `dtwin import --help` (and the importer's docstring).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from dtwin_ros.cli.common import pairs
from dtwin_ros.errors import DtwinError
from dtwin_ros.io import csv_import

COLUMNS_HELP = """\
CSV columns (header row first; units in the names):
  time_s              s, strictly increasing (relative or Unix time)
  lat_deg lon_deg     WGS84 degrees
  alt_m               GPS altitude, m
  throttle            fraction 0-1            (percent: --scale throttle=0.01)
  brake               0 released / 1 pressed  (other levels: --brake-levels=-1,0)
  battery_voltage_v   V
  battery_current_a   A, positive while discharging (ROS sign: --scale battery_current_a=-1)
  motor_rpm           mechanical motor speed, rpm
optional:
  soc                 fraction 0-1; blank cells = not logged
  wind_speed_mps wind_from_deg   weather-app wind (or --wind-speed-mps/--wind-from-deg)

Missing, non-numeric or out-of-range values and time gaps are reported per column
(count, first time) and rejected; --fill interpolates them linearly in time (throttle,
SoC and speeds are clipped to range instead). A column in another unit (throttle or SoC
in percent, voltage in mV, motor speed with the other sign) is rejected with the --scale
that converts it, even with --fill. An existing BAG is kept unless --force.
"""

# CLI flag -> trip metadata key (docs/ARCHITECTURE.md)
METADATA_FLAGS = {
    'name': 'name', 'description': 'description', 'mass_kg': 'gross_mass_kg',
    'frontal_area_m2': 'frontal_area_m2', 'drag_coefficient': 'drag_coefficient',
    'rolling_resistance_coefficient': 'rolling_resistance_coefficient',
    'air_density_kgpm3': 'air_density_kgpm3', 'initial_soc': 'initial_soc',
}


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        'import', help='convert a telemetry CSV export into a trip bag (MCAP)',
        description='Convert a telemetry logger CSV export into a trip bag (rosbag2, MCAP).',
        epilog=COLUMNS_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('csv', type=Path, metavar='CSV', help='telemetry CSV export')
    p.add_argument('--out', type=Path, required=True, metavar='BAG',
                   help='output bag directory, or a single file if it ends in .mcap')
    p.add_argument('--map', action='append', default=[], metavar='THEIRS=OURS',
                   help='rename a CSV column to one of ours (repeatable)')
    p.add_argument('--scale', action='append', default=[], metavar='OURS=FACTOR',
                   help='multiply one of our columns by FACTOR (repeatable), e.g. '
                        '--scale throttle=0.01 for a throttle in percent')
    p.add_argument('--fill', action='store_true',
                   help='interpolate gaps/NaNs and clip out-of-range values instead of failing '
                        '(a column in another unit still fails: convert it with --scale)')
    p.add_argument('--max-gap-s', type=float, default=1.0,
                   help='a longer step in time_s is a gap (default 1.0)')
    p.add_argument('--brake-levels', default='0,1', metavar='RELEASED,PRESSED',
                   help='brake column values (default 0,1; the paper logger: --brake-levels=-1,0)')
    p.add_argument('--wind-speed-mps', type=float, help='one wind report for the whole trip')
    p.add_argument('--wind-from-deg', type=float,
                   help='direction the wind blows FROM, deg clockwise from north')
    p.add_argument('--start-unix-s', type=float, default=0.0,
                   help='absolute time of time_s = 0 (default 0: time_s is taken as is)')
    p.add_argument('--metadata', type=Path, metavar='FILE.json',
                   help='trip metadata JSON object (flags below override its keys)')
    p.add_argument('--name', help='trip name (default: CSV file name)')
    p.add_argument('--description')
    p.add_argument('--mass-kg', type=float, help='gross mass: bike + rider(s), kg')
    p.add_argument('--frontal-area-m2', type=float)
    p.add_argument('--drag-coefficient', type=float)
    p.add_argument('--rolling-resistance-coefficient', type=float)
    p.add_argument('--air-density-kgpm3', type=float)
    p.add_argument('--initial-soc', type=float, help='fraction 0-1 (default: first soc cell)')
    p.add_argument('--force', action='store_true', help='replace an existing bag')
    p.add_argument('--no-compress', action='store_true', help='no zstd chunk compression')
    p.set_defaults(func=run)


def _metadata(args: argparse.Namespace) -> dict[str, Any]:
    metadata: dict[str, Any] = {}
    if args.metadata is not None:
        try:
            metadata = json.loads(args.metadata.read_text(encoding='utf-8'))
        except OSError as exc:
            raise DtwinError(f'{args.metadata}: cannot read ({exc.strerror})') from None
        except json.JSONDecodeError as exc:
            raise DtwinError(f'{args.metadata}: not valid JSON (line {exc.lineno}: {exc.msg})'
                             ) from None
        if not isinstance(metadata, dict):
            raise DtwinError(f'{args.metadata}: expected a JSON object')
    for flag, key in METADATA_FLAGS.items():
        if getattr(args, flag) is not None:
            metadata[key] = getattr(args, flag)
    return metadata


def run(args: argparse.Namespace) -> int:
    scale = {}
    for name, text in pairs(args.scale, '--scale').items():
        try:
            scale[name] = float(text)
        except ValueError:
            raise DtwinError(f'--scale {name}={text}: FACTOR must be a number') from None
    try:
        released, pressed = (float(x) for x in args.brake_levels.split(','))
    except ValueError:
        raise DtwinError(f'--brake-levels {args.brake_levels!r}: expected RELEASED,PRESSED'
                         ) from None
    if (args.wind_speed_mps is None) != (args.wind_from_deg is None):
        raise DtwinError('--wind-speed-mps and --wind-from-deg go together')
    wind = None if args.wind_speed_mps is None else (args.wind_speed_mps, args.wind_from_deg)
    notes: list[str] = []
    trip = csv_import.import_csv(
        args.csv, args.out, column_map=pairs(args.map, '--map'), overwrite=args.force,
        compress=not args.no_compress, fill=args.fill, scale=scale, max_gap_s=args.max_gap_s,
        brake_levels=(released, pressed), wind=wind, metadata=_metadata(args),
        start_unix_s=args.start_unix_s, notes=notes)
    for note in notes:
        print(f'dtwin import: {note}', file=sys.stderr)
    duration_s = float(trip.gps.t_s[-1]) if trip.gps.t_s.size else 0.0
    print(f'wrote {args.out}: {trip.gps.t_s.size} samples over {duration_s:.1f} s, '
          f'{trip.wind.t_s.size} wind report(s)')
    return 0

"""`dtwin import LOG --out BAG`: a telemetry CSV, a ride log or a vehicle's bag -> trip bag (MCAP).

A WheelLog / EUC World or VESC Tool CSV, a rosbag2 (with `--topic`), or a CSV whose `--map`
names ride-log columns goes through io/ride_import.py (speed, pack V and I; quirks dropped and
counted); a CSV with our trip columns (throttle, brake, GPS, motor rpm) through
io/csv_import.py. Column names, units and the fill policy: `dtwin import --help`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from dtwin_ros.cli.common import pairs
from dtwin_ros.csvfile import read_table
from dtwin_ros.errors import DtwinError
from dtwin_ros.io import csv_import
from dtwin_ros.io.map_hints import propose
from dtwin_ros.io.ride_import import import_ride
from dtwin_ros.io.ride_log import BAG_SUFFIXES, MAPPABLE, detect_format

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

Ride logs (no throttle, GPS or motor rpm needed), recognised without --map:
  WheelLog / EUC World CSV (date,time,speed,voltage,current,power,battery_level,distance,...)
  VESC Tool realtime CSV (ms_today;input_voltage;current_in;speed_meters_per_sec;...)
  rosbag2 (MCAP or sqlite3) of the vehicle's topics: --topic THEIRS=battery|speed|gps
  (sensor_msgs/BatteryState, nav_msgs/Odometry or geometry_msgs/TwistStamped, NavSatFix)
  any other CSV: --map THEIRS=OURS with OURS among time_s, speed_mps|speed_kmh,
  pack_voltage_v, pack_current_a (+ discharging), power_w, soc, distance_m, temperature_c,
  lat_deg, lon_deg, alt_m.
  Dropped and counted: junk rows, repeated rows, clock steps back, zero-voltage rows, idle
  rows at a ride's ends; a gap > --max-gap-s (60 s for ride logs) splits rides: the longest
  is imported unless --ride K or --all (one bag per ride, BAG_rideK).

Trip CSV: missing, non-numeric or out-of-range values and time gaps are reported per column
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
        'import', help='convert a telemetry CSV, ride log or vehicle bag into a trip bag (MCAP)',
        description='Convert a telemetry logger CSV export, a ride log (WheelLog, EUC World, '
                    'VESC Tool, mapped CSV) or a vehicle\'s rosbag2 into a trip bag (MCAP).',
        epilog=COLUMNS_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('csv', type=Path, metavar='LOG',
                   help='telemetry CSV export, ride-log CSV (.csv/.csv.gz) or rosbag2')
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
    p.add_argument('--max-gap-s', type=float, default=None,
                   help='a longer step in time is a gap (default 1.0 for a trip CSV, where '
                        'it is an error; 60 for a ride log, where it splits rides)')
    p.add_argument('--topic', action='append', default=[], metavar='THEIRS=OURS',
                   help='rosbag2 ride: which topic is the battery, speed or gps (repeatable)')
    p.add_argument('--ride', type=int, metavar='K',
                   help='ride log split at long gaps: import the K-th ride (1 = first)')
    p.add_argument('--all', action='store_true', dest='all_rides',
                   help='ride log: import every ride, one bag each (BAG_ride1, ...)')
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
    column_map = pairs(args.map, '--map')
    if is_ride_log(args.csv, column_map, args.topic):
        return _run_ride(args, column_map, scale)
    if args.ride is not None or args.all_rides or args.topic:
        raise DtwinError(f'{args.csv}: --ride, --all and --topic apply to ride logs; this is '
                         'a trip CSV (throttle, brake, GPS, motor rpm columns)')
    notes: list[str] = []
    trip = csv_import.import_csv(
        args.csv, args.out, column_map=column_map, overwrite=args.force,
        compress=not args.no_compress, fill=args.fill, scale=scale,
        max_gap_s=1.0 if args.max_gap_s is None else args.max_gap_s,
        brake_levels=(released, pressed), wind=wind, metadata=_metadata(args),
        start_unix_s=args.start_unix_s, notes=notes)
    for note in notes:
        print(f'dtwin import: {note}', file=sys.stderr)
    duration_s = float(trip.gps.t_s[-1]) if trip.gps is not None and trip.gps.t_s.size else 0.0
    n = trip.gps.t_s.size if trip.gps is not None else 0
    print(f'wrote {args.out}: {n} samples over {duration_s:.1f} s, '
          f'{trip.wind.t_s.size} wind report(s)')
    return 0


def is_ride_log(path: Path, column_map: dict[str, str], topics: list[str]) -> bool:
    """A bag, a recognised ride-log CSV, or a CSV whose --map names ride-log columns; or a
    foreign CSV without a throttle-like column (its error then hints ride-log maps)."""
    if topics or path.is_dir() or path.suffix in BAG_SUFFIXES:
        return True
    table = read_table(path)
    if detect_format(table) != 'mapped':
        return True
    ours = set(column_map.values())
    if ours & (set(MAPPABLE) - set(csv_import.COLUMNS)):
        return True
    if ours & set(csv_import.COLUMNS):
        return False
    header = [column_map.get(h, h) for h in table.header or ()]
    return table.header is not None and not (
        set(header) & set(csv_import.COLUMNS) or propose(header, ['throttle']))


def _run_ride(args: argparse.Namespace, column_map: dict[str, str],
              scale: dict[str, float]) -> int:
    written = import_ride(
        args.csv, args.out, overwrite=args.force, compress=not args.no_compress,
        metadata=_metadata(args), column_map=column_map, ride=args.ride,
        all_rides=args.all_rides, topic_map=pairs(args.topic, '--topic'), scale=scale,
        max_gap_s=60.0 if args.max_gap_s is None else args.max_gap_s)
    for ride, target in written:
        print(f'dtwin import: {ride.summary()}', file=sys.stderr)
        print(f'wrote {target}: {ride.t_s.size} samples over {ride.duration_s:.1f} s '
              f'(ride {ride.ride} of {ride.n_rides}; speed, pack voltage and current'
              + (', GPS' if ride.lat_deg is not None else '') + ')')
    return 0

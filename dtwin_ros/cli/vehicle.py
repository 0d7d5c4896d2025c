"""`dtwin vehicle new OUT.yaml --kind ... `: a complete parameter file (and its map CSVs beside it)
for a vehicle from its spec sheet (dtwin_ros/vehicles/spec.py); every command takes it with
--config. Prints what it wrote and the derived motor and pack figures; warnings on stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import DEFAULT_CONFIG, load_config
from dtwin_ros.vehicles.cells import cell_names, load_cell
from dtwin_ros.vehicles.spec import KINDS, VehicleSpec, design, write_design


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser('vehicle', help='make a parameter file for another vehicle',
                                   description='Parameter files for vehicles other than the '
                                   'Roam Air (the default, config/roam_air.yaml).')
    sub = parser.add_subparsers(dest='what', metavar='ACTION')
    sub.required = True
    cells = '; '.join(f'{n} ({load_cell(n).description})' for n in cell_names())
    kinds = '; '.join(f'{n}: C_d {k.drag_coefficient:g}, A {k.frontal_area_m2:g} m^2, C_rr '
                      f'{k.rolling_resistance:g}, gear {k.gear_ratio:g}' for n, k in KINDS.items())
    p = sub.add_parser(
        'new', help='a parameter file from a spec sheet',
        description='Write a complete ROS 2 parameter file for a vehicle from its spec sheet, '
        'with its OCV, ECM, torque-envelope and inverter-efficiency maps as CSVs beside it '
        '(OUT_ocv.csv, ...). Each value is commented with its source. The motor is sized so '
        'that the stated peak power and top speed hold at the pack voltage.',
        epilog=f'kinds: {kinds}.  cells: {cells}.')
    p.add_argument('out', type=Path, metavar='OUT.yaml', help='parameter file to write')
    p.add_argument('--kind', required=True, choices=list(KINDS), help='vehicle kind: road load '
                   'and motor defaults')
    p.add_argument('--pack-series', type=int, required=True, metavar='N', help='cells in series')
    p.add_argument('--pack-parallel', type=int, metavar='P',
                   help='cells in parallel (default: capacity / the cell capacity)')
    p.add_argument('--cell', default='lg_m50', choices=cell_names(),
                   help='cell type (default lg_m50)')
    p.add_argument('--capacity-ah', type=float, required=True, metavar='C',
                   help='pack capacity, A h')
    p.add_argument('--wheel-diameter-in', type=float, required=True, metavar='D',
                   help='driven wheel diameter, inches')
    p.add_argument('--gear-ratio', type=float, metavar='G',
                   help='motor turns per wheel turn (default: 1 for hub-motor kinds, 4 for a '
                   'motorcycle)')
    p.add_argument('--motor-peak-power-w', type=float, required=True, metavar='W',
                   help='motor peak shaft power, W')
    p.add_argument('--top-speed-kmh', type=float, required=True, metavar='S',
                   help='top speed on the flat, km/h')
    p.add_argument('--mass-kg', type=float, required=True, metavar='M',
                   help='gross mass: vehicle + rider, kg')
    p.set_defaults(func=run)


SPEC_FLAGS = ('kind', 'pack_series', 'pack_parallel', 'cell', 'capacity_ah', 'wheel_diameter_in',
              'gear_ratio', 'motor_peak_power_w', 'top_speed_kmh', 'mass_kg')


def run(args: argparse.Namespace) -> int:
    spec = VehicleSpec(args.kind, args.pack_series, args.capacity_ah, args.wheel_diameter_in,
                       args.motor_peak_power_w, args.top_speed_kmh, args.mass_kg,
                       args.pack_parallel, args.cell, args.gear_ratio)
    if args.out.resolve().parent == DEFAULT_CONFIG.parent:
        raise DtwinError(f'{args.out}: the bundled config/ folder holds the Roam Air defaults; '
                         'write the vehicle elsewhere')
    d = design(spec)
    flags = ' '.join(f'--{k.replace("_", "-")} {v}' for k, v in vars(args).items()
                     if k in SPEC_FLAGS and v is not None)
    header = (f'{args.kind} twin from its spec sheet, written by\n  dtwin vehicle new '
              f'{args.out.name} {flags}\n'
              '\nROS 2 parameter file (one block per node, `/**` shared); units in the names. '
              "Sources:\n'spec' = the sheet; 'kind default' and 'design rule' = "
              'dtwin_ros/vehicles/spec.py; cells = config/cells/cells.yaml.')
    written = write_design(d, args.out, header)
    load_config(args.out)  # the file must load as it is, without the Roam Air defaults
    for warning in d.warnings:
        print(f'dtwin: warning: {warning}', file=sys.stderr)
    s = d.summary
    print(f'wrote {args.out} (+ {", ".join(p.name for p in written[1:])})')
    print(f'pack {args.pack_series}S{int(s["pack_parallel"])}P {args.cell}: '
          f'{s["pack_ocv_mid_v"]:.1f} V at 50 % SoC, R_s {s["pack_r_s_ohm"] * 1000:.0f} mOhm; '
          f'peak {s["peak_battery_current_a"]:.0f} A')
    print(f'motor: peak torque {s["peak_torque_nm"]:.1f} N m, lambda_pm '
          f'{s["lambda_pm_wb"]:.4f} Wb, {s["pole_pairs"]:.0f} pole pairs; road load at top '
          f'speed {s["road_load_at_top_speed_w"]:.0f} W')
    return 0

"""`dtwin component {battery,vehicle,motor} CSV`: one twin component alone on measured data
(Table 11).

battery: the measured current drives the battery (zero-order hold of each logged sample onto the
fast step, 1 ms by default, uneven sampling and repeated stamps handled); the
predicted terminal voltage is scored against the measured one at every logged sample: MAE, RMSE,
largest |error| (mV), NRMSE, Pearson r, and the SoC it ends at. Initial SoC: --initial-soc, else
the OCV map inverted at the last sample of the rest the log starts with (the paper initialises
from the first measured voltage, Section 5.2). With a temperature_c column (deg C) the pack
temperature is scored too (RMSE, peak error = predicted peak - measured peak); with the thermal
model on it starts at the first measured temperature. Engines: fused (one compiled loop of the
battery kernel) or composed (the battery node with a component player); both give the same V_t
up to the float32 of the ROS message.

vehicle: the measured speed drives the vehicle's road-load model (eq. 41-46) at the rider rate;
it predicts the load force at the wheel and the torque at the motor, the road-load energy and
distance. With a measured load_force_n column (a dynamometer, a coast-down: m dv/dt) the force is
scored the same way (N).

motor: a dynamometer log (speed imposed, voltages in) drives the motor's dq model; the
currents and the shaft torque are scored (A, N m) when logged (docs/MOTOR.md).

Code: reading in io/measured.py, the battery loop in models/battery_alone.py, both engines in
engines/component.py; one module per component here (ROLES), what they print and
write in output.py.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dtwin_ros.cli.common import add_config_argument, load, pairs
from dtwin_ros.cli.component import battery, motor, vehicle
from dtwin_ros.engines.component import ENGINES
from dtwin_ros.io.battery_columns import SIGNS
from dtwin_ros.models.battery_alone import HOLD_BACKWARD, HOLDS

# role -> module with run(args, config, map)
ROLES = {'battery': battery, 'vehicle': vehicle, 'motor': motor}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'component', help='run one component (battery, vehicle, motor) alone on measured data '
        'and score it (paper Table 11)', description=__doc__.split('\n\n')[0] if __doc__ else None)
    sub = parser.add_subparsers(dest='role', metavar='COMPONENT')
    sub.required = True

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument('csv', type=Path, metavar='CSV', help='measured signals (.csv or .csv.gz)')
        add_config_argument(p)
        p.add_argument('--map', action='append', default=[], metavar='THEIRS=OURS',
                       help="rename a CSV column to one of ours, e.g. --map 'Time(s)=time_s' "
                       '(repeatable)')
        p.add_argument('--start-s', type=float, help='use samples from this time (file time, s)')
        p.add_argument('--duration-s', type=float, help='use this many seconds from the start')
        p.add_argument('--engine', choices=ENGINES, default='fused',
                       help='fused: one compiled loop (default, fast); composed: the ROS node '
                       'with a component player (slow)')
        p.add_argument('--out', type=Path, metavar='DIR',
                       help='write predicted.csv, the plot (PNG) and score.json here')
        p.add_argument('--json', action='store_true', help='print the score as JSON')
        p.set_defaults(func=run)

    p = sub.add_parser(
        'battery', help='measured current in, terminal voltage scored',
        description='Drive the battery with a measured current and score the terminal voltage. '
        'CSV columns: time_s (s), current_a (A, + = discharge), voltage_v (V), optional soc '
        '(0-1) and temperature_c (deg C); known cycler names (Bitrode, Arbin) need no --map, '
        'others go through --map.',
        epilog=__doc__.split('\n\n')[1] if __doc__ else None)
    common(p)
    p.add_argument('--capacity-ah', type=float, help='capacity, A h (default: from --config)')
    p.add_argument('--initial-soc', type=float,
                   help='initial SoC 0-1 (default: from the first rested voltage via the OCV map)')
    p.add_argument('--current-sign', choices=SIGNS, default='auto',
                   help='sign of a discharge current in the file (default: from the voltage '
                   'response, as characterise hppc)')
    p.add_argument('--current-hold', choices=HOLDS, default=HOLD_BACKWARD,
                   help='backward (default): a logged current is the current over the interval '
                   'that ends at its stamp, as cyclers log; forward: it holds until the next '
                   'stamp')
    p.add_argument('--current-unit', choices=('A', 'mA'), default='A')
    p.add_argument('--voltage-unit', choices=('V', 'mV'), default='V')

    p = sub.add_parser(
        'vehicle', help='measured speed in, road load (force, torque, energy) out',
        description='Drive the vehicle road-load model with a measured speed. CSV columns: '
        'time_s (s), speed_mps, speed_kmh or motor_rpm; optional grade_rad, headwind_mps, '
        'load_force_n (a measured load force to score against, N).',
        epilog=__doc__.split('\n\n')[2] if __doc__ else None)
    common(p)
    p.add_argument('--mass-kg', type=float, help='gross mass, kg (default: from --config)')
    p.add_argument('--coastdown', action='store_true',
                   help='the log is a coast-down (no drive, no brake): score the road load '
                   'against the measured one, -m_eff dv/dt - tau_f N / r_wheel')

    p = sub.add_parser(
        'motor', help='dynamometer log in (speed, voltages), currents and torque scored',
        description='Drive the motor dq model with logged voltages at an imposed shaft speed. '
        'CSV columns: time_s (s), speed_rpm (shaft), v_d_v and v_q_v (V) or v_a_v, v_b_v, '
        'v_c_v with theta_e_rad (or theta_m_rad); optional i_d_a, i_q_a (or i_a_a, i_b_a, '
        'i_c_a) and torque_nm (shaft, N m) to score.',
        epilog=__doc__.split('\n\n')[3] if __doc__ else None)
    common(p)


def run(args: argparse.Namespace) -> int:
    config = load(args.config)
    return ROLES[args.role].run(args, config, pairs(args.map, '--map'))

"""`dtwin bridge can`: run a CAN bridge node (nodes/bridge) between a bus and the twin's topics.

    dtwin bridge can --dbc config/can/generic.dbc --signals config/can/generic_signals.yaml \
        --interface socketcan --channel can0 [--bitrate 500000]

then, in another shell, `dtwin replay TRIP --external battery`. Everything after `--ros-args` is
passed to the node as standard ROS 2 arguments (-p, -r, --params-file). docs/HARDWARE.md.
"""

from __future__ import annotations

import argparse

from dtwin_ros.errors import DtwinError
from dtwin_ros.hardware.can_hold import HOLD_MODES

INTERFACES = ('socketcan', 'slcan', 'pcan', 'kvaser', 'vector', 'ixxat', 'gs_usb', 'serial',
              'virtual')


DESCRIPTION = """Run a CAN bridge: frames of a real BMS or motor controller become the twin's
topics, and the twin's topics become frames (a HIL bench), as the DBC and the signal map say.

  dtwin bridge can --dbc config/can/generic.dbc --signals config/can/generic_signals.yaml \\
      --interface socketcan --channel can0 --bitrate 500000

then, in another shell: dtwin replay TRIP --external battery. The bridge is a ROS 2 managed
node (can_bridge); it configures and activates itself. See docs/HARDWARE.md."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser('bridge', help='bridge real hardware (a CAN bus) into the twin',
                       description=DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    kinds = p.add_subparsers(dest='bridge_kind', metavar='KIND')
    kinds.required = True
    c = kinds.add_parser('can', help='a CAN bus described by a DBC and a signal map',
                         description=DESCRIPTION,
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    c.add_argument('--dbc', required=True, help='DBC file of the bus')
    c.add_argument('--signals', required=True, metavar='MAP.yaml',
                   help='signal map: DBC signals <-> twin topics (config/can/*.yaml)')
    c.add_argument('--interface', required=True,
                   help='python-can interface: ' + ', '.join(INTERFACES) + ', ...')
    c.add_argument('--channel', required=True,
                   help='can0 (socketcan), /dev/ttyACM0 (slcan), PCAN_USBBUS1 (pcan), 0 ...')
    c.add_argument('--bitrate', type=int, default=0, help='bit/s (default: as the adapter is)')
    c.add_argument('--watchdog-factor', type=float, default=3.0,
                   help='a frame is late after period_s x this (default 3)')
    c.add_argument('--on-timeout', choices=('stop', 'hold'), default='stop',
                   help='a late frame: stop the lockstep graph with an error, or hold the last '
                        'value and flag it (real time)')
    c.add_argument('--lockstep-frames', choices=HOLD_MODES, default='latest',
                   help='latest: hold the newest frame; each: one frame per step, in order')
    c.add_argument('--realtime', action='store_true',
                   help='the twin runs in real time (its source does not read /battery/state)')
    c.add_argument('--n-steps', type=int, default=0,
                   help='stop after answering this many steps (default: run until Ctrl-C)')
    c.add_argument('--ros-args', dest='ros_args', nargs=argparse.REMAINDER, default=[],
                   help='standard ROS 2 arguments for the node')
    c.set_defaults(func=run)


def ros_argv(args: argparse.Namespace) -> list[str]:
    params = {'dbc': args.dbc, 'signals': args.signals, 'interface': args.interface,
              'channel': args.channel, 'bitrate': args.bitrate,
              'watchdog_factor': float(args.watchdog_factor), 'on_timeout': args.on_timeout,
              'lockstep_frames': args.lockstep_frames, 'realtime': bool(args.realtime),
              'n_steps': args.n_steps, 'autostart': True}
    argv = ['--ros-args']
    for key, value in params.items():
        text = str(value).lower() if isinstance(value, bool) else \
            f"'{value}'" if isinstance(value, str) else str(value)  # '0': a string, not an int
        argv += ['-p', f'{key}:={text}']
    return argv + list(args.ros_args)


def run(args: argparse.Namespace) -> int:
    if args.watchdog_factor <= 0:
        raise DtwinError(f'--watchdog-factor: must be > 0, got {args.watchdog_factor:g}')
    from dtwin_ros.nodes.bridge.runner import BridgeExecutable
    from dtwin_ros.nodes.run import run_node

    return run_node(BridgeExecutable, ros_argv(args), raise_errors=True)

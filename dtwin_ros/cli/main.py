"""`dtwin` command line: one sub-command per module in `dtwin_ros.cli`.

Each sub-command module exposes `register(subparsers)`, which adds its parser and sets
`func=run` where `run(args) -> int`. A `DtwinError` becomes one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from dtwin_ros.errors import DtwinError
from dtwin_ros.rosenv import apply_ros_env_defaults

# Sub-command modules, in the order `dtwin --help` lists them.
SUBCOMMAND_MODULES = ('vehicle', 'replay', 'validate', 'cycle', 'component', 'route', 'import_csv',
                      'sweep', 'compare', 'sensitivity',
                      'characterise', 'dashboard', 'bridge')


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='dtwin',
        description='Digital twin of the Roam Air electric motorcycle powertrain (ROS 2).',
    )
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    sub.required = True
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(f'dtwin_ros.cli.{name}').register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    apply_ros_env_defaults()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except DtwinError as exc:
        print(f'dtwin: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('dtwin: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())

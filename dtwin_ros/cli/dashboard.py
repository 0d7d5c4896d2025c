"""`dtwin dashboard`: serve a running twin graph to Foxglove (the live dashboard node).

Start it, then a replay (`dtwin replay --engine composed`) in another terminal, or the other
way round: it joins whatever graph runs on this ROS domain. Connect Foxglove to the printed
ws:// address and import config/foxglove_layout.json. Ctrl-C stops it.
"""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    from dtwin_ros.nodes.dashboard.node import add_arguments

    p = subparsers.add_parser('dashboard', help='serve the running graph to Foxglove (WebSocket)',
                              description=__doc__.split('\n\n')[1] if __doc__ else None)
    add_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dtwin_ros.nodes.dashboard.node import DashboardExecutable, dashboard_argv
    from dtwin_ros.nodes.run import run_node

    return run_node(DashboardExecutable, dashboard_argv(args.port, args.host, args.rate_hz,
                                                        args.domain_id), raise_errors=True)

"""`dtwin replay [BAG]`: replay a trip bag through an engine, score it and write the report.

With BAG: run the trip's rider inputs, road and wind through the twin, score the prediction
against the bag's measurements, write OUT/report.json, report.md, report.html (plots, tables
and map on one self-contained page), predicted_vs_measured.png and outputs.mcap, and print the
score tables (paper Tables 11-14 layout). Without BAG: the first bundled trip (bags/ of the
repository or of the installed package); if none is bundled, the built-in synthetic ride runs
through the engine and a short summary is printed (no measurements to score against).
Ctrl-C: outputs.mcap is finished and report.json says complete: false; the exit code is then
130. --dashboard [PORT]: serve the run live to Foxglove on ws://127.0.0.1:PORT (default 8765;
0 picks a free port) while it runs (docs/DASHBOARD.md); the server stops when the replay
ends. A port in use is an error naming it (exit 2). Progress (steps, sim time, real-time
factor, ETA) is drawn on stderr only when it is a terminal.

Code: `replay/prepare.py` prepares the trip, `replay/scoring.py` scores it, `replay/pipeline.py`
runs the engine and writes the files (Ctrl-C handling there), `dtwin_ros.progress.Progress`
draws the progress line.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.cli.common import (
    EXIT_INTERRUPTED,
    add_common_arguments,
    bundled_bag_dirs,
    choose_engine,
    dashboard,
    dashboard_hooks,
    default_out,
    load,
    print_stamp_issues,
    progress_printer,
    run_domain,
    serve_result,
)
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.outputs import OutputsWriter
from dtwin_ros.models import metrics
from dtwin_ros.params import TwinConfig
from dtwin_ros.replay.pipeline import (
    RECORD_EVERY,
    engine_request,
    replay_prepared,
    run_engine,
)
from dtwin_ros.replay.prepare import RPM_PER_RAD_S, prepare_trip
from dtwin_ros.replay.reports.report import tables
from dtwin_ros.replay.scoring import pack_voltage_warning
from dtwin_ros.synthetic.demo_ride import synthetic_ride

SYNTHETIC_DURATION_S = 600.0


def default_bag() -> Path | None:
    """The first sorted *.mcap of the first bags/ directory that has one, or None."""
    for directory in bundled_bag_dirs():
        found = sorted(directory.glob('*.mcap')) if directory.is_dir() else []
        if found:
            return found[0]
    return None


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        'replay', help='replay a trip bag through the twin and score it against the bag',
        description=__doc__.split('\n\n')[1] if __doc__ else None)
    p.add_argument('bag', nargs='?', type=Path, metavar='BAG',
                   help='trip bag (.mcap or rosbag2 directory); default: the first bundled trip')
    add_common_arguments(p)
    p.add_argument('--out', type=Path, metavar='DIR',
                   help='output directory (default: dtwin_out/replay_<trip>)')
    p.add_argument('--realtime', action='store_true',
                   help='graph engines: step on wall-clock timers (hardware in the loop) instead '
                        'of lockstep; deadline overruns are counted and reported')
    p.add_argument('--external', action='append', default=[], metavar='ROLE',
                   choices=('battery', 'controller', 'motor', 'vehicle'),
                   help='graph engines: leave this node out; another process (a BMS driver, a '
                        'motor-controller bridge) publishes its topics (repeatable)')
    p.add_argument('--keep-temp', action='store_true',
                   help='graph engines: keep the run\'s temporary folder (the parameter file an '
                        'external node reads, the distributed children\'s logs); by default it '
                        'is removed when the run ends')
    p.set_defaults(func=run)


def graph_hooks(args: argparse.Namespace, engine: str) -> dict[str, Any]:
    """--realtime / --external as engine keywords; only the graph engines take them."""
    hooks: dict[str, Any] = {}
    if args.realtime:
        hooks['realtime'] = True
    if args.external:
        hooks['external'] = tuple(args.external)
    if hooks and engine == 'fused':
        raise DtwinError('--realtime and --external need a graph engine (--engine composed or '
                         'distributed)')
    if getattr(args, 'keep_temp', False) and engine != 'fused':
        hooks['keep_temp'] = True
    return hooks


def run(args: argparse.Namespace) -> int:
    config = load(args.config)
    engine = choose_engine(args.engine)
    bag = args.bag if args.bag is not None else default_bag()
    if bag is None:
        return run_synthetic(args, config, engine)
    prepared = prepare_trip(bag, config)
    warning = pack_voltage_warning(prepared)
    if warning:
        print(f'dtwin: warning: {warning}', file=sys.stderr)
    if prepared.ride_mode:
        print(f'dtwin: note: {prepared.source}: no throttle logged: the rider model follows '
              f'the logged wheel speed at {1.0 / prepared.rider_period_s:g} Hz', file=sys.stderr)
    out = args.out if args.out is not None else default_out('replay', Path(bag).stem)
    print_stamp_issues(prepared)
    with dashboard(args.dashboard) as dash, run_domain(args, engine) as domain_id:
        progress = progress_printer(config)
        progress.message(f'replaying {prepared.name} ({prepared.duration_s:.0f} s) '
                         f'through the {engine} engine')
        try:
            options = {**dashboard_hooks(dash, prepared), **graph_hooks(args, engine)}
            if domain_id is not None:
                options['domain_id'] = domain_id
            outcome = replay_prepared(prepared, engine, out, args.duration, progress=progress,
                                      options=options)
        except DtwinError as exc:
            progress.finish()
            serve_result(dash, getattr(exc, 'partial', None))
            if getattr(exc, 'partial', None) is not None:
                print(f'dtwin: note: what the engine recorded is scored in '
                      f'{out / "report.json"} (complete: false)', file=sys.stderr)
            raise
        progress.finish()
        serve_result(dash, outcome.result)
    report = outcome.report
    sim = report['sim']
    print(f"{prepared.name}: {engine} engine, {sim['steps']:,} steps in "
          f"{sim['wall_s'] or 0:.2f} s ({sim['realtime_factor'] or 0:,.0f}x real time)"
          f"{compile_note(sim.get('compile_s'))}\n")
    print(tables([report]))
    if args.realtime or args.external:
        print('Node counters (real-time overruns: a step started more than one period late)')
        print(outcome.result.report() if hasattr(outcome.result, 'report') else '-')
    print('wrote ' + ', '.join(str(p) for p in outcome.paths.values()))
    if outcome.interrupted:
        print('dtwin: interrupted; outputs.mcap is readable, report.json has complete: false',
              file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0


def compile_note(compile_s: float | None) -> str:
    """The kernels' compile (or cache load) time, kept out of the run's wall time."""
    shown = compile_s is not None and compile_s >= 0.005  # not the ms of a loaded kernel
    return f'; compile/cache load {compile_s:.2f} s before the run' if shown else ''


def run_synthetic(args: argparse.Namespace, config: TwinConfig, engine: str) -> int:
    """No bundled trip: the built-in synthetic ride through the engine, and a short summary."""
    duration_s = args.duration or SYNTHETIC_DURATION_S
    battery = config.node('battery')
    drive = synthetic_ride(duration_s, battery['rider_rate_hz'], battery['initial_soc'])
    out = args.out if args.out is not None else default_out('replay', 'synthetic')
    print(f'dtwin: no bundled trip found in {bundled_bag_dirs()[0]}; running the built-in '
          f'synthetic ride ({duration_s:g} s)', file=sys.stderr)
    progress = progress_printer(config)
    with dashboard(args.dashboard) as dash, run_domain(args, engine) as domain_id:
        try:
            with OutputsWriter(out / 'outputs.mcap', config) as writer:
                options = {**dashboard_hooks(dash), **graph_hooks(args, engine)}
                if domain_id is not None:
                    options['domain_id'] = domain_id
                result = run_engine(engine, engine_request(
                    config, drive, duration_s, RECORD_EVERY, progress, options))
                serve_result(dash, result)
                writer.write_result(result, progress=lambda done, total: progress(
                    'outputs', done, total))
        except KeyboardInterrupt:
            progress.finish()
            print(f'dtwin: interrupted; {out / "outputs.mcap"} is readable', file=sys.stderr)
            return EXIT_INTERRUPTED
        progress.finish()
    energy_wh = metrics.energy_wh(result['battery_power_w'], result['time_s'])
    distance_m = float(result['distance_m'][-1])
    per_km = f'{metrics.wh_per_km(energy_wh, distance_m):.1f}' if distance_m > 0 else '-'
    soc_change_pct = 100.0 * float(result['soc'][-1] - result['soc'][0])
    print(f'synthetic ride, {engine} engine: {result.steps:,} steps in {result.wall_s:.2f} s '
          f'({result.realtime_factor:,.0f}x real time){compile_note(result.compile_s)}')
    print(f'  energy {energy_wh:.1f} Wh, {per_km} Wh/km over {distance_m / 1000:.2f} km; '
          f'top speed {3.6 * float(np.max(result["vehicle_speed_mps"])):.1f} km/h '
          f'({float(np.max(result["motor_speed_rad_s"])) * RPM_PER_RAD_S:.0f} rpm)')
    print(f'  min voltage {float(np.min(result["battery_voltage_v"])):.2f} V; '
          f'SoC change {soc_change_pct:+.2f} %')
    print(f'wrote {out / "outputs.mcap"}')
    return 0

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
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.engines.domains import isolated_domain, join_hint
from dtwin_ros.engines.request import ENGINES
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.outputs import OutputsWriter
from dtwin_ros.models import metrics
from dtwin_ros.params import TwinConfig, config_layers, load_config, rates
from dtwin_ros.progress import Progress
from dtwin_ros.replay.pipeline import (
    DEFAULT_ENGINE,
    RECORD_EVERY,
    engine_request,
    get_engine,
    replay_prepared,
    run_engine,
)
from dtwin_ros.replay.prepare import RPM_PER_RAD_S, prepare_trip
from dtwin_ros.replay.reports.report import tables
from dtwin_ros.synthetic.demo_ride import synthetic_ride

PACKAGE_ROOT = Path(__file__).resolve().parents[2]
SYNTHETIC_DURATION_S = 600.0
EXIT_INTERRUPTED = 130
DASHBOARD_PORT = 8765  # `--dashboard` without a port


def bundled_bag_dirs() -> list[Path]:
    dirs = [PACKAGE_ROOT / 'bags', Path(sys.prefix) / 'share' / 'dtwin_ros' / 'bags']
    try:
        from ament_index_python.packages import get_package_share_directory
        dirs.append(Path(get_package_share_directory('dtwin_ros')) / 'bags')
    except Exception:  # noqa: BLE001 - no ament index here, or the package is not installed
        pass
    return dirs


def default_bag() -> Path | None:
    """The first sorted *.mcap of the first bags/ directory that has one, or None."""
    for directory in bundled_bag_dirs():
        found = sorted(directory.glob('*.mcap')) if directory.is_dir() else []
        if found:
            return found[0]
    return None


def add_common_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--engine', choices=tuple(ENGINES),
                   help=f'engine to run (default: {DEFAULT_ENGINE}, or fused if {DEFAULT_ENGINE} '
                        'is not installed)')
    p.add_argument('--duration', type=float, metavar='S',
                   help='replay only the first S seconds of each trip')
    p.add_argument('--config', type=Path, action='append', default=[], metavar='YAML',
                   help='parameter file layered over config/roam_air.yaml (repeatable: later '
                        'files override earlier ones)')
    p.add_argument('--dashboard', nargs='?', type=int, const=DASHBOARD_PORT, metavar='PORT',
                   help='serve the run live to Foxglove on ws://127.0.0.1:PORT '
                        f'(default port {DASHBOARD_PORT}; 0: any free port; give BAG before '
                        'a bare --dashboard)')
    p.add_argument('--domain-id', type=int, metavar='N',
                   help='graph engines: run on ROS domain N (default: a free private domain, '
                        'printed at the start; with --external or --realtime: ROS_DOMAIN_ID)')


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        'replay', help='replay a trip bag through the twin and score it against the bag',
        description=__doc__.split('\n\n')[1] if __doc__ else None)
    p.add_argument('bag', nargs='?', type=Path, metavar='BAG',
                   help='trip bag (.mcap or rosbag2 directory); default: the first bundled trip')
    add_common_arguments(p)
    p.add_argument('--out', type=Path, metavar='DIR',
                   help='output directory (default: dtwin_out/<trip>)')
    p.add_argument('--realtime', action='store_true',
                   help='graph engines: step on wall-clock timers (hardware in the loop) instead '
                        'of lockstep; deadline overruns are counted and reported')
    p.add_argument('--external', action='append', default=[], metavar='ROLE',
                   choices=('battery', 'controller', 'motor', 'vehicle'),
                   help='graph engines: leave this node out; another process (a BMS driver, a '
                        'motor-controller bridge) publishes its topics (repeatable)')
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
    return hooks


@contextmanager
def run_domain(args: argparse.Namespace, engine: str) -> Iterator[int | None]:
    """The ROS domain of a graph run: --domain-id N, the user's (ROS_DOMAIN_ID: None) for
    --external / --realtime runs that meet hardware, else a private one held for the run
    (engines/domains.py). Printed with how to join; None for the fused engine (no ROS)."""
    explicit = getattr(args, 'domain_id', None)
    if not get_engine(engine).graph:
        yield None
        return
    if explicit is not None:
        if not 0 <= explicit <= 232:
            raise DtwinError(f'--domain-id {explicit}: must be within 0-232 (0-101 on Linux)')
        print(f'dtwin: ROS domain {explicit}; join it with: ROS_DOMAIN_ID={explicit} '
              'dtwin dashboard', file=sys.stderr)
        yield explicit
        return
    if getattr(args, 'external', None) or getattr(args, 'realtime', False):
        yield None  # hardware in the loop: the user's domain
        return
    with isolated_domain() as domain_id:
        print(f'dtwin: {join_hint(domain_id)}', file=sys.stderr)
        yield domain_id


def choose_engine(requested: str | None) -> str:
    """The requested engine (DtwinError if unavailable); by default composed, else fused.
    The quasistatic engine is refused: a replay scores the twin's 1 kHz response (current and
    voltage at the recorded rate, the controller's transients) against the measured trip, and
    feeds dashboards, bridges and hardware in the loop, none of which one step a second has."""
    if requested == 'quasistatic':
        raise DtwinError('--engine quasistatic: replay and validation score the 1 kHz dynamics '
                         'against measurements; use fused, composed or distributed (the '
                         'quasistatic engine is for cycle, route and studies)')
    if requested is not None:
        get_engine(requested)
        return requested
    try:
        get_engine(DEFAULT_ENGINE)
        return DEFAULT_ENGINE
    except DtwinError as exc:
        print(f'dtwin: note: {exc}; using the fused engine', file=sys.stderr)
        return 'fused'


def load(paths: list[Path] | None) -> TwinConfig:
    """The --config layers over the bundled defaults."""
    return load_config(*config_layers(paths))


def progress_printer(config: TwinConfig, overall_steps: int = 0) -> Progress:
    """The progress line of a replay (`overall_steps`: of a batch); silent off a terminal."""
    dt_s, _ = rates(config)
    return Progress(dt_s=dt_s, overall_steps=overall_steps,
                    sim_s_per_unit={'engine': dt_s, 'outputs': dt_s * RECORD_EVERY})


@contextmanager
def dashboard(port: int | None) -> Iterator[Any]:
    """The live dashboard on `port` (None: no dashboard, yields None), stopped on the way out;
    DtwinError naming the port if it is taken."""
    if port is None:
        yield None
        return
    from dtwin_ros.nodes.dashboard.live import start_dashboard
    dash = start_dashboard(port)
    print(f'dtwin: dashboard on {dash.url} (Foxglove WebSocket; layout '
          'config/foxglove_layout.json)', file=sys.stderr)
    try:
        yield dash
    finally:
        dash.stop()


def dashboard_hooks(dash: Any, prepared: Any = None) -> dict[str, Callable[..., Any]]:
    """Engine hooks serving a run to `dash` (none without one): `live=dash.update`, which the
    graph engines call as they record; the fused engine takes none and is served afterwards
    (`serve_result`)."""
    if dash is None:
        return {}
    dash.new_run(prepared)
    return {'live': dash.update}


def serve_result(dash: Any, result: Any) -> None:
    """After a run: whatever the live hook has not served yet (a fused run: all of it)."""
    if dash is not None and result is not None:
        dash.publish_result(result)


def run(args: argparse.Namespace) -> int:
    config = load(args.config)
    engine = choose_engine(args.engine)
    bag = args.bag if args.bag is not None else default_bag()
    if bag is None:
        return run_synthetic(args, config, engine)
    prepared = prepare_trip(bag, config)
    out = args.out if args.out is not None else Path('dtwin_out') / Path(bag).stem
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


def print_stamp_issues(prepared: Any) -> None:
    """One line per bag topic with repeated or out-of-order stamps (handled: see bagfile.py)."""
    from dtwin_ros.replay.pipeline import stamp_report
    for topic, counts in stamp_report(prepared).items():
        print(f'dtwin: note: {prepared.source}: {topic}: {counts["repeated"]} repeated stamps '
              f'(first message kept), {counts["out_of_order"]} out of order (sorted)',
              file=sys.stderr)


def run_synthetic(args: argparse.Namespace, config: TwinConfig, engine: str) -> int:
    """No bundled trip: the built-in synthetic ride through the engine, and a short summary."""
    duration_s = args.duration or SYNTHETIC_DURATION_S
    battery = config.node('battery')
    drive = synthetic_ride(duration_s, battery['rider_rate_hz'], battery['initial_soc'])
    out = args.out if args.out is not None else Path('dtwin_out') / 'synthetic'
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

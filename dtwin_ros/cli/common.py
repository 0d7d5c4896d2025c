"""What several `dtwin` sub-commands share; every sub-command module imports its helpers from here
and from no other sub-command.

- output: `OUT_ROOT` and `default_out(command, name)` (dtwin_out/<command>_<name>), `pyplot()`
  (Agg), `thin()`, `fmt_r()`, EXIT_INTERRUPTED (130);
- flags: `pairs()` (NAME=VALUE items such as --map), `add_config_argument()`, `load()` (the
  --config layers over the bundled defaults);
- replay runs (`replay`, `validate`): `add_common_arguments`, `choose_engine`, `run_domain`,
  `progress_printer`, the live `dashboard`, `dashboard_hooks`, `serve_result`,
  `print_stamp_issues`, `bundled_bag_dirs`;
- rides (`cycle`, `route`): `ride_config` (--config, --mass-kg, --initial-soc), `ride_energy`;
- studies on Dask (`sweep`, `compare`, `sensitivity`, `validate`): `add_cluster_arguments`,
  `task_progress`, `print_stats`.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from dtwin_ros.engines.domains import isolated_domain, join_hint
from dtwin_ros.engines.request import ENGINES
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.battery import BatteryParams
from dtwin_ros.models.breakdown import ocv_energy_wh as usable_energy_wh
from dtwin_ros.models.breakdown import ocv_side_wh
from dtwin_ros.params import TwinConfig, config_layers, load_config, rates
from dtwin_ros.progress import Progress, format_duration
from dtwin_ros.replay.pipeline import DEFAULT_ENGINE, RECORD_EVERY, get_engine
from dtwin_ros.studies.runner import RunStats
from dtwin_ros.studies.sweep_report import number

PACKAGE_ROOT = Path(__file__).resolve().parents[2]
EXIT_INTERRUPTED = 130
DASHBOARD_PORT = 8765  # `--dashboard` without a port


OUT_ROOT = Path('dtwin_out')  # every command's default output folder lives under it


def default_out(command: str, name: str | None = None) -> Path:
    """The default --out of a command: dtwin_out/<command>_<name> (dtwin_out/<command>)."""
    return OUT_ROOT / (command if not name else f'{command}_{name}')


def add_config_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument('--config', type=Path, action='append', default=[], metavar='YAML',
                   help='parameter file layered over config/roam_air.yaml (repeatable: later '
                        'files override earlier ones)')


def fmt_r(value: float | None) -> str:
    return 'n/a' if value is None else f'{value:.4f}'


def pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend (files only, no display)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def thin(series: dict[str, np.ndarray], most: int = 20000) -> dict[str, np.ndarray]:
    """Every n-th sample, so a plot draws at most `most` points per series."""
    step = max(1, math.ceil(next(iter(series.values())).size / most))
    return {k: v[::step] for k, v in series.items()}


def pairs(items: list[str], flag: str) -> dict[str, str]:
    """NAME=VALUE items of a repeatable flag (`--map THEIRS=OURS`) as a dict."""
    found = {}
    for item in items:
        key, sep, value = item.partition('=')
        if not sep or not key.strip() or not value.strip():
            raise DtwinError(f'{flag} {item!r}: expected NAME=VALUE')
        found[key.strip()] = value.strip()
    return found


def load(paths: list[Path] | None) -> TwinConfig:
    """The --config layers over the bundled defaults."""
    return load_config(*config_layers(paths))


def bundled_bag_dirs() -> list[Path]:
    """Where bundled trip bags are looked for: the repository, the install, the ament index."""
    dirs = [PACKAGE_ROOT / 'bags', Path(sys.prefix) / 'share' / 'dtwin_ros' / 'bags']
    try:
        from ament_index_python.packages import get_package_share_directory
        dirs.append(Path(get_package_share_directory('dtwin_ros')) / 'bags')
    except Exception:  # noqa: BLE001 - no ament index here, or the package is not installed
        pass
    return dirs


def add_common_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--engine', choices=tuple(ENGINES),
                   help=f'engine to run (default: {DEFAULT_ENGINE}, or fused if {DEFAULT_ENGINE} '
                        'is not installed)')
    p.add_argument('--duration', type=float, metavar='S',
                   help='replay only the first S seconds of each trip')
    add_config_argument(p)
    p.add_argument('--dashboard', nargs='?', type=int, const=DASHBOARD_PORT, metavar='PORT',
                   help='serve the run live to Foxglove on ws://127.0.0.1:PORT '
                        f'(default port {DASHBOARD_PORT}; 0: any free port; give BAG before '
                        'a bare --dashboard)')
    p.add_argument('--domain-id', type=int, metavar='N',
                   help='graph engines: run on ROS domain N (default: a free private domain, '
                        'printed at the start; with --external or --realtime: ROS_DOMAIN_ID)')


def choose_engine(requested: str | None) -> str:
    """The requested engine (DtwinError if unavailable); by default composed, else fused."""
    if requested is not None:
        get_engine(requested)
        return requested
    try:
        get_engine(DEFAULT_ENGINE)
        return DEFAULT_ENGINE
    except DtwinError as exc:
        print(f'dtwin: note: {exc}; using the fused engine', file=sys.stderr)
        return 'fused'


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


def print_stamp_issues(prepared: Any) -> None:
    """One line per bag topic with repeated or out-of-order stamps (handled: see bagfile.py)."""
    from dtwin_ros.replay.pipeline import stamp_report
    for topic, counts in stamp_report(prepared).items():
        print(f'dtwin: note: {prepared.source}: {topic}: {counts["repeated"]} repeated stamps '
              f'(first message kept), {counts["out_of_order"]} out of order (sorted)',
              file=sys.stderr)


def ride_config(args: argparse.Namespace) -> tuple[TwinConfig, float]:
    """(config, initial SoC 0-1) from --config layers, --mass-kg (gross, kg) and --initial-soc."""
    config = load_config(*config_layers(args.config))
    if args.mass_kg is not None:
        config = config.with_overrides({'*': {'gross_mass_kg': args.mass_kg}})
    soc0 = config.node('battery')['initial_soc'] if args.initial_soc is None else args.initial_soc
    if not 0.0 <= soc0 <= 1.0:
        raise DtwinError(f'--initial-soc {soc0:g}: must be within 0-1')
    return config, float(soc0)


USABLE_SOC = (0.1, 1.0)  # the SoC window a range is computed over


class RideEnergy(NamedTuple):
    ocv_side_wh: float  # pack energy the ride used at the OCV (C * the OCV integral), Wh
    usable_pack_wh: float  # the same over USABLE_SOC, Wh
    range_km: float | None  # distance * usable / used (None when the ride used none)


def ride_energy(bp: BatteryParams, soc_start: float, soc_end: float,
                distance_km: float) -> RideEnergy:
    """The OCV-side energy between the ride's SoCs (negative when the ride charged the pack)
    and the range the usable pack gives at that consumption."""
    used_wh = ocv_side_wh(bp, soc_start, soc_end)
    usable_wh = usable_energy_wh(bp, *USABLE_SOC)
    range_km = distance_km * usable_wh / used_wh if used_wh > 0 and distance_km > 0 else None
    return RideEnergy(used_wh, usable_wh, range_km)


def add_cluster_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--workers', type=int, metavar='N',
                   help='worker processes of the embedded LocalCluster (default: one per CPU; '
                        '0: run in this process)')
    p.add_argument('--scheduler', metavar='ADDRESS',
                   help='a running Dask scheduler, e.g. tcp://host:8786, instead of a '
                        'LocalCluster (its workers need dtwin_ros and the same files)')


def task_progress(label: str, total: int) -> Progress:
    """done/total and the ETA on one line (terminal only)."""
    return Progress(total_steps=total, label=label)


def print_stats(stats: RunStats, stream: Any = None) -> None:
    """One line: tasks, workers, wall time, throughput, cluster and worker start-up."""
    where = 'this process' if stats.workers == 0 else f'{stats.workers} worker(s)'
    warm = [s for s in stats.warm_up_s.values() if number(s) is not None]
    warm_text = f', worker start-up {max(warm):.2f} s' if warm else ''
    start_text = (f', cluster start {stats.cluster_start_s:.1f} s'
                  if stats.cluster_start_s else '')
    rate = f'{stats.done / stats.wall_s:.2f} tasks/s' if stats.wall_s > 0 else '-'
    print(f'{stats.done} task(s) on {where} in {format_duration(stats.wall_s)} ({rate})'
          f'{start_text}{warm_text}', file=stream or sys.stdout)

"""Replay one prepared trip through an engine and write its report: what `dtwin replay` and
`dtwin validate` share.

Engines: 'fused' (`engines.fused.run_fused`), 'composed' and 'distributed' (`engines.composed.
run_composed`, `engines.distributed.run_distributed`, imported only when asked for). They share
run_fused's signature; an engine whose first parameter accepts a TwinConfig gets the trip's
config (not just its models), and one that takes `progress=` gets `progress(done, total)` calls.
`hooks` (e.g. `live=`, the dashboard's `update(channels, complete_columns)`) go to an engine
that takes them; the others are left out (the fused engine takes none).

Files: report.json, report.md, predicted_vs_measured.png (with a result), outputs.mcap and
report.html (`trips.html_report`). report.html is always written: interrupted before any sample,
it has the measured series, empty score tables and the "incomplete run" banner.

Ctrl-C: the engine call and the writing of outputs.mcap sit inside one KeyboardInterrupt guard.
outputs.mcap is always finished (footer written) by the OutputsWriter context manager; whatever
exists is scored and report.json says `complete: false` (`interrupted: true`). The fused engine
is one compiled call, so a Ctrl-C during it leaves no predicted samples: outputs.mcap then holds
the schemas only and every score is null, unless the engine attaches what it recorded to the
KeyboardInterrupt as `.partial` (a RunResult), which is then written and scored. A Ctrl-C while
outputs.mcap is written keeps the full scores; the MCAP holds the records written so far.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.run import DriveInputs, RunResult
from dtwin_ros.params import TwinConfig, TwinModels, build_models, rates
from dtwin_ros.trips.html_report import gps_track_of, series_from_replay, write_html_report
from dtwin_ros.trips.outputs import OutputsWriter
from dtwin_ros.trips.replay import PreparedTrip
from dtwin_ros.trips.report import write_report
from dtwin_ros.trips.validation import (
    COMPLETE_TOLERANCE_S,
    battery_only_voltage,
    empty_report,
    score_run,
)

ENGINES = {'fused': ('dtwin_ros.engines.fused', 'run_fused'),
           'composed': ('dtwin_ros.engines.composed', 'run_composed'),
           'distributed': ('dtwin_ros.engines.distributed', 'run_distributed')}
DEFAULT_ENGINE = 'composed'
RECORD_EVERY = 10  # record every 10th fast step: 100 Hz at the 1 kHz loop
Progress = Callable[[str, int, int], None]  # (stage, done, total)
EngineFn = Callable[..., RunResult]


def engine_function(name: str) -> EngineFn:
    """The run function of engine `name`; DtwinError if it is unknown or cannot be imported."""
    if name not in ENGINES:
        raise DtwinError(f'unknown engine {name!r} (expected one of: {", ".join(ENGINES)})')
    module_name, function_name = ENGINES[name]
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise DtwinError(f'engine {name} is not available ({exc})') from None
    function = getattr(module, function_name, None)
    if function is None:
        raise DtwinError(f'engine {name} is not available ({module_name}.{function_name} missing)')
    return function


@dataclass
class ReplayOutcome:
    prepared: PreparedTrip
    report: dict[str, Any]
    result: RunResult | None
    paths: dict[str, Path] = field(default_factory=dict)
    interrupted: bool = False
    live: Any = None  # graph engines: the nodes.live.LiveReplay (player, validator) of the run


def run_engine(run: EngineFn, config: TwinConfig, drive: DriveInputs, duration_s: float | None,
               record_every: int = RECORD_EVERY, progress: Progress | None = None,
               hooks: dict[str, Any] | None = None) -> RunResult:
    """Call an engine's run function with the models (or, if its first parameter takes one,
    the TwinConfig itself: the graph engines build their nodes from it) and rates of `config`;
    `hooks` (e.g. source_factory, extra_nodes) go to an engine that takes them."""
    dt_s, steps_per_rider = rates(config)
    accepted = inspect.signature(run).parameters
    first = next(iter(accepted.values()))
    models: TwinConfig | TwinModels = config if 'TwinConfig' in str(first.annotation) \
        else build_models(config)
    extra: dict[str, Any] = {}
    if 'progress' in accepted and progress is not None:
        extra['progress'] = lambda done, total: progress('engine', done, total)
    extra.update({key: value for key, value in (hooks or {}).items() if key in accepted})
    return run(models, drive, dt_s, steps_per_rider, duration_s=duration_s,
               record_every=record_every, **extra)


def replay_prepared(prepared: PreparedTrip, engine: str, out_dir: str | Path,
                    duration_s: float | None = None, record_every: int = RECORD_EVERY,
                    progress: Progress | None = None, write_outputs: bool = True,
                    hooks: dict[str, Any] | None = None) -> ReplayOutcome:
    """Run `engine` on the trip, score it, write report.json/.md, the PNG, outputs.mcap and
    report.html. `hooks`: more engine keywords (see run_engine), e.g. `live=dashboard.update`.

    An engine error that carries a partial result (`exc.partial`, e.g. RunAbortedError) is scored
    and written like an interruption, then raised again."""
    run = engine_function(engine)
    duration_s = prepared.duration_s if duration_s is None else min(duration_s,
                                                                    prepared.duration_s)
    if duration_s <= 0:
        raise DtwinError(f'--duration must be > 0 s, got {duration_s:g}')
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result: RunResult | None = None
    interrupted = False
    aborted: DtwinError | None = None
    paths: dict[str, Path] = {}
    writer = OutputsWriter(out / 'outputs.mcap', prepared.config) if write_outputs else None
    live = None
    accepted = inspect.signature(run).parameters
    if 'source_factory' in accepted:  # a graph engine: trip player, validator (nodes/live.py)
        from dtwin_ros.trips.live import LiveReplay
        live = LiveReplay(prepared, None if progress is None or 'progress' in accepted else
                          lambda done, total: progress('engine', done, total))
    engine_hooks = {**(live.hooks() if live is not None else {}), **(hooks or {})}
    try:
        try:
            result = run_engine(run, prepared.config, prepared.drive, duration_s, record_every,
                                progress, **({'hooks': engine_hooks} if engine_hooks else {}))
        except KeyboardInterrupt as exc:
            interrupted, result = True, getattr(exc, 'partial', None)
        except DtwinError as exc:
            if getattr(exc, 'partial', None) is None:
                raise
            aborted, result = exc, exc.partial  # type: ignore[attr-defined]
        if writer is not None and result is not None:
            writer.write_result(result, progress=None if progress is None else
                                lambda done, total: progress('outputs', done, total))
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if writer is not None:
            writer.close()
            paths['mcap'] = writer.path
    battery_only = battery_only_voltage(prepared)
    if result is None or result.channels.shape[1] < 2:
        report = empty_report(prepared, engine)
    else:
        reached = result['time_s'][-1] >= duration_s - COMPLETE_TOLERANCE_S
        report = score_run(prepared, result, complete=reached and not (interrupted or aborted),
                           battery_only=battery_only)
    report['interrupted'] = interrupted
    report['aborted'] = str(aborted) if aborted is not None else None
    report['outputs'] = str(paths['mcap']) if 'mcap' in paths else None
    paths.update(write_report(out, report, prepared, result, battery_only))
    paths['html'] = write_html_report(out, report,
                                      series_from_replay(prepared, result, battery_only),
                                      gps_track_of(prepared))
    if aborted is not None:
        raise aborted
    return ReplayOutcome(prepared, report, result, paths, interrupted, live)

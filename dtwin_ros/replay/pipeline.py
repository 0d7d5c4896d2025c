"""Replay one prepared trip through an engine and write its report: what `dtwin replay` and
`dtwin validate` share.

Engines: the registry of engines/request.py ('fused', 'composed', 'distributed'); every one is
called with a RunRequest built from the trip's config (`engine_request`). A graph engine also gets
the trip player and validator (replay/live.py); `options` (RunRequest fields: `live=` the
dashboard's `update(channels, complete_columns)`, `domain_id`, `realtime`, `external`) go into
the request. The fused engine calls no `live`: a dashboard gets
its run after it (cli/replay.py).

Files: report.json, report.md, predicted_vs_measured.png (with a result), outputs.mcap and
report.html (`replay.reports.html_report`). report.html is always written: interrupted before
any sample, it has the measured series, empty score tables and the "incomplete run" banner.
report.json `warnings`: one-line warnings (a measured pack voltage the configured pack cannot
give: `scoring.pack_voltage_warning`).

Ctrl-C: the engine call and the writing of outputs.mcap sit inside one KeyboardInterrupt guard.
outputs.mcap is always finished (footer written) by the OutputsWriter context manager; whatever
exists is scored and report.json says `complete: false` (`interrupted: true`). The fused engine
is one compiled call, so a Ctrl-C during it leaves no predicted samples: outputs.mcap then holds
the schemas only and every score is null, unless the engine attaches what it recorded to the
KeyboardInterrupt as `.partial` (a RunResult), which is then written and scored. A Ctrl-C while
outputs.mcap is written keeps the full scores; the MCAP holds the records written so far.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dtwin_ros.engines.request import Engine, RunRequest, engine
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.outputs import OutputsWriter
from dtwin_ros.models.run import DriveInputs, RunResult
from dtwin_ros.params import TwinConfig
from dtwin_ros.replay.prepare import PreparedTrip
from dtwin_ros.replay.reports.html_report import gps_track_of, series_from_replay, write_html_report
from dtwin_ros.replay.reports.report import write_report
from dtwin_ros.replay.scoring import (
    COMPLETE_TOLERANCE_S,
    battery_only_voltage,
    empty_report,
    pack_voltage_warning,
    score_run,
)

DEFAULT_ENGINE = 'composed'
RECORD_EVERY = 10  # record every 10th fast step: 100 Hz at the 1 kHz loop
Progress = Callable[[str, int, int], None]  # (stage, done, total)


def get_engine(name: str) -> Engine:
    """The engine called `name` (engines/request.py); DtwinError if unknown or unavailable."""
    return engine(name)


def run_engine(name: str, request: RunRequest) -> RunResult:
    return get_engine(name).run(request)


def engine_request(config: TwinConfig, drive: DriveInputs, duration_s: float | None,
                   record_every: int = RECORD_EVERY, progress: Progress | None = None,
                   options: dict[str, Any] | None = None) -> RunRequest:
    """A RunRequest at the config's rates; `progress(stage, ...)` gets stage 'engine';
    `options` are more RunRequest fields (live, realtime, external, domain_id, ...)."""
    engine_progress = None if progress is None else (
        lambda done, total: progress('engine', done, total))
    return RunRequest.for_config(config, drive, duration_s=duration_s, record_every=record_every,
                                 progress=engine_progress, **(options or {}))


def stamp_report(prepared: PreparedTrip) -> dict[str, dict[str, int]]:
    """Per telemetry topic of the bag: repeated stamps (dropped, the first kept) and stamps
    earlier than the one before (sorted into place); topics without either are left out."""
    trip = prepared.trip
    issues = getattr(trip, 'stamp_issues', None) or {}
    return {topic: dict(counts) for topic, counts in issues.items() if any(counts.values())}


@dataclass
class ReplayOutcome:
    prepared: PreparedTrip
    report: dict[str, Any]
    result: RunResult | None
    paths: dict[str, Path] = field(default_factory=dict)
    interrupted: bool = False
    live: Any = None  # graph engines: the nodes.live.LiveReplay (player, validator) of the run


def replay_prepared(prepared: PreparedTrip, engine: str, out_dir: str | Path,
                    duration_s: float | None = None, record_every: int = RECORD_EVERY,
                    progress: Progress | None = None, write_outputs: bool = True,
                    options: dict[str, Any] | None = None) -> ReplayOutcome:
    """Run `engine` on the trip, score it, write report.json/.md, the PNG, outputs.mcap and
    report.html. `options`: more RunRequest fields, e.g. `live=dashboard.update`, `domain_id`.

    An engine error that carries a partial result (`exc.partial`, e.g. RunAbortedError) is scored
    and written like an interruption, then raised again."""
    chosen = get_engine(engine)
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
    options = dict(options or {})
    if chosen.graph:  # trip player and validator as nodes of the graph (replay/live.py)
        from dtwin_ros.replay.live import LiveReplay
        live = LiveReplay(prepared)
        options = {**live.hooks(), **options}
    request = engine_request(prepared.config, prepared.drive, duration_s, record_every, progress,
                             options)
    try:
        try:
            result = run_engine(engine, request)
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
    warning = pack_voltage_warning(prepared)
    report['warnings'] = [warning] if warning else []
    report.setdefault('sim', {})['compile_s'] = None if result is None else float(result.compile_s)
    report['bag_stamps'] = stamp_report(prepared)
    report['aborted'] = str(aborted) if aborted is not None else None
    report['outputs'] = str(paths['mcap']) if 'mcap' in paths else None
    paths.update(write_report(out, report, prepared, result, battery_only))
    paths['html'] = write_html_report(out, report,
                                      series_from_replay(prepared, result, battery_only),
                                      gps_track_of(prepared))
    if aborted is not None:
        raise aborted
    return ReplayOutcome(prepared, report, result, paths, interrupted, live)

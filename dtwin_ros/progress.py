"""Progress of replays and batch validations on a terminal: one line, redrawn in place.

    progress = Progress(total_steps=n_steps, dt_s=0.001, label='trip1')
    for k in ...: progress.update(k)         # cheap: redraws at most every 0.2 s (5 Hz)
    progress.finish()

shows `trip1  steps 120,000/600,000 (20 %)  sim 120.0/600.0 s  4.9x real time  ETA 1:38` on
stderr with a carriage return, cut to the terminal's width so it never wraps. Quiet (writes
nothing) when the stream is not a TTY, so logs, pipes and CI output stay clean.

A batch (`dtwin validate`): `Progress(overall_steps=sum of the trips' steps)`, then
`progress.start('[2/6] trip2', total_steps=...)` per trip; the ETA then covers the whole batch.
`progress(stage, done, total)` is the `replay.pipeline.Progress` callback, so a Progress can be
passed wherever that is taken.
"""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Callable
from typing import TextIO

MIN_INTERVAL_S = 0.2  # at most 5 redraws a second
BATCH_STAGE = 'engine'  # the pipeline stage whose steps the batch ETA counts


def format_duration(seconds: float) -> str:
    """12 -> '0:12', 98 -> '1:38', 3725 -> '1:02:05'."""
    whole = max(0, int(round(seconds)))
    hours, rest = divmod(whole, 3600)
    minutes, secs = divmod(rest, 60)
    return f'{hours}:{minutes:02d}:{secs:02d}' if hours else f'{minutes}:{secs:02d}'


class Progress:
    """Steps, sim time, real-time factor and ETA on one refreshed stderr line (TTY only)."""

    def __init__(self, total_steps: int = 0, dt_s: float = 0.0, label: str = '', *,
                 overall_steps: int = 0, sim_s_per_unit: dict[str, float] | None = None,
                 stream: TextIO | None = None,
                 enabled: bool | None = None, min_interval_s: float = MIN_INTERVAL_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = _isatty(self.stream) if enabled is None else enabled
        self.min_interval_s = min_interval_s
        self.clock = clock
        self.dt_s = dt_s
        self.overall_steps = overall_steps  # 0: the ETA covers the current item only
        self.sim_s_per_unit = sim_s_per_unit or {}  # pipeline stage -> sim s per count
        self.stage = ''  # the pipeline stage within the item ('engine', 'outputs')
        self.finished_steps = 0  # steps of the items before the current one
        self._width = 0  # length of the line on screen
        self._open = False
        self.start(label, total_steps, dt_s)

    def start(self, label: str = '', total_steps: int = 0, dt_s: float | None = None) -> None:
        """A new item (a trip, a stage): its own step count and timer."""
        if self._open:
            self.finish()
        self.label = label
        self.stage = ''
        self.total_steps = total_steps
        self.dt_s = self.dt_s if dt_s is None else dt_s
        self.done_steps = 0
        self._start_s = self.clock()
        self._last_draw_s = -1e300

    def update(self, done_steps: int, total_steps: int | None = None) -> None:
        """`done_steps` of the current item are done; redraws when 0.2 s have passed."""
        self.done_steps = done_steps
        if total_steps is not None:
            self.total_steps = total_steps
        if not self.enabled:
            return
        now_s = self.clock()
        last = self.total_steps > 0 and done_steps >= self.total_steps
        if now_s - self._last_draw_s < self.min_interval_s and not last:
            return
        self._last_draw_s = now_s
        self._draw(self.line(now_s - self._start_s))

    def advance(self, steps: int = 1) -> None:
        self.update(self.done_steps + steps)

    def __call__(self, stage: str, done: int, total: int) -> None:
        """The (stage, done, total) callback of replay.pipeline: a new stage of the current item
        gets its own line, timer and ETA (`sim_s_per_unit[stage]` turns counts into sim s).
        The item's first stage keeps the item's timer (from `start`), so an engine that reports
        its first count late (after starting its graph) is not credited with that wait."""
        if stage != self.stage:
            dt_s = self.sim_s_per_unit.get(stage, self.dt_s)
            if self.stage == '' and self.done_steps == 0:  # the item's first stage
                self.total_steps, self.dt_s = total, dt_s
            else:
                self.start(self.label, total, dt_s)
            self.stage = stage
        self.update(done, total)

    def line(self, elapsed_s: float) -> str:
        done, total = self.done_steps, self.total_steps
        parts = [' '.join(p for p in (self.label, self.stage) if p)] if \
            self.label or self.stage else []
        parts.append(f'steps {done:,}/{total:,} ({100.0 * done / total:3.0f} %)' if total
                     else f'steps {done:,}')
        if self.dt_s > 0:
            sim_s = done * self.dt_s
            parts.append(f'sim {sim_s:,.1f}/{total * self.dt_s:,.1f} s' if total
                         else f'sim {sim_s:,.1f} s')
            if elapsed_s > 0 and done:
                parts.append(f'{sim_s / elapsed_s:,.1f}x real time')
        eta_s = self.eta_s(elapsed_s)
        if eta_s is not None:
            parts.append(f'ETA {format_duration(eta_s)}')
        return '  '.join(parts)

    def eta_s(self, elapsed_s: float) -> float | None:
        """Seconds left at the rate so far: of the batch with overall_steps (while simulation
        steps are counted), else of the item (e.g. its 'outputs' stage, which counts records)."""
        batch = bool(self.overall_steps) and self.stage in ('', BATCH_STAGE)
        done = self.finished_steps + self.done_steps if batch else self.done_steps
        total = self.overall_steps if batch else self.total_steps
        if not (done > 0 and total > done and elapsed_s > 0):
            return None
        return (total - done) * elapsed_s / self.done_steps if self.done_steps else None

    def message(self, text: str) -> None:
        """A line of its own (above the progress line); only on a terminal."""
        if self.enabled:
            self._clear()
            print(text, file=self.stream, flush=True)

    def finish(self) -> None:
        """End the current item: its last state stays on screen, the cursor on a new line."""
        if self.enabled and self.done_steps:
            self._draw(self.line(self.clock() - self._start_s))  # the last, unthrottled
        if self._open:
            print(file=self.stream, flush=True)
        self._open = False
        self._width = 0
        if self.stage in ('', BATCH_STAGE):  # only simulation steps count towards the batch
            self.finished_steps += self.done_steps
        self.done_steps = 0

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.finish()

    def _draw(self, text: str) -> None:
        columns = shutil.get_terminal_size((100, 24)).columns
        text = text[:max(10, columns - 1)]
        self.stream.write('\r' + text.ljust(self._width))
        self.stream.flush()
        self._width = len(text)
        self._open = True

    def _clear(self) -> None:
        if self._open:
            self.stream.write('\r' + ' ' * self._width + '\r')
            self.stream.flush()
            self._open = False
            self._width = 0


def _isatty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or closed
        return False

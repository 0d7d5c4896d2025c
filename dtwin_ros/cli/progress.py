"""Progress lines for long runs: steps, sim time, real-time factor and ETA on one refreshed line.

Only on a terminal (stderr is a TTY); silent otherwise, so logs and pipes stay clean.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

MIN_INTERVAL_S = 0.25


class ProgressPrinter:
    """Callable `(stage, done, total)`; `sim_s_per_unit[stage]` turns counts into sim seconds."""

    def __init__(self, sim_s_per_unit: dict[str, float], stream: TextIO | None = None,
                 enabled: bool | None = None) -> None:
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.sim_s_per_unit = sim_s_per_unit
        self._stage = ''
        self._start_s = 0.0
        self._last_s = 0.0
        self._open = False

    def message(self, text: str) -> None:
        """A status line (only on a terminal)."""
        if self.enabled:
            self.finish()
            print(text, file=self.stream, flush=True)

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        now_s = time.perf_counter()
        if stage != self._stage:
            self.finish()
            self._stage, self._start_s, self._last_s = stage, now_s, 0.0
        if done < total and now_s - self._last_s < MIN_INTERVAL_S:
            return
        self._last_s = now_s
        elapsed_s = now_s - self._start_s
        sim_s = done * self.sim_s_per_unit.get(stage, 0.0)
        rt = f'  {sim_s / elapsed_s:,.0f}x real time' if elapsed_s > 0 and sim_s > 0 else ''
        eta = f'  ETA {elapsed_s * (total - done) / done:,.0f} s' if 0 < done < total else ''
        pct = 100.0 * done / total if total else 100.0
        print(f'\r  {stage}: {done:,}/{total:,} ({pct:3.0f} %)  sim {sim_s:,.1f} s{rt}{eta}   ',
              end='', file=self.stream, flush=True)
        self._open = True

    def finish(self) -> None:
        if self._open:
            print(file=self.stream, flush=True)
            self._open = False

"""What a bridge answers for each twin step from frames that come at the bus's own rate (no rclpy).

Mode 'latest' (zero-order hold): a step takes the newest value of every field; a frame's values
stay until the next frame of the same message replaces them (BMS frames at 10-100 Hz into the
1 kHz graph: each value is held for 10-100 steps). Mode 'each': every step takes the next frame
of each message in arrival order, and waits (take() is None) until one is there: a recorded log
or a simulator paced by the graph, reproduced exactly in lockstep.
Either way a step waits until every message has delivered once. Thread-safe (the bus thread
puts, the ROS executor takes).
"""

from __future__ import annotations

import threading
from collections import deque

from dtwin_ros.errors import DtwinError

HOLD_MODES = ('latest', 'each')


class FrameHold:
    def __init__(self, frames: tuple[str, ...], mode: str = 'latest') -> None:
        if mode not in HOLD_MODES:
            raise DtwinError(f'lockstep_frames: expected one of {", ".join(HOLD_MODES)}, '
                             f'got {mode!r}')
        self.mode = mode
        self.frames = frames
        self.lock = threading.Lock()
        self.held: dict[str, float] = {}
        self.seen: set[str] = set()
        self.queues: dict[str, deque[dict[str, float]]] = {f: deque() for f in frames}
        self.held_steps = 0  # steps answered with no new frame since the previous step
        self._fresh = False

    def put(self, frame: str, values: dict[str, float]) -> None:
        with self.lock:
            if self.mode == 'each':
                self.queues[frame].append(values)
            else:
                self.held.update(values)
                self.seen.add(frame)
                self._fresh = True

    def queued(self, frame: str) -> int:
        return len(self.queues[frame])

    def take(self) -> dict[str, float] | None:
        """The fields for the next step, or None while some message has not delivered."""
        with self.lock:
            if self.mode == 'each':
                if not all(self.queues.values()):
                    return None
                for q in self.queues.values():
                    self.held.update(q.popleft())
                return dict(self.held)
            if len(self.seen) < len(self.frames):
                return None
            if not self._fresh:
                self.held_steps += 1
            self._fresh = False
            return dict(self.held)

"""Real-time mode: one ticker per process steps every twin node of that process on the wall clock.

Step k is released at t0 + k dt (t0 on the machine's steady clock, CLOCK_MONOTONIC, which every
process on the machine shares: a distributed run passes one t0 to all its children). The engine
spins its executor through `Ticker.spin`, which waits for the executor's events only until the
next release, then runs every released step, and within a step the nodes in dataflow order
(vehicle, controller, battery, motor: the order lockstep resolves), each with the latest inputs
(zero-order hold).

Why not an rclpy timer: its fires lie on its own grid (creation time + m dt), so with a random
offset to the release grid a step may wait almost a whole period and any jitter makes it an
overrun (measured: 1 % to 20 % of steps from run to run); and the EventsExecutor wakes a timer
thread that then wakes the spinning thread, two scheduler hops per step. Waiting in spin_once
until the release is one hop: ~0.15 ms after the release at the median, as a bare sleep loop.

Topics between nodes of the same process do not go through DDS: the ticker hands the producer's
message straight to the consumer's inbox (and to the recorder of a composed run), so in one
process every node sees the inputs of the step before, exactly as in lockstep; DDS carries them
to other processes and observers (nodes/twin/base.py Tap). Across processes feedback may be older
than one step; the controller and the motor then hold their commands in the rotor frame
(nodes/twin/controller.py, nodes/twin/motor.py).

Overrun: a step that starts more than one period after its release (t_start - (t0 + k dt) > dt),
i.e. when the next step is already due. Steps before every required input has arrived once are
skipped and not counted (the node has not started). `overruns` / `steps` is the overrun share.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

from rclpy.executors import Executor

from dtwin_ros.nodes.contract import PRODUCER, READERS

if TYPE_CHECKING:  # a composed run's recorder (nodes/harness/), handed in from above
    from dtwin_ros.nodes.harness.recorder import Recorder
    from dtwin_ros.nodes.twin.base import TwinNode

ORDER = ('vehicle', 'controller', 'battery', 'motor')  # within one step, as lockstep resolves it
START_POLL_NS = 20_000_000  # before the start: how often to look whether every node connected
READERS_OF_RECORDER = tuple(t for t, readers in READERS.items() if 'recorder' in readers)


class Ticker:
    """Steps `nodes` (all in this process, all realtime) at their releases while `spin` runs."""

    def __init__(self, nodes: list[TwinNode], recorder: Recorder | None = None) -> None:
        self.nodes = sorted(nodes, key=lambda n: ORDER.index(n.ROLE))
        if not self.nodes:
            raise ValueError('ticker: no nodes')
        options = self.nodes[0].options
        self.dt_ns = self.nodes[0].dt_ns
        self.n_steps = options.n_steps
        self.t0_ns = int(options.t0_ns)  # 0: when every node has connected
        self.next_step = 1
        self.steps = 0
        self.overruns = 0
        self.max_late_ns = 0
        self.started = False
        self.finished = False
        self._wire_local(recorder)

    def _wire_local(self, recorder: Recorder | None) -> None:
        """Hand in-process topics straight from producer to consumer (no DDS hop)."""
        by_role = {n.ROLE: n for n in self.nodes}
        for node in self.nodes:
            for inbox in node.inboxes:
                producer = by_role.get(PRODUCER.get(inbox.topic, ''))
                if producer is not None:
                    producer.hand_over(inbox.topic, inbox.put_local)
                    node.local_input(inbox)
        if recorder is not None:
            for topic in READERS_OF_RECORDER:
                producer = by_role.get(PRODUCER[topic])
                if producer is not None:
                    producer.hand_over(topic, recorder.local_callback(topic))

    def spin(self, executor: Executor, for_s: float) -> None:
        """Spin `executor` for `for_s` seconds of wall time, stepping the nodes when due."""
        end_ns = time.monotonic_ns() + int(for_s * 1e9)
        while True:
            now_ns = time.monotonic_ns()
            if not self.started and not self.finished:
                self._try_start(now_ns)
            if self.started and not self.finished:
                release_ns = self.t0_ns + self.next_step * self.dt_ns
                if now_ns >= release_ns:
                    self._run_due(now_ns)
                    continue
                wake_ns = min(release_ns, end_ns)
            else:
                wake_ns = min(now_ns + START_POLL_NS, end_ns)
            if now_ns >= end_ns:
                return
            executor.spin_once(timeout_sec=(wake_ns - now_ns) * 1e-9)

    def _try_start(self, now_ns: int) -> None:
        if not all(n.connected for n in self.nodes):
            return
        self.started = True
        if not self.t0_ns:
            self.t0_ns = now_ns
        self.next_step = max(1, (now_ns - self.t0_ns) // self.dt_ns + 1)
        for node in self.nodes:
            node.next_step = self.next_step

    def _run_due(self, now_ns: int) -> None:
        """Run every released step, late ones back to back."""
        due = (now_ns - self.t0_ns) // self.dt_ns
        n = self.n_steps
        if n:
            due = min(due, n)
        while self.next_step <= due:
            k = self.next_step
            late_ns = time.monotonic_ns() - self.t0_ns - k * self.dt_ns
            overrun = late_ns > self.dt_ns
            stepped = False
            for node in self.nodes:
                stepped |= node.realtime_step(k, overrun)
            if stepped:
                self.steps += 1
                self.overruns += overrun
                self.max_late_ns = max(self.max_late_ns, late_ns)
            self.next_step = k + 1
        if n and self.next_step > n:
            self.finished = True
            for node in self.nodes:
                node.finish_realtime()

    def counters(self) -> dict[str, Any]:
        return {'steps': self.steps, 'overruns': self.overruns,
                'max_late_ms': round(self.max_late_ns * 1e-6, 3)}


@contextmanager
def frozen_gc() -> Iterator[None]:
    """Real time: collect once, then keep everything alive so far out of later collections
    (gc.freeze). A full collection of the graph's heap (rclpy, numba, numpy) takes ~60 ms here,
    sixty missed steps; afterwards only the run's own garbage is scanned."""
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()

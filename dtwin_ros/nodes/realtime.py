"""Real-time mode: one wall-clock timer per process steps every twin node of that process.

Step k is released at t0 + k dt (t0 on the machine's steady clock, CLOCK_MONOTONIC, which every
process on the machine shares: a distributed run passes one t0 to all its children). Each timer
callback runs every released step, and within a step the nodes in dataflow order
(vehicle, controller, battery, motor: the order lockstep resolves), each with the latest inputs
(zero-order hold).

Topics between nodes of the same process do not go through DDS: the ticker hands the producer's
message straight to the consumer's inbox, so in one process every node sees the inputs of the
step before, exactly as in lockstep (DDS still carries them to the recorder and to other
processes). Across processes feedback may be older than one step; the controller and the motor
then hold their commands in the rotor frame (nodes/controller.py, nodes/motor.py).

Phase: an rclpy timer fires on its own grid (creation time + m dt), not on the release grid.
With a random offset between the two, a step released just after a timer fire waits almost a
whole period, and any jitter makes it an overrun (measured: 1 % to 20 % overruns from run to run).
So the ticker waits on a start-up timer until the first step is less than one period away,
spins the last stretch on the steady clock, and creates the step timer at that step's release:
from then on each timer fire is a release.

Overrun: a step that starts more than one period after its release (t_start - (t0 + k dt) > dt),
i.e. when the next step is already due. Steps before every required input has arrived once are
skipped and not counted (the node has not started). `overruns` / `steps` is the overrun share.
"""

from __future__ import annotations

import gc
import inspect
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.timer import Timer

from dtwin_ros.nodes.base import TwinNode
from dtwin_ros.nodes.contract import PRODUCER, READERS
from dtwin_ros.nodes.recorder import Recorder

ORDER = ('vehicle', 'controller', 'battery', 'motor')  # within one step, as lockstep resolves it
READERS_OF_RECORDER = tuple(t for t, readers in READERS.items() if 'recorder' in readers)


class Ticker:
    """Steps `nodes` (all in this process, all realtime) on one timer hosted by `host`."""

    def __init__(self, host: Node, nodes: list[TwinNode], recorder: Recorder | None = None
                 ) -> None:
        self.nodes = sorted(nodes, key=lambda n: ORDER.index(n.ROLE))
        if not self.nodes:
            raise ValueError('ticker: no nodes')
        options = self.nodes[0].options
        self.dt_ns = self.nodes[0].dt_ns
        self.spr = options.steps_per_rider
        self.n_steps = options.n_steps
        self.t0_ns = int(options.t0_ns)  # 0: when every node has connected
        self.next_step = 1
        self.steps = 0
        self.overruns = 0
        self.max_late_ns = 0
        self.started = False
        self._wire_local(recorder)
        self.host = host
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._start_timer = host.create_timer(self.dt_ns * 1e-9, quick(self._wait_for_start),
                                              clock=self.steady)
        self._timer: Timer | None = None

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
                    producer.hand_over(topic, recorder.local_input(topic))

    def _wait_for_start(self) -> None:
        """Start-up timer: start once every node has connected, then align the step timer."""
        now_ns = time.monotonic_ns()
        if not self.started:
            if not all(n.connected for n in self.nodes):
                return
            self.started = True
            if not self.t0_ns:
                self.t0_ns = now_ns
            self.next_step = max(1, (now_ns - self.t0_ns) // self.dt_ns + 1)
            for node in self.nodes:
                node.next_step = self.next_step
        release_ns = self.t0_ns + self.next_step * self.dt_ns
        if release_ns - now_ns > self.dt_ns:
            return  # a shared t0 still ahead: wait on this timer
        while time.monotonic_ns() < release_ns:
            pass  # at most one period, once per run
        self._start_timer.cancel()
        self._timer = self.host.create_timer(self.dt_ns * 1e-9, quick(self._tick),
                                             clock=self.steady)
        self._tick()

    def _tick(self) -> None:
        now_ns = time.monotonic_ns()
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
        if n and self.next_step > n and self._timer is not None:
            for node in self.nodes:
                node.finish_realtime()
            self._timer.cancel()

    def counters(self) -> dict[str, Any]:
        return {'steps': self.steps, 'overruns': self.overruns,
                'max_late_ms': round(self.max_late_ns * 1e-6, 3)}


def quick(method: Callable[[], None]) -> Callable[[], None]:
    """A timer callback whose signature is known up front: rclpy's EventsExecutor inspects the
    callback's signature at every call (for an optional TimerInfo argument), 8 us for a bound
    method, 1.4 us with __signature__ set: 1 % of the 1 kHz step budget saved."""
    def callback() -> None:
        method()
    callback.__signature__ = inspect.Signature()  # type: ignore[attr-defined]
    return callback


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

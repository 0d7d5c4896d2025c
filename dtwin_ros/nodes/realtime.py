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

Overrun: a step that starts more than one period after its release (t_start - (t0 + k dt) > dt),
i.e. when the next step is already due. Steps before every required input has arrived once are
skipped and not counted (the node has not started). `overruns` / `steps` is the overrun share.
"""

from __future__ import annotations

import time
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from dtwin_ros.nodes.base import TwinNode
from dtwin_ros.nodes.contract import PRODUCER

ORDER = ('vehicle', 'controller', 'battery', 'motor')  # within one step, as lockstep resolves it


class Ticker:
    """Steps `nodes` (all in this process, all realtime) on one timer hosted by `host`."""

    def __init__(self, host: Node, nodes: list[TwinNode]) -> None:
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
        self._wire_local()
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = host.create_timer(self.dt_ns * 1e-9, self._tick, clock=self.steady)

    def _wire_local(self) -> None:
        """Hand in-process topics straight from producer to consumer (no DDS hop)."""
        by_role = {n.ROLE: n for n in self.nodes}
        for node in self.nodes:
            for inbox in node.inboxes:
                producer = by_role.get(PRODUCER.get(inbox.topic, ''))
                if producer is not None:
                    producer.hand_over(inbox.topic, inbox)
                    node.local_input(inbox)

    def _tick(self) -> None:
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
            for node in self.nodes:
                node.finish_realtime()
            self._timer.cancel()

    def counters(self) -> dict[str, Any]:
        return {'steps': self.steps, 'overruns': self.overruns,
                'max_late_ms': round(self.max_late_ns * 1e-6, 3)}

"""The real-time ticker (nodes/twin/realtime.py) on stand-in nodes and executor: every step is run,
in order, never before its release; a stall is counted as overruns, and the steps it delayed are
caught up rather than skipped."""

from __future__ import annotations

import time
from dataclasses import dataclass

from dtwin_ros.nodes.twin.realtime import Ticker

DT_NS = 1_000_000
N_STEPS = 300


@dataclass
class Options:
    n_steps: int = N_STEPS
    t0_ns: int = 0


class FakeNode:
    """What the ticker uses of a TwinNode: ROLE, options, dt_ns, connected, inboxes, stepping."""

    def __init__(self, role: str) -> None:
        self.ROLE = role
        self.options = Options()
        self.dt_ns = DT_NS
        self.connected = True
        self.inboxes: list = []
        self.next_step = 1
        self.stepped: list[tuple[int, int, bool]] = []  # (k, time ns, overrun)
        self.finished = False

    def realtime_step(self, k: int, overrun: bool) -> bool:
        self.stepped.append((k, time.monotonic_ns(), overrun))
        return True

    def finish_realtime(self) -> None:
        self.finished = True


class SleepingExecutor:
    """spin_once sleeps its timeout, except once: a stall of stall_s at stall_at_s."""

    def __init__(self, stall_at_s: float | None = None, stall_s: float = 0.0) -> None:
        self.stall_at_ns = None if stall_at_s is None else time.monotonic_ns() + stall_at_s * 1e9
        self.stall_s = stall_s

    def spin_once(self, timeout_sec: float) -> None:
        if self.stall_at_ns is not None and time.monotonic_ns() >= self.stall_at_ns:
            self.stall_at_ns = None
            time.sleep(self.stall_s)  # another callback hogging the thread, or the machine
            return
        time.sleep(timeout_sec)


def run(executor: SleepingExecutor) -> tuple[Ticker, list[FakeNode]]:
    nodes = [FakeNode(role) for role in ('motor', 'vehicle', 'battery', 'controller')]
    ticker = Ticker(nodes)  # type: ignore[arg-type]
    deadline_s = time.monotonic() + 30.0
    while not ticker.finished:
        assert time.monotonic() < deadline_s, 'the ticker did not finish'
        ticker.spin(executor, 0.1)  # type: ignore[arg-type]
    return ticker, nodes


def test_every_step_runs_in_dataflow_order_and_never_before_its_release() -> None:
    ticker, nodes = run(SleepingExecutor())
    by_role = {n.ROLE: n for n in nodes}
    order = [n.ROLE for n in ticker.nodes]
    assert order == ['vehicle', 'controller', 'battery', 'motor']
    for node in nodes:
        assert [k for k, _, _ in node.stepped] == list(range(1, N_STEPS + 1))
        assert all(t_ns >= ticker.t0_ns + k * DT_NS for k, t_ns, _ in node.stepped)
        assert node.finished
    for k in range(N_STEPS):  # within a step: vehicle, controller, battery, motor
        times = [by_role[role].stepped[k][1] for role in order]
        assert times == sorted(times)
    assert ticker.counters()['steps'] == N_STEPS


def test_a_stall_is_counted_as_overruns_and_caught_up() -> None:
    ticker, nodes = run(SleepingExecutor(stall_at_s=0.1, stall_s=0.02))
    late = [k for k, _, overrun in nodes[0].stepped if overrun]
    assert [k for k, _, _ in nodes[0].stepped] == list(range(1, N_STEPS + 1))  # none skipped
    assert ticker.overruns == len(late) >= 18  # a 20 ms stall: at least 19 steps > 1 ms late
    assert ticker.counters()['max_late_ms'] >= 19.0

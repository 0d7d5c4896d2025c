"""Teardown order with external nodes: let them leave the graph before this process's nodes go.

A participant that leaves while this process is inside `rcl_node_fini` has deadlocked Fast DDS
(its discovery thread, handling the departure, and the node's teardown wait on each other). An
external node started with the run's parameter file exits right after its last step, which is
exactly when the engine would tear down. So once the run is complete, `wait_for_departures`
spins on until every external role that reported itself finished on /diagnostics has left the
graph (its node name and the publishers of its topics gone), at most DEPART_S. A role that has
not reported finished within REPORT_S keeps running (`n_steps` 0, a bench device or bridge) and
is not waited for: it leaves when its user stops it, after the engine is gone.
Returns the roles still in the graph when the wait ended.
"""

from __future__ import annotations

import time
from typing import Any

from dtwin_ros.nodes.contract import PRODUCER

REPORT_S = 3.0  # after the run: time for an exiting external node's "finished" report
DEPART_S = 15.0  # at most this long for a finished external node to leave
SETTLE_S = 0.3  # spinning on after the last departure (discovery callbacks)


def present(node: Any, role: str) -> bool:
    """Whether the role's node or any publisher of its topics is still in the graph."""
    if role in node.get_node_names():
        return True
    return any(node.count_publishers(topic) for topic, producer in PRODUCER.items()
               if producer == role)


def wait_for_departures(executor: Any, node: Any, listener: Any, external: tuple[str, ...],
                        spin_s: float = 0.1) -> list[str]:
    if not external:
        return []
    start = time.monotonic()
    while True:
        now = time.monotonic()
        finished = [r for r in external if listener.finished((r,))]
        staying = [r for r in finished if present(node, r)]
        unknown = [r for r in external if r not in finished and present(node, r)]
        if not staying and (not unknown or now - start > REPORT_S):
            break
        if now - start > DEPART_S:
            return staying
        executor.spin_once(timeout_sec=spin_s)
    end = time.monotonic() + SETTLE_S
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=spin_s)
    return [r for r in external if present(node, r)]

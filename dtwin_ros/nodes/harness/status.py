"""Status listener: collects every node's latched report on /diagnostics (counters, errors), so
an engine knows the counters of nodes in other processes and which node failed first."""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from dtwin_ros.nodes.contract import Topic

# Transient local like the nodes' publishers (each keeps its last report for late joiners).
STATUS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _byte(level: bytes | int) -> int:
    """DiagnosticStatus.level is a byte (b'\\x02' in rclpy)."""
    return level[0] if isinstance(level, bytes) else int(level)


class NodeStatus:
    __slots__ = ('name', 'level', 'message', 'values')

    def __init__(self, status: DiagnosticStatus) -> None:
        self.name = status.name
        self.level = _byte(status.level)
        self.message = status.message
        self.values = {kv.key: kv.value for kv in status.values}

    @property
    def failed(self) -> bool:
        return self.level == _byte(DiagnosticStatus.ERROR)

    @property
    def failed_at_unix_s(self) -> float:
        return float(self.values.get('failed_at_unix_s', math.inf))

    def counters(self) -> dict[str, int | float | str]:
        out: dict[str, int | float | str] = {}
        for key, value in self.values.items():
            if key in ('finished', 'failed_at_unix_s'):
                continue
            try:
                out[key] = int(value)
            except ValueError:
                try:
                    out[key] = float(value)
                except ValueError:
                    out[key] = value
        return out


class StatusListener(Node):
    def __init__(self, *, context: Context | None = None,
                 node_name: str = 'status_listener') -> None:
        super().__init__(node_name, context=context)
        self.latest: dict[str, NodeStatus] = {}
        self.create_subscription(DiagnosticArray, Topic.STATUS, self._on_status, STATUS_QOS)

    def _on_status(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.hardware_id == 'dtwin_ros':
                self.latest[status.name] = NodeStatus(status)

    def finished(self, names: tuple[str, ...]) -> bool:
        return all(n in self.latest and self.latest[n].values.get('finished') == 'True'
                   for n in names)

    def first_failure(self) -> NodeStatus | None:
        failed = [s for s in self.latest.values() if s.failed]
        return min(failed, key=lambda s: s.failed_at_unix_s) if failed else None

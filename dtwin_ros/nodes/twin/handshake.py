"""The lockstep start handshake: no message of step 0 or later goes out before every node of the
run has matched every peer it talks to, in both directions.

DDS matches a link twice: the writer discovers the reader (get_subscription_count) and the reader
discovers the writer (get_publisher_count), in either order. A sample sent when only the writer
knows the reader is dropped by the reader and comes back only with a later heartbeat repair
(seconds under load: a lost step 1 or 2 then looked like a dead producer). So each role waits
until all its own endpoints are matched (writers: the readers READERS requires; readers: a
publisher for every twin topic whose producer takes part), then announces itself on READY_TOPIC
(std_msgs/String = role, reliable, transient local: late joiners get it), and starts only when
every role of `RunOptions.peers` has announced. With no peers (real time, a node run alone) the
handshake is complete at once once the node's own endpoints are matched.
"""

from __future__ import annotations

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from dtwin_ros.nodes.contract import PRODUCER, required_readers

READY_TOPIC = '/twin/ready'
HANDSHAKE_PATIENCE = 2  # waiting for peers: this many startup timeouts without progress
READY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=16,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


def unmatched(node: Node, present: tuple[str, ...], realtime: bool) -> str | None:
    """The first of the node's stream endpoints not matched yet, as text; None when all are."""
    for pub in node.publishers:
        need = required_readers(pub.topic_name, present, realtime)
        have = pub.get_subscription_count()
        if have < need:
            return f'{pub.topic_name} has {have} of {need} subscribers'
    for sub in node.subscriptions:
        producer = PRODUCER.get(sub.topic_name)
        if producer in present and sub.get_publisher_count() < 1:
            return f'{sub.topic_name} has no publisher matched yet (published by {producer})'
    return None


class Handshake:
    """One role's part: call poll() until it returns True (then the role may start)."""

    def __init__(self, node: Node, role: str, present: tuple[str, ...], peers: tuple[str, ...],
                 realtime: bool = False) -> None:
        self.node = node
        self.role = role
        self.present = present
        self.peers = frozenset(peers)
        self.realtime = realtime
        self.heard: set[str] = set()
        self.announced = False
        self.waiting = 'not polled yet'
        if self.peers:
            self._pub = node.create_publisher(String, READY_TOPIC, READY_QOS)
            self._sub = node.create_subscription(String, READY_TOPIC, self._on_ready, READY_QOS)

    def _on_ready(self, msg: String) -> None:
        self.heard.add(msg.data)

    def poll(self) -> bool:
        if not self.announced:
            missing = unmatched(self.node, self.present, self.realtime)
            if missing is not None:
                self.waiting = missing
                return False
            self.announced = True
            if self.peers:
                self._pub.publish(String(data=self.role))
                self.heard.add(self.role)
        absent = sorted(self.peers - self.heard)
        if absent:
            self.waiting = 'waiting for ' + ', '.join(absent) + ' to be ready'
            return False
        self.waiting = ''
        return True

    def destroy(self) -> None:
        """Release the handshake's own endpoints (a node that outlives it)."""
        if self.peers:
            self.node.destroy_publisher(self._pub)
            self.node.destroy_subscription(self._sub)

    def progress(self) -> int:
        """Grows with every step towards completion (a startup watchdog resets on it)."""
        return matched_endpoints(self.node) + len(self.heard) + int(self.announced)


def matched_endpoints(node: Node) -> int:
    """How many endpoint matches the node has (grows while its peers start, however slowly)."""
    return sum(p.get_subscription_count() for p in node.publishers) \
        + sum(s.get_publisher_count() for s in node.subscriptions)


class StartClock:
    """The startup watchdog's clock: reset whenever the node's matches or handshake advance, so
    the startup timeout measures lack of progress, not a slow (loaded) start."""

    def __init__(self, node: Node, now_s: float) -> None:
        self.node = node
        self.since_s = now_s
        self._seen = -1

    def idle_s(self, now_s: float, handshake: Handshake | None = None) -> float:
        seen = matched_endpoints(self.node) if handshake is None else handshake.progress()
        if seen > self._seen:
            self._seen, self.since_s = seen, now_s
        return now_s - self.since_s


def start_gate(node: Node, outputs: list, handshake: Handshake | None, idle_s: float,
               wait_s: float) -> tuple[bool, str | None]:
    """Before step 0, every poll: (open, error). Open once each output has its readers
    (`outputs`: (publisher, readers needed)) and, with peers, the handshake is complete. The
    error names what is missing after `wait_s` without progress (twice as long for peers, so a
    peer that cannot match names the cause)."""
    short = [(pub.topic_name, pub.get_subscription_count(), need)
             for pub, need in outputs if pub.get_subscription_count() < need]
    if short:
        topic, have, need = short[0]
        return False, (f'{node.get_name()}: {topic} has {have} of {need} subscribers after '
                       f'{wait_s:g} s' if idle_s > wait_s else None)
    if handshake is not None and not handshake.poll():
        patience_s = HANDSHAKE_PATIENCE * wait_s
        return False, (f'{node.get_name()}: start handshake: {handshake.waiting} (no progress '
                       f'for {patience_s:g} s)' if idle_s > patience_s else None)
    return True, None

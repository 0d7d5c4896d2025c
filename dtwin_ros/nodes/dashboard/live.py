"""`dtwin replay --dashboard`'s live dashboard, served from a child process.

`start_dashboard(port, host)` starts a child process that runs the `LiveDashboard` (the
Foxglove SDK's server, decimation, JSON, scores, measured telemetry, GPS) and returns a
`LiveDashboardProcess` with the same methods, for the replay's engine to call. Each `update`
sends the child only the recorded columns it has not sent yet (a few kB every spin slice) over
a pipe and returns: whatever a client does (reads slowly, stalls, vanishes) costs the child, not
the replay. In the replay's process the server would share the GIL with the engine: its clock
thread and the encoding of every message slowed a composed replay by 10-20 % with a slow
client (benchmarks/bench_dashboard.py).

Flow control: the child acknowledges every batch; with MAX_UNACKED batches outstanding the next
columns wait in the recorder's array and go with a later batch, so the pipe never fills and a
send never blocks. A child that dies ends the dashboard (one warning line); the replay goes on.
"""

from __future__ import annotations

import multiprocessing
import signal
import sys
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.run import RunResult
from dtwin_ros.nodes.dashboard.feed import DEFAULT_RATE_HZ
from dtwin_ros.nodes.dashboard.server import (
    DEFAULT_HOST,
    DEFAULT_PORT,
    LiveDashboard,
    held_ready,
    trip_feeds,
)

MAX_UNACKED = 4  # batches in flight before update() holds columns back
START_TIMEOUT_S = 30.0  # the child imports numpy and the SDK, then binds the port
CHILD_POLL_S = 0.05


class LiveDashboardProcess:
    """The LiveDashboard's interface (new_run, update, poll, publish_result, wants, counters,
    stop, url, port) in front of a child process that runs it."""

    def __init__(self, port: int = DEFAULT_PORT, host: str = DEFAULT_HOST,
                 rate_hz: float = DEFAULT_RATE_HZ) -> None:
        spawn = multiprocessing.get_context('spawn')  # no fork of a process with DDS threads
        self._conn, child_conn = spawn.Pipe()
        self._process = spawn.Process(target=_serve, args=(child_conn, port, host, rate_hz),
                                      name='dtwin-dashboard', daemon=True)
        self._process.start()
        child_conn.close()
        self.host = host
        reply = self._reply(START_TIMEOUT_S)
        if reply[0] == 'error':
            self._process.join(timeout=5.0)
            raise DtwinError(reply[1])
        self.port = int(reply[1])
        self._sent = 0  # columns of this run sent to the child
        self._unacked = 0
        self._alive = True

    @property
    def url(self) -> str:
        return f'ws://{self.host}:{self.port}'

    def new_run(self, prepared: Any = None) -> None:
        self._sent = 0
        self._send(('new_run', *trip_feeds(prepared)))

    def update(self, channels: np.ndarray, complete_columns: int, held: bool = False) -> None:
        """Send columns [sent so far, complete_columns) unless MAX_UNACKED batches are out."""
        self._take_acks()
        complete_columns = min(complete_columns, channels.shape[1])
        if not held:  # only columns whose held inputs have arrived: a column goes once
            complete_columns = held_ready(channels, self._sent, complete_columns)
        if complete_columns <= self._sent or (self._unacked >= MAX_UNACKED and not held):
            return
        block = np.array(channels[:, self._sent:complete_columns])
        if self._send(('columns', self._sent, block, held)):
            self._unacked += 1
            self._sent = complete_columns

    def poll(self, partial: Any, *_: Any) -> None:
        result = partial()
        self.update(result.channels, result.channels.shape[1], held=True)

    def publish_result(self, result: RunResult) -> None:
        self.update(result.channels, result.channels.shape[1], held=True)

    def wants(self, topic: str) -> bool:
        return bool(self._call('wants', topic))

    def counters(self) -> dict[str, int]:
        return self._call('counters') or {}

    def stop(self) -> None:
        if self._alive:
            self._send(('stop',))
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join(timeout=5.0)
        self._conn.close()
        self._alive = False

    # ---- pipe -------------------------------------------------------------------------------

    def _send(self, message: tuple[Any, ...]) -> bool:
        if not self._alive:
            return False
        try:
            self._conn.send(message)
            return True
        except (BrokenPipeError, EOFError, OSError):
            self._died()
            return False

    def _reply(self, timeout_s: float) -> tuple[Any, ...]:
        """The child's next message that is not an ack."""
        while self._conn.poll(timeout_s):
            try:
                message = self._conn.recv()
            except (EOFError, OSError):
                break
            if message[0] == 'ack':
                self._unacked -= 1
                continue
            return message
        code = self._process.exitcode
        return ('error', f'dashboard: its process stopped (exit code {code}) before replying'
                if code is not None else 'dashboard: its process did not reply within '
                f'{timeout_s:g} s')

    def _take_acks(self) -> None:
        try:
            while self._alive and self._conn.poll(0):
                if self._conn.recv()[0] == 'ack':
                    self._unacked -= 1
        except (EOFError, OSError):
            self._died()

    def _call(self, name: str, *args: Any) -> Any:
        if not self._send(('call', name, *args)):
            return None
        reply = self._reply(10.0)
        return reply[1] if reply[0] == 'result' else None

    def _died(self) -> None:
        if self._alive:
            self._alive = False
            print(f'dtwin: warning: the dashboard process stopped (exit code '
                  f'{self._process.exitcode}); the run goes on without it', file=sys.stderr)


def start_dashboard(port: int = DEFAULT_PORT, host: str = DEFAULT_HOST,
                    rate_hz: float = DEFAULT_RATE_HZ) -> LiveDashboardProcess:
    """The live dashboard of `dtwin replay --dashboard`: serving on host:port once it returns;
    DtwinError naming the port if it is taken. Per run: .new_run(prepared), then .update /
    .poll as the run records, or .publish_result(result) after it."""
    return LiveDashboardProcess(port, host, rate_hz)


def _serve(conn: Connection, port: int, host: str, rate_hz: float) -> None:
    """The child: run a LiveDashboard on the columns the parent sends, until it says stop or
    goes away. Ctrl-C is the parent's to handle: it stops the child when it is done."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        live = LiveDashboard(port, host, rate_hz)
    except DtwinError as exc:
        conn.send(('error', str(exc)))
        return
    conn.send(('ready', live.port))
    channels = np.empty((0, 0))
    try:
        while True:
            if not conn.poll(CHILD_POLL_S):
                continue
            message = conn.recv()
            kind = message[0]
            if kind == 'stop':
                break
            if kind == 'new_run':
                live.start_run(*message[1:])
                channels = np.empty((0, 0))
            elif kind == 'columns':
                start, block, held = message[1:]
                channels = _grown(channels, start + block.shape[1], block.shape[0])
                channels[:, start:start + block.shape[1]] = block
                live.update(channels, start + block.shape[1], held=held)
                conn.send(('ack',))
            elif kind == 'call':
                conn.send(('result', getattr(live, message[1])(*message[2:])))
    except (EOFError, OSError):  # the parent went away
        pass
    finally:
        live.stop()


def _grown(channels: np.ndarray, columns: int, rows: int) -> np.ndarray:
    """`channels` with room for `columns` columns (doubling, new columns NaN)."""
    if channels.shape[1] >= columns and channels.shape[0] == rows:
        return channels
    grown = np.full((rows, max(columns, 2 * channels.shape[1], 1024)), np.nan)
    if channels.shape[0] == rows:
        grown[:, :channels.shape[1]] = channels
    return grown

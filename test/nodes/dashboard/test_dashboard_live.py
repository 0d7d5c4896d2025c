"""The replay's live dashboard in a child process (nodes/dashboard/live.py): it never holds the
replay up, whatever its process or its clients do."""

from __future__ import annotations

import os
import signal
import socket
import threading

import numpy as np
import pytest

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.run import CH, CHANNELS
from dtwin_ros.nodes.dashboard.live import MAX_UNACKED, start_dashboard

pytestmark = pytest.mark.slow  # dashboard child processes

JOIN_S = 20.0  # generous: a blocked update would never return at all


def columns(n: int) -> np.ndarray:
    out = np.zeros((len(CHANNELS), n))
    out[CH['time_s']] = np.arange(n) * 0.01
    return out


def returns_in_time(calls: threading.Thread) -> bool:
    calls.start()
    calls.join(JOIN_S)
    return not calls.is_alive()


def test_a_stopped_dashboard_process_never_blocks_update() -> None:
    dash = start_dashboard(0)
    try:
        dash.new_run()
        channels = columns(200_001)  # 2000 s at 100 Hz: 35 MB, far more than a pipe holds
        os.kill(dash._process.pid, signal.SIGSTOP)  # the child takes nothing from the pipe
        try:
            updates = threading.Thread(
                target=lambda: [dash.update(channels, n) for n in range(100, 200_001, 100)])
            assert returns_in_time(updates)
            assert dash._unacked == MAX_UNACKED  # the rest waits in the recorder's array
        finally:
            os.kill(dash._process.pid, signal.SIGCONT)
        dash.publish_result(type('Result', (), {'channels': channels})())  # the tail: all sent
        assert dash.counters()['kept'] > 0
        assert dash._sent == channels.shape[1]
    finally:
        dash.stop()


def test_a_dead_dashboard_process_is_reported_once_and_the_run_goes_on(
        capsys: pytest.CaptureFixture[str]) -> None:
    dash = start_dashboard(0)
    try:
        dash.new_run()
        os.kill(dash._process.pid, signal.SIGKILL)
        dash._process.join(JOIN_S)
        channels = columns(1000)
        for n in range(100, 1001, 100):
            dash.update(channels, n)  # no exception: the replay does not depend on it
        assert dash.counters() == {}
    finally:
        dash.stop()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'dashboard process stopped' in err[0] and '-9' in err[0]


def test_a_taken_port_is_a_one_line_error_from_the_child() -> None:
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(DtwinError, match=rf'^dashboard: port {port} on 127\.0\.0\.1 is '
                                             'already in use'):
            start_dashboard(port)

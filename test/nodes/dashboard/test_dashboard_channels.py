"""`dtwin replay --dashboard` (composed engine): a Foxglove client in its own process subscribes to
every advertised channel before the run starts; every channel delivers, and every JSON message
holds its channel's schema (numbers are numbers, never null)."""

from __future__ import annotations

import json
import selectors
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from dtwin_ros.cli.main import main
from dtwin_ros.nodes.dashboard import live as dashboard_live
from dtwin_ros.nodes.dashboard.feed import FEEDS, GPS_TOPIC

CLIENT = Path(__file__).with_name('foxglove_client.py')
TOPICS = sorted({f.topic for f in FEEDS} | {GPS_TOPIC})  # the 13 advertised channels
DURATION_S = 5.0
TIMEOUT_S = 60.0


def read_line(process: subprocess.Popen, timeout_s: float) -> str:
    with selectors.DefaultSelector() as sel:
        sel.register(process.stdout, selectors.EVENT_READ)
        assert sel.select(timeout_s), 'the client printed nothing in time'
    return process.stdout.readline()


@pytest.mark.slow
def test_every_advertised_channel_delivers_and_holds_its_schema(
        tmp_path: Path, trip_bag: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    clients: list[subprocess.Popen] = []
    real_start = dashboard_live.start_dashboard

    def start_with_client(port: int) -> Any:
        """The replay's dashboard, returned once the client has subscribed to every channel."""
        dash = real_start(port)
        client = subprocess.Popen([sys.executable, str(CLIENT), dash.url, '--expect',
                                   str(len(TOPICS)), '--max-wall-s', str(4 * TIMEOUT_S)],
                                  stdout=subprocess.PIPE, text=True)
        clients.append(client)
        assert read_line(client, TIMEOUT_S).split() == ['subscribed', str(len(TOPICS))]
        deadline_s = time.monotonic() + TIMEOUT_S
        while not all(dash.wants(topic) for topic in TOPICS):
            assert time.monotonic() < deadline_s, 'the subscriptions did not reach the server'
            time.sleep(0.01)
        return dash

    monkeypatch.setattr(dashboard_live, 'start_dashboard', start_with_client)
    try:
        assert main(['replay', str(trip_bag), '--engine', 'composed', '--out', str(tmp_path),
                     '--duration', str(DURATION_S), '--dashboard', '0']) == 0
        (client,) = clients
        report = json.loads(read_line(client, TIMEOUT_S))  # the server closed: the counts
        client.wait(timeout=TIMEOUT_S)
    finally:
        for client in clients:
            if client.poll() is None:
                client.kill()
                client.wait(timeout=TIMEOUT_S)
    counts = report['counts']
    assert report['channels'] == TOPICS
    assert report['violations'] == {}
    assert all(counts[topic] > 0 for topic in TOPICS), counts
    records = int(DURATION_S * 100) + 1  # 100 Hz records (record_every 10 at 1 kHz)
    # held inputs go out as the run records them (not only in a tail after the run)
    assert counts['/vehicle/load'] >= records // 2 and counts['/rider/input'] >= records // 2
    assert counts['/road/grade'] >= int(DURATION_S)  # one per rider period (1 Hz)
    assert counts['/telemetry/rider'] >= 10 * int(DURATION_S)  # the logged ~50 Hz rider input

"""Benchmark: does a live dashboard (and a slow or stalled Foxglove client) slow a replay down?

The composed engine runs the synthetic ride (1 kHz loop, in this process, recorded at 100 Hz as
`dtwin replay` does) in these conditions, each round in a rotated order. The speed of this
machine drifts by +-15 % over minutes, so the change against no dashboard is taken within each
round (paired) and its median printed, with the CPU time this process spent per sim second.
  - no dashboard;
  - live dashboard (`start_dashboard`: a child process fed the recorded columns, no DDS
    readers), through the engine's `live` hook every 0.1 s, as `dtwin replay --dashboard` does:
    no client / a slow client / a stalled client;
  - dashboard node in a child process (`spawn_dashboard`: best-effort readers on the graph's
    topics, only 50 Hz of the 1 kHz ones decoded): no client / a stalled client.
A slow client, in its own process as a Foxglove app is, subscribes to every channel and reads one
message per `--client-period` s; a stalled one subscribes and never reads. The goal: within
10 % of no dashboard.

Run: .venv/bin/python benchmarks/bench_dashboard.py [--seconds 20] [--rounds 7] [--skip-node]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.context import Context
from websockets.sync.client import connect

from dtwin_ros.engines.composed import NODE_CLASSES, run_graph_in_process
from dtwin_ros.engines.graph import prepare
from dtwin_ros.engines.request import RunRequest
from dtwin_ros.nodes.dashboard.node import spawn_dashboard, start_dashboard
from dtwin_ros.params import build_models, load_config, rates
from dtwin_ros.replay.pipeline import RECORD_EVERY
from dtwin_ros.rosenv import apply_ros_env_defaults
from dtwin_ros.synthetic.demo_ride import synthetic_ride

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
BASE = 'no dashboard'
MAX_QUEUE = 4  # the slow client's websockets queue: it stops reading the socket when full


class SlowClient:
    """A Foxglove client in its own process, as the app would be (a client thread in this
    process would compete with the replay for the GIL and measure itself): subscribes to every
    channel and reads one message per period_s (None: never reads). websockets queues at most
    MAX_QUEUE unread messages and then stops reading the socket, so the server meets TCP
    back-pressure as from a slow network or a busy app."""

    def __init__(self, url: str, period_s: float | None) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, __file__, '--client', url, '--client-period', str(period_s or 0)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        ready = self.proc.stdout.readline() if self.proc.stdout else ''
        if not ready.startswith('subscribed'):
            raise RuntimeError(f'slow client did not subscribe: {ready!r}')

    def close(self) -> int:
        """Stop the client; the number of messages it read."""
        out, _ = self.proc.communicate('stop\n', timeout=10)
        return int(out.split()[-1]) if out.split() else 0


def client_main(url: str, period_s: float) -> None:
    """The slow client process: subscribe, print 'subscribed', read until stdin says stop."""
    ws = connect(url, subprotocols=SUBPROTOCOLS, open_timeout=10, max_size=None,
                 max_queue=MAX_QUEUE, close_timeout=1.0).__enter__()
    json.loads(ws.recv(timeout=10))  # serverInfo
    channels: list[dict[str, Any]] = []
    while not channels:
        message = json.loads(ws.recv(timeout=10))
        channels = message.get('channels', []) if message['op'] == 'advertise' else []
    ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
        {'id': i, 'channelId': c['id']} for i, c in enumerate(channels)]}))
    print('subscribed', flush=True)
    stop = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.readline(), stop.set()), daemon=True).start()
    frames = 0
    while not stop.wait(period_s if period_s > 0 else 0.2):
        if period_s > 0:
            try:
                ws.recv(timeout=1.0)
                frames += 1
            except Exception:  # noqa: BLE001 - the server dropped us: a result, not an error
                break
    print(frames, flush=True)
    ws.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='sim seconds per run')
    parser.add_argument('--rounds', type=int, default=7)
    parser.add_argument('--client-period', type=float, default=0.1,
                        help='the slow client reads one frame per this many seconds')
    parser.add_argument('--skip-node', action='store_true',
                        help='leave out the node-process conditions')
    parser.add_argument('--client', metavar='URL', help=argparse.SUPPRESS)  # the client process
    args = parser.parse_args()
    if args.client:
        client_main(args.client, args.client_period)
        return
    apply_ros_env_defaults()
    domain_id = int(os.environ.get('ROS_DOMAIN_ID', '0')) or 42
    config = load_config()
    models = build_models(config)
    dt_s, spr = rates(config)
    drive = synthetic_ride(args.seconds)

    served: dict[str, int] = {}

    def replay(live: Callable[[Any, int], None] | None = None) -> tuple[float, float]:
        """(real-time factor, CPU seconds of this process per sim second)."""
        spec = prepare(RunRequest(models, drive, dt_s, spr, args.seconds, RECORD_EVERY))
        context = Context()
        rclpy.init(context=context, domain_id=domain_id)
        cpu_s = time.process_time()
        try:
            result = run_graph_in_process(spec, drive, tuple(NODE_CLASSES), context,
                                          'composed', live=live)
        finally:
            cpu_s = time.process_time() - cpu_s
            rclpy.shutdown(context=context)
        return result.realtime_factor, cpu_s / args.seconds

    def live(period_s: float | None, client: bool) -> tuple[float, float]:
        with_client = None
        dash = start_dashboard(0)
        try:
            dash.new_run()
            with_client = SlowClient(dash.url, period_s) if client else None
            figures = replay(dash.update)
            served['live'] = dash.counters()['kept']
            return figures
        finally:
            if with_client is not None:
                read = with_client.close()
                if period_s is not None:
                    served['read'] = read
            dash.stop()

    def node(client: bool) -> tuple[float, float]:
        with spawn_dashboard(0, domain_id=domain_id) as dash:
            reader = SlowClient(dash.url, None) if client else None
            time.sleep(1.0)
            figures = replay()
            if reader is not None:
                reader.close()
            return figures

    slow = f'live, slow client ({args.client_period:g} s/msg)'
    conditions: dict[str, Callable[[], tuple[float, float]]] = {
        BASE: replay,
        'live, no client': lambda: live(None, client=False),
        slow: lambda: live(args.client_period, client=True),
        'live, stalled client': lambda: live(None, client=True),
        'node process, no client': lambda: node(client=False),
        'node process, stalled client': lambda: node(client=True),
    }
    if args.skip_node:
        conditions = {k: v for k, v in conditions.items() if not k.startswith('node')}
    replay()  # warm-up: imports, numba cache, DDS
    rtf: dict[str, list[float]] = {name: [] for name in conditions}
    ratio: dict[str, list[float]] = {name: [] for name in conditions}
    cpu: dict[str, list[float]] = {name: [] for name in conditions}
    names = list(conditions)
    for round_index in range(args.rounds):
        order = names[round_index % len(names):] + names[:round_index % len(names)]
        figures = {name: conditions[name]() for name in order}  # rotated: no order bias
        for name, (factor, cpu_per_sim_s) in figures.items():
            rtf[name].append(factor)
            ratio[name].append(factor / figures[BASE][0])
            cpu[name].append(cpu_per_sim_s)
        print(f'round {round_index + 1}: '
              + ', '.join(f'{figures[name][0]:.2f}' for name in names)
              + f'  (live dashboard kept {served.get("live", 0)} messages, the slow client '
              f'read {served.get("read", 0)})', flush=True)
    print(f'\ncomposed engine, {args.seconds:g} s synthetic ride at 1 kHz, {args.rounds} rounds; '
          'speed change = median over rounds of (real-time factor / the same round\'s '
          f'{BASE!r}); CPU = this process, client excluded:')
    print(f'  {"condition":36s} {"x real time":>11s} {"change":>8s} {"min..max":>15s} '
          f'{"CPU s/sim s":>11s}')
    for name in names:
        change = [100.0 * (r - 1.0) for r in ratio[name]]
        print(f'  {name:36s} {statistics.median(rtf[name]):11.2f} '
              f'{statistics.median(change):+7.1f}% {min(change):+6.1f}..{max(change):+5.1f}% '
              f'{statistics.median(cpu[name]):11.3f}')

if __name__ == '__main__':
    main()

"""Benchmark: does a live dashboard (and a slow or stalled Foxglove client) slow a replay down?

The composed engine runs the synthetic ride (1 kHz loop, in this process) in these conditions,
interleaved over `--rounds` rounds (a machine shared with other work drifts); printed: the median
real-time factor of each and its change against no dashboard.
  - no dashboard;
  - live dashboard (`start_dashboard`: in this process, no DDS readers), fed the recorder's
    channels every 0.1 s by a steady timer on the recorder (the hook proposed for the engines,
    emulated here by a Recorder subclass): no client / a slow client / a stalled client;
  - dashboard node in a child process (`spawn_dashboard`: best-effort readers on the graph's
    topics, 50 Hz content filter on the 1 kHz ones): no client / a stalled client.
A slow client subscribes to every channel and reads one frame per `--client-period` s; a stalled
one subscribes and never reads. The goal: within 10 % of no dashboard.

Run: .venv/bin/python benchmarks/bench_dashboard.py [--seconds 30] [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import threading
import time
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from websockets.sync.client import connect

from dtwin_ros.engines import composed
from dtwin_ros.engines.composed import NODE_CLASSES, run_graph_in_process
from dtwin_ros.engines.graph import prepare
from dtwin_ros.nodes.dashboard import spawn_dashboard, start_dashboard
from dtwin_ros.params import build_models, load_config, rates
from dtwin_ros.rosenv import apply_ros_env_defaults
from dtwin_ros.trips.synthetic import synthetic_ride

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
LIVE_PERIOD_S = 0.1
STEADY = Clock(clock_type=ClockType.STEADY_TIME)


class TappedRecorder(composed.Recorder):
    """The proposed engine hook: a steady timer hands `live(channels, complete_columns)` the
    recorder's array every LIVE_PERIOD_S."""

    live: Callable[[Any, int], None] | None = None

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        live = TappedRecorder.live
        if live is not None:
            self.create_timer(LIVE_PERIOD_S, lambda: live(self.out, self.progress() // self.every
                                                          + 1), clock=STEADY)


composed.Recorder = TappedRecorder  # run_graph_in_process builds its recorder from this name


class SlowClient:
    """Subscribes to every channel; reads one frame per period_s (None: never reads)."""

    def __init__(self, url: str, period_s: float | None) -> None:
        self.ws = connect(url, subprotocols=SUBPROTOCOLS, open_timeout=10,
                          max_size=None).__enter__()
        json.loads(self.ws.recv(timeout=10))  # serverInfo
        channels: list[dict[str, Any]] = []
        while not channels:
            message = json.loads(self.ws.recv(timeout=10))
            channels = message.get('channels', []) if message['op'] == 'advertise' else []
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': i, 'channelId': c['id']} for i, c in enumerate(channels)]}))
        self.frames = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._read, args=(period_s,), daemon=True)
        self.thread.start()

    def _read(self, period_s: float | None) -> None:
        while not self.stop.wait(period_s if period_s is not None else 0.2):
            if period_s is None:
                continue
            try:
                self.ws.recv(timeout=1.0)
                self.frames += 1
            except Exception:  # noqa: BLE001 - the server dropped us: a result, not an error
                return

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=5.0)
        self.ws.__exit__(None, None, None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=30.0, help='sim seconds per run')
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--client-period', type=float, default=0.1,
                        help='the slow client reads one frame per this many seconds')
    parser.add_argument('--skip-node', action='store_true',
                        help='leave out the node-process conditions')
    args = parser.parse_args()
    apply_ros_env_defaults()
    domain_id = int(os.environ.get('ROS_DOMAIN_ID', '0')) or 42
    config = load_config()
    models = build_models(config)
    dt_s, spr = rates(config)
    drive = synthetic_ride(args.seconds)

    served: dict[str, int] = {}

    def replay() -> float:
        spec = prepare(models, drive, dt_s, spr, args.seconds, 10)
        context = Context()
        rclpy.init(context=context, domain_id=domain_id)
        try:
            result = run_graph_in_process(spec, drive, tuple(NODE_CLASSES), context,
                                          'composed')
        finally:
            rclpy.shutdown(context=context)
        return result.realtime_factor

    def live(period_s: float | None, client: bool) -> float:
        with_client = None
        dash = start_dashboard(0)
        try:
            dash.new_run()
            with_client = SlowClient(dash.url, period_s) if client else None
            TappedRecorder.live = dash.update
            rtf = replay()
            served['live'] = dash.counters()['kept']
            return rtf
        finally:
            TappedRecorder.live = None
            if with_client is not None:
                with_client.close()
            dash.stop()

    def node(client: bool) -> float:
        with spawn_dashboard(0, domain_id=domain_id) as dash:
            reader = SlowClient(dash.url, None) if client else None
            time.sleep(1.0)
            rtf = replay()
            if reader is not None:
                reader.close()
            return rtf

    slow = f'live, slow client ({args.client_period:g} s/frame)'
    conditions: dict[str, Callable[[], float]] = {
        'no dashboard': replay,
        'live, no client': lambda: live(None, client=False),
        slow: lambda: live(args.client_period, client=True),
        'live, stalled client': lambda: live(None, client=True),
        'node process, no client': lambda: node(client=False),
        'node process, stalled client': lambda: node(client=True),
    }
    if args.skip_node:
        conditions = {k: v for k, v in conditions.items() if not k.startswith('node')}
    replay()  # warm-up: imports, numba cache, DDS
    results: dict[str, list[float]] = {}
    for round_index in range(args.rounds):
        for name, run in conditions.items():
            results.setdefault(name, []).append(run())
        print(f'round {round_index + 1}: ' + ', '.join(f'{v[-1]:.2f}' for v in results.values())
              + f'  (live dashboard kept {served.get("live", 0)} messages)', flush=True)
    base = statistics.median(results['no dashboard'])
    print(f'\ncomposed engine, {args.seconds:g} s synthetic ride at 1 kHz, median of '
          f'{args.rounds} interleaved rounds (real-time factor):')
    for name, values in results.items():
        rtf = statistics.median(values)
        print(f'  {name:36s} {rtf:6.2f}x  ({100.0 * (rtf / base - 1.0):+5.1f} %)  '
              f'min {min(values):.2f} max {max(values):.2f}')


if __name__ == '__main__':
    main()

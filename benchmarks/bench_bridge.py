"""Benchmark: the CAN bridge (nodes/bridge) on python-can's virtual bus, in this process.

  - decode only: frames/s through the codec (hardware/can_codec.py), no ROS;
  - burst: N MCU_Status frames sent back to back; frames/s decoded and published as
    /telemetry/motor, counted by a subscriber (DDS on loopback);
  - latency frame -> topic: frames at --rate-hz, each carrying its index in MCU_MotorSpeed;
    the time from bus.send to the subscriber's callback, median and 99th percentile;
  - latency frame -> /battery/state (real time): BMS_Pack at 100 Hz, a stand-in controller
    publishing /controller/dc_bus at 1 kHz; the time from bus.send to the first /battery/state
    answer that carries the frame (adds the zero-order hold: up to one 1 ms step).

Run: .venv/bin/python benchmarks/bench_bridge.py [--frames 20000] [--seconds 5]
"""

from __future__ import annotations

import argparse
import statistics
import threading
import time
from pathlib import Path

import can
import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from sensor_msgs.msg import BatteryState, JointState

from dtwin_ros.hardware.can_codec import decode, encode
from dtwin_ros.hardware.can_map import load_map
from dtwin_ros.nodes.bridge.can_bridge import CanBridge
from dtwin_ros.nodes.bridge.topics import RPM_PER_RAD_S
from dtwin_ros.nodes.contract import (
    STREAM_QOS,
    Topic,
    dc_bus_bytes,
    parse_battery_state,
    parse_joint_state,
)
from dtwin_ros.rosenv import apply_ros_env_defaults

CAN = Path(__file__).resolve().parents[1] / 'config' / 'can'
DBC, READ, HIL = CAN / 'generic.dbc', CAN / 'generic_signals.yaml', CAN / 'generic_hil.yaml'


def pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def bench_decode(n: int) -> float:
    rule = next(f for f in load_map(READ, DBC).reads() if f.name == 'BMS_Pack')
    hil = next(f for f in load_map(HIL, DBC).writes() if f.name == 'BMS_Pack')
    data, _ = encode(hil, {'voltage_v': 72.0, 'current_a': 30.0, 'soc': 0.5})
    t0 = time.perf_counter()
    for _ in range(n):
        decode(rule, data)
    return n / (time.perf_counter() - t0)


def status_frame(index: int) -> can.Message:
    speed = index % 20000
    return can.Message(arbitration_id=0x200, is_extended_id=False,
                       data=speed.to_bytes(2, 'little', signed=True) + bytes(6))


class Rig:
    def __init__(self, channel: str, **params: object) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.bridge = CanBridge(context=self.context, overrides={
            'dbc': str(DBC), 'signals': str(READ), 'interface': 'virtual', 'channel': channel,
            'on_timeout': 'hold',  # only some frames are sent here
            **params})
        self.probe = Node('bench_probe', context=self.context)
        self.executor = EventsExecutor(context=self.context)
        for node in (self.bridge, self.probe):
            self.executor.add_node(node)
        self.bridge.trigger_configure()
        self.bridge.trigger_activate()
        self.sim = can.Bus(interface='virtual', channel=channel)

    def spin_until(self, done, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not done() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
        return done()

    def close(self) -> None:
        self.sim.shutdown()
        self.executor.shutdown()
        self.bridge.destroy_node()
        self.probe.destroy_node()
        rclpy.shutdown(context=self.context)


def bench_telemetry(n_frames: int, seconds: float, rate_hz: float) -> None:
    rig = Rig('bench_telemetry')
    got: list[tuple[float, float]] = []
    sub = rig.probe.create_subscription(
        JointState, '/telemetry/motor',
        lambda m: got.append((time.monotonic(), parse_joint_state(m)[1] * RPM_PER_RAD_S)),
        STREAM_QOS, raw=True)
    rig.spin_until(lambda: sub.get_publisher_count() > 0, 10.0)
    t0 = time.monotonic()
    for i in range(n_frames):
        rig.sim.send(status_frame(i))
    counts = rig.bridge.counts
    rig.spin_until(lambda: counts['frames'] >= n_frames, 120.0)
    elapsed = time.monotonic() - t0
    seen = [-1]

    def settled() -> bool:  # no new message for 0.5 s
        if len(got) == seen[0]:
            return True
        seen[0] = len(got)
        return False
    while not settled():
        rig.spin_until(lambda: False, 0.5)
    print(f'burst: {counts["frames"]}/{n_frames} frames decoded and published in '
          f'{elapsed:.2f} s = {counts["frames"] / elapsed:,.0f} frames/s (a subscriber '
          f'with the twin\'s keep-last-1000 QoS received {len(got)})')
    got.clear()
    sent: dict[int, float] = {}
    stop = threading.Event()

    def sender() -> None:
        period_s, i, next_s = 1.0 / rate_hz, 0, time.monotonic()
        while not stop.is_set():
            sent[i] = time.monotonic()
            rig.sim.send(status_frame(i))
            i += 1
            next_s += period_s
            stop.wait(max(0.0, next_s - time.monotonic()))

    thread = threading.Thread(target=sender)
    thread.start()
    rig.spin_until(lambda: False, seconds)
    stop.set()
    thread.join()
    rig.spin_until(lambda: False, 0.2)
    lat_ms = [(t - sent[round(v)]) * 1e3 for t, v in got if round(v) in sent]
    print(f'latency frame -> /telemetry/motor at {rate_hz:g} Hz ({len(lat_ms)} frames): median '
          f'{statistics.median(lat_ms):.3f} ms, p99 {pct(lat_ms, 0.99):.3f} ms, max '
          f'{max(lat_ms):.3f} ms')
    rig.close()


def bench_battery(seconds: float) -> None:
    rig = Rig('bench_battery', realtime=True, battery_readers=1)
    hil = next(f for f in load_map(HIL, DBC).writes() if f.name == 'BMS_Pack')
    answers: list[tuple[float, float]] = []
    rig.probe.create_subscription(
        BatteryState, Topic.BATTERY,
        lambda m: answers.append((time.monotonic(), parse_battery_state(m)[0])), STREAM_QOS,
        raw=True)
    dc_bus = rig.probe.create_publisher(BatteryState, Topic.DC_BUS, STREAM_QOS)
    step = [0]

    def controller() -> None:  # the twin's 1 kHz loop, as far as the bridge sees it
        step[0] += 1
        dc_bus.publish(dc_bus_bytes(step[0] * 1_000_000, 72.0, 10.0))

    rig.probe.create_timer(0.001, controller)
    sent: dict[int, float] = {}
    stop = threading.Event()

    def bms() -> None:
        i, next_s = 0, time.monotonic()
        while not stop.is_set():
            data, _ = encode(hil, {'voltage_v': 50.0 + 0.01 * (i % 3000), 'current_a': 10.0,
                                   'soc': 0.5})
            sent[i % 3000] = time.monotonic()
            rig.sim.send(can.Message(arbitration_id=0x100, data=data, is_extended_id=False))
            i += 1
            next_s += 0.01
            stop.wait(max(0.0, next_s - time.monotonic()))

    thread = threading.Thread(target=bms)
    thread.start()
    rig.spin_until(lambda: False, seconds)
    stop.set()
    thread.join()
    first: dict[int, float] = {}
    for t, v in answers:
        key = round((v - 50.0) / 0.01)
        if key in sent and key not in first and t >= sent[key]:
            first[key] = t
    lat_ms = [(first[k] - sent[k]) * 1e3 for k in first]
    steps = rig.bridge.counts['steps']
    print(f'real time, BMS 100 Hz into a 1 kHz loop (stand-in timer at {steps / seconds:.0f} '
          f'Hz): {steps} steps answered, '
          f'{rig.bridge.counts["held_steps"]} with a held frame; latency frame -> '
          f'/battery/state ({len(lat_ms)} frames): median {statistics.median(lat_ms):.3f} ms, '
          f'p99 {pct(lat_ms, 0.99):.3f} ms')
    rig.close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--frames', type=int, default=20000)
    p.add_argument('--seconds', type=float, default=5.0)
    p.add_argument('--rate-hz', type=float, default=200.0)
    args = p.parse_args()
    apply_ros_env_defaults()
    print(f'decode only: {bench_decode(args.frames):,.0f} frames/s')
    bench_telemetry(args.frames, args.seconds, args.rate_hz)
    bench_battery(args.seconds)


if __name__ == '__main__':
    main()

"""Drive source: publishes a ride's exogenous inputs (/rider/input, /road/grade,
/environment/wind, stamped t = j * steps_per_rider * dt) and /clock.

Lockstep: sample j goes out while j <= (last step the graph finished) // steps_per_rider + window,
so the graph never waits for it and memory stays flat; progress is read from /battery/state (the
last link of each step), which also paces /clock (every `clock_period_s` of sim time).
Lockstep with `options.peers`: nothing goes out before the start handshake
(nodes/twin/handshake.py).
Real time: sample j goes out when the wall clock reaches its time; /clock follows the wall clock.
The trip player publishes the same topics from a bag; this class only needs the four arrays.
"""

from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import BatteryState, Joy

from dtwin_ros.nodes.contract import (
    STREAM_QOS,
    Topic,
    fill_joy,
    fill_vector,
    new_joy,
    raw_stamp_ns,
    required_readers,
    set_stamp,
    step_ns,
)
from dtwin_ros.nodes.twin.base import POLL_S, RunOptions
from dtwin_ros.nodes.twin.handshake import Handshake, StartClock, start_gate


class DriveSource(Node):
    ROLE = 'source'

    def __init__(self, throttle: np.ndarray, brake: np.ndarray, grade_rad: np.ndarray,
                 headwind_mps: np.ndarray, options: RunOptions, *, window: int = 5,
                 clock_period_s: float = 0.01, context: Context | None = None,
                 node_name: str = 'drive_source') -> None:
        super().__init__(node_name, context=context)
        self.options = options
        self.dt_ns = step_ns(options.dt_s)
        self.spr = options.steps_per_rider
        self.inputs = [np.asarray(a, dtype=np.float64).tolist()
                       for a in (throttle, brake, grade_rad, headwind_mps)]
        n_available = len(self.inputs[0])
        n = options.n_steps
        self.n_samples = n_available if not n else min(n_available, (n - 1) // self.spr + 1)
        self.window = int(window)
        self.clock_every = max(1, int(clock_period_s / options.dt_s))
        self.next_sample = 0
        self.next_clock_step = 0
        self.error: str | None = None
        self.failed_at_s = 0.0
        self.connected = False
        self.finished = False
        self.handshake: Handshake | None = None
        pubs = []
        for topic, msg_type in ((Topic.RIDER, Joy), (Topic.GRADE, Vector3Stamped),
                                (Topic.WIND, Vector3Stamped)):
            pub = self.create_publisher(msg_type, topic, STREAM_QOS)
            pubs.append((pub, required_readers(topic, options.present)))
        self._outputs = pubs
        self.rider_pub, self.grade_pub, self.wind_pub = (p for p, _ in pubs)
        self.clock_pub = self.create_publisher(ClockMsg, Topic.CLOCK, STREAM_QOS)
        self.joy = new_joy()
        self.grade_msg = Vector3Stamped()
        self.wind_msg = Vector3Stamped()
        self.clock_msg = ClockMsg()
        self._start_clock = StartClock(self, time.monotonic())  # startup: lack of progress
        self._t0_ns = 0
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._poll_timer = self.create_timer(POLL_S, self._poll, clock=self.steady)
        if not options.realtime:  # real time is paced by the wall clock instead
            self.create_subscription(BatteryState, Topic.BATTERY, self._on_progress, STREAM_QOS,
                                     raw=True)

    def _poll(self) -> None:
        if self.connected or self.error:
            if self.options.realtime and self.connected and not self.finished:
                self._realtime_tick()
            return
        if self.options.peers and not self.options.realtime and self.handshake is None:
            # nodes/twin/handshake.py: nothing goes out before every role has matched every peer
            self.handshake = Handshake(self, self.ROLE, self.options.present, self.options.peers)
        idle_s = self._start_clock.idle_s(time.monotonic(), self.handshake)
        opened, error = start_gate(self, self._outputs, self.handshake, idle_s,
                                   self.options.startup_timeout_s)
        if error:
            self._fail(error)
        if not opened:
            return
        self.connected = True
        self._t0_ns = self.options.t0_ns or self.steady.now().nanoseconds
        if not self.options.realtime:
            self._publish_until(self.window)
            self._publish_clock(0)

    def _fail(self, message: str) -> None:
        self.failed_at_s = time.monotonic()
        self.error = message
        self.get_logger().error(message)

    def _on_progress(self, msg: bytes) -> None:
        k = raw_stamp_ns(msg) // self.dt_ns
        if self.connected:
            self._publish_until(k // self.spr + self.window)
        if k >= self.next_clock_step:
            self._publish_clock(k)
        if self.options.n_steps and k >= self.options.n_steps:
            self.finished = True

    def _realtime_tick(self) -> None:
        elapsed_ns = self.steady.now().nanoseconds - self._t0_ns
        if elapsed_ns < 0:
            return  # step 0 is still ahead (a shared t0)
        k = elapsed_ns // self.dt_ns
        self._publish_until(k // self.spr)
        self._publish_clock(k)
        if self.options.n_steps and k >= self.options.n_steps:
            self.finished = True

    def _publish_until(self, last_sample: int) -> None:
        last = min(last_sample, self.n_samples - 1)
        throttle, brake, grade, wind = self.inputs
        while self.next_sample <= last:
            j = self.next_sample
            t_ns = j * self.spr * self.dt_ns
            fill_joy(self.joy, throttle[j], brake[j])
            set_stamp(self.joy.header.stamp, t_ns)
            self.rider_pub.publish(self.joy)
            fill_vector(self.grade_msg, grade[j], 0.0, 0.0)
            set_stamp(self.grade_msg.header.stamp, t_ns)
            self.grade_pub.publish(self.grade_msg)
            fill_vector(self.wind_msg, wind[j], 0.0, 0.0)
            set_stamp(self.wind_msg.header.stamp, t_ns)
            self.wind_pub.publish(self.wind_msg)
            self.next_sample = j + 1

    def _publish_clock(self, k: int) -> None:
        set_stamp(self.clock_msg.clock, k * self.dt_ns)
        self.clock_pub.publish(self.clock_msg)
        self.next_clock_step = k + self.clock_every


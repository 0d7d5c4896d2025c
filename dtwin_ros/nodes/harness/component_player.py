"""Component player: stands in for a twin node's neighbours, playing recorded signals on their
topics in lockstep and collecting what the node under test predicts (paper Table 11).

Roles it plays:
- 'battery': /controller/dc_bus stamped k carries the measured pack current I[k] (paper sign in,
  ROS sign on the wire); it collects /battery/state (V_t, SoC) for k = 0..n.
- 'vehicle': at every rider step j, /motor/joint_state stamped j spr (theta, omega_m measured),
  /road/grade, /environment/wind and /rider/input (no throttle, no brake: the road load alone)
  stamped t_j; it collects /vehicle/load stamped j spr + 1.

Lockstep: inputs go out at most `window` node steps ahead of the last output received, so
memory stays flat; the node steps only when its inputs for the step are in (nodes/twin/base.py).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rclpy.context import Context
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import BatteryState, JointState, Joy

from dtwin_ros.nodes.contract import (
    STREAM_QOS,
    Topic,
    dc_bus_bytes,
    fill_joy,
    fill_vector,
    joint_state_bytes,
    new_joy,
    parse_battery_state,
    parse_battery_temperature_c,
    raw_stamp_ns,
    set_stamp,
    stamp_ns,
    step_ns,
)
from dtwin_ros.nodes.twin.base import POLL_S, RunOptions


class ComponentPlayer(Node):
    """Plays `inputs` (name -> one value per node step, already on the node's step grid)."""

    def __init__(self, role: str, inputs: dict[str, np.ndarray], options: RunOptions, *,
                 window: int = 50, context: Context | None = None) -> None:
        super().__init__('component_player', context=context)
        self.role = role
        self.options = options
        self.dt_ns = step_ns(options.dt_s)
        self.spr = options.steps_per_rider
        self.inputs = {k: np.asarray(v, dtype=np.float64).tolist() for k, v in inputs.items()}
        self.window = int(window)
        self.n_inputs = len(next(iter(self.inputs.values())))
        self.next_input = 0  # index into the input series
        self.outputs: dict[int, tuple[float, ...]] = {}
        self.done = Future()
        self.error: str | None = None
        self.connected = False
        self._since_s = time.monotonic()
        self._grade = Vector3Stamped()
        self._wind = Vector3Stamped()
        self._rider = new_joy()
        fill_joy(self._rider, 0.0, 0.0)
        sub = self.create_subscription
        if role == 'battery':
            self._pubs = [self.create_publisher(BatteryState, Topic.DC_BUS, STREAM_QOS)]
            self._publish: Callable[[int], None] = self._publish_battery_input
            sub(BatteryState, Topic.BATTERY, self._on_battery, STREAM_QOS, raw=True)
        elif role == 'vehicle':
            self._pubs = [self.create_publisher(JointState, Topic.JOINT, STREAM_QOS),
                          self.create_publisher(Vector3Stamped, Topic.GRADE, STREAM_QOS),
                          self.create_publisher(Vector3Stamped, Topic.WIND, STREAM_QOS),
                          self.create_publisher(Joy, Topic.RIDER, STREAM_QOS)]
            self._publish = self._publish_vehicle_input
            sub(WrenchStamped, Topic.LOAD, self._on_load, STREAM_QOS)
        else:
            raise ValueError(f'component player: no role {role!r}')
        self._timer = self.create_timer(POLL_S, self._poll)

    # ---- barrier and pacing -----------------------------------------------------------------

    def _poll(self) -> None:
        if self.connected or self.done.done():
            return
        if any(p.get_subscription_count() < 1 for p in self._pubs):
            if time.monotonic() - self._since_s > self.options.startup_timeout_s:
                self.error = f'component_player: {self.role} node never subscribed'
                self.done.set_result(False)
            return
        self.connected = True
        self._publish_until(self.window)

    def _publish_until(self, last: int) -> None:
        last = min(last, self.n_inputs - 1)
        while self.next_input <= last:
            self._publish(self.next_input)
            self.next_input += 1

    def _got(self, index: int, values: tuple[float, ...]) -> None:
        self.outputs[index] = values
        if self.connected:
            self._publish_until(index + self.window)
        if len(self.outputs) == self.expected and not self.done.done():
            self.done.set_result(True)

    @property
    def expected(self) -> int:
        return self.n_inputs + 1 if self.role == 'battery' else self.n_inputs

    # ---- battery ------------------------------------------------------------------------------

    def _publish_battery_input(self, i: int) -> None:
        k = i + 1  # I[k] for k = 1..n
        self._pubs[0].publish(dc_bus_bytes(k * self.dt_ns, 0.0, self.inputs['current_a'][i]))

    def _on_battery(self, msg: bytes) -> None:
        k = raw_stamp_ns(msg) // self.dt_ns
        self._got(k, (*parse_battery_state(msg), parse_battery_temperature_c(msg)))

    # ---- vehicle ------------------------------------------------------------------------------

    def _publish_vehicle_input(self, j: int) -> None:
        t_ns = j * self.spr * self.dt_ns
        joint, grade, wind, rider = self._pubs
        joint.publish(joint_state_bytes(t_ns, self.inputs['motor_position_rad'][j],
                                        self.inputs['motor_speed_rad_s'][j], 0.0))
        for pub, msg, key in ((grade, self._grade, 'grade_rad'),
                              (wind, self._wind, 'headwind_mps')):
            fill_vector(msg, self.inputs[key][j], 0.0, 0.0)
            set_stamp(msg.header.stamp, t_ns)
            pub.publish(msg)
        set_stamp(self._rider.header.stamp, t_ns)
        rider.publish(self._rider)

    def _on_load(self, msg: WrenchStamped) -> None:
        k = stamp_ns(msg.header.stamp) // self.dt_ns
        self._got((k - 1) // self.spr, (msg.wrench.torque.z, msg.wrench.force.x, float(k)))

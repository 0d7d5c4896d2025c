"""Vehicle node: road loads at the motor shaft (dtwin_ros.models.vehicle), at the rider rate.

Rider step k ((k-1) % steps_per_rider == 0) needs /motor/joint_state stamped k-1 and /road/grade,
/environment/wind stamped t_{k-1}; it publishes stamped k: /vehicle/load (torque.z = tau_l at the
motor shaft N m, force.x = F_l at the wheel N) and /vehicle/odom (twist.linear.x = v_bike m/s,
pose.position.x = distance r_wheel / N_sprocket * theta_m, m).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from dtwin_ros.models.vehicle import VehicleInputs, VehicleParams, distance_m
from dtwin_ros.models.vehicle import initial_state as model_initial_state
from dtwin_ros.models.vehicle import step as model_step
from dtwin_ros.nodes.contract import Topic, fill_load, fill_odom, new_odom, parse_joint_state
from dtwin_ros.nodes.twin.base import RunOptions, TwinNode
from dtwin_ros.params import TwinConfig, vehicle_params


class VehicleNode(TwinNode):
    ROLE = 'vehicle'
    RIDER_ONLY = True
    STEPS_FROM_INITIAL_STATE = 1

    def __init__(self, values: dict[str, Any] | None, options: RunOptions | None,
                 **kwargs: Any) -> None:
        super().__init__(values, options, **kwargs)
        spr = self.options.steps_per_rider
        self.joint = self.add_input(Topic.JOINT, JointState, keep_every=spr)
        self.grade = self.add_input(Topic.GRADE, Vector3Stamped, required=False, raw=False)
        self.wind = self.add_input(Topic.WIND, Vector3Stamped, required=False, raw=False)
        self.load_pub = self.add_output(Topic.LOAD, WrenchStamped)
        self.odom_pub = self.add_output(Topic.ODOM, Odometry)
        self.load_msg = WrenchStamped()
        self.odom_msg = new_odom()
        self.state = model_initial_state(self.model)

    def build_model(self, values: dict[str, Any]) -> VehicleParams:
        return vehicle_params(TwinConfig(Path('/'), {'vehicle': values}))

    def missing(self, k: int) -> str | None:
        j = k - 1
        for inbox in (self.joint, self.grade, self.wind):
            if j not in inbox.msgs:
                return inbox.topic
        return None

    def step(self, k: int) -> None:
        j = k - 1
        theta, omega, _ = parse_joint_state(self.take(self.joint, j))
        held = self.state  # real time: the road as last sampled, until a new sample arrives
        every = not self.options.realtime  # lockstep: the samples stamped k - 1
        grade = self.take(self.grade, j).vector.x if every or self.grade.fresh else held.grade_rad
        wind = self.take(self.wind, j).vector.x if every or self.wind.fresh else held.headwind_mps
        p = self.model
        self.state, out = model_step(p, held, VehicleInputs(omega, grade, wind),
                                     self.spr * self.dt_s)
        fill_load(self.load_msg, out.load_torque_nm, out.load_force_n)
        self.load_pub.publish(self.stamp(self.load_msg, k))
        fill_odom(self.odom_msg, out.speed_mps, distance_m(p, theta))
        self.odom_pub.publish(self.stamp(self.odom_msg, k))


def main(argv: list[str] | None = None) -> int:
    from dtwin_ros.nodes.run import run_node
    return run_node(VehicleNode, argv)


if __name__ == '__main__':
    sys.exit(main())

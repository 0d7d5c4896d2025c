"""Controller node: torque reference (Algorithm 1, rider rate), FOC current loops and battery
limiting (dtwin_ros.models.controller) between the pack, the rider and the motor.

Step k needs /battery/state, /motor/joint_state and /motor/phase_currents stamped k-1 and, at rider
steps ((k-1) % steps_per_rider == 0), /rider/input stamped t_{k-1}. It publishes stamped k:
/controller/phase_voltages, /controller/dc_bus (I_bus[k], ROS sign, and the bus voltage used),
/controller/torque (x = tau_ref, y = tau_cmd N m) and /controller/power (x = P_dc, y = P_ac,
z = P_copper W, the controller's estimates).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from geometry_msgs.msg import Vector3Stamped
from sensor_msgs.msg import BatteryState, JointState, Joy

from dtwin_ros.models.controller import (
    INITIAL_STATE,
    ControllerParams,
    controller_step,
    torque_reference,
)
from dtwin_ros.nodes.base import RunOptions, TwinNode
from dtwin_ros.nodes.contract import (
    Topic,
    dc_bus_bytes,
    parse_battery_state,
    parse_joint_state,
    parse_joy,
    parse_vector,
    vector_bytes,
)
from dtwin_ros.params import TwinConfig, controller_params


class ControllerNode(TwinNode):
    ROLE = 'controller'

    def __init__(self, values: dict[str, Any] | None, options: RunOptions, **kwargs: Any) -> None:
        super().__init__(values, options, **kwargs)
        self.state = INITIAL_STATE
        self.torque_ref_nm = 0.0
        self.battery = self.add_input(Topic.BATTERY, BatteryState)
        self.joint = self.add_input(Topic.JOINT, JointState)
        self.currents = self.add_input(Topic.PHASE_CURRENTS, Vector3Stamped)
        self.rider = self.add_input(Topic.RIDER, Joy, required=False, raw=False)
        self.voltage_pub = self.add_output(Topic.PHASE_VOLTAGES, Vector3Stamped)
        self.dc_bus_pub = self.add_output(Topic.DC_BUS, BatteryState)
        self.torque_pub = self.add_output(Topic.TORQUE, Vector3Stamped)
        self.power_pub = self.add_output(Topic.POWER, Vector3Stamped)

    def build_model(self, values: dict[str, Any]) -> ControllerParams:
        return controller_params(TwinConfig(Path('/'), {'controller': values}))

    def missing(self, k: int) -> str | None:
        j = k - 1
        if j not in self.battery.msgs:
            return Topic.BATTERY
        if j not in self.joint.msgs:
            return Topic.JOINT
        if j not in self.currents.msgs:
            return Topic.PHASE_CURRENTS
        if j % self.spr == 0 and j not in self.rider.msgs:
            return Topic.RIDER
        return None

    def step(self, k: int) -> None:
        j = k - 1
        v_bus, i_bus, soc = parse_battery_state(self.take(self.battery, j))
        theta, omega, _ = parse_joint_state(self.take(self.joint, j))
        i_a, i_b, i_c = parse_vector(self.take(self.currents, j))
        p = self.model
        if self.options.realtime:
            if self.rider.fresh:
                throttle, brake = parse_joy(self.rider.take_latest())
                self.torque_ref_nm = torque_reference(p, throttle, brake, omega, soc)
        elif j % self.spr == 0:
            throttle, brake = parse_joy(self.take(self.rider, j))
            self.torque_ref_nm = torque_reference(p, throttle, brake, omega, soc)
        self.state, co = controller_step(p, self.state, self.torque_ref_nm, v_bus, i_bus, soc,
                                         i_a, i_b, i_c, theta, omega, self.dt_s)
        t_ns = k * self.dt_ns
        self.voltage_pub.publish(vector_bytes(t_ns, co.v_a_v, co.v_b_v, co.v_c_v))
        self.dc_bus_pub.publish(dc_bus_bytes(t_ns, v_bus, co.bus_current_a))
        self.torque_pub.publish(vector_bytes(t_ns, self.torque_ref_nm, co.torque_cmd_nm, 0.0))
        copper_w = 1.5 * p.r_s_ohm * (co.i_d_a * co.i_d_a + co.i_q_a * co.i_q_a)  # eq. 39
        self.power_pub.publish(vector_bytes(t_ns, co.dc_power_w, co.ac_power_w, copper_w))


def main(argv: list[str] | None = None) -> int:
    from dtwin_ros.nodes.runner import node_main
    return node_main(ControllerNode, argv)


if __name__ == '__main__':
    sys.exit(main())

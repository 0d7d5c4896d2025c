"""Controller node: torque reference (Algorithm 1, rider rate), FOC current loops and battery
limiting (dtwin_ros.models.controller) between the pack, the rider and the motor.

Step k needs /battery/state, /motor/joint_state and /motor/phase_currents stamped k-1 and, at rider
steps ((k-1) % steps_per_rider == 0), /rider/input stamped t_{k-1}. It publishes stamped k:
/controller/phase_voltages, /controller/dc_bus (I_bus[k], ROS sign, and the bus voltage used),
/controller/torque (x = tau_ref, y = tau_cmd N m), /controller/power (x = P_dc, y = P_ac,
z = P_copper W, the controller's estimates) and /controller/thermal (x = winding, y = inverter
temperature deg C, z = the thermal derating factor 0-1; also stamped 0 at the start). The pack
temperature for derating comes in /battery/state's temperature field.

Real time: the battery state is the latest (zero-order hold). The motor feedback is the newest
step s for which both /motor/joint_state and /motor/phase_currents have arrived (an angle and
currents of different steps would give a wrong dq transform). In one process s = k - 1 always
(nodes/twin/realtime.py). Across processes s may be older: the model is told its age k - 1 - s and
whether it is new since the last step, and extrapolates the angle / holds its integrators
(models/controller.py `step`).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from geometry_msgs.msg import Vector3Stamped
from sensor_msgs.msg import BatteryState, JointState, Joy

from dtwin_ros.models.controller import ControllerParams, reference
from dtwin_ros.models.controller import initial_state as model_initial_state
from dtwin_ros.models.node_kernels import controller_step
from dtwin_ros.nodes.contract import (
    Topic,
    dc_bus_bytes,
    parse_battery_state,
    parse_battery_temperature_c,
    parse_joint_state,
    parse_joy,
    parse_vector,
    vector_bytes,
)
from dtwin_ros.nodes.twin.base import RunOptions, TwinNode
from dtwin_ros.params import TwinConfig, controller_params


class ControllerNode(TwinNode):
    ROLE = 'controller'
    STEPS_FROM_INITIAL_STATE = 1

    def __init__(self, values: dict[str, Any] | None, options: RunOptions | None,
                 **kwargs: Any) -> None:
        super().__init__(values, options, **kwargs)
        self.state = model_initial_state(self.model)
        self.battery = self.add_input(Topic.BATTERY, BatteryState)
        self.joint = self.add_input(Topic.JOINT, JointState)
        self.currents = self.add_input(Topic.PHASE_CURRENTS, Vector3Stamped)
        self.rider = self.add_input(Topic.RIDER, Joy, required=False, raw=False)
        self.voltage_pub = self.add_output(Topic.PHASE_VOLTAGES, Vector3Stamped, raw=True)
        self.dc_bus_pub = self.add_output(Topic.DC_BUS, BatteryState, raw=True)
        self.torque_pub = self.add_output(Topic.TORQUE, Vector3Stamped, raw=True)
        self.power_pub = self.add_output(Topic.POWER, Vector3Stamped, raw=True)
        self.thermal_pub = self.add_output(Topic.THERMAL, Vector3Stamped, raw=True)
        self.feedback_step = -1  # real time: step of the motor feedback used last
        self.stale_feedback = 0  # real time: steps whose feedback was older than k - 1
        self.held_integrators = 0  # real time: steps without new feedback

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

    def ready_realtime(self) -> bool:
        return self.feedback_step >= 0 or bool(self.joint.msgs.keys() & self.currents.msgs.keys())

    def _realtime_feedback(self, k: int) -> tuple[float, float, float, float, float, int, bool]:
        """(theta, omega, i_a, i_b, i_c) of the newest consistent feedback, how many steps it is
        older than k - 1, and whether it is new since the last step."""
        joint, currents = self.joint.msgs, self.currents.msgs
        common = joint.keys() & currents.keys()
        s = max(common) if common else self.feedback_step
        for box in (joint, currents):
            for old in [step for step in box if step < s]:
                del box[old]
        theta, omega, _ = parse_joint_state(joint[s])
        age = k - 1 - s
        if age > 0:
            self.stale_feedback += 1
        fresh = s > self.feedback_step
        if not fresh:
            self.held_integrators += 1
        self.feedback_step = s
        return (theta, omega, *parse_vector(currents[s]), age, fresh)

    def step(self, k: int) -> None:
        j = k - 1
        battery_msg = self.take(self.battery, j)
        v_bus, i_bus, soc = parse_battery_state(battery_msg)
        if self.options.realtime:
            theta, omega, i_a, i_b, i_c, age, fresh = self._realtime_feedback(k)
            rider = self.rider.take_latest() if self.rider.fresh else None
        else:
            theta, omega, _ = parse_joint_state(self.take(self.joint, j))
            i_a, i_b, i_c = parse_vector(self.take(self.currents, j))
            age, fresh = 0, True
            rider = self.take(self.rider, j) if j % self.spr == 0 else None
        p = self.model
        if rider is not None:  # Algorithm 1 at the rider rate
            self.state = reference(p, self.state, *parse_joy(rider), omega, soc)
        self.state, co = controller_step(self.model_args, tuple(self.state), (  # ControllerInputs
            v_bus, i_bus, soc, i_a, i_b, i_c, theta, omega, age, fresh,
            parse_battery_temperature_c(battery_msg)), self.dt_s)
        t_ns = k * self.dt_ns
        self.voltage_pub.publish(vector_bytes(t_ns, co.v_a_v, co.v_b_v, co.v_c_v))
        self.dc_bus_pub.publish(dc_bus_bytes(t_ns, v_bus, co.bus_current_a))
        self.torque_pub.publish(vector_bytes(t_ns, self.state.torque_ref_nm, co.torque_cmd_nm,
                                             0.0))
        self.power_pub.publish(vector_bytes(t_ns, co.dc_power_w, co.ac_power_w, co.copper_loss_w))
        self._publish_thermal(t_ns, co.derate)

    def publish_initial(self) -> None:
        self._publish_thermal(0, 1.0)

    def _publish_thermal(self, t_ns: int, derate: float) -> None:
        s = self.state
        self.thermal_pub.publish(vector_bytes(t_ns, s.winding_temperature_c,
                                              s.inverter_temperature_c, derate))

    def counters(self) -> dict[str, int]:
        counts = super().counters()
        if self.options.realtime:
            counts['stale_feedback'] = self.stale_feedback
            counts['held_integrators'] = self.held_integrators
        return counts


def main(argv: list[str] | None = None) -> int:
    from dtwin_ros.nodes.run import run_node
    return run_node(ControllerNode, argv)


if __name__ == '__main__':
    sys.exit(main())

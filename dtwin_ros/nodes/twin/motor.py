"""Motor node: IPMSM dq model with the drivetrain (dtwin_ros.models.motor) between the
controller's phase voltages and the vehicle's load.

Step k needs /controller/phase_voltages stamped k and, at rider steps, /vehicle/load stamped k
(tau_l, held until the next rider step). It publishes stamped k: /motor/joint_state (position
theta_m rad unwrapped, velocity omega_m rad/s, effort tau_e N m), /motor/phase_currents
(i_a, i_b, i_c A) and /motor/dq_currents (x = i_d, y = i_q A). Step 0 is published at start.

Real time: the phase voltages are the latest command (zero-order hold). A command stamped j < k
(late, from another process) was computed for the rotor angle theta[j - 1]; the model holds it in
the rotor frame (models/motor.py), since holding abc voltages while the rotor turns (up to 2 rad
electrical per step) would apply a wrong voltage vector.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from sensor_msgs.msg import JointState

from dtwin_ros.models.motor import MotorOutput, MotorParams, output, with_load
from dtwin_ros.models.motor import initial_state as model_initial_state
from dtwin_ros.models.node_kernels import motor_step
from dtwin_ros.nodes.contract import (
    Topic,
    joint_state_bytes,
    parse_load,
    parse_vector,
    raw_stamp_ns,
    vector_bytes,
)
from dtwin_ros.nodes.twin.base import RunOptions, TwinNode
from dtwin_ros.params import TwinConfig, motor_params


class MotorNode(TwinNode):
    ROLE = 'motor'

    def __init__(self, values: dict[str, Any] | None, options: RunOptions | None, *,
                 initial_speed_rad_s: float | None = None, **kwargs: Any) -> None:
        super().__init__(values, options, **kwargs)
        initial_speed_rad_s = self.run_extras.get('initial_speed_rad_s', initial_speed_rad_s)
        if initial_speed_rad_s is None:
            initial_speed_rad_s = self.values['initial_speed_rpm'] * math.pi / 30.0
        self.state = model_initial_state(self.model, initial_speed_rad_s)
        self.voltages = self.add_input(Topic.PHASE_VOLTAGES, Vector3Stamped)
        self.load = self.add_input(Topic.LOAD, WrenchStamped, required=False, raw=False)
        self.joint_pub = self.add_output(Topic.JOINT, JointState, raw=True)
        self.currents_pub = self.add_output(Topic.PHASE_CURRENTS, Vector3Stamped, raw=True)
        self.dq_pub = self.add_output(Topic.DQ, Vector3Stamped, raw=True)
        self.theta_at: dict[int, float] = {0: 0.0}  # real time: recent rotor angles by step
        self.held_commands = 0  # real time: steps that used an older command

    def build_model(self, values: dict[str, Any]) -> MotorParams:
        return motor_params(TwinConfig(Path('/'), {'motor': values}))

    def publish_initial(self) -> None:
        self._publish(0, output(self.model, self.state))

    def missing(self, k: int) -> str | None:
        if k not in self.voltages.msgs:
            return Topic.PHASE_VOLTAGES
        if (k - 1) % self.spr == 0 and k not in self.load.msgs:
            return Topic.LOAD
        return None

    def step(self, k: int) -> None:
        msg = self.take(self.voltages, k)
        theta_now = self.state.theta_m_rad
        command_theta = theta_now  # lockstep: computed for theta[k - 1]
        if self.options.realtime:
            j = raw_stamp_ns(msg) // self.dt_ns
            theta_then = self.theta_at.get(j - 1)
            if j < k and theta_then is not None:  # late: computed for theta[j - 1]
                self.held_commands += 1
                command_theta = theta_then
            self.theta_at[k - 1] = theta_now
            self.theta_at.pop(k - 64, None)
            if self.load.fresh:
                self.state = with_load(self.state, *parse_load(self.load.take_latest()))
        elif (k - 1) % self.spr == 0:
            self.state = with_load(self.state, *parse_load(self.take(self.load, k)))
        v_a, v_b, v_c = parse_vector(msg)  # MotorInputs, as a plain tuple
        self.state, out = motor_step(self.model_args, tuple(self.state),
                                     (v_a, v_b, v_c, command_theta), self.dt_s)
        self._publish(k, out)

    def _publish(self, k: int, out: MotorOutput) -> None:
        t_ns = k * self.dt_ns
        s = self.state
        self.joint_pub.publish(joint_state_bytes(t_ns, s.theta_m_rad, s.omega_m_rad_s,
                                                 out.torque_e_nm))
        self.currents_pub.publish(vector_bytes(t_ns, out.i_a_a, out.i_b_a, out.i_c_a))
        self.dq_pub.publish(vector_bytes(t_ns, s.i_d_a, s.i_q_a, 0.0))

    def counters(self) -> dict[str, int]:
        counts = super().counters()
        if self.options.realtime:
            counts['held_commands'] = self.held_commands
        return counts


def main(argv: list[str] | None = None) -> int:
    from dtwin_ros.nodes.run import run_node
    return run_node(MotorNode, argv)


if __name__ == '__main__':
    sys.exit(main())

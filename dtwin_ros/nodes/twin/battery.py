"""Battery node: Thevenin pack (dtwin_ros.models.battery) between the controller's DC-bus draw and
the pack state it reports.

Step k: /controller/dc_bus stamped k (I_bus[k]) -> step -> /battery/state stamped k.
Step 0 (published at start): V_t of the rested pack at the initial SoC and V_p, current 0.
The pack temperature of the thermal model travels in BatteryState.temperature (deg C). The node
steps it in still air: airflow (battery.heat_transfer_w_per_k_per_mps > 0) needs the bike speed,
which only the fused engine hands the battery, so the node refuses it.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from sensor_msgs.msg import BatteryState

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.battery import BatteryParams, terminal_voltage_at
from dtwin_ros.models.battery import initial_state as model_initial_state
from dtwin_ros.models.node_kernels import battery_step
from dtwin_ros.nodes.contract import Topic, battery_state_bytes, parse_dc_bus
from dtwin_ros.nodes.twin.base import RunOptions, TwinNode
from dtwin_ros.params import TwinConfig, battery_params


class BatteryNode(TwinNode):
    ROLE = 'battery'

    def __init__(self, values: dict[str, Any] | None, options: RunOptions | None, *,
                 initial_v_p_v: float = 0.0, **kwargs: Any) -> None:
        super().__init__(values, options, **kwargs)
        initial_v_p_v = self.run_extras.get('initial_v_p_v', initial_v_p_v)
        self.state = model_initial_state(self.model, self.values['initial_soc'], initial_v_p_v)
        self.dc_bus = self.add_input(Topic.DC_BUS, BatteryState)
        self.state_pub = self.add_output(Topic.BATTERY, BatteryState, raw=True)

    def build_model(self, values: dict[str, Any]) -> BatteryParams:
        params = battery_params(TwinConfig(Path('/'), {'battery': values}))
        if params.heat_capacity_j_per_k > 0.0 and params.heat_transfer_w_per_k_per_mps > 0.0:
            raise DtwinError('battery.heat_transfer_w_per_k_per_mps > 0 (airflow with speed) '
                             'runs on the fused engine only; set it to 0 for the node graph')
        return params

    def publish_initial(self) -> None:
        s = self.state
        self._publish(0, terminal_voltage_at(self.model, s.soc, s.v_p_v, s.temperature_c, 0.0),
                      0.0)

    def missing(self, k: int) -> str | None:
        return None if k in self.dc_bus.msgs else Topic.DC_BUS

    def step(self, k: int) -> None:
        current_a = parse_dc_bus(self.take(self.dc_bus, k))
        self.state, v_t = battery_step(self.model_args, tuple(self.state), current_a, self.dt_s)
        self._publish(k, v_t, current_a)

    def _publish(self, k: int, v_t: float, current_a: float) -> None:
        self.state_pub.publish(battery_state_bytes(k * self.dt_ns, v_t, current_a, self.state.soc,
                                                   self.model.capacity_ah,
                                                   self.state.temperature_c))


def main(argv: list[str] | None = None) -> int:
    from dtwin_ros.nodes.run import run_node
    return run_node(BatteryNode, argv)


if __name__ == '__main__':
    sys.exit(main())

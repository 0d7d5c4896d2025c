"""The closed HIL loop: a bench motor controller's DC current (MCU_Status frames on a virtual bus)
drives the twin's battery (its own executable, real time); the twin's pack goes back to the
controller as BMS_Pack frames (config/can/generic_hil.yaml)."""

from __future__ import annotations

import subprocess
import sys

import can
import pytest

from dtwin_ros.hardware.can_map import load_dbc
from dtwin_ros.models.battery import initial_state, step, terminal_voltage
from dtwin_ros.params import battery_params, load_config

from .can_peers import DBC, HIL_MAP
from .test_can_bridge import bridge, channel

pytestmark = pytest.mark.slow  # real-time loop through the bridge

DRAW_A = 40.0  # the bench controller's DC current, paper sign (+ = drawn from the pack)
RUN_STEPS = 3000  # the twin's battery: 3 s at 1 kHz


def test_a_bench_controllers_dc_current_drives_the_twins_battery(ros_context, spinner) -> None:
    db = load_dbc(DBC)
    bp = battery_params(load_config())
    soc_drop_pct = 100.0 * DRAW_A * RUN_STEPS * 0.001 / 3600.0 / bp.capacity_ah  # eq. 30
    chan = channel()
    node = spinner.add(bridge(ros_context, chan, signals=str(HIL_MAP), realtime=True,
                              on_timeout='hold'))
    controller = can.Bus(interface='virtual', channel=chan)  # the bench controller's side
    status = db.encode_message('MCU_Status', {'MCU_MotorSpeed': 1000, 'MCU_MotorTorque': 20.0,
                                              'MCU_DcCurrent': DRAW_A, 'MCU_DcVoltage': 70.0})
    task = controller.send_periodic(can.Message(arbitration_id=0x200, data=status,
                                                is_extended_id=False), 0.01)
    battery = subprocess.Popen(
        [sys.executable, '-m', 'dtwin_ros.nodes.twin.battery', '--ros-args',
         '-p', 'realtime:=true', '-p', f'n_steps:={RUN_STEPS}', '-p', 'present:=battery',
         '-p', 'initial_soc:=0.8'], stderr=subprocess.PIPE, text=True)
    packs: list[dict[str, float]] = []

    def battery_done() -> bool:
        while (msg := controller.recv(timeout=0.0)) is not None:
            if msg.arbitration_id == 0x100:
                packs.append(db.decode_message(0x100, msg.data))
        return battery.poll() is not None

    try:
        node.trigger_configure()
        node.trigger_activate()
        assert spinner.until(battery_done, 90.0), 'the battery process did not finish'
        # the bridge may lag the 1 kHz battery on a loaded machine: its frames catch up after
        spinner.until(lambda: battery_done() and any(
            p['BMS_SoC'] <= 80.0 - 0.5 * soc_drop_pct for p in packs), 20.0)
    finally:
        task.stop()
        if battery.poll() is None:
            battery.kill()
        _, err = battery.communicate(timeout=10.0)
        controller.shutdown()
    assert battery.returncode == 0, err
    loaded = [p for p in packs if abs(p['BMS_PackCurrent'] - DRAW_A) < 0.05]
    assert len(loaded) > 50, f'{len(loaded)} of {len(packs)} BMS_Pack frames carry the draw'
    # the pack the controller sees is the twin's Thevenin model under the bench's current:
    # V_t between its values after 0.1 s and after the whole run, SoC down by I t / C (eq. 30)
    state, dt_s = initial_state(bp, 0.8), 0.001
    v_t = []
    for _ in range(RUN_STEPS):
        state, v = step(bp, state, DRAW_A, dt_s)
        v_t.append(v)
    last = min(loaded, key=lambda p: p['BMS_SoC'])  # the latest state the controller saw
    assert min(v_t) - 0.011 <= last['BMS_PackVoltage'] <= v_t[100] + 0.011
    assert last['BMS_PackVoltage'] < terminal_voltage(bp, 0.8, 0.0, 0.0) - 1.0  # under load
    assert 0.0 < 80.0 - last['BMS_SoC'] <= soc_drop_pct + 0.011

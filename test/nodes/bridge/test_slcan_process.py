"""The bridge as its own process on an SLCAN adapter (here a pseudo-terminal pair with a peer
speaking the adapter's side), exactly as with a USB-CAN adapter on /dev/ttyACM0: the twin with
--external battery in this process gives the composed run's outputs."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.engines.composed import run_composed
from dtwin_ros.params import load_config, rates

from .can_peers import DBC, READ_MAP, SlcanPeer, bms_frames
from .conftest import RIDE_S, launch_ride

pytestmark = pytest.mark.slow  # bridge and twin processes over a serial line


def test_bridge_process_on_slcan_drives_the_twin_like_its_battery(recorded_run,
                                                                 tmp_path) -> None:
    ref = recorded_run
    frames = bms_frames(ref['battery_voltage_v'], ref['battery_current_a'], ref['soc'])
    n_steps = RIDE_S * 1000
    peer = SlcanPeer()
    bridge = subprocess.Popen(
        [sys.executable, '-m', 'dtwin_ros.cli.main', 'bridge', 'can', '--dbc', str(DBC),
         '--signals', str(READ_MAP), '--interface', 'slcan', '--channel', peer.path,
         '--bitrate', '500000', '--lockstep-frames', 'each', '--n-steps', str(n_steps),
         '--watchdog-factor', '1000',  # 10 s: a loaded machine's gaps are not a dead BMS
         '--ros-args', '-p', 'start_grace_s:=300.0'],  # MCU frames: not sent here
        stderr=(tmp_path / 'bridge.err').open('w'))
    errors: list[BaseException] = []

    def bms() -> None:
        try:
            peer.send(frames, timeout_s=60.0)
        except BaseException as exc:  # reported by the test below
            errors.append(exc)

    writer = threading.Thread(target=bms, daemon=True)
    try:
        assert peer.opened.wait(timeout=60.0), (bridge.poll(), peer.commands)
        writer.start()
        config = load_config()
        dt_s, spr = rates(config)
        try:
            result = run_composed(config, launch_ride(), dt_s, spr, external=('battery',))
        except Exception as exc:
            raise AssertionError(f'{exc}; bridge: {(tmp_path / "bridge.err").read_text()}') from exc
        # 0: steps 0..n answered
        assert bridge.wait(timeout=30) == 0, (tmp_path / 'bridge.err').read_text()
    finally:
        if bridge.poll() is None:
            bridge.kill()
            bridge.wait(timeout=5)
        writer.join(timeout=5)
        peer.close()
    assert not errors, errors
    assert peer.commands[:4] == ['C', 'S6', '', 'O']  # closed, 500 kbit/s, no FD rate, open
    assert result.steps == n_steps
    assert np.max(np.abs(result['battery_voltage_v'] - ref['battery_voltage_v'])) <= 0.005 + 1e-4
    assert np.max(np.abs(result['battery_current_a'] - ref['battery_current_a'])) <= 0.05 + 1e-4
    speed, ref_speed = result['motor_speed_rad_s'], ref['motor_speed_rad_s']
    assert np.max(np.abs(speed - ref_speed)) <= 1e-3 * np.max(np.abs(ref_speed))


def test_dtwin_replay_external_battery_runs_on_a_bms_through_the_bridge(tmp_path) -> None:
    """The documented pair of commands: `dtwin bridge can ...` (a process, SLCAN) and
    `dtwin replay BAG --engine composed --external battery`; the BMS reports a steady 71.5 V
    (sent once: held for every step), so the report's battery is the BMS's."""
    import json

    from dtwin_ros.cli.main import main

    bag = Path(__file__).resolve().parents[3] / 'bags' / 'trip1_flat_high_speed.mcap'
    peer = SlcanPeer()
    bridge = subprocess.Popen(
        [sys.executable, '-m', 'dtwin_ros.cli.main', 'bridge', 'can', '--dbc', str(DBC),
         '--signals', str(READ_MAP), '--interface', 'slcan', '--channel', peer.path,
         '--on-timeout', 'hold', '--ros-args', '-p', 'start_grace_s:=300.0'],
        stderr=(tmp_path / 'bridge.err').open('w'))
    try:
        assert peer.opened.wait(timeout=60.0), (bridge.poll(), peer.commands)
        peer.send(bms_frames(np.array([71.5]), np.array([0.0]), np.array([0.8])))
        out = tmp_path / 'out'
        code = main(['replay', str(bag), '--engine', 'composed', '--external', 'battery',
                     '--duration', '2', '--out', str(out)])
        assert code == 0, (tmp_path / 'bridge.err').read_text()
    finally:
        bridge.terminate()  # Ctrl-C-like stop of a bridge meant to run until stopped
        bridge.wait(timeout=10)
        peer.close()
    assert bridge.returncode == 0, (tmp_path / 'bridge.err').read_text()
    report = json.loads((out / 'report.json').read_text())
    assert report['complete'] is True
    assert 'holding the last value' in (tmp_path / 'bridge.err').read_text()


def test_a_garbled_serial_line_is_a_bad_frame_not_a_dead_bus(ros_context, spinner) -> None:
    from dtwin_ros.nodes.bridge.can_bridge import CanBridge

    peer = SlcanPeer()
    node = spinner.add(CanBridge(context=ros_context, overrides={
        'dbc': str(DBC), 'signals': str(READ_MAP), 'interface': 'slcan', 'channel': peer.path,
        'start_grace_s': 300.0, 'on_timeout': 'hold'}))
    try:
        node.trigger_configure()
        node.trigger_activate()
        assert peer.opened.wait(timeout=10.0)
        os.write(peer.master, b't1008ZZ00000000000000\r')  # noise on the serial line
        peer.send([(0x200, bytes(8))])  # then a good MCU_Status frame
        assert spinner.until(lambda: node.counts['frames'] == 1, 10.0)
        assert spinner.until(lambda: bool(node.warnings), 5.0)
    finally:
        node.trigger_deactivate()
        node.trigger_cleanup()
        peer.close()
    assert node.counts['bad_frames'] == 1 and node.error is None
    assert any(w.startswith('unreadable frame from the adapter (') for w in node.warnings)

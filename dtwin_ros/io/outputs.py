"""outputs.mcap: the twin's predicted signals as ROS 2 messages (opens in Foxglove, rosbags, mcap).

Written with mcap_ros2's Writer: one schema per type, each the full ROS 2 message definition with
its dependencies appended ("====" separator, "MSG: pkg/Type" lines, as rosbag2 stores them; the
text comes from rosbags' type store, constants included). Stamps (header and log time) are sim
time in integer ns from the start of the replay (plus `stamp_offset_ns`).

Topics (types in sensor_msgs / geometry_msgs / nav_msgs):
- /battery/state, BatteryState: voltage V_t, current (ROS sign: < 0 discharging),
  percentage = SoC, charge and capacity in A h;
- /motor/joint_state, JointState: name ['motor'], position theta_m rad, velocity omega_m rad/s,
  effort tau_e N m;
- /motor/dq_currents, Vector3Stamped: x = i_d, y = i_q, A;
- /vehicle/odom, Odometry: pose.position.x = distance m, twist.linear.x = bike speed m/s, once
  every `odom_period_s` (the vehicle rate).

Interruption: messages go out in compressed chunks of `chunk_size` bytes as they fill, and
`close()` (also on any exception, KeyboardInterrupt included, through the context manager)
writes the last chunk and the summary/footer, so an interrupted replay leaves a complete, indexed
file. A hard kill loses at most the open chunk; the chunks before it stay readable in order, and
`iter_outputs` reads such a file (no footer, a cut last record) up to where it ends.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer

from dtwin_ros.io.bag import TYPESTORE
from dtwin_ros.models.run import RunResult
from dtwin_ros.params import TwinConfig, load_config

TOPIC_TYPES = {
    '/battery/state': 'sensor_msgs/msg/BatteryState',
    '/motor/joint_state': 'sensor_msgs/msg/JointState',
    '/motor/dq_currents': 'geometry_msgs/msg/Vector3Stamped',
    '/vehicle/odom': 'nav_msgs/msg/Odometry',
}
PROGRESS_EVERY_RECORDS = 2000
_ZEROS36 = [0.0] * 36
_IDENTITY = {'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}


def message_definition(msgtype: str) -> str:
    """Full ROS 2 definition of `msgtype` with its dependencies, as mcap_ros2 expects."""
    text, _ = TYPESTORE.generate_msgdef(msgtype, ros_version=2)
    return text


def _header(ns: int, frame_id: str) -> dict[str, Any]:
    return {'stamp': {'sec': ns // 1_000_000_000, 'nanosec': ns % 1_000_000_000},
            'frame_id': frame_id}


class OutputsWriter:
    """Context manager writing predicted signals to an MCAP file; always finishes the file."""

    def __init__(self, path: str | Path, config: TwinConfig | None = None,
                 stamp_offset_ns: int = 0, odom_period_s: float = 1.0,
                 chunk_size: int = 256 * 1024) -> None:
        config = config or load_config()
        vehicle = config.node('vehicle')
        self.path = Path(path)
        self.capacity_ah = float(config.node('battery')['capacity_ah'])
        self.motor_rad_per_m = vehicle['sprocket_ratio'] / vehicle['wheel_radius_m']
        self.stamp_offset_ns = int(stamp_offset_ns)
        self.odom_period_s = float(odom_period_s)
        self.messages = 0
        self.last_time_s = -math.inf
        self._next_odom_s = 0.0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] | None = open(self.path, 'wb')  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._file, chunk_size=chunk_size)
        self._schemas = {topic: self._writer.register_msgdef(msgtype, message_definition(msgtype))
                         for topic, msgtype in TOPIC_TYPES.items()}

    def __enter__(self) -> OutputsWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Write the last chunk and the footer, close the file (idempotent)."""
        if self._file is None:
            return
        try:
            self._writer.finish()
        finally:
            self._file.close()
            self._file = None

    def _write(self, topic: str, ns: int, message: dict[str, Any]) -> None:
        self._writer.write_message(topic, self._schemas[topic], message, log_time=ns,
                                   publish_time=ns, sequence=self.messages)
        self.messages += 1

    def write_step(self, time_s: float, voltage_v: float, current_a: float, soc: float,
                   speed_rad_s: float, angle_rad: float, torque_nm: float, i_d_a: float,
                   i_q_a: float, bike_speed_mps: float | None = None,
                   distance_m: float | None = None) -> None:
        """One sim step (current in the paper sign, I > 0 discharging); odometry when given."""
        if self._file is None:
            raise ValueError(f'{self.path}: writer is closed')
        if time_s < self.last_time_s:
            raise ValueError(f'{self.path}: time {time_s} s goes backwards')
        self.last_time_s = time_s
        ns = self.stamp_offset_ns + int(round(time_s * 1e9))
        status = 2 if current_a > 0 else (1 if current_a < 0 else 3)
        self._write('/battery/state', ns, {
            'header': _header(ns, 'battery'), 'voltage': voltage_v, 'temperature': math.nan,
            'current': -current_a if current_a else 0.0, 'charge': soc * self.capacity_ah,
            'capacity': self.capacity_ah, 'design_capacity': self.capacity_ah,
            'percentage': soc, 'power_supply_status': status, 'power_supply_health': 0,
            'power_supply_technology': 2, 'present': True, 'cell_voltage': [],
            'cell_temperature': [], 'location': '', 'serial_number': ''})
        self._write('/motor/joint_state', ns, {
            'header': _header(ns, 'motor'), 'name': ['motor'], 'position': [angle_rad],
            'velocity': [speed_rad_s], 'effort': [torque_nm]})
        self._write('/motor/dq_currents', ns, {
            'header': _header(ns, 'motor'), 'vector': {'x': i_d_a, 'y': i_q_a, 'z': 0.0}})
        if bike_speed_mps is not None and distance_m is not None:
            self._write('/vehicle/odom', ns, {
                'header': _header(ns, 'odom'), 'child_frame_id': 'base_link',
                'pose': {'pose': {'position': {'x': distance_m, 'y': 0.0, 'z': 0.0},
                                  'orientation': _IDENTITY}, 'covariance': _ZEROS36},
                'twist': {'twist': {'linear': {'x': bike_speed_mps, 'y': 0.0, 'z': 0.0},
                                    'angular': {'x': 0.0, 'y': 0.0, 'z': 0.0}},
                          'covariance': _ZEROS36}})

    def write_result(self, result: RunResult, start: int = 0, stop: int | None = None,
                     progress: Callable[[int, int], None] | None = None) -> int:
        """Write records [start, stop) of a RunResult; returns the next record index. Odometry
        goes out at the first record at or after each multiple of `odom_period_s`."""
        n = result.channels.shape[1]
        stop = n if stop is None else min(stop, n)
        columns = {name: result[name].tolist() for name in (
            'time_s', 'battery_voltage_v', 'battery_current_a', 'soc', 'motor_speed_rad_s',
            'motor_torque_nm', 'i_d_a', 'i_q_a', 'vehicle_speed_mps', 'distance_m')}
        t, dist = columns['time_s'], columns['distance_m']
        for i in range(start, stop):
            odom = t[i] >= self._next_odom_s - 1e-9
            if odom:
                self._next_odom_s = (np.floor(t[i] / self.odom_period_s + 1e-9) + 1) \
                    * self.odom_period_s
            self.write_step(
                t[i], columns['battery_voltage_v'][i], columns['battery_current_a'][i],
                columns['soc'][i], columns['motor_speed_rad_s'][i],
                dist[i] * self.motor_rad_per_m, columns['motor_torque_nm'][i],
                columns['i_d_a'][i], columns['i_q_a'][i],
                columns['vehicle_speed_mps'][i] if odom else None, dist[i] if odom else None)
            if progress is not None and (i - start) % PROGRESS_EVERY_RECORDS == 0:
                progress(i - start, stop - start)
        if progress is not None:
            progress(stop - start, stop - start)
        return stop


def iter_outputs(path: str | Path, topics: list[str] | None = None
                 ) -> Iterator[tuple[str, int, Any]]:
    """(topic, log time ns, decoded message) of an outputs.mcap in file order; a file without
    its footer (a killed run) is read record by record up to where it was cut."""
    with open(path, 'rb') as stream:
        try:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            indexed = reader.get_summary() is not None
        except (McapError, ValueError, EOFError):
            indexed = False
        stream.seek(0)
        if indexed:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _, channel, message, ros_msg in reader.iter_decoded_messages(
                    topics=topics, log_time_order=False):
                yield channel.topic, message.log_time, ros_msg
            return
        salvage = NonSeekingReader(stream, decoder_factories=[DecoderFactory()])
        try:
            for _, channel, message, ros_msg in salvage.iter_decoded_messages(
                    topics=topics, log_time_order=False):
                yield channel.topic, message.log_time, ros_msg
        except (McapError, EOFError, ValueError, struct.error):  # the cut end of the file
            return

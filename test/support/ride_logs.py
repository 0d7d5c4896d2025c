"""Ride-log test inputs: the real WheelLog log's lines, quirky copies of it, and a vehicle's own
rosbag2 written with rosbags (battery at 10 Hz with the ROS sign, speed at 20 Hz, GPS at 1 Hz)."""

from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

REPO = Path(__file__).resolve().parents[2]
EUC = REPO / 'data/real/euc_wheellog/2020_05_16_08_02_06.csv'
VESC = REPO / 'test/data/ride_logs/vesc_tool_rt.csv'


def euc_lines() -> list[str]:
    return EUC.read_text().splitlines()


def write(tmp_path: Path, lines: list[str], name: str = 'ride.csv') -> Path:
    path = tmp_path / name
    path.write_text('\n'.join(lines) + '\n')
    return path


def shift_minutes(line: str, minutes: int) -> str:
    cells = line.split(',')
    h, m, s = cells[1].split(':')
    total = int(h) * 60 + int(m) + minutes
    cells[1] = f'{total // 60:02d}:{total % 60:02d}:{s}'
    return ','.join(cells)


TS = get_typestore(Stores.ROS2_HUMBLE)
T = TS.types
START_NS = 1_700_000_000 * 1_000_000_000


def _header(ns: int):
    return T['std_msgs/msg/Header'](
        stamp=T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9),
        frame_id='base_link')


def _battery(ns: int, v: float, i_ros: float):
    return T['sensor_msgs/msg/BatteryState'](
        header=_header(ns), voltage=v, temperature=25.0, current=i_ros, charge=np.nan,
        capacity=np.nan, design_capacity=np.nan, percentage=0.8, power_supply_status=2,
        power_supply_health=1, power_supply_technology=2, present=True,
        cell_voltage=np.zeros(0, np.float32), cell_temperature=np.zeros(0, np.float32),
        location='pack', serial_number='')


def _vec(x: float = 0.0, y: float = 0.0):
    return T['geometry_msgs/msg/Vector3'](x=x, y=y, z=0.0)


def _twist(ns: int, speed: float):
    return T['geometry_msgs/msg/TwistStamped'](
        header=_header(ns), twist=T['geometry_msgs/msg/Twist'](linear=_vec(speed), angular=_vec()))


def _odometry(ns: int, speed: float):
    pose = T['geometry_msgs/msg/PoseWithCovariance'](
        pose=T['geometry_msgs/msg/Pose'](
            position=T['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0),
            orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)),
        covariance=np.zeros(36))
    twist = T['geometry_msgs/msg/TwistWithCovariance'](
        twist=T['geometry_msgs/msg/Twist'](linear=_vec(0.6 * speed, 0.8 * speed),
                                           angular=_vec()), covariance=np.zeros(36))
    return T['nav_msgs/msg/Odometry'](header=_header(ns), child_frame_id='base_link', pose=pose,
                                      twist=twist)


def _fix(ns: int, k: int):
    status = T['sensor_msgs/msg/NavSatStatus'](status=0, service=1)
    return T['sensor_msgs/msg/NavSatFix'](
        header=_header(ns), status=status, latitude=53.38 + 1e-5 * k, longitude=-6.25,
        altitude=20.0, position_covariance=np.zeros(9), position_covariance_type=0)


def make_bag(path: Path, storage: StoragePlugin, speed_type: str) -> Path:
    """20 s: battery at 10 Hz (ROS sign), speed at 20 Hz ramping 0.5 m/s^2, GPS at 1 Hz."""
    writer = Writer(path, version=8, storage_plugin=storage)
    with writer:
        battery = writer.add_connection('/bms/state', 'sensor_msgs/msg/BatteryState', typestore=TS)
        speed = writer.add_connection('/wheel/odom', speed_type, typestore=TS)
        gps = writer.add_connection('/gnss/fix', 'sensor_msgs/msg/NavSatFix', typestore=TS)
        build = _odometry if speed_type == 'nav_msgs/msg/Odometry' else _twist
        for k in range(400):
            ns = START_NS + k * 50_000_000
            t = k * 0.05
            writer.write(speed, ns, TS.serialize_cdr(build(ns, 0.5 * t), speed_type))
            if k % 2 == 0:
                msg = _battery(ns, 50.0 - 0.01 * k, -(10.0 + 0.05 * k))
                writer.write(battery, ns, TS.serialize_cdr(msg, 'sensor_msgs/msg/BatteryState'))
            if k % 20 == 0:
                writer.write(gps, ns, TS.serialize_cdr(_fix(ns, k), 'sensor_msgs/msg/NavSatFix'))
    return path

"""A vehicle's own rosbag2 (MCAP and sqlite3) read as a ride log through a topic map."""

from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from dtwin_ros.errors import DtwinError
from dtwin_ros.io.ride_log import read_ride_log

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


@pytest.mark.parametrize('storage,speed_type', [
    (StoragePlugin.MCAP, 'geometry_msgs/msg/TwistStamped'),
    (StoragePlugin.SQLITE3, 'nav_msgs/msg/Odometry'),
])
def test_bag_ride(tmp_path, storage, speed_type):
    bag = make_bag(tmp_path / 'vehicle_bag', storage, speed_type)
    log = read_ride_log(bag, topic_map={'/bms/state': 'battery', '/wheel/odom': 'speed',
                                        '/gnss/fix': 'gps'})
    assert log.format == 'rosbag2'
    assert log.start_unix_s == pytest.approx(START_NS / 1e9)
    assert log.period_s == pytest.approx(0.1)
    assert log.pack_current_a[0] == pytest.approx(10.0)  # ROS sign -> paper sign
    # speed |(x, y)| interpolated at the battery stamps: 0.5 m/s^2 ramp
    np.testing.assert_allclose(log.speed_mps, 0.5 * log.t_s, atol=1e-6)  # stamps: float s
    assert log.soc[0] == pytest.approx(0.8) and log.temperature_c[0] == pytest.approx(25.0)
    assert log.lat_deg is not None and np.isnan(log.lat_deg[-1])  # after the last fix
    assert log.lat_deg[10] == pytest.approx(53.38 + 1e-5 * 20)


def test_bag_topics_detected_and_refused(tmp_path):
    bag = make_bag(tmp_path / 'b', StoragePlugin.MCAP, 'geometry_msgs/msg/TwistStamped')
    assert read_ride_log(bag).t_s.size == read_ride_log(
        bag, topic_map={'/bms/state': 'battery'}).t_s.size  # one topic per type: found
    with pytest.raises(DtwinError, match='/gnss/fix has type sensor_msgs/msg/NavSatFix; speed'):
        read_ride_log(bag, topic_map={'/gnss/fix': 'speed'})
    with pytest.raises(DtwinError, match=r"no topic /bms \(topics: /bms/state"):
        read_ride_log(bag, topic_map={'/bms': 'battery'})
    with pytest.raises(DtwinError, match="unknown role 'motor'"):
        read_ride_log(bag, topic_map={'/bms/state': 'motor'})

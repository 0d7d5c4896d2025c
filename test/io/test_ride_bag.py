"""A vehicle's own rosbag2 (MCAP and sqlite3) read as a ride log through a topic map."""

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin
from support.ride_logs import START_NS, make_bag

from dtwin_ros.errors import DtwinError
from dtwin_ros.io.ride_log import read_ride_log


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

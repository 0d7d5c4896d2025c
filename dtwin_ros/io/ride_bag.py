"""A vehicle's own rosbag2 (MCAP or sqlite3) -> ride-log columns, through a topic map.

`read_bag_columns(path, topic_map)`: topic_map THEIR_TOPIC -> 'battery' (sensor_msgs/msg/
BatteryState: voltage V, current A with the ROS sign, < 0 discharging, returned with the paper's
sign; percentage 0-1 -> soc, NaN kept; temperature degC), 'speed' (nav_msgs/msg/Odometry or
geometry_msgs/msg/TwistStamped: |linear.x, linear.y| m/s) and optionally 'gps'
(sensor_msgs/msg/NavSatFix; fixes with status -1 are skipped). Without a map, topics whose type
is one of those and that are the only one of their type are taken. Times: header stamps (log
time where a topic's header stamps are all zero), in s since the epoch. Columns are sampled at
the battery messages (one row each, in bag order: the cleaning in ride_log.py then drops what
steps back); speed and GPS are interpolated linearly onto those stamps, NaN outside their span.
Returns (columns with ride_log.MAPPABLE names, battery messages read). DtwinError, one line
naming the bag and topic, for a missing topic or a topic of another type.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.io.bag import bag_topics, iter_messages

ROLES: dict[str, tuple[str, ...]] = {
    'battery': ('sensor_msgs/msg/BatteryState',),
    'speed': ('nav_msgs/msg/Odometry', 'geometry_msgs/msg/TwistStamped'),
    'gps': ('sensor_msgs/msg/NavSatFix',),
}
REQUIRED_ROLES = ('battery', 'speed')
_NO_FIX = -1


def _stamp_ns(msg: Any, log_ns: int) -> int:
    header = getattr(msg, 'header', None)
    if header is None:
        return log_ns
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def resolve_topics(path: Path, types: dict[str, str], topic_map: Mapping[str, str]
                   ) -> dict[str, str]:
    """role -> their topic, from `topic_map` or, for unmapped roles, the one topic of a type."""
    roles: dict[str, str] = {}
    for theirs, role in topic_map.items():
        if role not in ROLES:
            raise DtwinError(f'--topic {theirs}={role}: unknown role {role!r}; known: '
                             f'{", ".join(ROLES)}')
        if theirs not in types:
            raise DtwinError(f'{path}: no topic {theirs} (topics: {", ".join(sorted(types))})')
        if types[theirs] not in ROLES[role]:
            raise DtwinError(f'{path}: {theirs} has type {types[theirs]}; {role} needs '
                             f'{" or ".join(ROLES[role])}')
        roles[role] = theirs
    for role, msgtypes in ROLES.items():
        if role in roles:
            continue
        candidates = [t for t, ty in types.items() if ty in msgtypes]
        if len(candidates) == 1:
            roles[role] = candidates[0]
        elif role in REQUIRED_ROLES:
            found = ', '.join(candidates) if candidates else 'none'
            raise DtwinError(f'{path}: which topic is the {role}? ({" or ".join(msgtypes)} '
                             f'topics: {found}); name it with --topic THEIRS={role}')
    return roles


def read_bag_columns(path: str | Path, topic_map: Mapping[str, str]
                     ) -> tuple[dict[str, np.ndarray], int]:
    """Ride-log columns of a bag (module doc)."""
    path = Path(path)
    types = bag_topics(path)
    roles = resolve_topics(path, types, topic_map)
    by_topic = {topic: role for role, topic in roles.items()}
    stamps: dict[str, list[int]] = {role: [] for role in roles}
    logs: dict[str, list[int]] = {role: [] for role in roles}
    rows: dict[str, list[tuple[float, ...]]] = {role: [] for role in roles}
    for topic, msgtype, log_ns, msg in iter_messages(path, list(by_topic)):
        role = by_topic[topic]
        if role == 'battery':
            row: tuple[float, ...] = (msg.voltage, -msg.current, msg.percentage,
                                      msg.temperature)
        elif role == 'speed':
            twist = msg.twist.twist if msgtype == 'nav_msgs/msg/Odometry' else msg.twist
            row = (float(np.hypot(twist.linear.x, twist.linear.y)),)
        else:
            if msg.status.status == _NO_FIX:
                continue
            row = (msg.latitude, msg.longitude, msg.altitude)
        stamps[role].append(_stamp_ns(msg, log_ns))
        logs[role].append(log_ns)
        rows[role].append(row)
    times: dict[str, np.ndarray] = {}
    for role in roles:
        ns = np.array(stamps[role], dtype=np.int64)
        if ns.size and not np.any(ns):
            ns = np.array(logs[role], dtype=np.int64)
        times[role] = ns / 1e9
    if not rows['battery']:
        raise DtwinError(f'{path}: {roles["battery"]}: no messages')
    if not rows['speed']:
        raise DtwinError(f'{path}: {roles["speed"]}: no messages')
    battery = np.array(rows['battery'], dtype=np.float64)
    t = times['battery']
    cols = {'time_s': t, 'pack_voltage_v': battery[:, 0], 'pack_current_a': battery[:, 1],
            'soc': battery[:, 2], 'temperature_c': battery[:, 3],
            'speed_mps': _onto(t, times['speed'], np.array(rows['speed'])[:, 0])}
    if rows.get('gps'):
        gps = np.array(rows['gps'], dtype=np.float64)
        for k, name in enumerate(('lat_deg', 'lon_deg', 'alt_m')):
            cols[name] = _onto(t, times['gps'], gps[:, k])
    return cols, len(rows['battery'])


def _onto(t: np.ndarray, t_src: np.ndarray, values: np.ndarray) -> np.ndarray:
    """values(t_src) interpolated at t (sorted by time first), NaN outside t_src's span."""
    order = np.argsort(t_src, kind='stable')
    t_src, values = t_src[order], values[order]
    out = np.interp(t, t_src, values)
    return np.where((t < t_src[0]) | (t > t_src[-1]), np.nan, out)

"""One trip's telemetry: a log per topic, the metadata, and the checks every trip passes.

Times are seconds since the trip's earliest stamp (`start_time_ns` keeps that absolute stamp).
Battery current uses the paper's sign (I > 0 discharging, Section 3.1). A trip holds what was
logged: the battery log always; GPS, rider, motor and wheel logs may be None (a ride log of a
vehicle without throttle, GPS or motor-speed logging), but a trip needs a rider log or a wheel
log to be replayed. `validate_trip` raises `DtwinError` naming the source and the topic/field of
the first bad value of the logs present. Read and written as bags by `dtwin_ros.io.bag`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.io import checks

TOPIC_METADATA = '/trip/metadata'
TOPIC_GPS = '/gps/fix'
TOPIC_RIDER = '/telemetry/rider'
TOPIC_BATTERY = '/telemetry/battery'
TOPIC_MOTOR = '/telemetry/motor'
TOPIC_WIND = '/environment/wind_report'
TOPIC_WHEEL = '/telemetry/wheel'

MSGTYPES: dict[str, str] = {
    TOPIC_METADATA: 'std_msgs/msg/String',
    TOPIC_GPS: 'sensor_msgs/msg/NavSatFix',
    TOPIC_RIDER: 'sensor_msgs/msg/Joy',
    TOPIC_BATTERY: 'sensor_msgs/msg/BatteryState',
    TOPIC_MOTOR: 'sensor_msgs/msg/JointState',
    TOPIC_WIND: 'geometry_msgs/msg/Vector3Stamped',
    TOPIC_WHEEL: 'nav_msgs/msg/Odometry',
}
REQUIRED_TOPICS = (TOPIC_METADATA, TOPIC_BATTERY)
OPTIONAL_TOPICS = (TOPIC_GPS, TOPIC_RIDER, TOPIC_MOTOR, TOPIC_WIND, TOPIC_WHEEL)


def _f64(values: Any) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).reshape(-1)


@dataclass
class GpsTrack:
    """`/gps/fix`: WGS84 fixes."""

    t_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_m: np.ndarray


@dataclass
class RiderLog:
    """`/telemetry/rider`: throttle fraction 0-1 and electrical brake (True = pressed)."""

    t_s: np.ndarray
    throttle: np.ndarray
    brake: np.ndarray


@dataclass
class BatteryLog:
    """`/telemetry/battery`: terminal voltage, current (PAPER sign: > 0 discharging), SoC 0-1."""

    t_s: np.ndarray
    voltage_v: np.ndarray
    current_a: np.ndarray
    soc: np.ndarray  # NaN where the logger gave none


@dataclass
class MotorLog:
    """`/telemetry/motor`: mechanical motor speed."""

    t_s: np.ndarray
    speed_rad_s: np.ndarray


@dataclass
class WindReports:
    """`/environment/wind_report`: sparse weather-app reports (speed, direction blown FROM)."""

    t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    speed_mps: np.ndarray = field(default_factory=lambda: np.zeros(0))
    from_deg: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass
class WheelLog:
    """`/telemetry/wheel` (nav_msgs/Odometry along the path): the vehicle's own speed
    (twist.linear.x, m/s) and trip distance since the ride's start (pose.position.x, m; NaN
    where the logger gave none)."""

    t_s: np.ndarray
    speed_mps: np.ndarray
    distance_m: np.ndarray


_Log = GpsTrack | RiderLog | BatteryLog | MotorLog | WindReports | WheelLog


def _normalise(log: _Log) -> None:
    for name in log.__dataclass_fields__:
        value = getattr(log, name)
        setattr(log, name, np.asarray(value, dtype=bool).reshape(-1) if name == 'brake'
                else _f64(value))
    sizes = {name: getattr(log, name).size for name in log.__dataclass_fields__}
    if len(set(sizes.values())) > 1:
        raise ValueError(f'{type(log).__name__}: arrays differ in length {sizes}')


@dataclass
class TripRecord:
    """One trip: a log per topic, the metadata JSON object and the absolute stamp of t_s = 0."""

    gps: GpsTrack | None
    rider: RiderLog | None
    battery: BatteryLog
    motor: MotorLog | None
    wind: WindReports = field(default_factory=WindReports)
    metadata: dict[str, Any] = field(default_factory=dict)
    start_time_ns: int = 0
    # per topic, as read from a bag: {'repeated': n, 'out_of_order': n} (see in_stamp_order)
    stamp_issues: dict[str, dict[str, int]] = field(default_factory=dict)
    wheel: WheelLog | None = None

    def __post_init__(self) -> None:
        for _, log in self.logs():
            _normalise(log)
        self.start_time_ns = int(self.start_time_ns)

    def logs(self) -> list[tuple[str, _Log]]:
        """(topic, log) of every log present, in MSGTYPES order."""
        logs = ((TOPIC_GPS, self.gps), (TOPIC_RIDER, self.rider), (TOPIC_BATTERY, self.battery),
                (TOPIC_MOTOR, self.motor), (TOPIC_WIND, self.wind), (TOPIC_WHEEL, self.wheel))
        return [(topic, log) for topic, log in logs if log is not None]

    def motor_or_wheel(self, wheel_radius_m: float, sprocket_ratio: float) -> MotorLog:
        """The motor log, or (none logged) the wheel log's speed x N / r_wheel as motor speed."""
        if self.motor is not None:
            return self.motor
        if self.wheel is None:
            raise DtwinError(f'neither {TOPIC_MOTOR} nor {TOPIC_WHEEL} logged')
        return MotorLog(self.wheel.t_s, self.wheel.speed_mps * sprocket_ratio / wheel_radius_m)

    @property
    def t_end_s(self) -> float:
        """Latest sample time of any data log."""
        return max((float(log.t_s[-1]) for _, log in self.logs() if log.t_s.size), default=0.0)

    def stamps_ns(self, t_s: np.ndarray) -> np.ndarray:
        """Absolute stamps (int64 ns) of trip times t_s."""
        return self.start_time_ns + np.round(_f64(t_s) * 1e9).astype(np.int64)


def validate_trip(trip: TripRecord, source: str) -> None:
    """Raise DtwinError naming `source` and the topic/field of the first bad value."""
    checks.check_metadata(trip.metadata, f'{source}: {TOPIC_METADATA}')
    try:
        json.dumps(trip.metadata, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise DtwinError(f'{source}: {TOPIC_METADATA}: not JSON-serialisable ({exc})') from None
    for topic, log in trip.logs():
        if topic != TOPIC_WIND and log.t_s.size == 0:
            raise DtwinError(f'{source}: {topic}: no messages')
        for name in log.__dataclass_fields__:
            if name != 'brake':
                checks.check_values(f'{source}: {topic}', name, getattr(log, name), log.t_s)
        if np.any(np.diff(log.t_s) < 0):
            raise DtwinError(f'{source}: {topic}: t_s is not in increasing order')

"""Trip player: a trip bag as the twin's inputs plus the measured telemetry, in sim time.

    python -m dtwin_ros.replay.player_main BAG [--rate R | --as-fast-as-possible] [--free-running]
        [--start-offset S] [--duration S] [--loop] [--remap FROM:=TO ...] [--start-paused]

The bag goes through `replay.prepare.prepare_trip` (road preprocessing, 1 Hz rider inputs, initial
state). The twin's inputs (/rider/input, /road/grade, /environment/wind, /clock) are published
exactly as `DriveSource` does (this class is one); the measured signals go out on
/telemetry/battery (BatteryState, ROS sign), /telemetry/motor (JointState 'motor', rad/s),
/telemetry/rider (Joy) and /gps/fix (NavSatFix), re-stamped to sim time (t = 0 at the start of
the played span) and published once the graph is within `telemetry_lead_s` (0.1 s) of their
stamp: the lead lets a validator have every measured sample before the graph's last step.

Pacing. Lockstep (default, as fast as possible): the graph paces the player through its progress
on /battery/state; inputs go out at most `window` rider periods ahead. `--rate R` in lockstep caps
it at R x real time (the graph runs at most `window` periods ahead of the scaled wall clock; the
twin nodes' input_timeout_s must exceed rider period / R). `--free-running` ignores the graph:
sample j goes out when the wall clock x R reaches it (for hardware, or a graph in real-time mode).

Pause and step: ROS parameter `paused` (bool), or std_msgs/String on /trip_player/control:
'pause', 'resume', 'step' or 'step N' (N rider periods). In lockstep a pause takes effect after
the samples already sent (at most `window` periods) and starves the graph: its nodes stop with
"no input" after their input_timeout_s unless that parameter is raised. Free-running, a pause
freezes the sim clock.

Start offset and duration are whole rider periods (the offset is rounded down). A graph fed from
an offset needs the state there: `initial_state_at` (logged at start). `--loop` replays the span
again and again with the stamps running on (sim time never goes back), so the graph must run
without an end (n_steps 0); the composed engine's recorder cannot, so loop is standalone only.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import BatteryState, JointState, Joy, NavSatFix, NavSatStatus
from std_msgs.msg import String

from dtwin_ros.errors import DtwinError
from dtwin_ros.nodes.contract import (
    GPS_FIX,
    NS_PER_S,
    STREAM_QOS,
    TELEMETRY_BATTERY,
    TELEMETRY_MOTOR,
    TELEMETRY_RIDER,
    battery_status,
    raw_stamp_ns,
    ros_current_a,
    set_stamp,
)
from dtwin_ros.nodes.harness.source import DriveSource
from dtwin_ros.nodes.twin.base import RunOptions

if TYPE_CHECKING:  # the harness plays a trip prepared above it (replay/prepare.py)
    from dtwin_ros.replay.prepare import PreparedTrip

CONTROL_TOPIC = '~/control'  # /trip_player/control
Progress = Callable[[int, int], None]  # (steps done, steps in total; 0 = open-ended)


class _NodeWithArgs(Node):
    """Passes the player's ROS arguments (remapping rules) to Node; sits after DriveSource in the
    MRO, so DriveSource's plain `super().__init__(name, context=...)` reaches it."""

    _node_cli_args: list[str] = []

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        super().__init__(node_name, cli_args=self._node_cli_args, **kwargs)


class _Cycle:
    """A sequence read as repeating forever (the --loop inputs)."""

    def __init__(self, values: list[float]) -> None:
        self.values = values

    def __getitem__(self, j: int) -> float:
        return self.values[j % len(self.values)]


@dataclass
class _Stream:
    """One telemetry topic: sim stamps (ns), rows, and how a row fills the message."""

    pub: Any
    msg: Any
    stamps_ns: list[int]
    rows: list[tuple[float, ...]]
    fill: Callable[[Any, tuple[float, ...]], None]
    next: int = 0  # index into the (looped) sequence


def played_span(prepared: PreparedTrip, start_offset_s: float = 0.0,
                duration_s: float | None = None) -> tuple[int, float]:
    """(first rider sample, duration s) of the span to play; DtwinError when outside the trip."""
    period_s = prepared.rider_period_s
    first = int(math.floor(start_offset_s / period_s + 1e-9))
    if start_offset_s < 0 or first >= prepared.drive.rider_steps:
        raise DtwinError(f'{prepared.source}: start offset {start_offset_s:g} s outside the '
                         f'trip\'s {prepared.duration_s:g} s')
    available_s = prepared.duration_s - first * period_s
    if duration_s is None:
        return first, available_s
    if duration_s <= 0:
        raise DtwinError(f'--duration must be > 0 s, got {duration_s:g}')
    return first, min(float(duration_s), available_s)


def initial_state_at(prepared: PreparedTrip, t_s: float) -> dict[str, float]:
    """The measured state at sim time t_s: {'initial_soc', 'initial_speed_rpm'} (SoC logged, else
    the initial SoC Coulomb-counted with the measured current (eq. 30); at t = 0 prepare_trip's
    own values)."""
    if t_s <= 0:
        return {'initial_soc': float(prepared.drive.initial_soc),
                'initial_speed_rpm': float(prepared.config.node('motor')['initial_speed_rpm'])}
    m = prepared.measured
    logged = np.isfinite(m.soc)
    if np.any(logged):
        soc = float(np.interp(t_s, m.battery_time_s[logged], m.soc[logged]))
    else:
        keep = m.battery_time_s <= t_s
        charge_ah = np.trapezoid(m.battery_current_a[keep], m.battery_time_s[keep]) / 3600.0
        capacity_ah = prepared.config.node('battery')['capacity_ah']
        soc = float(prepared.drive.initial_soc) - float(charge_ah) / capacity_ah
    speed_rpm = max(float(np.interp(t_s, m.motor_time_s, m.motor_speed_rpm)), 0.0)
    return {'initial_soc': soc, 'initial_speed_rpm': speed_rpm}


class TripPlayer(DriveSource, _NodeWithArgs):
    """DriveSource fed from a prepared trip, plus the measured telemetry (module docstring)."""

    def __init__(self, prepared: PreparedTrip, options: RunOptions, *,
                 start_offset_s: float = 0.0, duration_s: float | None = None,
                 rate: float | None = None, loop: bool = False, remap: Sequence[str] = (),
                 start_paused: bool = False, window: int = 5, clock_period_s: float = 0.01,
                 telemetry_lead_s: float = 0.1, progress: Progress | None = None,
                 context: Context | None = None, node_name: str = 'trip_player') -> None:
        if rate is not None and not rate > 0:
            raise DtwinError(f'--rate must be > 0, got {rate:g}')
        if loop and options.n_steps:
            raise DtwinError('--loop needs a graph without an end (RunOptions.n_steps = 0)')
        first, span_s = played_span(prepared, start_offset_s, duration_s)
        period_s = prepared.rider_period_s
        n_span = int(math.ceil(span_s / period_s - 1e-9))
        d = prepared.drive
        arrays = [np.asarray(a, dtype=np.float64)[first:first + n_span]
                  for a in (d.throttle, d.brake, d.grade_rad, d.headwind_mps)]
        self._node_cli_args = ['--ros-args', *[arg for rule in remap
                                               for arg in ('-r', _check_rule(rule))]]
        super().__init__(*arrays, options, window=window, clock_period_s=clock_period_s,
                         context=context, node_name=node_name)
        self.prepared = prepared
        self.start_offset_s = first * period_s
        self.period_ns = self.spr * self.dt_ns
        self.loop_ns = n_span * self.period_ns if loop else 0
        if loop:
            self.inputs = [_Cycle(values) for values in self.inputs]  # type: ignore[misc]
            self.n_samples = sys.maxsize
        end_ns = options.n_steps * self.dt_ns if options.n_steps else \
            int(round(span_s * NS_PER_S))
        self.rate = rate
        self.paced = rate is not None or options.realtime
        self.speed = rate if rate is not None else 1.0
        self.paused = bool(start_paused)
        self._hold = -1 if start_paused else None  # lockstep: last sample a pause lets out
        self._wanted = -1  # lockstep: last sample the graph's progress asks for
        self._paced_ns = 0  # sim time the (scaled, pause-frozen) wall clock has reached
        self._wall_ns: int | None = None
        self.lead_ns = int(round(telemetry_lead_s * NS_PER_S))
        self.progress = progress
        self._next_progress_ns = 0
        self.telemetry_sent = 0
        self._streams = self._telemetry_streams(end_ns)
        self._next_telemetry_ns = self._earliest_pending()
        self.declare_parameter('paused', self.paused,
                               ParameterDescriptor(description='hold the replay (see module doc)'))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_subscription(String, CONTROL_TOPIC, self._on_control, 10)

    # ---- telemetry --------------------------------------------------------------------------

    def _telemetry_streams(self, end_ns: int) -> list[_Stream]:
        trip = self.prepared.trip
        if trip is None:
            raise DtwinError(f'{self.prepared.source}: no trip record to play telemetry from')
        zero_ns = int(round((self.prepared.sim_start_s + self.start_offset_s) * NS_PER_S))
        last_ns = self.loop_ns - 1 if self.loop_ns else end_ns

        def pick(t_s: np.ndarray, *columns: np.ndarray) -> tuple[list[int], list[tuple]]:
            ns = np.round(np.asarray(t_s) * NS_PER_S).astype(np.int64) - zero_ns
            keep = (ns >= 0) & (ns <= last_ns)
            rows = list(zip(*(np.asarray(c, dtype=np.float64)[keep].tolist() for c in columns),
                            strict=True))
            return ns[keep].tolist(), rows

        vehicle = self.prepared.config.node('vehicle')
        m = trip.motor_or_wheel(vehicle['wheel_radius_m'], vehicle['sprocket_ratio'])
        b, r, g = trip.battery, trip.rider, trip.gps
        battery = BatteryState()
        battery.header.frame_id = 'battery'
        battery.temperature = battery.charge = battery.capacity = math.nan
        battery.design_capacity = math.nan
        battery.power_supply_technology = BatteryState.POWER_SUPPLY_TECHNOLOGY_LION
        battery.present = True
        motor = JointState()
        motor.header.frame_id = 'motor'
        motor.name = ['motor']
        motor.velocity = [0.0]
        rider = Joy()
        rider.header.frame_id = 'handlebar'
        rider.axes = [0.0]
        rider.buttons = [0]
        fix = NavSatFix()
        fix.header.frame_id = 'gps'
        fix.status.status = NavSatStatus.STATUS_FIX
        fix.status.service = NavSatStatus.SERVICE_GPS
        specs = ((TELEMETRY_BATTERY, battery, (b.t_s, b.voltage_v, b.current_a, b.soc),
                  _fill_battery),
                 (TELEMETRY_MOTOR, motor, (m.t_s, m.speed_rad_s), _fill_motor),
                 (TELEMETRY_RIDER, rider, None if r is None else (r.t_s, r.throttle, r.brake),
                  _fill_rider),
                 (GPS_FIX, fix, None if g is None else (g.t_s, g.lat_deg, g.lon_deg, g.alt_m),
                  _fill_fix))
        streams = []
        for topic, msg, columns, fill in specs:
            if columns is None:  # not logged (a ride without throttle or GPS)
                continue
            stamps, rows = pick(*columns)
            pub = self.create_publisher(type(msg), topic, STREAM_QOS)
            streams.append(_Stream(pub, msg, stamps, rows, fill))
        return streams

    def telemetry_publishers(self) -> list[Any]:
        return [s.pub for s in self._streams]

    def _stamp_of(self, s: _Stream, i: int) -> int | None:
        n = len(s.stamps_ns)
        if n == 0 or (not self.loop_ns and i >= n):
            return None
        return s.stamps_ns[i % n] + (i // n) * self.loop_ns

    def _earliest_pending(self) -> int:
        stamps = [self._stamp_of(s, s.next) for s in self._streams]
        return min((t for t in stamps if t is not None), default=sys.maxsize)

    def _publish_telemetry(self, upto_ns: int) -> None:
        """Every measured sample stamped <= upto_ns (sim time) not sent yet."""
        for s in self._streams:
            n = len(s.stamps_ns)
            while True:
                t_ns = self._stamp_of(s, s.next)
                if t_ns is None or t_ns > upto_ns:
                    break
                s.fill(s.msg, s.rows[s.next % n])
                set_stamp(s.msg.header.stamp, t_ns)
                s.pub.publish(s.msg)
                s.next += 1
                self.telemetry_sent += 1
        self._next_telemetry_ns = self._earliest_pending()

    # ---- pacing (overrides of DriveSource) --------------------------------------------------

    def _publish_until(self, last_sample: int) -> None:
        if not self.options.realtime:
            self._wanted = max(self._wanted, last_sample)
            if self._hold is not None:
                last_sample = min(last_sample, self._hold)
            if self.rate is not None:
                last_sample = min(last_sample, self._paced_ns // self.period_ns + self.window)
        super()._publish_until(last_sample)

    def _advance_pacer(self) -> None:
        now_ns = self.steady.now().nanoseconds
        if self._wall_ns is not None and not self.paused:
            self._paced_ns += int((now_ns - self._wall_ns) * self.speed)
        self._wall_ns = now_ns

    def _poll(self) -> None:
        if self.connected and self.paced:
            self._advance_pacer()
        super()._poll()  # barrier; free-running: _realtime_tick
        if self.connected and self._wall_ns is None:  # the pacer starts with the graph: at
            self._wall_ns = self._t0_ns if self.options.realtime else self.steady.now().nanoseconds
            # (real time) DriveSource's t0, which may be a start time shared by the engine
        if self.connected and self.rate is not None and not self.options.realtime:
            self._publish_until(self._wanted)  # the wall clock lets more out

    def _on_progress(self, msg: bytes) -> None:
        super()._on_progress(msg)
        if self.options.realtime:
            return
        t_ns = raw_stamp_ns(msg)
        if t_ns + self.lead_ns >= self._next_telemetry_ns:
            self._publish_telemetry(t_ns + self.lead_ns)
        self._report_progress(t_ns)

    def _realtime_tick(self) -> None:
        """Free-running: the scaled wall clock (frozen while paused) is the sim time."""
        if self._paced_ns < 0:
            return  # step 0 is still ahead (a shared t0)
        n = self.options.n_steps
        k = self._paced_ns // self.dt_ns
        if n:
            k = min(k, n)
        self._publish_until(k // self.spr)
        if k >= self.next_clock_step:
            self._publish_clock(k)
        t_ns = k * self.dt_ns
        if t_ns + self.lead_ns >= self._next_telemetry_ns:
            self._publish_telemetry(t_ns + self.lead_ns)
        self._report_progress(t_ns)
        if n and k >= n:
            self.finished = True

    def _report_progress(self, t_ns: int) -> None:
        if self.progress is not None and t_ns >= self._next_progress_ns:
            self._next_progress_ns = t_ns + self.period_ns
            self.progress(t_ns // self.dt_ns, self.options.n_steps)

    # ---- pause / step -----------------------------------------------------------------------

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name == 'paused':
                if not isinstance(p.value, bool):
                    return SetParametersResult(successful=False, reason='paused: expected bool')
                self._set_paused(p.value)
        return SetParametersResult(successful=True)

    def _set_paused(self, paused: bool) -> None:
        if paused and not self.paused:
            self._hold = self.next_sample - 1
        elif not paused:
            self._hold = None
        self.paused = paused
        self._release()

    def step(self, periods: int = 1) -> None:
        """While paused: let `periods` more rider periods out."""
        if not self.paused:
            return
        if self._hold is not None:
            self._hold += periods
        self._paced_ns += periods * self.period_ns
        self._release()

    def _release(self) -> None:
        """Lockstep: send what a resume or step now lets out."""
        if self.connected and not self.options.realtime:
            self._publish_until(self._wanted)

    def _on_control(self, msg: String) -> None:
        words = msg.data.strip().lower().split()
        if words in (['pause'], ['resume']):
            self.set_parameters([Parameter('paused', value=words[0] == 'pause')])
        elif words and words[0] == 'step' and len(words) <= 2 and \
                (len(words) == 1 or words[1].isdigit()):
            self.step(int(words[1]) if len(words) == 2 else 1)
        else:
            self.get_logger().warning(f"control: unknown command {msg.data!r} (expected 'pause', "
                                      "'resume', 'step' or 'step N')")


def _check_rule(rule: str) -> str:
    if rule.count(':=') != 1 or rule.startswith(':=') or rule.endswith(':='):
        raise DtwinError(f'--remap {rule!r}: expected FROM:=TO')
    return rule


def _fill_battery(msg: BatteryState, row: tuple[float, ...]) -> None:
    voltage_v, current_a, soc = row
    msg.voltage = voltage_v
    msg.current = ros_current_a(current_a)
    msg.percentage = soc
    msg.power_supply_status = battery_status(current_a)


def _fill_motor(msg: JointState, row: tuple[float, ...]) -> None:
    msg.velocity[0] = row[0]


def _fill_rider(msg: Joy, row: tuple[float, ...]) -> None:
    msg.axes[0] = row[0]
    msg.buttons[0] = 1 if row[1] > 0.5 else 0


def _fill_fix(msg: NavSatFix, row: tuple[float, ...]) -> None:
    msg.latitude, msg.longitude, msg.altitude = row


__all__ = ['TripPlayer', 'initial_state_at', 'played_span']

"""The dashboard's Foxglove side: `DashboardServer` (the SDK's WebSocket server, one channel per
FEEDS topic plus /gps/fix, decimation, the broadcast sim clock), used by the DashboardNode, and
`LiveDashboard`, the same server fed straight from a replay's recorded channels (no DDS).

`dtwin replay --dashboard` runs a LiveDashboard in a child process (dashboard_live.py): the
replay's engine hands its recorder's channels to `.update` every spin slice (or `.poll(partial)`),
and the trip's measured telemetry and GPS fixes are served alongside up to the same sim time,
with running scores against them on /validation/metrics once a sim second. A node in
another process (`dashboard.spawn_dashboard`) would cost the 1 kHz writers one more remote
reader each: about a third of the composed engine's speed (benchmarks/bench_dashboard.py).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any

import foxglove
import numpy as np
from foxglove import Channel
from foxglove.channels import LocationFixChannel
from foxglove.messages import LocationFix, Timestamp
from foxglove.websocket import Capability, WebSocketServer

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.run import CH, RunResult
from dtwin_ros.nodes.contract import NS_PER_S
from dtwin_ros.nodes.dashboard.feed import (
    DEFAULT_RATE_HZ,
    FAST_TOPICS,
    FEEDS,
    GPS_TOPIC,
    RPM_PER_RAD_S,
    Decimator,
    SimClock,
    battery_json,
    dq_json,
    grade_json,
    header,
    load_json,
    motor_json,
    odom_json,
    present,
    rider_json,
    torque_json,
)
from dtwin_ros.nodes.dashboard.front import SubprotocolFront
from dtwin_ros.nodes.validation.scorer import Scorer
from dtwin_ros.params import battery_params

DEFAULT_PORT = 8765
DEFAULT_HOST = '127.0.0.1'
MESSAGE_BACKLOG = 1024  # messages queued per client before the SDK drops the oldest
CLOCK_PERIOD_S = 0.05  # broadcast the sim time at most 20 times a (wall-clock) second


def open_server(context: foxglove.Context, backlog: int = MESSAGE_BACKLOG) -> WebSocketServer:
    """The SDK's WebSocket server with the Time capability, on a free loopback port behind the
    dashboard's front (dashboard_front.py), which owns the port clients connect to."""
    try:
        return foxglove.start_server(name='dtwin_ros dashboard', host='127.0.0.1', port=0,
                                     capabilities=[Capability.Time], context=context,
                                     message_backlog_size=backlog)
    except RuntimeError as exc:
        raise DtwinError(f'dashboard: cannot start the Foxglove server ({exc})') from None


class DashboardServer:
    """Foxglove channels for FEEDS and /gps/fix on host:port (0: any free port, see .port)."""

    def __init__(self, port: int = DEFAULT_PORT, host: str = DEFAULT_HOST,
                 rate_hz: float = DEFAULT_RATE_HZ, backlog: int = MESSAGE_BACKLOG) -> None:
        if rate_hz <= 0:
            raise DtwinError(f'dashboard: --rate-hz must be > 0, got {rate_hz:g}')
        self.fox = foxglove.Context()
        self.front = SubprotocolFront(host, port)  # binds first: a taken port fails here
        try:
            self.server = open_server(self.fox, backlog)
        except DtwinError:
            self.front.close()
            raise
        self.front.forward_to(self.server.port)
        self.host = host
        self.rate_hz = rate_hz
        self.channels = {f.topic: Channel(f.topic, schema=f.schema(), context=self.fox)
                         for f in FEEDS}
        self.gps = LocationFixChannel(GPS_TOPIC, context=self.fox)
        self.decimators = {topic: Decimator(rate_hz if topic in FAST_TOPICS else 0.0)
                           for topic in (*self.channels, GPS_TOPIC)}
        self.clock = SimClock()
        self.restarts = 0
        self._stop = threading.Event()
        self._clock_thread = threading.Thread(target=self._clock_loop, daemon=True,
                                              name='dashboard-clock')
        self._clock_thread.start()

    @property
    def port(self) -> int:
        return self.front.port

    @property
    def url(self) -> str:
        return f'ws://{self.host}:{self.port}'

    def wants(self, topic: str) -> bool:
        """A client subscribes to this channel (nothing else needs to be built)."""
        return (self.gps if topic == GPS_TOPIC else self.channels[topic]).has_sinks()

    def admit(self, topic: str, t_ns: int, drives_clock: bool = False) -> bool:
        """Clock, new-run and decimation bookkeeping; True when the message is to be sent."""
        decimator = self.decimators[topic]
        if decimator.restarted(t_ns):
            self.restart()
        if drives_clock:
            self.clock.observe(t_ns)
        return decimator.keep(t_ns)

    def log(self, topic: str, t_ns: int, fields: dict[str, Any]) -> None:
        self.channels[topic].log({**header(t_ns), **present(fields)}, log_time=t_ns)

    def log_fix(self, t_ns: int, lat_deg: float, lon_deg: float, alt_m: float) -> None:
        sec, nsec = divmod(t_ns, NS_PER_S)
        self.gps.log(LocationFix(timestamp=Timestamp(sec, nsec), frame_id='gps',
                                 latitude=lat_deg, longitude=lon_deg, altitude=alt_m),
                     log_time=t_ns)

    def observe_clock(self, t_ns: int) -> None:
        """A /clock sample: it sets the broadcast time from now on (back > 1 s: a new run)."""
        if self.clock.from_clock and self.clock.now_ns is not None \
                and t_ns < self.clock.now_ns - NS_PER_S:
            self.restart()
        self.clock.observe(t_ns, clock_topic=True)

    def restart(self) -> None:
        """A new run began (sim time went back): clients drop the old one's data."""
        self.restarts += 1
        for decimator in self.decimators.values():
            decimator.reset()
        self.clock.reset()
        self.server.clear_session()

    def broadcast_clock(self) -> None:
        t_ns = self.clock.due()
        if t_ns is not None:
            self.server.broadcast_time(t_ns)

    def _clock_loop(self) -> None:
        while not self._stop.wait(CLOCK_PERIOD_S):
            self.broadcast_clock()

    def counters(self) -> dict[str, int]:
        return {'kept': sum(d.kept for d in self.decimators.values()),
                'dropped': sum(d.dropped for d in self.decimators.values()),
                'restarts': self.restarts}

    def stop(self) -> None:
        self._stop.set()
        self._clock_thread.join(timeout=2.0)
        self.front.close()
        self.server.stop()


# Recorded channels (models/run.CHANNELS) -> served topic and its JSON builder.
RECORD_FEEDS: tuple[tuple[str, Callable[[np.ndarray], dict[str, Any]]], ...] = (
    ('/battery/state', lambda c: battery_json(c[CH['battery_voltage_v']],
                                              c[CH['battery_current_a']], c[CH['soc']])),
    ('/motor/joint_state', lambda c: motor_json(c[CH['motor_speed_rad_s']],
                                                c[CH['motor_torque_nm']])),
    ('/motor/dq_currents', lambda c: dq_json(c[CH['i_d_a']], c[CH['i_q_a']])),
    ('/controller/torque', lambda c: torque_json(c[CH['torque_ref_nm']],
                                                 c[CH['torque_cmd_nm']])),
    ('/vehicle/odom', lambda c: odom_json(c[CH['vehicle_speed_mps']], c[CH['distance_m']])),
    # held inputs: the recorder's array has them once their message arrived (see held_ready)
    ('/vehicle/load', lambda c: load_json(c[CH['load_torque_nm']])),
    ('/rider/input', lambda c: rider_json(c[CH['throttle']], c[CH['brake']])),
)
HELD_ROWS = tuple(CH[name] for name in ('load_torque_nm', 'throttle', 'brake'))


def held_ready(channels: np.ndarray, start: int, stop: int) -> int:
    """The end of the columns from `start` (up to `stop`) whose held inputs (load torque, rider
    input) the recorder already has: a live recorder's array is NaN where they are not known yet
    (harness/recorder.py), a finished run's has them everywhere."""
    unknown = np.isnan(channels[HELD_ROWS, start:stop]).any(axis=0)
    return start + int(np.argmax(unknown)) if unknown.any() else max(start, stop)

METRICS_TOPIC = '/validation/metrics'
METRICS_PERIOD_S = 1.0  # running scores once a sim second, as the validator publishes them


class LiveScores:
    """The validator's scores (validation/scorer.py, fed the recorded channels) against the
    measured series, on the measured stamps the run has reached."""

    def __init__(self, measured: Any, battery: Any = None,
                 distance: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        self.measured = measured
        self.scorer = Scorer(battery)
        self.distance = distance  # (sim time s, measured distance so far m), or None
        self.columns = 0  # recorded columns fed so far
        self.next = {'battery': 0, 'motor': 0}  # measured samples fed so far

    def update(self, channels: np.ndarray, columns: int) -> None:
        c = channels[:, self.columns:columns]
        t_pred = c[CH['time_s']]
        if not t_pred.size or not np.isfinite(t_pred[-1]):
            return
        self.columns = columns
        self.scorer.predicted_battery(t_pred, c[CH['battery_power_w']], c[CH['battery_voltage_v']])
        self.scorer.predicted_motor(t_pred, c[CH['motor_speed_rad_s']] * RPM_PER_RAD_S)
        m = self.measured
        for name, time_s in (('battery', m.battery_time_s), ('motor', m.motor_time_s)):
            i0 = self.next[name]
            i1 = int(np.searchsorted(time_s, t_pred[-1], side='right'))
            if i1 <= i0:
                continue
            if name == 'battery':
                self.scorer.measured_battery(time_s[i0:i1], m.terminal_voltage_v[i0:i1],
                                             m.battery_current_a[i0:i1])
            else:
                self.scorer.measured_motor(time_s[i0:i1], m.motor_speed_rpm[i0:i1])
            self.next[name] = i1

    def distance_m(self) -> float:
        t_s = self.scorer.predicted_t_s
        if self.distance is None or not t_s >= 0:
            return 0.0 if self.distance is not None else math.nan
        return float(np.interp(t_s, *self.distance))

    def message(self) -> dict[str, Any]:
        metrics: dict[str, dict[str, Any]] = self.scorer.scores()  # the validator's names, keys
        metrics['energy'] = self.scorer.energy(self.distance_m())
        metrics = {name: {k: _finite(v) for k, v in values.items()}
                   for name, values in metrics.items()}
        status = [{'name': name, 'level': 0, 'message': 'running', 'values': values}
                  for name, values in metrics.items()]
        return {'status': status, 'metrics': metrics}


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


Fixes = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # sim time s, lat, lon, alt
# What a trip adds to its measured series: sampled series to serve in sim time ('grade': (t_s,
# grade_rad), 'rider': (t_s, throttle, brake)), the measured distance so far ('distance': (t_s,
# m)) and the battery parameters ('battery') the scores need.
Inputs = dict[str, Any]


def trip_feeds(prepared: Any) -> tuple[Any, Fixes | None, Inputs | None]:
    """What the live dashboard serves of a PreparedTrip (or None): measured series, GPS fixes,
    and the series no engine records: the grade input (one value per rider period, stamped at
    its start as the source publishes it) and the measured rider input (/telemetry/rider)."""
    if prepared is None:
        return None, None, None
    fixes = None
    grade = np.asarray(prepared.drive.grade_rad, dtype=np.float64)
    inputs: Inputs = {'grade': (np.arange(grade.size) * prepared.rider_period_s, grade)}
    road = prepared.road  # the smoothed GPS path, as the validator's Wh/km (replay/live.py)
    x0_m = float(np.interp(prepared.sim_start_s, road.time_s, road.distance_m))
    inputs['distance'] = (road.time_s - prepared.sim_start_s, road.distance_m - x0_m)
    inputs['battery'] = battery_params(prepared.config)  # the battery model alone
    g = prepared.trip.gps if prepared.trip is not None else None
    if g is not None:
        fixes = (g.t_s - prepared.sim_start_s, g.lat_deg, g.lon_deg, g.alt_m)
    r = prepared.trip.rider if prepared.trip is not None else None
    if r is not None:
        inputs['rider'] = (np.asarray(r.t_s) - prepared.sim_start_s,
                           np.asarray(r.throttle, dtype=np.float64),
                           np.asarray(r.brake, dtype=np.float64))
    return prepared.measured, fixes, inputs


class LiveDashboard(DashboardServer):
    """The dashboard inside a replay: fed the recorder's channels as they fill, in sim time."""

    def __init__(self, port: int = DEFAULT_PORT, host: str = DEFAULT_HOST,
                 rate_hz: float = DEFAULT_RATE_HZ) -> None:
        super().__init__(port, host, rate_hz)
        self._next_column = 0
        self._measured: list[tuple[str, np.ndarray, Callable[[int], dict[str, Any]]]] = []
        self._measured_next: list[int] = []
        self._fixes: Fixes | None = None
        self._fix_next = 0
        self._scores: LiveScores | None = None
        self._metrics_due_s = METRICS_PERIOD_S

    def new_run(self, prepared: Any = None) -> None:
        """Before each run: start serving from its first column; with a PreparedTrip, serve its
        measured telemetry and GPS track along with the run."""
        self.start_run(*trip_feeds(prepared))

    def start_run(self, measured: Any = None, fixes: Fixes | None = None,
                  inputs: Inputs | None = None) -> None:
        """new_run from what it takes of the trip: its MeasuredSeries, GPS fixes and Inputs."""
        self._next_column = 0
        self._measured, self._measured_next, self._fixes, self._fix_next = [], [], None, 0
        self._scores, self._metrics_due_s = None, METRICS_PERIOD_S
        if inputs and 'grade' in inputs:
            t_grade, grade = inputs['grade']
            self._measured.append(('/road/grade', t_grade, lambda i: grade_json(grade[i])))
        if inputs and 'rider' in inputs:
            t_rider, throttle, brake = inputs['rider']
            self._measured.append(('/telemetry/rider', t_rider,
                                   lambda i: rider_json(throttle[i], brake[i])))
        if measured is not None:
            m = measured
            self._scores = LiveScores(m, (inputs or {}).get('battery'),
                                      (inputs or {}).get('distance'))
            self._measured += [
                ('/telemetry/battery', m.battery_time_s, lambda i: battery_json(
                    m.terminal_voltage_v[i], m.battery_current_a[i], m.soc[i])),
                ('/telemetry/motor', m.motor_time_s,
                 lambda i: motor_json(m.motor_speed_rpm[i] / RPM_PER_RAD_S)),
            ]
        self._measured_next = [0] * len(self._measured)
        self._fixes = fixes

    def update(self, channels: np.ndarray, complete_columns: int, held: bool = False) -> None:
        """Serve recorded columns [served so far, complete_columns) and the measured samples up
        to the newest of them. `channels` is the recorder's (len(CHANNELS), n) array; `held`:
        its held inputs (load torque, rider input) are filled in, as in a partial result; else
        the columns wait until the recorder has them (held_ready)."""
        time_row = channels[CH['time_s']]
        stop = min(complete_columns, channels.shape[1])
        if not held:
            stop = held_ready(channels, self._next_column, stop)
        for j in range(self._next_column, stop):
            t_s = float(time_row[j])
            if not np.isfinite(t_s):
                continue
            t_ns = int(round(t_s * NS_PER_S))
            column = channels[:, j]
            for topic, build in RECORD_FEEDS:
                if self.admit(topic, t_ns, drives_clock=True) and self.wants(topic):
                    self.log(topic, t_ns, build(column))
            self._serve_measured(t_s)
            if self._scores is not None and t_s >= self._metrics_due_s:
                self._serve_scores(channels, j + 1, t_ns)
        self._next_column = max(self._next_column, stop)

    def poll(self, partial: Callable[[], RunResult], *_: Any) -> None:
        """The composed/distributed engines' `poll(partial, ...)` hook: serve what is recorded."""
        result = partial()
        self.update(result.channels, result.channels.shape[1], held=True)

    def publish_result(self, result: RunResult) -> None:
        """A finished run (the fused engine's): everything, at once."""
        self.update(result.channels, result.channels.shape[1], held=True)

    def _serve_scores(self, channels: np.ndarray, columns: int, t_ns: int) -> None:
        assert self._scores is not None
        self._metrics_due_s = (t_ns / NS_PER_S // METRICS_PERIOD_S + 1) * METRICS_PERIOD_S
        self._scores.update(channels, columns)
        if self.admit(METRICS_TOPIC, t_ns) and self.wants(METRICS_TOPIC):
            self.log(METRICS_TOPIC, t_ns, self._scores.message())

    def _serve_measured(self, until_s: float) -> None:
        for index, (topic, time_s, build) in enumerate(self._measured):
            i = self._measured_next[index]
            while i < time_s.size and time_s[i] <= until_s:
                t_ns = int(round(float(time_s[i]) * NS_PER_S))
                if t_ns >= 0 and self.admit(topic, t_ns) and self.wants(topic):
                    self.log(topic, t_ns, build(i))
                i += 1
            self._measured_next[index] = i
        if self._fixes is not None:
            t_s, lat, lon, alt = self._fixes
            i = self._fix_next
            while i < t_s.size and t_s[i] <= until_s:
                t_ns = int(round(float(t_s[i]) * NS_PER_S))
                if t_ns >= 0 and self.admit(GPS_TOPIC, t_ns) and self.wants(GPS_TOPIC):
                    self.log_fix(t_ns, float(lat[i]), float(lon[i]), float(alt[i]))
                i += 1
            self._fix_next = i

"""Validator: running scores on the measured stamps agree with the offline report of the same
run; /validation/metrics is published at 1 Hz of sim time; the trip player + validator run as
run_composed hooks and through `dtwin replay`'s pipeline."""

from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import BatteryState, JointState, NavSatFix

from dtwin_ros.engines.composed import run_composed
from dtwin_ros.models.road import haversine_m
from dtwin_ros.nodes import wire
from dtwin_ros.nodes.contract import (
    STREAM_QOS,
    battery_state_bytes,
    joint_state_bytes,
    ros_current_a,
    set_stamp,
)
from dtwin_ros.nodes.validation.validator import METRICS_TOPIC, SIGNALS, Validator
from dtwin_ros.params import battery_params, rates
from dtwin_ros.replay.live import LiveReplay, trip_distance
from dtwin_ros.replay.pipeline import engine_request, replay_prepared, run_engine
from dtwin_ros.replay.scoring import score_run

RPM_PER_RAD_S = 30.0 / math.pi
KEYS = ('mae', 'rmse', 'range', 'nrmse', 'r')
ENERGY = ('predicted_wh', 'measured_wh', 'predicted_wh_per_km', 'measured_wh_per_km')


@pytest.fixture(scope='module')
def fused(prepared_trip):
    return run_engine('fused', engine_request(prepared_trip.config, prepared_trip.drive, None))


def make_validator(prepared, context, **kwargs):
    dt_s, _ = rates(prepared.config)
    return Validator(dt_s, battery=battery_params(prepared.config),
                     distance_m_at=trip_distance(prepared), context=context, **kwargs)


def predicted_messages(result):
    """(stamp ns, kind, bytes) of the records, plus one off-record step that must be ignored."""
    out = []
    for i, t_s in enumerate(result['time_s']):
        t_ns = int(round(t_s * 1e9))
        out.append((t_ns, 'battery', battery_state_bytes(
            t_ns, result['battery_voltage_v'][i], result['battery_current_a'][i],
            result['soc'][i], 45.0)))
        out.append((t_ns, 'motor', joint_state_bytes(t_ns, 0.0, result['motor_speed_rad_s'][i],
                                                     0.0)))
    out.insert(2, (5_000_000, 'battery', battery_state_bytes(5_000_000, 1e3, 1e3, 0.5, 45.0)))
    return out


def measured_messages(prepared):
    m = prepared.measured
    out = []
    for t_s, v, i, soc in zip(m.battery_time_s, m.terminal_voltage_v, m.battery_current_a, m.soc,
                              strict=True):
        t_ns = int(round(t_s * 1e9))
        out.append((t_ns, 'battery', wire.encode_battery_state(
            t_ns, v, ros_current_a(i), math.nan, math.nan, soc, 2)))
    for t_s, rpm in zip(m.motor_time_s, m.motor_speed_rpm, strict=True):
        msg = JointState(name=['motor'], velocity=[rpm / RPM_PER_RAD_S])
        set_stamp(msg.header.stamp, int(round(t_s * 1e9)))
        out.append((int(round(t_s * 1e9)), 'motor', msg))
    return sorted(out, key=lambda x: x[0])


def feed(validator, predicted, measured):
    handlers = {('p', 'battery'): validator._on_predicted_battery,
                ('p', 'motor'): validator._on_predicted_motor,
                ('m', 'battery'): validator._on_measured_battery,
                ('m', 'motor'): validator._on_measured_motor}
    for source, messages in (('p', predicted), ('m', measured)):
        for _, kind, msg in messages:
            handlers[source, kind](msg)


def assert_agrees(snapshot, report, rel=1e-9):
    for signal in SIGNALS:
        for key in KEYS:
            assert snapshot[signal][key] == pytest.approx(report[signal][key], rel=rel), \
                (signal, key)
    for key in ENERGY:
        assert snapshot['energy'][key] == pytest.approx(report['energy'][key], rel=rel), key
    assert snapshot['energy']['error_pct'] == pytest.approx(report['energy']['error_pct'],
                                                            rel=1e-5, abs=1e-6)


@pytest.mark.parametrize('order', ['predicted_first', 'measured_first', 'interleaved'])
def test_running_scores_agree_with_the_offline_report(prepared_trip, fused, ros_context, order):
    validator = make_validator(prepared_trip, ros_context)
    predicted, measured = predicted_messages(fused), measured_messages(prepared_trip)
    if order == 'predicted_first':
        feed(validator, predicted, [])
        feed(validator, [], measured)
    elif order == 'measured_first':
        feed(validator, [], measured)
        feed(validator, predicted, [])
    else:  # as a run delivers them: the measured samples 0.1 s ahead of the graph
        merged = sorted([(t_ns, 0, kind, msg) for t_ns, kind, msg in predicted]
                        + [(t_ns - 100_000_000, 1, kind, msg) for t_ns, kind, msg in measured],
                        key=lambda x: (x[0], x[1]))
        for _, source, kind, msg in merged:
            one = [(0, kind, msg)]
            feed(validator, [] if source else one, one if source else [])
    report = score_run(prepared_trip, fused)
    snapshot = validator.snapshot()
    assert_agrees(snapshot, report)
    assert snapshot['battery_power']['n'] == prepared_trip.measured.battery_time_s.size
    if order == 'interleaved':
        assert validator.published == 13  # t = 0, 1, ..., 12 s


def test_metrics_message_has_a_status_per_signal(prepared_trip, fused, ros_context):
    validator = make_validator(prepared_trip, ros_context)
    feed(validator, predicted_messages(fused), measured_messages(prepared_trip))
    msg = validator.publish_metrics()
    names = [s.name for s in msg.status]
    assert names == [f'validation: {s}' for s in SIGNALS] + ['validation: energy']
    values = {s.name: {kv.key: kv.value for kv in s.values} for s in msg.status}
    power = values['validation: battery_power']
    assert power['unit'] == 'W' and int(power['n']) == prepared_trip.measured.battery_time_s.size
    assert float(power['r']) == validator.snapshot()['battery_power']['r']
    assert float(values['validation: energy']['measured_wh_per_km']) > 0
    assert msg.header.stamp.sec == 12


def test_distance_from_gps_when_no_trip_is_given(ros_context):
    validator = Validator(0.001, context=ros_context)
    lat = -33.93 + np.arange(20) * 1e-5
    for la in lat:
        validator._on_fix(NavSatFix(latitude=float(la), longitude=18.86, altitude=100.0))
    expected_m = float(np.sum(haversine_m(lat[:-1], 18.86, lat[1:], 18.86)))
    assert validator.distance_m() == pytest.approx(expected_m, rel=1e-12)
    assert validator.snapshot()['battery_power']['n'] == 0
    assert math.isnan(validator.snapshot()['battery_power']['r'])


class MetricsTap(Node):
    def __init__(self, context) -> None:
        super().__init__('metrics_tap', context=context)
        self.metrics: list[DiagnosticArray] = []
        self.telemetry = 0
        self.create_subscription(DiagnosticArray, METRICS_TOPIC, self.metrics.append, STREAM_QOS)
        self.create_subscription(BatteryState, '/telemetry/battery', self._count, STREAM_QOS)

    def _count(self, _msg: BatteryState) -> None:
        self.telemetry += 1


@pytest.mark.slow
def test_player_and_validator_in_run_composed(prepared_trip):
    p = prepared_trip
    taps: list[MetricsTap] = []
    live = LiveReplay(p, extra_nodes=(lambda spec, context: taps.append(MetricsTap(context))
                                      or taps[-1],))
    dt_s, spr = rates(p.config)
    result = run_composed(p.config, p.drive, dt_s, spr, record_every=10, **live.hooks())
    assert_agrees(live.validator.snapshot(), score_run(p, result))
    tap = taps[0]
    assert tap.telemetry == p.measured.battery_time_s.size
    assert len(tap.metrics) >= 10  # 1 Hz of sim time over 12 s; the last may come after the end
    last = {kv.key: float(kv.value) for kv in tap.metrics[-1].status[0].values if kv.key != 'unit'}
    assert last['n'] > 0 and -1.0 <= last['r'] <= 1.0


@pytest.mark.slow
def test_dtwin_replay_composed_uses_player_and_validator(prepared_trip, tmp_path):
    outcome = replay_prepared(prepared_trip, 'composed', tmp_path, duration_s=5.0)
    live = outcome.live
    assert live is not None and live.player is not None and live.player.telemetry_sent > 0
    snapshot = live.validator.snapshot()
    report = outcome.report
    assert report['complete'] is True and report['compared_s'] == pytest.approx(5.0)
    assert_agrees(snapshot, report)
    assert live.validator.published >= 5

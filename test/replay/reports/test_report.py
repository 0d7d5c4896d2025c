"""report.json / report.md / PNG and outputs.mcap (complete, interrupted, cut short)."""

import json
import math

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from support.from_run import synthetic_trip_record

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.io.outputs import TOPIC_TYPES, OutputsWriter, iter_outputs
from dtwin_ros.params import build_models, load_config, rates
from dtwin_ros.replay.prepare import prepare_trip
from dtwin_ros.replay.reports.report import (
    FIGURE_NAME,
    jsonable,
    summary_table,
    tables,
    write_report,
)
from dtwin_ros.replay.scoring import REPORT_KEYS, battery_only_voltage, score_run

CONFIG = load_config()


@pytest.fixture(scope='module')
def replayed():
    prepared = prepare_trip(synthetic_trip_record(30.0, noise=0.5), CONFIG)
    dt_s, steps_per_rider = rates(prepared.config)
    result = run_fused(build_models(prepared.config), prepared.drive, dt_s, steps_per_rider,
                       record_every=10)
    return prepared, result


def test_report_files(tmp_path, replayed):
    prepared, result = replayed
    battery_only = battery_only_voltage(prepared)
    report = score_run(prepared, result, battery_only=battery_only)
    report['terminal_voltage_twin']['nrmse'] = math.nan  # written as null, not NaN
    paths = write_report(tmp_path, report, prepared, result, battery_only)
    written = json.loads(paths['json'].read_text())
    for key, inner in REPORT_KEYS.items():
        assert key in written and all(sub in written[key] for sub in inner or ())
    assert written['terminal_voltage_twin']['nrmse'] is None
    assert 'NaN' not in paths['json'].read_text()
    markdown = paths['md'].read_text()
    for title in ('Table 11', 'Table 12', 'Table 13', 'Table 14'):
        assert title in markdown
    assert '| Wh/km predicted |' in markdown and 'synthetic twin trip' in markdown
    # the energy breakdown (models/breakdown.py): in report.json and as a table in report.md
    b = written['breakdown']
    assert b['terminal_wh'] == pytest.approx(result.energy_j['battery'] / 3600.0)
    assert b['aero_wh'] > 0 and b['rolling_wh'] > 0 and b['copper_wh'] > 0
    assert '## Energy breakdown' in markdown and '| aerodynamic drag (eq. 43) |' in markdown
    assert paths['png'] == tmp_path / FIGURE_NAME
    assert paths['png'].read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_text_tables_one_row_per_trip():
    rows = [{'trip': 'a', 'complete': True, 'energy': {'error_pct': 1.234},
             'battery_power': {'r': 0.97}},
            {'trip': 'b', 'complete': False}]
    text = summary_table(rows)
    lines = [line for line in text.strip().splitlines() if not line.startswith('note: ')]
    assert len(lines) == 4 and lines[2].startswith('a ') and '1.23' in lines[2]
    assert '0.9700' in lines[2] and 'b (incomplete)' in lines[3] and ' - ' in lines[3]
    assert text.strip().splitlines()[-1] == 'note: b: incomplete, the engine stopped early, ' \
        'after - s of - s'  # why b is incomplete, under the table
    assert tables(rows).count('Trip') == 5 and 'note: b: incomplete' in tables(rows)
    assert 'note:' not in summary_table(rows, markdown=True)
    assert jsonable({'x': [np.float64('nan'), np.int64(3)]}) == {'x': [None, 3]}


def test_outputs_mcap_topics_stamps_and_values(tmp_path, replayed):
    prepared, result = replayed
    path = tmp_path / 'outputs.mcap'
    with OutputsWriter(path, prepared.config) as writer:
        writer.write_result(result)
    n = result.channels.shape[1]
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        counts = {c.topic: summary.statistics.channel_message_counts[c.id]
                  for c in summary.channels.values()}
        assert {s.name for s in summary.schemas.values()} == set(TOPIC_TYPES.values())
        assert counts == {'/battery/state': n, '/motor/joint_state': n, '/motor/dq_currents': n,
                          '/vehicle/odom': 31}
        stamps: dict[str, list[int]] = {}
        for _, channel, message, msg in reader.iter_decoded_messages():
            header_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            assert header_ns == message.log_time
            stamps.setdefault(channel.topic, []).append(header_ns)
            if channel.topic == '/battery/state' and len(stamps[channel.topic]) == 500:
                i = 499
                assert msg.voltage == pytest.approx(result['battery_voltage_v'][i], rel=1e-6)
                assert msg.current == pytest.approx(-result['battery_current_a'][i], rel=1e-6)
                assert msg.percentage == pytest.approx(result['soc'][i], rel=1e-6)
            if channel.topic == '/vehicle/odom' and len(stamps[channel.topic]) == 11:
                i = 1000  # t = 10 s
                assert header_ns == 10_000_000_000
                assert msg.twist.twist.linear.x == pytest.approx(result['vehicle_speed_mps'][i])
                assert msg.pose.pose.position.x == pytest.approx(result['distance_m'][i])
    for topic, values in stamps.items():
        assert np.all(np.diff(values) > 0), topic
    assert stamps['/battery/state'][0] == 0
    with AnyReader([path]) as bag:  # rosbags (what ros2 bag tooling uses) reads it too
        assert {c.topic: c.msgtype for c in bag.connections} == TOPIC_TYPES


def test_interrupted_write_still_leaves_an_indexed_file(tmp_path, replayed):
    prepared, result = replayed
    path = tmp_path / 'outputs.mcap'

    def interrupt(done, total):
        if done >= 2000:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt), OutputsWriter(path, prepared.config) as writer:
        writer.write_result(result, progress=interrupt)
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    assert sum(summary.statistics.channel_message_counts.values()) == writer.messages
    assert 3 * 2000 < writer.messages < 3 * result.channels.shape[1]


def test_killed_writer_file_is_readable_up_to_the_cut(tmp_path, replayed):
    prepared, result = replayed
    path = tmp_path / 'outputs.mcap'
    writer = OutputsWriter(path, prepared.config, chunk_size=16 * 1024)
    writer.write_result(result)
    writer._file.flush()  # what the OS has of a killed process: the chunks written so far
    cut = path.read_bytes()
    writer.close()
    killed = tmp_path / 'killed.mcap'
    killed.write_bytes(cut[:len(cut) - 100])  # no footer, the last record cut
    messages = list(iter_outputs(killed))
    assert 1000 < len(messages) < writer.messages
    times = [ns for _, ns, _ in messages]
    assert times == sorted(times)
    assert len(list(iter_outputs(path))) == writer.messages

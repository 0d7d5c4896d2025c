"""Trip bag I/O (docs/ARCHITECTURE.md, TRIP BAG FORMAT): round trips and bad bags."""

import json
import math
import shutil
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import MessageIndex
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer as McapRos2Writer

from dtwin_ros.errors import DtwinError
from dtwin_ros.io import bag
from dtwin_ros.io.record import (
    TOPIC_WHEEL,
    BatteryLog,
    GpsTrack,
    MotorLog,
    RiderLog,
    TripRecord,
    WindReports,
)

START_NS = 1_700_000_000_123_456_789
METADATA = {'name': 'test trip', 'description': 'unit test', 'gross_mass_kg': 229.2,
            'frontal_area_m2': 0.78, 'drag_coefficient': 0.61, 'air_density_kgpm3': 1.185,
            'initial_soc': 0.9, 'synthetic': True}


def make_trip(n: int = 250, soc: bool = False, wind: bool = True) -> TripRecord:
    t_s = np.arange(n) * 0.02  # 50 Hz, starts at 0
    k = np.arange(n)
    return TripRecord(
        gps=GpsTrack(t_s, -33.93 + 1e-6 * k, 18.86 + 2e-6 * k, 110.0 + 0.01 * t_s),
        rider=RiderLog(t_s, np.clip(np.sin(t_s), 0.0, 1.0), k % 50 == 7),
        battery=BatteryLog(t_s, 80.0 - 0.1 * t_s, 30.0 * np.sin(3 * t_s),  # charges and drains
                           0.9 - 1e-4 * k if soc else np.full(n, np.nan)),
        motor=MotorLog(t_s, 200.0 + 10.0 * np.cos(t_s)),
        wind=WindReports([0.0, 2.5], [3.0, 4.5], [90.0, 200.0]) if wind else WindReports(),
        metadata=dict(METADATA),
        start_time_ns=START_NS,
    )


def f32(values: np.ndarray) -> np.ndarray:
    return np.asarray(values, dtype=np.float32).astype(np.float64)


def assert_same_trip(read: TripRecord, trip: TripRecord) -> None:
    assert read.start_time_ns == trip.start_time_ns
    assert read.metadata == trip.metadata
    for log in ('gps', 'rider', 'battery', 'motor', 'wind'):
        np.testing.assert_array_equal(read.stamps_ns(getattr(read, log).t_s),
                                      trip.stamps_ns(getattr(trip, log).t_s))
        np.testing.assert_allclose(getattr(read, log).t_s, getattr(trip, log).t_s, atol=1e-12)
    # float64 fields are exact
    np.testing.assert_array_equal(read.gps.lat_deg, trip.gps.lat_deg)
    np.testing.assert_array_equal(read.gps.lon_deg, trip.gps.lon_deg)
    np.testing.assert_array_equal(read.gps.alt_m, trip.gps.alt_m)
    np.testing.assert_array_equal(read.motor.speed_rad_s, trip.motor.speed_rad_s)
    np.testing.assert_array_equal(read.wind.speed_mps, trip.wind.speed_mps)
    np.testing.assert_array_equal(read.wind.from_deg, trip.wind.from_deg)
    np.testing.assert_array_equal(read.rider.brake, trip.rider.brake)
    # Joy axes and BatteryState fields are float32 on the wire
    np.testing.assert_array_equal(read.rider.throttle, f32(trip.rider.throttle))
    np.testing.assert_array_equal(read.battery.voltage_v, f32(trip.battery.voltage_v))
    np.testing.assert_array_equal(read.battery.current_a, f32(trip.battery.current_a))
    np.testing.assert_array_equal(read.battery.soc, f32(trip.battery.soc))  # NaN == NaN here


@pytest.mark.parametrize('name', ['trip_bag', 'trip.mcap'])
@pytest.mark.parametrize('soc', [False, True])
def test_round_trip_directory_and_single_mcap(tmp_path, name, soc):
    trip = make_trip(soc=soc)
    path = bag.write_trip_bag(tmp_path / name, trip)
    assert_same_trip(bag.read_trip_bag(path), trip)


def test_round_trip_uncompressed_without_wind(tmp_path):
    trip = make_trip(wind=False)
    path = bag.write_trip_bag(tmp_path / 'plain', trip, compress=False)
    read = bag.read_trip_bag(path)
    assert read.wind.t_s.size == 0 and read.wind.speed_mps.size == 0
    assert_same_trip(read, trip)


def test_directory_bag_is_rosbag2_v9_mcap_with_zstd_chunks(tmp_path):
    path = bag.write_trip_bag(tmp_path / 'trip_bag', make_trip())
    metadata_yaml = (path / 'metadata.yaml').read_text()
    assert 'storage_identifier: mcap' in metadata_yaml and 'version: 9' in metadata_yaml
    with open(path / 'trip_bag.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
        decoded = {}
        for _, channel, _, message in reader.iter_decoded_messages():
            decoded.setdefault(channel.topic, message)
    assert set(decoded) == set(bag.MSGTYPES) - {TOPIC_WHEEL}  # no wheel log
    assert json.loads(decoded['/trip/metadata'].data) == METADATA


def test_single_mcap_is_indexed_one_channel_per_zstd_chunk(tmp_path):
    """The repacked single file: Foxglove/mcap summary (schemas, channels, statistics, chunk and
    metadata indexes, valid CRCs), rosbag2 metadata and QoS kept, and a message index for every
    message (rosbags' reader and Foxglove's indexed reader both need them)."""
    trip = make_trip(n=2000)
    path = bag.write_trip_bag(tmp_path / 'trip.mcap', trip)
    data = path.read_bytes()
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        metadata = list(reader.iter_metadata())
        decoded = [(c.topic, m.log_time, d) for _, c, m, d in reader.iter_decoded_messages()]
    assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
    channels = {c.topic: c for c in summary.channels.values()}
    assert set(channels) == set(bag.MSGTYPES) - {TOPIC_WHEEL}
    assert {c.message_encoding for c in channels.values()} == {'cdr'}
    assert all('offered_qos_profiles' in c.metadata for c in channels.values())
    assert 'transient_local' in channels['/trip/metadata'].metadata['offered_qos_profiles']
    assert [m.name for m in metadata] == ['rosbag2']
    assert 'storage_identifier: mcap' in metadata[0].metadata['serialized_metadata']
    stats = summary.statistics
    assert stats.message_count == len(decoded) == 1 + 4 * 2000 + 2
    assert stats.metadata_count == 1 and stats.chunk_count == len(summary.chunk_indexes)
    assert [t for _, t, _ in decoded] == sorted(t for _, t, _ in decoded)  # log-time order
    assert json.loads(decoded[0][2].data) == METADATA
    indexed = 0
    for index in summary.chunk_indexes:
        assert index.compression == 'zstd' and index.compressed_size < index.uncompressed_size
        assert len(index.message_index_offsets) == 1  # one channel per chunk
        [(channel_id, offset)] = index.message_index_offsets.items()
        assert offset == index.chunk_start_offset + index.chunk_length
        entries, rest = divmod(index.message_index_length - 15, 16)  # 15 B record head
        assert data[offset] == 0x07 and entries > 0 and rest == 0
        assert struct.unpack_from('<H', data, offset + 9)[0] == channel_id
        indexed += entries
    assert indexed == stats.message_count
    with open(path, 'rb') as stream:  # chunk and data-section CRCs
        records = list(StreamReader(stream, validate_crcs=True).records)
    assert sum(isinstance(r, MessageIndex) for r in records) == len(summary.chunk_indexes)
    summary_start, summary_offset_start, summary_crc = struct.unpack_from('<QQI', data, -8 - 20)
    footer_head = struct.pack('<BQQQ', 0x02, 20, summary_start, summary_offset_start)
    assert summary_crc == zlib.crc32(footer_head, zlib.crc32(data[summary_start:-8 - 29]))


def test_bag_current_has_ros_sign(tmp_path):
    trip = make_trip()
    path = bag.write_trip_bag(tmp_path / 'trip_bag', trip)
    ros_current = [m.message.current for m in bag.iter_messages(path, ['/telemetry/battery'])]
    # paper sign: > 0 discharging; ROS: BatteryState.current < 0 while discharging
    np.testing.assert_array_equal(ros_current, -f32(trip.battery.current_a))
    statuses = [m.message.power_supply_status
                for m in bag.iter_messages(path, ['/telemetry/battery'])]
    assert statuses[1] == 2  # sin(0.06) > 0: discharging


def test_existing_path_needs_overwrite(tmp_path):
    path = bag.write_trip_bag(tmp_path / 'trip_bag', make_trip())
    with pytest.raises(DtwinError, match='exists already'):
        bag.write_trip_bag(path, make_trip())
    bag.write_trip_bag(path, make_trip(n=100), overwrite=True)
    assert bag.read_trip_bag(path).gps.t_s.size == 100


def test_writer_rejects_bad_trip_and_writes_nothing(tmp_path):
    trip = make_trip()
    trip.battery.voltage_v[10] = np.nan
    with pytest.raises(DtwinError, match=r'bad_bag: /telemetry/battery voltage_v: 1 NaN/missing'):
        bag.write_trip_bag(tmp_path / 'bad_bag', trip)
    assert not (tmp_path / 'bad_bag').exists()


# ------------------------------------------------------------------ bags from other writers


def _header(ns: int, frame: str = 'x') -> dict:
    return {'stamp': {'sec': ns // 10**9, 'nanosec': ns % 10**9}, 'frame_id': frame}


def _foreign_messages(n: int = 20) -> dict[str, list[dict]]:
    """Plain-dict messages of every topic, as another logger would write them."""
    ns = [START_NS + 20_000_000 * i for i in range(n)]
    return {
        '/trip/metadata': [{'data': json.dumps(METADATA)}],
        '/gps/fix': [{'header': _header(t), 'status': {'status': 0, 'service': 1},
                      'latitude': -33.9, 'longitude': 18.8, 'altitude': 100.0,
                      'position_covariance': [0.0] * 9, 'position_covariance_type': 0}
                     for t in ns],
        '/telemetry/rider': [{'header': _header(t), 'axes': [0.5], 'buttons': [0]} for t in ns],
        '/telemetry/battery': [{'header': _header(t), 'voltage': 78.0, 'temperature': 25.0,
                                'current': -12.0, 'charge': math.nan, 'capacity': math.nan,
                                'design_capacity': 45.0, 'percentage': 0.8,
                                'power_supply_status': 2, 'power_supply_health': 0,
                                'power_supply_technology': 2, 'present': True,
                                'cell_voltage': [], 'cell_temperature': [], 'location': '',
                                'serial_number': ''} for t in ns],
        '/telemetry/motor': [{'header': _header(t), 'name': ['wheel', 'motor'],
                              'position': [], 'velocity': [1.0, 250.0], 'effort': []}
                             for t in ns],
    }


def write_foreign_mcap(path: Path, messages: dict[str, list[dict]],
                       types: dict[str, str] | None = None) -> Path:
    """Write a single .mcap with the mcap_ros2 writer (not rosbags, no rosbag2 metadata)."""
    types = {**bag.MSGTYPES, **(types or {})}
    with open(path, 'wb') as stream:
        writer = McapRos2Writer(stream)
        for topic, items in messages.items():
            msgdef, _ = bag.TYPESTORE.generate_msgdef(types[topic], ros_version=2)
            schema = writer.register_msgdef(types[topic], msgdef)
            for k, item in enumerate(items):
                stamp = START_NS + 20_000_000 * k
                writer.write_message(topic, schema, item, log_time=stamp, publish_time=stamp)
        writer.finish()
    return path


def test_reads_single_mcap_from_another_writer(tmp_path):
    trip = bag.read_trip_bag(write_foreign_mcap(tmp_path / 'other.mcap', _foreign_messages()))
    assert trip.start_time_ns == START_NS and trip.gps.t_s[-1] == pytest.approx(0.38)
    np.testing.assert_array_equal(trip.battery.current_a, 12.0)  # ROS -12 A -> paper +12 A
    np.testing.assert_array_equal(trip.motor.speed_rad_s, 250.0)  # joint named 'motor'
    np.testing.assert_allclose(trip.battery.soc, 0.8, rtol=1e-7)
    assert trip.wind.t_s.size == 0


@pytest.mark.parametrize('topic', bag.REQUIRED_TOPICS)
def test_missing_required_topic_names_file_and_topic(tmp_path, topic):
    messages = _foreign_messages()
    del messages[topic]
    path = write_foreign_mcap(tmp_path / 'missing.mcap', messages)
    with pytest.raises(DtwinError, match=f'missing.mcap: missing required topic {topic} '):
        bag.read_trip_bag(path)


@pytest.mark.parametrize(('topic', 'key', 'value', 'field'), [
    ('/telemetry/battery', 'voltage', math.nan, 'voltage_v'),
    ('/telemetry/battery', 'voltage', 250.0, 'voltage_v'),
    ('/telemetry/battery', 'current', 5000.0, 'current_a'),
    ('/telemetry/battery', 'percentage', 80.0, 'soc'),
    ('/telemetry/rider', 'axes', [1.5], 'throttle'),
    ('/gps/fix', 'latitude', 95.0, 'lat_deg'),
    ('/gps/fix', 'altitude', math.nan, 'alt_m'),
    ('/telemetry/motor', 'velocity', [0.0, -50.0], 'speed_rad_s'),
])
def test_bad_value_names_file_topic_and_field(tmp_path, topic, key, value, field):
    messages = _foreign_messages()
    messages[topic][5][key] = value
    path = write_foreign_mcap(tmp_path / 'bad.mcap', messages)
    with pytest.raises(DtwinError) as caught:
        bag.read_trip_bag(path)
    message = str(caught.value)
    assert f'bad.mcap: {topic} {field}: 1 ' in message and 't=0.100 s' in message
    assert '\n' not in message and caught.value.__cause__ is None


def test_wrong_type_and_bad_metadata(tmp_path):
    messages = _foreign_messages()
    messages['/telemetry/motor'] = [{'header': _header(0), 'vector': {'x': 1.0, 'y': 0.0,
                                                                     'z': 0.0}}]
    path = write_foreign_mcap(tmp_path / 'typed.mcap', messages,
                              {'/telemetry/motor': 'geometry_msgs/msg/Vector3Stamped'})
    with pytest.raises(DtwinError, match='/telemetry/motor has type geometry_msgs/msg/Vector3'):
        bag.read_trip_bag(path)
    messages = _foreign_messages()
    messages['/trip/metadata'] = [{'data': '{"gross_mass_kg": -3}'}]
    path = write_foreign_mcap(tmp_path / 'meta.mcap', messages)
    with pytest.raises(DtwinError, match='meta.mcap: /trip/metadata: gross_mass_kg'):
        bag.read_trip_bag(path)
    messages['/trip/metadata'] = [{'data': 'not json'}]
    path = write_foreign_mcap(tmp_path / 'meta2.mcap', messages)
    with pytest.raises(DtwinError, match='not valid JSON'):
        bag.read_trip_bag(path)


def test_gps_without_fix_is_skipped(tmp_path):
    messages = _foreign_messages()
    messages['/gps/fix'][0].update(status={'status': -1, 'service': 1}, latitude=math.nan)
    trip = bag.read_trip_bag(write_foreign_mcap(tmp_path / 'nofix.mcap', messages))
    assert trip.gps.t_s.size == 19 and trip.gps.t_s[0] == pytest.approx(0.02)


# ------------------------------------------------------------------ corrupt and truncated


@pytest.fixture
def good_bag(tmp_path) -> Path:
    return bag.write_trip_bag(tmp_path / 'good_bag', make_trip(n=2000))


@pytest.mark.parametrize('damage', ['half', 'tail', 'garbage', 'empty'])
def test_corrupt_or_truncated_single_mcap(tmp_path, good_bag, damage):
    data = (good_bag / 'good_bag.mcap').read_bytes()
    damaged = {'half': data[:len(data) // 2], 'tail': data[:-5],
               'garbage': b'not an mcap file at all' * 10, 'empty': b''}[damage]
    path = tmp_path / 'broken.mcap'
    path.write_bytes(damaged)
    with pytest.raises(DtwinError, match='broken.mcap: cannot read bag') as caught:
        bag.read_trip_bag(path)
    assert '\n' not in str(caught.value) and caught.value.__cause__ is None


def test_truncated_mcap_inside_directory_bag(tmp_path, good_bag):
    broken = tmp_path / 'broken_bag'
    shutil.copytree(good_bag, broken)
    (broken / 'good_bag.mcap').write_bytes((good_bag / 'good_bag.mcap').read_bytes()[:5000])
    with pytest.raises(DtwinError, match='broken_bag: cannot read bag'):
        bag.read_trip_bag(broken)


def test_not_a_bag(tmp_path):
    with pytest.raises(DtwinError, match='nowhere: no such bag'):
        bag.read_trip_bag(tmp_path / 'nowhere')
    (tmp_path / 'empty_dir').mkdir()
    with pytest.raises(DtwinError, match='empty_dir: not a bag'):
        bag.read_trip_bag(tmp_path / 'empty_dir')
    (tmp_path / 'trip.csv').write_text('a,b\n')
    with pytest.raises(DtwinError, match='trip.csv: not a bag'):
        bag.read_trip_bag(tmp_path / 'trip.csv')


def test_iter_messages_and_topics(good_bag):
    topics = bag.bag_topics(good_bag)
    assert topics == {t: ty for t, ty in bag.MSGTYPES.items() if t != TOPIC_WHEEL}
    stamps = [m.log_time_ns for m in bag.iter_messages(good_bag, ['/gps/fix'])]
    assert len(stamps) == 2000 and stamps[0] == START_NS and stamps == sorted(stamps)
    assert list(bag.iter_messages(good_bag, ['/not/there'])) == []


def test_metadata_must_be_json(tmp_path):
    trip = make_trip()
    trip.metadata['gross_mass_kg'] = np.float32(229.2)  # not a JSON number
    with pytest.raises(DtwinError, match='/trip/metadata'):
        bag.write_trip_bag(tmp_path / 'meta_bag', trip)

"""Trip bags: read and write the TRIP BAG FORMAT of docs/ARCHITECTURE.md (rosbag2, MCAP storage).

A bag is a rosbag2 directory (metadata.yaml + one .mcap) or a single .mcap file; both are read
with rosbags' AnyReader. Both are written with rosbags' rosbag2 Writer (version 9, MCAP,
zstd-compressed chunks), so `ros2 bag`, rosbags and Foxglove open them; a single .mcap file is then
repacked smaller (`_repack_mcap`: one channel per chunk, zstd level 19, same records and CDR bytes).

Inside a `TripRecord` times are seconds since the earliest stamp of the data topics (header
stamps; log times for a topic whose header stamps are all zero) and `start_time_ns` keeps that
absolute stamp, so write -> read preserves stamps to the nanosecond. Battery current uses the
paper's sign (I > 0 discharging, Section 3.1); the bag uses the ROS sign (BatteryState.current < 0
discharging); the conversion happens here, at the bag boundary, and nowhere else.
Per data topic, messages are taken in stamp order: stamps earlier than the one before are sorted
into place, repeated stamps keep the first message; both are counted in `TripRecord.stamp_issues`
(reported by `dtwin replay`, report.json `bag_stamps`).

Every problem with a bag (unreadable, truncated, missing topic, NaN, out-of-range value) raises
`DtwinError` with one line naming the file and the topic/field.
"""

from __future__ import annotations

import json
import math
import shutil
import struct
import tempfile
import zlib
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import (
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    MetadataIndex,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime as _QosTime
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from dtwin_ros.errors import DtwinError
from dtwin_ros.io.record import (
    MSGTYPES,
    OPTIONAL_TOPICS,
    REQUIRED_TOPICS,
    TOPIC_BATTERY,
    TOPIC_GPS,
    TOPIC_METADATA,
    TOPIC_MOTOR,
    TOPIC_RIDER,
    TOPIC_WHEEL,
    TOPIC_WIND,
    BatteryLog,
    GpsTrack,
    MotorLog,
    RiderLog,
    TripRecord,
    WheelLog,
    WindReports,
    validate_trip,
)

TYPESTORE = get_typestore(Stores.ROS2_KILTED)
_NAVSAT_STATUS_NO_FIX = -1


# --------------------------------------------------------------------------- writing


def _stamp(typestore: Any, ns: int) -> Any:
    header = typestore.types['std_msgs/msg/Header']
    time = typestore.types['builtin_interfaces/msg/Time']
    return lambda frame_id: header(stamp=time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
                                   frame_id=frame_id)


def _messages(trip: TripRecord) -> Iterator[tuple[int, str, Any]]:
    """(stamp ns, topic, message) for every sample, in stamp order (metadata first)."""
    T = TYPESTORE.types
    empty32 = np.zeros(0, dtype=np.float32)
    builders = {
        TOPIC_GPS: lambda i, h: T['sensor_msgs/msg/NavSatFix'](
            header=h('gps'), status=T['sensor_msgs/msg/NavSatStatus'](status=0, service=1),
            latitude=float(trip.gps.lat_deg[i]), longitude=float(trip.gps.lon_deg[i]),
            altitude=float(trip.gps.alt_m[i]), position_covariance=np.zeros(9),
            position_covariance_type=0),
        TOPIC_RIDER: lambda i, h: T['sensor_msgs/msg/Joy'](
            header=h('handlebar'), axes=np.array([trip.rider.throttle[i]], dtype=np.float32),
            buttons=np.array([int(trip.rider.brake[i])], dtype=np.int32)),
        TOPIC_BATTERY: lambda i, h: T['sensor_msgs/msg/BatteryState'](
            header=h('battery'), voltage=float(trip.battery.voltage_v[i]), temperature=math.nan,
            current=-float(trip.battery.current_a[i]),  # paper sign -> ROS sign
            charge=math.nan, capacity=math.nan, design_capacity=math.nan,
            percentage=float(trip.battery.soc[i]),
            power_supply_status=2 if trip.battery.current_a[i] > 0 else 1,
            power_supply_health=0, power_supply_technology=2, present=True,
            cell_voltage=empty32, cell_temperature=empty32, location='', serial_number=''),
        TOPIC_MOTOR: lambda i, h: T['sensor_msgs/msg/JointState'](
            header=h('motor'), name=['motor'], position=np.zeros(0),
            velocity=np.array([trip.motor.speed_rad_s[i]]), effort=np.zeros(0)),
        TOPIC_WIND: lambda i, h: T['geometry_msgs/msg/Vector3Stamped'](
            header=h('map'), vector=T['geometry_msgs/msg/Vector3'](
                x=float(trip.wind.speed_mps[i]), y=float(trip.wind.from_deg[i]), z=0.0)),
        TOPIC_WHEEL: lambda i, h: _wheel_message(T, h('path'), float(trip.wheel.speed_mps[i]),
                                                 float(trip.wheel.distance_m[i])),
    }
    logs = dict(trip.logs())
    topics = list(logs)
    stamps = [trip.stamps_ns(logs[t].t_s) for t in topics]
    all_ns = np.concatenate(stamps)
    topic_index = np.concatenate([np.full(s.size, k) for k, s in enumerate(stamps)])
    sample_index = np.concatenate([np.arange(s.size) for s in stamps])
    first_ns = int(all_ns.min())
    yield first_ns, TOPIC_METADATA, T['std_msgs/msg/String'](data=json.dumps(trip.metadata))
    for k in np.lexsort((topic_index, all_ns)):
        ns = int(all_ns[k])
        topic = topics[topic_index[k]]
        yield ns, topic, builders[topic](int(sample_index[k]), _stamp(TYPESTORE, ns))


def _wheel_message(T: Any, header: Any, speed_mps: float, distance_m: float) -> Any:
    """nav_msgs/Odometry along the path: pose.position.x = trip distance, twist.linear.x =
    wheel speed (covariances unknown: -1 on the diagonal's first element, REP 145 style)."""
    vector = T['geometry_msgs/msg/Vector3']
    point = T['geometry_msgs/msg/Point'](x=distance_m, y=0.0, z=0.0)
    pose = T['geometry_msgs/msg/Pose'](
        position=point, orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0))
    unknown = np.zeros(36)
    unknown[0] = -1.0
    twist = T['geometry_msgs/msg/Twist'](linear=vector(x=speed_mps, y=0.0, z=0.0),
                                         angular=vector(x=0.0, y=0.0, z=0.0))
    return T['nav_msgs/msg/Odometry'](
        header=header, child_frame_id='base_link',
        pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=unknown),
        twist=T['geometry_msgs/msg/TwistWithCovariance'](twist=twist, covariance=unknown))


_LATCHED = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
               _QosTime(0, 0), _QosTime(0, 0), QosLiveliness.AUTOMATIC, _QosTime(0, 0), False)


def _write_directory_bag(directory: Path, trip: TripRecord, compress: bool) -> None:
    writer = Writer(directory, version=9, storage_plugin=StoragePlugin.MCAP)
    if compress:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.set_custom_data('dtwin_trip_format', '1')
    with writer:
        connections = {
            topic: writer.add_connection(
                topic, msgtype, typestore=TYPESTORE,
                offered_qos_profiles=[_LATCHED] if topic == TOPIC_METADATA else ())
            for topic, msgtype in MSGTYPES.items()
            if topic == TOPIC_METADATA or topic in dict(trip.logs())
        }
        for ns, topic, message in _messages(trip):
            writer.write(connections[topic], ns, TYPESTORE.serialize_cdr(message, MSGTYPES[topic]))


# Chunks of the single-file form: up to this many uncompressed bytes of one channel's messages
# (each channel of a bundled trip fits in one), zstd at this level. Same-topic CDR records side by
# side at level 19 come out ~1/3 smaller than rosbags' time-interleaved 1 MiB level-3 chunks.
_CHUNK_BYTES = 4 * 1024 * 1024
_ZSTD_LEVEL = 19


class _DataWriter:
    """The magic and data section of an MCAP file: records appended to `stream`, with the
    data-section CRC and the offset of the next record."""

    def __init__(self, stream: Any) -> None:
        self.stream = stream
        stream.write(MCAP0_MAGIC)
        self.crc = zlib.crc32(MCAP0_MAGIC)
        self.offset = len(MCAP0_MAGIC)

    def put(self, *records: Any) -> int:
        """Write records; return the offset of the first."""
        builder = RecordBuilder()
        for record in records:
            record.write(builder)
        data = builder.end()
        start = self.offset
        self.stream.write(data)
        self.crc = zlib.crc32(data, self.crc)
        self.offset += len(data)
        return start


def _repack_mcap(source: Path, target: Path, compress: bool) -> None:
    """Rewrite the MCAP file rosbags wrote as `target`, smaller and fully indexed.

    Kept from `source`: the ros2 profile, every schema and channel record (with rosbags'
    'offered_qos_profiles' channel metadata), every message record (log and publish time,
    sequence and CDR bytes untouched) and the 'rosbag2' metadata record. Changed: each chunk
    holds one channel's messages (chunks of different channels overlap in time, which MCAP
    allows), compressed with zstd level `_ZSTD_LEVEL`. Message indexes stay: rosbags' reader
    counts a chunk's messages per channel from them (no index: it reads no message at all) and
    Foxglove's indexed reader rejects a chunk without them."""
    with source.open('rb') as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
        if summary is None:
            raise DtwinError(f'{source}: rosbags wrote no MCAP summary')
        metadata = list(reader.iter_metadata())
        by_channel: dict[int, list[Message]] = {cid: [] for cid in sorted(summary.channels)}
        for _, _, message in reader.iter_messages(log_time_order=False):
            by_channel[message.channel_id].append(message)
    schemas = [summary.schemas[k] for k in sorted(summary.schemas)]
    channels = [summary.channels[k] for k in sorted(summary.channels)]
    compressor = zstandard.ZstdCompressor(level=_ZSTD_LEVEL)
    chunk_indexes: list[ChunkIndex] = []
    with target.open('wb') as stream:
        out = _DataWriter(stream)
        out.put(Header(profile=header.profile,
                       library=f'dtwin_ros bagfile ({header.library} repacked)'),
                *schemas, *channels)
        for channel_id, messages in by_channel.items():
            start = 0
            while start < len(messages):
                builder, index = RecordBuilder(), MessageIndex(channel_id, [])
                stop = start
                while stop < len(messages) and (stop == start or builder.count < _CHUNK_BYTES):
                    index.records.append((messages[stop].log_time, builder.count))
                    messages[stop].write(builder)
                    stop += 1
                raw = builder.end()
                times = [m.log_time for m in messages[start:stop]]
                data = compressor.compress(raw) if compress else raw
                chunk = Chunk(compression='zstd' if compress else '', data=data,
                              message_start_time=min(times), message_end_time=max(times),
                              uncompressed_crc=zlib.crc32(raw), uncompressed_size=len(raw))
                chunk_start = out.put(chunk)
                index_start = out.put(index)
                chunk_indexes.append(ChunkIndex(
                    message_start_time=chunk.message_start_time,
                    message_end_time=chunk.message_end_time, chunk_start_offset=chunk_start,
                    chunk_length=index_start - chunk_start,
                    message_index_offsets={channel_id: index_start},
                    message_index_length=out.offset - index_start,
                    compression=chunk.compression, compressed_size=len(data),
                    uncompressed_size=len(raw)))
                start = stop
        metadata_indexes = []
        for record in metadata:
            offset = out.put(record)
            metadata_indexes.append(MetadataIndex(offset=offset, length=out.offset - offset,
                                                  name=record.name))
        out.put(DataEnd(data_section_crc=out.crc))
        counts = {cid: len(messages) for cid, messages in by_channel.items()}
        every = [m.log_time for messages in by_channel.values() for m in messages]
        statistics = Statistics(
            message_count=len(every), schema_count=len(schemas), channel_count=len(channels),
            attachment_count=0, metadata_count=len(metadata), chunk_count=len(chunk_indexes),
            message_start_time=min(every, default=0), message_end_time=max(every, default=0),
            channel_message_counts=counts)
        summary_start = out.offset
        builder = RecordBuilder()
        offsets: list[SummaryOffset] = []
        groups = ((Opcode.SCHEMA, schemas), (Opcode.CHANNEL, channels),
                  (Opcode.STATISTICS, [statistics]), (Opcode.CHUNK_INDEX, chunk_indexes),
                  (Opcode.METADATA_INDEX, metadata_indexes))
        for opcode, records in groups:
            if records:
                group_start = builder.count
                for record in records:
                    record.write(builder)
                offsets.append(SummaryOffset(group_opcode=opcode,
                                             group_start=summary_start + group_start,
                                             group_length=builder.count - group_start))
        summary_offset_start = summary_start + builder.count
        for offset_record in offsets:
            offset_record.write(builder)
        summary_data = builder.end()
        # the footer CRC covers the summary and the footer's opcode, length and two offsets
        footer_crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 20, summary_start,
                                            summary_offset_start), zlib.crc32(summary_data))
        stream.write(summary_data)
        builder = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
               summary_crc=footer_crc).write(builder)
        stream.write(builder.end())
        stream.write(MCAP0_MAGIC)


def write_trip_bag(
    path: str | Path, trip: TripRecord, compress: bool = True, overwrite: bool = False
) -> Path:
    """Write `trip` as a rosbag2 bag (a directory), or as a single MCAP file if `path` ends in
    .mcap. The trip is validated first: a bad trip never becomes a bag. Returns the path."""
    path = Path(path)
    validate_trip(trip, str(path))
    if path.exists():
        if not overwrite:
            raise DtwinError(f'{path}: exists already (pass overwrite to replace it)')
        if path.is_dir() and (path / 'metadata.yaml').exists():
            shutil.rmtree(path)
        elif path.is_file() and path.suffix == '.mcap':
            path.unlink()
        else:
            raise DtwinError(f'{path}: exists and is not a bag; not replacing it')
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix != '.mcap':
        _write_directory_bag(path, trip, compress)
        return path
    with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
        directory = Path(tmp) / path.stem
        _write_directory_bag(directory, trip, compress)
        packed = Path(tmp) / path.name
        _repack_mcap(directory / f'{path.stem}.mcap', packed, compress)
        shutil.move(packed, path)
    return path


# --------------------------------------------------------------------------- reading


class BagMessage(NamedTuple):
    """One deserialized message: topic, ROS type, bag log time (ns), message object."""

    topic: str
    msgtype: str
    log_time_ns: int
    message: Any


def _one_line(exc: BaseException) -> str:
    return ' '.join(str(exc).split()) or type(exc).__name__


def _storage_path(path: Path) -> Path:
    if not path.exists():
        raise DtwinError(f'{path}: no such bag (expected a rosbag2 directory or a .mcap file)')
    if path.is_dir() and not (path / 'metadata.yaml').exists():
        mcaps = sorted(path.glob('*.mcap'))
        if len(mcaps) != 1:
            raise DtwinError(f'{path}: not a bag (no metadata.yaml and not exactly one .mcap)')
        return mcaps[0]
    if path.is_file() and path.suffix == '.db3':
        if not (path.parent / 'metadata.yaml').exists():
            raise DtwinError(f'{path}: a sqlite3 bag needs its metadata.yaml beside it; '
                             'give the rosbag2 directory')
        return path.parent
    if path.is_file() and path.suffix != '.mcap':
        raise DtwinError(f'{path}: not a bag (expected a rosbag2 directory or a .mcap file)')
    return path


def iter_messages(path: str | Path, topics: Sequence[str] | None = None) -> Iterator[BagMessage]:
    """Yield the deserialized messages of a bag (all topics, or `topics`) in log-time order."""
    path = Path(path)
    storage = _storage_path(path)
    try:
        with AnyReader([storage], default_typestore=TYPESTORE) as reader:
            wanted = [c for c in reader.connections if topics is None or c.topic in topics]
            if not wanted:  # rosbags reads every connection when given none
                return
            for connection, log_time_ns, raw in reader.messages(connections=wanted):
                yield BagMessage(connection.topic, connection.msgtype, log_time_ns,
                                 reader.deserialize(raw, connection.msgtype))
    except DtwinError:
        raise
    except Exception as exc:  # rosbags, zstd, struct, OS errors: one line, no traceback
        raise DtwinError(f'{path}: cannot read bag (corrupt or truncated?): {_one_line(exc)}'
                         ) from None


def bag_topics(path: str | Path) -> dict[str, str]:
    """{topic: message type} of a bag."""
    path = Path(path)
    storage = _storage_path(path)
    try:
        with AnyReader([storage], default_typestore=TYPESTORE) as reader:
            return {c.topic: c.msgtype for c in reader.connections}
    except Exception as exc:
        raise DtwinError(f'{path}: cannot read bag (corrupt or truncated?): {_one_line(exc)}'
                         ) from None


def in_stamp_order(ns: np.ndarray, values: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
    """A topic's messages in stamp order: `out_of_order` counts stamps earlier than the one
    before them in the bag (sorted into place), `repeated` counts stamps equal to an earlier
    one (dropped; the first message with that stamp is kept)."""
    out_of_order = int(np.count_nonzero(np.diff(ns) < 0))
    order = np.argsort(ns, kind='stable')
    ns, values = ns[order], values[order]
    keep = np.ones(ns.size, dtype=bool)
    keep[1:] = ns[1:] != ns[:-1]
    repeated = int(ns.size - np.count_nonzero(keep))
    return ns[keep], values[keep], {'repeated': repeated, 'out_of_order': out_of_order}


def _row(topic: str, msg: Any, where: str) -> tuple[float, ...] | None:
    """The numbers of one message, or None to skip it (a NavSatFix without a fix)."""
    if topic == TOPIC_GPS:
        if msg.status.status == _NAVSAT_STATUS_NO_FIX:
            return None
        return msg.latitude, msg.longitude, msg.altitude
    if topic == TOPIC_RIDER:
        if len(msg.axes) < 1 or len(msg.buttons) < 1:
            raise DtwinError(f'{where}: needs axes[0] (throttle) and buttons[0] (brake)')
        if msg.buttons[0] not in (0, 1):
            raise DtwinError(f'{where}: buttons[0] (brake) = {msg.buttons[0]}, expected 0 or 1')
        return float(msg.axes[0]), float(msg.buttons[0])
    if topic == TOPIC_BATTERY:
        return msg.voltage, -msg.current, msg.percentage  # ROS sign -> paper sign
    if topic == TOPIC_MOTOR:
        names = list(msg.name)
        index = names.index('motor') if 'motor' in names else 0
        if len(msg.velocity) <= index:
            raise DtwinError(f'{where}: no velocity for joint {"motor" if names else 0}')
        return (float(msg.velocity[index]),)
    if topic == TOPIC_WHEEL:
        return msg.twist.twist.linear.x, msg.pose.pose.position.x
    return msg.vector.x, msg.vector.y


_ROW_WIDTH = {TOPIC_GPS: 3, TOPIC_RIDER: 2, TOPIC_BATTERY: 3, TOPIC_MOTOR: 1, TOPIC_WIND: 2,
              TOPIC_WHEEL: 2}


def read_trip_bag(path: str | Path) -> TripRecord:
    """Read and validate a trip bag (rosbag2 directory or .mcap file) -> TripRecord."""
    path = Path(path)
    types = bag_topics(path)
    for topic in (*REQUIRED_TOPICS, *OPTIONAL_TOPICS):
        if topic in types and types[topic] != MSGTYPES[topic]:
            raise DtwinError(f'{path}: {topic} has type {types[topic]}, expected {MSGTYPES[topic]}')
        if topic not in types and topic in REQUIRED_TOPICS:
            raise DtwinError(f'{path}: missing required topic {topic} ({MSGTYPES[topic]})')
    if TOPIC_RIDER not in types and TOPIC_WHEEL not in types:
        raise DtwinError(f'{path}: neither {TOPIC_RIDER} (throttle) nor {TOPIC_WHEEL} (wheel '
                         'speed): nothing to ride the twin with')
    rows: dict[str, list[tuple[float, ...]]] = {t: [] for t in MSGTYPES if t != TOPIC_METADATA}
    header_ns: dict[str, list[int]] = {t: [] for t in rows}
    log_ns: dict[str, list[int]] = {t: [] for t in rows}
    metadata_text: str | None = None
    for topic, _, log_time_ns, msg in iter_messages(path, list(MSGTYPES)):
        if topic == TOPIC_METADATA:
            metadata_text = msg.data if metadata_text is None else metadata_text
            continue
        row = _row(topic, msg, f'{path}: {topic}')
        if row is not None:
            rows[topic].append(row)
            header_ns[topic].append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            log_ns[topic].append(log_time_ns)
    if metadata_text is None:
        raise DtwinError(f'{path}: {TOPIC_METADATA}: no message')
    try:
        metadata = json.loads(metadata_text)
    except json.JSONDecodeError as exc:
        raise DtwinError(f'{path}: {TOPIC_METADATA}: not valid JSON ({exc.msg})') from None
    for topic in (*REQUIRED_TOPICS[1:], *OPTIONAL_TOPICS):
        if topic == TOPIC_WIND or topic not in types:
            continue
        if not rows[topic]:
            raise DtwinError(f'{path}: {topic}: no messages' +
                             (' with a GPS fix' if topic == TOPIC_GPS else ''))
    stamps: dict[str, np.ndarray] = {}
    for topic in rows:
        ns = np.array(header_ns[topic], dtype=np.int64)
        stamps[topic] = ns if np.any(ns != 0) else np.array(log_ns[topic], dtype=np.int64)
    start_ns = int(min(s.min() for s in stamps.values() if s.size))
    columns: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    issues: dict[str, dict[str, int]] = {}
    for topic, ns in stamps.items():
        if topic not in types and topic != TOPIC_WIND:
            continue
        values = np.array(rows[topic], dtype=np.float64).reshape(ns.size, _ROW_WIDTH[topic])
        ns, values, issues[topic] = in_stamp_order(ns, values)
        columns[topic] = ((ns - start_ns) / 1e9, values)

    def log(topic: str, build: Any) -> Any:
        return build(*columns[topic]) if topic in columns else None

    trip = TripRecord(
        gps=log(TOPIC_GPS, lambda t, g: GpsTrack(t, g[:, 0], g[:, 1], g[:, 2])),
        rider=log(TOPIC_RIDER, lambda t, r: RiderLog(t, r[:, 0], r[:, 1] > 0.5)),
        battery=log(TOPIC_BATTERY, lambda t, b: BatteryLog(t, b[:, 0], b[:, 1], b[:, 2])),
        motor=log(TOPIC_MOTOR, lambda t, m: MotorLog(t, m[:, 0])),
        wind=log(TOPIC_WIND, lambda t, w: WindReports(t, w[:, 0], w[:, 1])),
        metadata=metadata,
        start_time_ns=start_ns,
        stamp_issues=issues,
        wheel=log(TOPIC_WHEEL, lambda t, w: WheelLog(t, w[:, 0], w[:, 1])),
    )
    validate_trip(trip, str(path))
    return trip

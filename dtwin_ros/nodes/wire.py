"""CDR (XCDR1, little-endian) encoding of the fast-loop messages, for raw publish/subscribe.

Building and deserialising rclpy message objects costs most of a 1 kHz step in Python (a
BatteryState has a dozen fields and a nested Header); the fast topics are therefore published and
taken as serialized bytes, packed and unpacked here with `struct`. The bytes are exactly what
rclpy.serialization produces for the same message (test/nodes/test_wire.py checks both ways), so
any other ROS 2 node reads and writes these topics with the ordinary message types. Decoders
accept any frame_id and trailing arrays, so foreign publishers (a real BMS) work too.

Layouts (offsets after the 4-byte encapsulation header, CDR alignment to the field size):
  std_msgs/Header: int32 sec, uint32 nanosec, string frame_id (uint32 length incl. NUL, bytes).
"""

from __future__ import annotations

import struct

from dtwin_ros.errors import DtwinError

ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR, little-endian
NS_PER_S = 1_000_000_000

_ONE = b'\x01\x00\x00\x00'
_SIX = b'\x06\x00\x00\x00'
_STAMP = struct.Struct('<iI')
_U32 = struct.Struct('<I')
_F64 = struct.Struct('<d')
_3F64 = struct.Struct('<ddd')
_7F32 = struct.Struct('<7f')
# Empty frame_id: length 1, NUL, 3 padding bytes; then what follows is 8-aligned.
_VECTOR3_STAMPED = struct.Struct('<4siII4xddd')
_BATTERY_STATE = struct.Struct('<4siII4x7f4BIII4xI1x')
_JOINT_STATE = struct.Struct('<4siII4xII6sxxIxxxxdIxxxxdIxxxxd')


def stamp_ns_of(data: bytes) -> int:
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return sec * NS_PER_S + nanosec


def _check(data: bytes, what: str) -> None:
    if data[:2] != ENCAPSULATION[:2]:
        raise DtwinError(f'{what}: unsupported CDR encapsulation {data[:4].hex()} '
                         '(expected little-endian XCDR1)')


def _after_header(data: bytes) -> int:
    """Offset (relative to the encapsulation) just after the Header's frame_id."""
    (length,) = _U32.unpack_from(data, 12)
    return 12 + length


def _align(rel: int, size: int) -> int:
    return (rel + size - 1) & ~(size - 1)


# ---- geometry_msgs/Vector3Stamped ---------------------------------------------------------------

def encode_vector3_stamped(t_ns: int, x: float, y: float, z: float) -> bytes:
    sec, nanosec = divmod(t_ns, NS_PER_S)
    return _VECTOR3_STAMPED.pack(ENCAPSULATION, sec, nanosec, 1, x, y, z)


def decode_vector3_stamped(data: bytes) -> tuple[float, float, float]:
    if len(data) == _VECTOR3_STAMPED.size and data[12:16] == _ONE:
        return _3F64.unpack_from(data, 20)
    _check(data, 'Vector3Stamped')
    return _3F64.unpack_from(data, 4 + _align(_after_header(data), 8))


# ---- sensor_msgs/BatteryState (voltage ... percentage, status, health, technology, present) ----

def encode_battery_state(t_ns: int, voltage_v: float, current: float, charge_ah: float,
                         capacity_ah: float, percentage: float, status: int,
                         temperature_c: float = float('nan'), technology: int = 2,
                         present: bool = True) -> bytes:
    """current in ROS sign (BatteryState's own convention); no cells, location or serial."""
    sec, nanosec = divmod(t_ns, NS_PER_S)
    return _BATTERY_STATE.pack(ENCAPSULATION, sec, nanosec, 1, voltage_v, temperature_c, current,
                               charge_ah, capacity_ah, capacity_ah, percentage, status, 0,
                               technology, 1 if present else 0, 0, 0, 1, 1)


def decode_battery_state(data: bytes) -> tuple[float, float, float]:
    """(voltage V, current A in ROS sign, percentage 0-1), the float32 values widened."""
    if len(data) == _BATTERY_STATE.size and data[12:16] == _ONE:
        v, _, i, _, _, _, soc = _7F32.unpack_from(data, 20)
        return v, i, soc
    _check(data, 'BatteryState')
    v, _, i, _, _, _, soc = _7F32.unpack_from(data, 4 + _align(_after_header(data), 4))
    return v, i, soc


def decode_battery_temperature(data: bytes) -> float:
    """The temperature field, deg C (float32 widened; NaN when not measured)."""
    if len(data) == _BATTERY_STATE.size and data[12:16] == _ONE:
        return _7F32.unpack_from(data, 20)[1]
    _check(data, 'BatteryState')
    return _7F32.unpack_from(data, 4 + _align(_after_header(data), 4))[1]


# ---- sensor_msgs/JointState with one joint ------------------------------------------------------

def encode_joint_state(t_ns: int, position: float, velocity: float, effort: float,
                       name: bytes = b'motor') -> bytes:
    if len(name) != 5:
        return _encode_joint_state_any(t_ns, position, velocity, effort, name)
    sec, nanosec = divmod(t_ns, NS_PER_S)
    return _JOINT_STATE.pack(ENCAPSULATION, sec, nanosec, 1, 1, 6, name, 1, position, 1,
                             velocity, 1, effort)


def _encode_joint_state_any(t_ns: int, position: float, velocity: float, effort: float,
                            name: bytes) -> bytes:
    sec, nanosec = divmod(t_ns, NS_PER_S)
    out = bytearray(ENCAPSULATION + struct.pack('<iII', sec, nanosec, 1) + b'\x00')
    _pad(out, 4)
    out += struct.pack('<II', 1, len(name) + 1) + name + b'\x00'
    for value in (position, velocity, effort):
        _pad(out, 4)
        out += _U32.pack(1)
        _pad(out, 8)
        out += _F64.pack(value)
    return bytes(out)


def _pad(out: bytearray, size: int) -> None:
    out += b'\x00' * (_align(len(out) - 4, size) - (len(out) - 4))


def decode_joint_state(data: bytes) -> tuple[float, float, float]:
    """(position, velocity, effort) of the first joint; effort 0 when not given."""
    if len(data) == _JOINT_STATE.size and data[12:16] == _ONE and data[24:28] == _SIX:
        return _F64.unpack_from(data, 44)[0], _F64.unpack_from(data, 60)[0], \
            _F64.unpack_from(data, 76)[0]
    _check(data, 'JointState')
    rel = _align(_after_header(data), 4)
    (n_names,) = _U32.unpack_from(data, 4 + rel)
    rel += 4
    for _ in range(n_names):
        rel = _align(rel, 4)
        (length,) = _U32.unpack_from(data, 4 + rel)
        rel += 4 + length
    values = []
    for _ in range(3):
        rel = _align(rel, 4)
        (count,) = _U32.unpack_from(data, 4 + rel)
        rel += 4
        if count:
            rel = _align(rel, 8)
            values.append(_F64.unpack_from(data, 4 + rel)[0])
        else:
            values.append(None)
        rel += 8 * count
    if values[0] is None or values[1] is None:
        raise DtwinError('JointState: expected position and velocity of joint "motor"')
    return values[0], values[1], values[2] if values[2] is not None else 0.0

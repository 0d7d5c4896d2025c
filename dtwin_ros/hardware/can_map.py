"""The CAN signal map: which DBC signal feeds which field of which twin topic (no rclpy).

Input: a DBC file (cantools) and a signal-map YAML (config/can/*.yaml documents every key):

    frames:
      BMS_Pack:                  # a message of the DBC
        direction: read          # read: bus -> twin topic; write: twin topic -> bus
        period_s: 0.01           # expected period; watchdog: period_s x watchdog factor
        signals:
          BMS_PackVoltage: {topic: /battery/state, field: voltage_v, min: 50.0, max: 84.0}
          BMS_PackCurrent: {topic: /battery/state, field: current_a, sign: 1, scale: 1.0}
          BMS_MaxDischargeCurrent: {value: 200.0}   # write only: a constant

Output: a CanMap of FrameRules. field = sign * scale * DBC physical value (read); the inverse on
write. Fields are the twin's quantities in their units (TOPIC_FIELDS); currents in the paper's
sign (+ = discharge), which nodes/contract.py converts to the ROS sign, once. `min`/`max` are
limits in field units (e.g. the pack's voltage window) on top of the DBC's own [min|max].
Every mistake (file, frame, signal, key) is a DtwinError of one line naming it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from dtwin_ros.errors import DtwinError
from dtwin_ros.textfile import read_text

# Fields a topic carries, per direction (units in the names; currents paper sign, + = discharge).
TOPIC_FIELDS: dict[tuple[str, str], tuple[str, ...]] = {
    ('read', '/battery/state'): ('voltage_v', 'current_a', 'soc', 'temperature_c'),
    ('read', '/telemetry/battery'): ('voltage_v', 'current_a'),
    ('read', '/telemetry/motor'): ('speed_rpm', 'torque_nm'),
    ('read', '/telemetry/motor_currents'): ('i_a_a', 'i_b_a', 'i_c_a'),
    ('read', '/controller/dc_bus'): ('current_a', 'voltage_v'),  # HIL: a bench controller's draw
    ('write', '/battery/state'): ('voltage_v', 'current_a', 'soc'),
    ('write', '/controller/torque'): ('torque_ref_nm', 'torque_cmd_nm'),
    ('write', '/motor/joint_state'): ('speed_rpm', 'torque_nm'),
}
# A topic read from the bus needs these fields mapped (the rest are optional).
REQUIRED_FIELDS: dict[str, tuple[str, ...]] = {
    '/battery/state': ('voltage_v', 'current_a'),
    '/telemetry/battery': ('voltage_v', 'current_a'),
    '/telemetry/motor': ('speed_rpm',),
    '/controller/dc_bus': ('current_a',),
}
SIGNAL_KEYS = {'topic', 'field', 'scale', 'sign', 'min', 'max', 'value'}
FRAME_KEYS = {'direction', 'period_s', 'signals'}


@dataclass(frozen=True)
class SignalRule:
    signal: str
    topic: str  # '' for a constant (write only)
    field: str
    factor: float  # sign * scale: field = factor * DBC value
    low: float | None  # limits in field units (the map's min/max)
    high: float | None
    dbc_low: float | None  # the DBC's [min|max], in DBC units
    dbc_high: float | None
    resolution: float  # the DBC's scale, in field units
    value: float | None = None  # a constant (write only)


@dataclass(frozen=True)
class FrameRule:
    name: str
    frame_id: int
    extended: bool
    length: int  # bytes, as the DBC has it
    direction: str
    period_s: float
    signals: tuple[SignalRule, ...]
    message: Any  # the cantools Message

    @property
    def topics(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(s.topic for s in self.signals if s.topic))

    def signal_names(self) -> str:
        return ', '.join(s.signal for s in self.signals)


@dataclass(frozen=True)
class CanMap:
    dbc_path: Path
    map_path: Path
    frames: tuple[FrameRule, ...]

    def reads(self) -> tuple[FrameRule, ...]:
        return tuple(f for f in self.frames if f.direction == 'read')

    def writes(self) -> tuple[FrameRule, ...]:
        return tuple(f for f in self.frames if f.direction == 'write')

    def by_id(self) -> dict[tuple[int, bool], FrameRule]:
        return {(f.frame_id, f.extended): f for f in self.reads()}

    def topics(self, direction: str) -> tuple[str, ...]:
        return tuple(dict.fromkeys(t for f in self.frames if f.direction == direction
                                   for t in f.topics))

    def frames_for(self, topic: str, direction: str = 'read') -> tuple[FrameRule, ...]:
        return tuple(f for f in self.frames if f.direction == direction and topic in f.topics)


def load_dbc(path: str | Path) -> Any:
    """The cantools database of `path`; a missing or corrupt file is one DtwinError line."""
    import cantools

    p = Path(path)
    if not p.is_file():
        raise DtwinError(f'{p}: DBC file not found')
    try:
        return cantools.database.load_file(str(p), database_format='dbc', strict=True)
    except Exception as exc:  # cantools raises ParseError, ValueError, UnicodeError ...
        detail = ' '.join(str(exc).split())[:160] or type(exc).__name__
        raise DtwinError(f'{p}: not a valid DBC file ({detail})') from None


def load_map(map_path: str | Path, dbc_path: str | Path) -> CanMap:
    """Read the signal map and check it against the DBC (every frame and signal it names)."""
    mp = Path(map_path)
    text = read_text(mp, 'signal map')
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise DtwinError(f'{mp}: not valid YAML ({" ".join(str(exc).split())[:120]})') from None
    if not isinstance(doc, dict) or not isinstance(doc.get('frames'), dict) or not doc['frames']:
        raise DtwinError(f'{mp}: expected a mapping "frames:" of DBC message names')
    db = load_dbc(dbc_path)
    frames = tuple(_frame(mp, Path(dbc_path), db, name, spec)
                   for name, spec in doc['frames'].items())
    _check_required(mp, frames)
    return CanMap(Path(dbc_path), mp, frames)


def _frame(mp: Path, dbc: Path, db: Any, name: str, spec: Any) -> FrameRule:
    where = f'{mp}: frames.{name}'
    if not isinstance(spec, dict):
        raise DtwinError(f'{where}: expected a mapping')
    unknown = set(spec) - FRAME_KEYS
    if unknown:
        raise DtwinError(f'{where}: unknown key {sorted(unknown)[0]!r} (expected '
                         + ', '.join(sorted(FRAME_KEYS)) + ')')
    try:
        message = db.get_message_by_name(name)
    except KeyError:
        raise DtwinError(f'{where}: message {name} is not in {dbc}') from None
    direction = spec.get('direction')
    if direction not in ('read', 'write'):
        raise DtwinError(f'{where}.direction: expected read or write, got {direction!r}')
    period_s = _number(f'{where}.period_s', spec.get('period_s'))
    if period_s <= 0.0:
        raise DtwinError(f'{where}.period_s: must be > 0, got {period_s:g}')
    signals = spec.get('signals')
    if not isinstance(signals, dict) or not signals:
        raise DtwinError(f'{where}.signals: expected a mapping of DBC signal names')
    rules = tuple(_signal(f'{where}.signals.{sig}', dbc, message, direction, sig, s)
                  for sig, s in signals.items())
    return FrameRule(name, int(message.frame_id), bool(message.is_extended_frame),
                     int(message.length), direction, period_s, rules, message)


def _signal(where: str, dbc: Path, message: Any, direction: str, name: str,
            spec: Any) -> SignalRule:
    if not isinstance(spec, dict):
        raise DtwinError(f'{where}: expected a mapping (topic, field, ...)')
    unknown = set(spec) - SIGNAL_KEYS
    if unknown:
        raise DtwinError(f'{where}: unknown key {sorted(unknown)[0]!r}')
    try:
        sig = message.get_signal_by_name(name)
    except KeyError:
        raise DtwinError(f'{where}: signal {name} is not in message {message.name} of '
                         f'{dbc}') from None
    scale = _number(f'{where}.scale', spec.get('scale', 1.0))
    sign = _number(f'{where}.sign', spec.get('sign', 1))
    if sign not in (1.0, -1.0) or scale == 0.0:
        raise DtwinError(f'{where}: sign must be 1 or -1 and scale non-zero')
    low = None if spec.get('min') is None else _number(f'{where}.min', spec['min'])
    high = None if spec.get('max') is None else _number(f'{where}.max', spec['max'])
    dbc_low = None if sig.minimum is None else float(sig.minimum)
    dbc_high = None if sig.maximum is None else float(sig.maximum)
    resolution = abs(scale * float(sig.scale))
    if 'value' in spec:
        if direction != 'write' or 'topic' in spec:
            raise DtwinError(f'{where}.value: a constant is for write frames, without a topic')
        return SignalRule(name, '', '', sign * scale, low, high, dbc_low, dbc_high, resolution,
                          _number(f'{where}.value', spec['value']))
    topic, field = spec.get('topic'), spec.get('field')
    fields = TOPIC_FIELDS.get((direction, topic))
    if fields is None:
        known = ', '.join(sorted({t for d, t in TOPIC_FIELDS if d == direction}))
        raise DtwinError(f'{where}.topic: cannot {direction} {topic!r} (known: {known})')
    if field not in fields:
        raise DtwinError(f'{where}.field: {topic} has no field {field!r} (expected '
                         + ', '.join(fields) + ')')
    return SignalRule(name, topic, field, sign * scale, low, high, dbc_low, dbc_high,
                      resolution)


def _check_required(mp: Path, frames: tuple[FrameRule, ...]) -> None:
    mapped: dict[str, set[str]] = {}
    for f in frames:
        if f.direction == 'read':
            for s in f.signals:
                mapped.setdefault(s.topic, set()).add(s.field)
    for topic, have in mapped.items():
        missing = [f for f in REQUIRED_FIELDS.get(topic, ()) if f not in have]
        if missing:
            raise DtwinError(f'{mp}: {topic} is read but no signal gives its '
                             + ', '.join(missing))


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DtwinError(f'{where}: expected a number, got {value!r}')
    return float(value)

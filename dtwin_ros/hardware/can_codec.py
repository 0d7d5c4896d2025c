"""CAN frames <-> twin fields through a FrameRule (hardware/can_map.py), and the frame watchdog.
No rclpy.

decode(rule, data) -> Decoded: the frame's fields {(topic, field): value} in field units, and the
out-of-range flags (DBC [min|max] and the map's limits), one text each; a flagged signal is left
out of the values (never passed on). A frame whose length is not the DBC's raises FrameError.
encode(rule, fields) -> (bytes, flags): a value outside the DBC range or the map's limits is
flagged and clamped to the range (a frame always goes out well formed).
Watchdog: a frame unseen for longer than period_s x factor (before its first frame: the start
grace) is stale; stale() names the frame and its signals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from dtwin_ros.errors import DtwinError
from dtwin_ros.hardware.can_map import FrameRule, SignalRule


class FrameError(DtwinError):
    """A frame that cannot be decoded (wrong length, bad bits)."""


@dataclass
class Decoded:
    values: dict[tuple[str, str], float] = field(default_factory=dict)
    flags: list[str] = field(default_factory=list)


def _range_flag(rule: FrameRule, s: SignalRule, dbc_value: float, value: float) -> str | None:
    if not math.isfinite(value):
        return f'{rule.name}.{s.signal} = {value} is not finite'
    if s.dbc_low is not None and dbc_value < s.dbc_low - 1e-9 \
            or s.dbc_high is not None and dbc_value > s.dbc_high + 1e-9:
        return (f'{rule.name}.{s.signal} = {dbc_value:g} outside the DBC range '
                f'[{s.dbc_low:g}|{s.dbc_high:g}]')
    if s.low is not None and value < s.low or s.high is not None and value > s.high:
        lo = '-inf' if s.low is None else f'{s.low:g}'
        hi = 'inf' if s.high is None else f'{s.high:g}'
        return f'{rule.name}.{s.signal} -> {s.field} = {value:g} outside the limits [{lo}|{hi}]'
    return None


def decode(rule: FrameRule, data: bytes | bytearray) -> Decoded:
    if len(data) != rule.length:
        raise FrameError(f'frame {rule.name} (0x{rule.frame_id:X}): {len(data)} bytes, the DBC '
                         f'says {rule.length}')
    try:
        physical = rule.message.decode(bytes(data), decode_choices=False, scaling=True)
    except Exception as exc:  # cantools DecodeError and friends
        raise FrameError(f'frame {rule.name} (0x{rule.frame_id:X}): {exc}') from None
    out = Decoded()
    for s in rule.signals:
        dbc_value = float(physical[s.signal])
        value = s.factor * dbc_value
        flag = _range_flag(rule, s, dbc_value, value)
        if flag is None:
            out.values[(s.topic, s.field)] = value
        else:
            out.flags.append(flag)
    return out


def encode(rule: FrameRule, fields: dict[str, float]) -> tuple[bytes, list[str]]:
    """`fields`: field -> value of the frame's topic(s) (constants come from the map)."""
    physical: dict[str, float] = {}
    flags: list[str] = []
    for sig in rule.message.signals:  # unmapped signals of the message go out as 0
        physical[sig.name] = 0.0 if (sig.minimum or 0.0) <= 0.0 <= (sig.maximum or 0.0) \
            else float(sig.minimum or 0.0)
    for s in rule.signals:
        value = s.value if s.value is not None else fields.get(s.field, math.nan)
        if not math.isfinite(value):
            flags.append(f'{rule.name}.{s.signal}: no finite {s.field or "value"} to send')
            continue
        dbc_value = value / s.factor
        flag = _range_flag(rule, s, dbc_value, value)
        if flag is not None:
            flags.append(flag)
            value = min(max(value, -math.inf if s.low is None else s.low),
                        math.inf if s.high is None else s.high)
            dbc_value = value / s.factor
            dbc_value = min(max(dbc_value, -math.inf if s.dbc_low is None else s.dbc_low),
                            math.inf if s.dbc_high is None else s.dbc_high)
        physical[s.signal] = dbc_value
    data = rule.message.encode(physical, scaling=True, padding=False, strict=False)
    return bytes(data), flags


@dataclass
class Stale:
    frame: str
    signals: str
    age_s: float
    limit_s: float

    def text(self) -> str:
        seen = 'never received' if math.isinf(self.age_s) else \
            f'not received for {self.age_s:.3f} s'
        return (f'watchdog: frame {self.frame} ({self.signals}) {seen}, limit '
                f'{self.limit_s:g} s')


class Watchdog:
    """Bookkeeping of when each read frame was last seen (time in s, any monotonic clock)."""

    def __init__(self, frames: tuple[FrameRule, ...], factor: float, start_grace_s: float) -> None:
        if factor <= 0.0:
            raise DtwinError(f'watchdog factor must be > 0, got {factor:g}')
        self.rules = {f.name: f for f in frames}
        self.factor = float(factor)
        self.start_grace_s = float(start_grace_s)
        self.started_s = math.nan
        self.last_s: dict[str, float] = {}

    def limit_s(self, name: str) -> float:
        return self.rules[name].period_s * self.factor

    def start(self, now_s: float) -> None:
        self.started_s = now_s
        self.last_s.clear()

    def seen(self, name: str, now_s: float) -> None:
        self.last_s[name] = now_s

    def stale(self, now_s: float) -> list[Stale]:
        out = []
        for name, rule in self.rules.items():
            last = self.last_s.get(name)
            if last is None:
                if now_s - self.started_s > self.start_grace_s:
                    out.append(Stale(name, rule.signal_names(), math.inf, self.start_grace_s))
                continue
            age_s = now_s - last
            if age_s > self.limit_s(name):
                out.append(Stale(name, rule.signal_names(), age_s, self.limit_s(name)))
        return out

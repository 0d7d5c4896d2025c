"""Test doubles on the other end of a CAN bus: a simulated BMS (frames encoded from a recorded
battery run) and an SLCAN peer (the serial side of a USB-CAN adapter) on a pseudo-terminal."""

from __future__ import annotations

import os
import select
import threading
import time
import tty
from pathlib import Path

import numpy as np

from dtwin_ros.hardware.can_codec import encode
from dtwin_ros.hardware.can_map import load_map

CAN = Path(__file__).resolve().parents[3] / 'config' / 'can'
DBC = CAN / 'generic.dbc'
READ_MAP = CAN / 'generic_signals.yaml'
HIL_MAP = CAN / 'generic_hil.yaml'


def bms_frames(voltage_v: np.ndarray, current_a: np.ndarray, soc: np.ndarray
               ) -> list[tuple[int, bytes]]:
    """(frame id, data) of BMS_Pack for each recorded step (paper-sign current)."""
    rule = next(f for f in load_map(HIL_MAP, DBC).writes() if f.name == 'BMS_Pack')
    out = []
    for v, i, s in zip(voltage_v, current_a, soc, strict=True):
        data, flags = encode(rule, {'voltage_v': float(v), 'current_a': float(i),
                                    'soc': float(s)})
        assert not flags, flags
        out.append((rule.frame_id, data))
    return out


def slcan_line(frame_id: int, data: bytes) -> bytes:
    return f't{frame_id:03X}{len(data):d}{data.hex().upper()}\r'.encode()


class SlcanPeer:
    """The adapter's side of a pty pair: answers the host's commands (C, S6, O, ...) with CR,
    collects the frames the host sends (t..., T...), and writes frames to the host once it has
    opened the channel (O)."""

    def __init__(self) -> None:
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.path = os.ttyname(slave)
        self._slave = slave  # kept open so the pty stays up between host opens
        self.commands: list[str] = []
        self.sent_by_host: list[str] = []
        self.opened = threading.Event()
        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        buf = b''
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.05)
            if not ready:
                continue
            try:
                buf += os.read(self.master, 4096)
            except OSError:
                return
            while b'\r' in buf:
                line, buf = buf.split(b'\r', 1)
                text = line.decode(errors='replace')
                if text[:1] in ('t', 'T'):
                    self.sent_by_host.append(text)
                    os.write(self.master, b'z\r' if text[0] == 't' else b'Z\r')
                    continue
                self.commands.append(text)
                os.write(self.master, b'\r')
                if text in ('O', 'L'):
                    self.opened.set()

    def send(self, frames: list[tuple[int, bytes]], timeout_s: float = 30.0) -> None:
        """Write frames to the host (blocks while the pty buffer is full, up to timeout_s)."""
        deadline = time.monotonic() + timeout_s
        lines = [slcan_line(fid, data) for fid, data in frames]
        for start in range(0, len(lines), 32):  # whole lines per write, as an adapter's USB packets
            chunk = b''.join(lines[start:start + 32])
            while chunk:
                if time.monotonic() > deadline:
                    raise TimeoutError('SLCAN peer: the host stopped reading')
                _, ready, _ = select.select([], [self.master], [], 0.05)
                if ready:
                    chunk = chunk[os.write(self.master, chunk):]

    def close(self) -> None:
        self._stop.set()
        self._reader.join(timeout=2.0)
        os.close(self.master)
        os.close(self._slave)

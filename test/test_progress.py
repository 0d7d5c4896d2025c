"""Progress: a refreshed line on a terminal (a pty), silence on a pipe, 5 Hz throttle, ETA."""

from __future__ import annotations

import io
import os
import select
import subprocess
import sys
import time

from dtwin_ros.progress import Progress, format_duration

SCRIPT = """
from dtwin_ros.progress import Progress
p = Progress(total_steps=2000, dt_s=0.001, label='trip1')
for k in range(0, 2001, 100):
    p.update(k)
p.finish()
"""


class FakeClock:
    def __init__(self) -> None:
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


def run_with_stderr(stderr_fd: int) -> int:
    process = subprocess.Popen([sys.executable, '-c', SCRIPT], stderr=stderr_fd,
                               stdout=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
    return process.wait(timeout=60)


def read_all(fd: int, timeout_s: float = 5.0) -> bytes:
    data = b''
    deadline_s = time.monotonic() + timeout_s
    while time.monotonic() < deadline_s:
        ready, _, _ = select.select([fd], [], [], 0.1)
        if not ready:
            if data:
                break
            continue
        try:
            chunk = os.read(fd, 4096)
        except OSError:  # the pty closed
            break
        if not chunk:
            break
        data += chunk
    return data


def test_prints_a_refreshed_line_on_a_pty() -> None:
    master, slave = os.openpty()
    try:
        assert run_with_stderr(slave) == 0
        out = read_all(master).decode()
    finally:
        os.close(slave)
        os.close(master)
    assert '\r' in out and 'trip1' in out
    assert 'steps 2,000/2,000 (100 %)' in out and 'sim 2.0/2.0 s' in out
    assert out.rstrip(' ').endswith(('\n', '\r\n'))  # finish() leaves the cursor on a new line


def test_silent_on_a_pipe() -> None:
    read_end, write_end = os.pipe()
    try:
        assert run_with_stderr(write_end) == 0
        os.close(write_end)
        assert read_all(read_end, timeout_s=1.0) == b''
    finally:
        os.close(read_end)


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_throttled_to_5_hz_with_rate_and_eta() -> None:
    clock, stream = FakeClock(), Tty()
    p = Progress(total_steps=600_000, dt_s=0.001, label='trip1', stream=stream, clock=clock)
    for k in range(1, 1001):  # 1000 updates within 0.1 s: one redraw
        clock.now_s += 0.0001
        p.update(k * 10)
    assert stream.getvalue().count('\r') == 1
    clock.now_s += 0.25
    p.update(120_000)  # 120 s of sim in 0.35 s wall
    text = stream.getvalue().rsplit('\r', 1)[1]
    assert 'steps 120,000/600,000 ( 20 %)' in text and 'sim 120.0/600.0 s' in text
    assert '342.9x real time' in text and 'ETA 0:01' in text
    assert stream.getvalue().count('\r') == 2


def test_batch_eta_covers_the_remaining_trips() -> None:
    clock, stream = FakeClock(), Tty()
    p = Progress(overall_steps=3000, dt_s=0.001, stream=stream, clock=clock)
    p.start('[1/3] a', total_steps=1000)
    clock.now_s += 10.0
    p.update(1000)
    p.finish()
    p.start('[2/3] b', total_steps=1000)
    clock.now_s += 5.0
    p.update(500)  # 100 steps/s: 1500 steps of the batch left -> 15 s
    assert p.eta_s(5.0) == 15.0
    assert 'ETA 0:15' in stream.getvalue().rsplit('\r', 1)[1]


def test_pipeline_callback_and_quiet_when_disabled() -> None:
    stream = io.StringIO()  # not a TTY
    p = Progress(stream=stream)
    p('engine', 10, 100)
    p.message('hello')
    p.finish()
    assert stream.getvalue() == ''
    tty = Tty()
    q = Progress(stream=tty, dt_s=0.001)
    q('engine', 50, 100)
    q('outputs', 5, 10)  # a new stage ends the old line and starts its own
    q.finish()
    assert 'engine  steps 50/100' in tty.getvalue() and 'outputs  steps 5/10' in tty.getvalue()
    assert format_duration(3725) == '1:02:05' and format_duration(98) == '1:38'


def test_pipeline_stages_within_a_batch_item() -> None:
    clock, stream = FakeClock(), Tty()
    p = Progress(overall_steps=2000, sim_s_per_unit={'engine': 0.001, 'outputs': 0.01},
                 stream=stream, clock=clock)
    p.start('[1/2] a')
    clock.now_s += 1.0
    p('engine', 1000, 1000)
    p('outputs', 50, 50)  # records, not steps: not counted towards the batch
    assert 'sim 0.5/0.5 s' in stream.getvalue()  # 50 records x 10 ms
    p.finish()
    assert p.finished_steps == 1000
    assert '[1/2] a engine  steps 1,000/1,000' in stream.getvalue()
    assert '[1/2] a outputs  steps 50/50' in stream.getvalue()


def test_replay_stages_on_a_terminal_only() -> None:
    """What `dtwin replay` draws (the former cli.progress.ProgressPrinter's test)."""
    quiet = io.StringIO()  # not a TTY
    p = Progress(sim_s_per_unit={'engine': 0.001}, stream=quiet)
    p('engine', 500, 1000)
    p.message('hello')
    p.finish()
    assert quiet.getvalue() == ''
    clock, loud = FakeClock(), io.StringIO()
    p = Progress(sim_s_per_unit={'engine': 0.001}, stream=loud, enabled=True, clock=clock)
    p('engine', 0, 1000)
    clock.now_s += 0.3
    p('engine', 500, 1000)
    clock.now_s += 0.3
    p('engine', 1000, 1000)
    p.finish()
    text = loud.getvalue()
    assert 'engine  steps 500/1,000 ( 50 %)  sim 0.5/1.0 s' in text and 'real time' in text
    assert 'ETA 0:00' in text and 'steps 1,000/1,000 (100 %)' in text and text.endswith('\n')


def test_first_stage_keeps_the_item_timer_and_outputs_eta_is_its_own() -> None:
    clock, stream = FakeClock(), Tty()
    p = Progress(overall_steps=4000, sim_s_per_unit={'engine': 0.001, 'outputs': 0.01},
                 stream=stream, clock=clock)
    p.start('[1/2] a', total_steps=2000)
    clock.now_s += 2.0  # the graph starting: no count yet
    p('engine', 1000, 2000)  # 1000 steps in 2 s, not in 0 s
    assert '0.5x real time' in stream.getvalue()
    clock.now_s += 2.0
    p('engine', 2000, 2000)
    p('outputs', 0, 200)
    clock.now_s += 1.0
    p('outputs', 100, 200)  # 100 records/s: 1 s left of this stage, not of the batch
    assert p.eta_s(1.0) == 1.0

"""The project's own launcher (there is no `ros2 launch` here): start node processes, watch them,
stop them cleanly.

- Each child runs `python -X faulthandler -m <module> <args>` with stdout+stderr in
  `<log_dir>/<name>.log`: a child that crashes (SIGSEGV, SIGABRT) leaves its threads' Python
  tracebacks there, and ChildDiedError names the signal, the innermost frame and the log.
- On Linux a child gets SIGTERM if the launcher itself dies (PR_SET_PDEATHSIG), so no orphans.
- `check()` raises ChildDiedError (name, exit code, last log line) for a child that exited with a
  non-zero code (0 means it finished its part of the run).
- `stop()` sends SIGINT (rclpy shuts down cleanly), then SIGTERM, then SIGKILL, each with a
  timeout. Ctrl-C reaches the children directly (same process group) and the launcher's stop().
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from dtwin_ros.errors import DtwinError
from dtwin_ros.rosenv import apply_ros_env_defaults

PR_SET_PDEATHSIG = 1


class ChildDiedError(DtwinError):
    def __init__(self, name: str, returncode: int, last_line: str) -> None:
        super().__init__(f'node {name} {exit_text(returncode)}'
                         + (f': {last_line}' if last_line else ''))
        self.name = name
        self.returncode = returncode


def exit_text(returncode: int) -> str:
    """'exited with code 3', or for a signal 'died of SIGSEGV (signal 11)'."""
    if returncode >= 0:
        return f'exited with code {returncode}'
    try:
        name = signal.Signals(-returncode).name
    except ValueError:
        name = 'an unknown signal'
    return f'died of {name} (signal {-returncode})'


def crash_summary(text: str) -> str:
    """From a faulthandler dump: 'Fatal Python error: Segmentation fault, in FILE, line N in
    FUNC' (the crashing thread's innermost frame); '' when the text holds no dump."""
    lines = text.splitlines()
    fatal = next((i for i, ln in enumerate(lines) if ln.startswith('Fatal Python error:')), None)
    if fatal is None:
        return ''
    frame = ''
    for ln in lines[fatal + 1:]:
        if ln.strip().startswith('File "'):
            frame = ln.strip().removeprefix('File ').replace('"', '')
            break  # faulthandler lists the innermost frame first
    return lines[fatal].strip() + (f', in {frame}' if frame else '')


def _die_with_parent() -> None:  # runs in the child between fork and exec
    try:
        libc = ctypes.CDLL('libc.so.6', use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


@dataclass
class Child:
    name: str
    process: subprocess.Popen
    log_path: Path

    def last_line(self) -> str:
        try:
            text = self.log_path.read_text(errors='replace')
        except OSError:
            return ''
        crash = crash_summary(text)
        if crash:
            return f'{crash} (traceback in {self.log_path})'
        lines = [ln for ln in text.splitlines() if ln.strip()]
        errors = [ln for ln in lines if 'error:' in ln]
        return (errors or lines or [''])[-1].strip()


class ProcessGroup:
    """Children of one run; use as a context manager so they are always stopped."""

    def __init__(self, log_dir: Path, env: dict[str, str] | None = None) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = apply_ros_env_defaults(dict(os.environ if env is None else env))
        self.children: list[Child] = []

    def start(self, name: str, module: str, args: list[str]) -> Child:
        log_path = self.log_dir / f'{name}.log'
        log = log_path.open('wb')
        preexec = _die_with_parent if sys.platform.startswith('linux') else None
        process = subprocess.Popen([sys.executable, '-X', 'faulthandler', '-m', module, *args],
                                   stdout=log,
                                   stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                   env=self.env, preexec_fn=preexec)
        log.close()
        child = Child(name, process, log_path)
        self.children.append(child)
        return child

    def check(self) -> None:
        for child in self.children:
            rc = child.process.poll()
            if rc is not None and rc != 0:
                raise ChildDiedError(child.name, rc, child.last_line())

    def wait(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        for child in self.children:
            try:
                child.process.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                return False
        return True

    def stop(self, timeout_s: float = 3.0) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [c for c in self.children if c.process.poll() is None]
            if not alive:
                return
            for child in alive:
                child.process.send_signal(sig)
            deadline = time.monotonic() + timeout_s
            for child in alive:
                try:
                    child.process.wait(max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

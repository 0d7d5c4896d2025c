"""Headless Chromium for tests that look at a page as a person would (Debian's `chromium`).

`ensure_chromium()` finds /usr/bin/chromium; tests never install it (.ci/run does, and the README
says how). A test that needs the browser fails, never skips, when it is missing.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

import pytest

CANDIDATES = ('/usr/bin/chromium', '/usr/bin/chromium-browser')
APT_COMMAND = 'apt-get update && apt-get install -y chromium'
RUN_TIMEOUT_S = 90.0
FLAGS = ('--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
         '--disable-background-networking', '--disable-component-update', '--disable-sync',
         '--hide-scrollbars', '--mute-audio')


def find_chromium() -> str | None:
    for path in CANDIDATES:
        if os.access(path, os.X_OK):
            return path
    return shutil.which('chromium')


def ensure_chromium() -> str:
    """The chromium binary, or the test fails with the command that installs it."""
    found = find_chromium()
    if found is None:
        pytest.fail(f'headless Chromium not found at {CANDIDATES[0]}; install it: {APT_COMMAND}')
    return found


def _run(args: list[str]) -> subprocess.CompletedProcess[bytes]:
    """Run chromium in its own process group; on a timeout the whole group is ended."""
    with tempfile.TemporaryDirectory(prefix='dtwin-chromium-') as profile:
        cmd = [ensure_chromium(), *FLAGS, f'--user-data-dir={profile}', *args]
        process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                   stdin=subprocess.DEVNULL, start_new_session=True)
        try:
            out, err = process.communicate(timeout=RUN_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
            pytest.fail(f'chromium did not finish within {RUN_TIMEOUT_S:g} s: {" ".join(args)}')
        return subprocess.CompletedProcess(cmd, process.returncode, out, err)


def screenshot(page: Path, png: Path, width_px: int = 1200, height_px: int = 2400) -> Path:
    result = _run([f'--screenshot={png}', f'--window-size={width_px},{height_px}',
                   page.resolve().as_uri()])
    if not png.is_file():
        pytest.fail(f'chromium wrote no screenshot (exit {result.returncode}): '
                    f'{result.stderr.decode(errors="replace")[-500:]}')
    return png


def dump_dom(page: Path) -> str:
    """The document after rendering (`--dump-dom`)."""
    result = _run(['--dump-dom', page.resolve().as_uri()])
    return result.stdout.decode(errors='replace')

"""A private ROS 2 domain for one run, so that runs on one machine never hear each other.

`isolated_domain()` holds an exclusive lock (fcntl.flock) on `<lock dir>/domain_<id>.lock` for the
first free id of ISOLATED_DOMAINS and yields the id; the lock goes with the `with` block or the
process (a killed run frees its id at once). Every process that allocates here (replays, tests,
benchmarks of any checkout and any user) sees the same lock files, so two live runs never get the
same id. Ids: 1-94. ROS documents 0-101 as safe on Linux (FastDDS uses UDP ports 7400 + 250 * id
and up, below the ephemeral range); 0 is the default domain (the user's own graph, hardware) and
95-101 are left for fixed manual ids. DTWIN_DOMAIN_LOCK_DIR overrides the lock directory.

A run joins a domain through rclpy.init(domain_id=...) of its context (before any node exists) and
--domain-id on every child process; a dashboard or bridge joins with
`ROS_DOMAIN_ID=<id> dtwin dashboard` (or `dtwin dashboard --domain-id <id>`).
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from dtwin_ros.errors import DtwinError

ISOLATED_DOMAINS = range(1, 95)


def lock_dir() -> Path:
    """Shared by every user of the machine (DDS ports are too): a sticky world-writable folder."""
    path = Path(os.environ.get('DTWIN_DOMAIN_LOCK_DIR')
                or Path(tempfile.gettempdir()) / 'dtwin_ros_domains')
    if not path.is_dir():
        path.mkdir(parents=True, exist_ok=True)
        try:
            path.chmod(0o1777)
        except OSError:
            pass
    return path


def _try_lock(path: Path) -> IO[bytes] | None:
    try:
        handle = path.open('ab')
    except PermissionError:  # another user's file we cannot open for append: read-only lock
        try:
            handle = path.open('rb')
        except OSError:
            return None
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        return None
    try:
        path.chmod(0o666)
    except OSError:
        pass
    return handle


def acquire_domain(ids: range | tuple[int, ...] = ISOLATED_DOMAINS) -> tuple[int, IO[bytes]]:
    """(id, handle): the lock is held until handle.close() or the process ends."""
    directory = lock_dir()
    user_id = os.environ.get('ROS_DOMAIN_ID', '')
    start = os.getpid() % len(ids)  # spread concurrent starters over the range
    for i in range(len(ids)):
        domain_id = ids[(start + i) % len(ids)]
        if str(domain_id) == user_id:
            continue  # the user's own graph lives there
        handle = _try_lock(directory / f'domain_{domain_id}.lock')
        if handle is not None:
            return domain_id, handle
    raise DtwinError(f'no free ROS domain id in {min(ids)}-{max(ids)} (lock files in '
                     f'{directory}); pass --domain-id N to choose one')


@contextmanager
def isolated_domain(ids: range | tuple[int, ...] = ISOLATED_DOMAINS) -> Iterator[int]:
    """A domain id no other live run on this machine holds, for the `with` block."""
    domain_id, handle = acquire_domain(ids)
    try:
        yield domain_id
    finally:
        handle.close()


def join_hint(domain_id: int) -> str:
    return (f'ROS domain {domain_id} (private to this run); join it with: '
            f'ROS_DOMAIN_ID={domain_id} dtwin dashboard')

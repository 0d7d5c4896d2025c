"""The launcher names a child that died: its exit code, or the signal with the innermost Python
frame from the child's faulthandler dump and where the whole traceback is."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from dtwin_ros.engines.launcher import ChildDiedError, ProcessGroup, crash_summary, exit_text

CRASHER = '''
import os, signal, sys

def deep_in_the_kernel():
    os.kill(os.getpid(), signal.SIGSEGV)

if sys.argv[1] == 'segv':
    deep_in_the_kernel()
print('dtwin crasher: error: bad parameter', file=sys.stderr)
sys.exit(2)
'''


def run_child(tmp_path: Path, how: str) -> ChildDiedError:
    (tmp_path / 'crasher_mod.py').write_text(CRASHER)
    env = {**os.environ, 'PYTHONPATH': f'{tmp_path}{os.pathsep}{os.environ.get("PYTHONPATH", "")}'}
    with ProcessGroup(tmp_path / 'logs', env=env) as group:
        child = group.start('motor', 'crasher_mod', [how])
        child.process.wait(timeout=60)
        with pytest.raises(ChildDiedError) as info:
            group.check()
    return info.value


def test_a_child_killed_by_sigsegv_leaves_a_traceback_and_one_line(tmp_path: Path) -> None:
    err = run_child(tmp_path, 'segv')
    message = str(err)
    assert '\n' not in message
    assert message.startswith('node motor died of SIGSEGV (signal 11): Fatal Python error: '
                              'Segmentation fault, in ')
    assert 'crasher_mod.py, line 5 in deep_in_the_kernel' in message
    log = tmp_path / 'logs' / 'motor.log'
    assert message.endswith(f'(traceback in {log})')
    assert 'line 8 in <module>' in log.read_text()  # the whole stack is in the log


def test_a_child_that_exits_with_an_error_is_named_with_its_line(tmp_path: Path) -> None:
    err = run_child(tmp_path, 'exit')
    assert str(err) == 'node motor exited with code 2: dtwin crasher: error: bad parameter'


def test_exit_texts() -> None:
    assert exit_text(3) == 'exited with code 3'
    assert exit_text(-9) == 'died of SIGKILL (signal 9)'
    assert exit_text(-200) == 'died of an unknown signal (signal 200)'
    assert crash_summary('no dump here\n') == ''

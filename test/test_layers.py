"""The layer, purity and cycle contracts of .importlinter hold (`lint-imports` from the repo root)
and `ruff check .` is clean, so the README's test command checks both."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_are_kept() -> None:
    exe = Path(sys.executable).with_name('lint-imports')
    command = [str(exe) if exe.exists() else shutil.which('lint-imports') or 'lint-imports',
               '--no-cache']
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
    assert 'Contracts: 3 kept, 0 broken.' in done.stdout


def test_ruff_finds_nothing() -> None:
    exe = Path(sys.executable).with_name('ruff')
    command = [str(exe) if exe.exists() else shutil.which('ruff') or 'ruff', 'check', '.']
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]

"""Optional numba compilation for the physics kernels.

Kernels are compiled without fast-math, so IEEE semantics hold and the fused engine (one compiled
loop) and the nodes (which call the same compiled kernels one step at a time) agree to the bit.
They are compiled without numba's runtime (NRT) too: a kernel allocates no array (the lookups
of models/lookup.py exist for that), and so does no reference counting (`njit(nrt=True)` for a
function that must allocate).
Set DTWIN_NO_JIT=1 to run the kernels as plain Python (slow; for debugging).

numba's on-disk cache is keyed by each file's own timestamp, so an edit to a kernel that another
file inlines would leave stale machine code behind. The cache therefore lives in a directory named
after a hash of every kernel source file: any edit starts a fresh cache.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

F = TypeVar('F', bound=Callable)
PACKAGE = Path(__file__).resolve().parents[1]
KERNEL_SOURCES = (*sorted((PACKAGE / 'models').glob('*.py')), PACKAGE / 'engines' / 'fused.py',
                  PACKAGE / 'engines' / 'quasistatic.py')

try:
    if os.environ.get('DTWIN_NO_JIT'):
        raise ImportError('disabled by DTWIN_NO_JIT')
    import numba
    from numba import njit as _numba_njit
    from numba import prange
except ImportError:  # pragma: no cover - exercised only without numba
    _numba_njit = None
    prange = range

JIT_ENABLED = _numba_njit is not None


def _cache_dir() -> Path:
    digest = hashlib.sha256(numba.__version__.encode())
    for path in KERNEL_SOURCES:
        digest.update(path.read_bytes())
    base = Path(os.environ.get('XDG_CACHE_HOME', Path.home() / '.cache'))
    return base / 'dtwin_ros' / f'numba-{digest.hexdigest()[:16]}'


if JIT_ENABLED and not os.environ.get('NUMBA_CACHE_DIR'):
    numba.config.CACHE_DIR = str(_cache_dir())


def njit(fn: F | None = None, *, nrt: bool = False, parallel: bool = False,
         inline: bool = False) -> F:
    """Compile `fn` with numba (cached on disk) when numba is available.

    Without numba's runtime (nrt=False, the default) the kernel may not allocate arrays, and
    then carries no reference counting: with it, every array taken from a parameter tuple and
    passed on costs an incref/decref pair of calls, which was most of a fused step
    (docs/PERFORMANCE.md). A function that allocates says @njit(nrt=True). parallel=True:
    `prange` loops run on numba's threads. inline=True: inlined into its callers by numba itself
    (numba IR), where LLVM would keep a call that passes NamedTuples through memory.
    """
    if fn is None:
        return lambda f: njit(f, nrt=nrt, parallel=parallel, inline=inline)
    if _numba_njit is None:
        return fn
    return _numba_njit(cache=True, _nrt=nrt, parallel=parallel,
                       inline='always' if inline else 'never')(fn)

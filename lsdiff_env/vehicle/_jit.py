"""The one place that imports numba: cached JIT decorators with a safe cache location.

numba keys each cached kernel on the timestamp of its own source file only, so a kernel
that calls a function of another module keeps stale machine code when that module
changes.  We therefore point numba's cache at a folder named after a hash of the whole
package's source (``$NUMBA_CACHE_DIR`` or ``~/.cache/lsdiff_env``): any edit gives a fresh
cache, an unchanged package starts from compiled code (well under a second to first step).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

try:
    import numba
except ImportError as exc:  # pragma: no cover - numba is a core dependency
    raise ImportError(
        "lsdiff_env needs numba for its compiled vehicle core: pip install numba"
    ) from exc

_PACKAGE = Path(__file__).resolve().parents[1]


def _cache_dir() -> str:
    digest = hashlib.sha1(numba.__version__.encode())
    for path in sorted(_PACKAGE.rglob("*.py")):
        digest.update(path.relative_to(_PACKAGE).as_posix().encode())
        digest.update(path.read_bytes())
    root = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "lsdiff_env")
    return os.path.join(root, f"numba-{digest.hexdigest()[:16]}")


numba.config.CACHE_DIR = _cache_dir()

jit = numba.njit(cache=True, nogil=True)
jit_parallel = numba.njit(cache=True, nogil=True, parallel=True)
prange = numba.prange

"""The one place that imports numba: cached JIT decorators with a safe cache location.

numba keys each cached kernel on the timestamp of its own source file only, so a kernel
that calls a function of another module keeps stale machine code when that module
changes.  We therefore point numba's cache at a folder named after a hash of the whole
package's source, under ``$NUMBA_CACHE_DIR``, else ``$XDG_CACHE_HOME/lsdiff_env`` (an
absolute path only, as the XDG spec asks), else ``~/.cache/lsdiff_env``: any edit gives a
fresh cache, an unchanged package starts from compiled code.  If that folder cannot be
written, the cache goes to the temporary folder, and if that fails too the kernels are
compiled in memory every start; either way one warning says so.

The parallel kernels use the ``workqueue`` threading layer unless
``NUMBA_THREADING_LAYER`` names another (see :mod:`.threads` for why).
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
from pathlib import Path

try:
    import numba
except ImportError as exc:  # pragma: no cover - numba is a core dependency
    raise ImportError(
        "lsdiff_env needs numba for its compiled vehicle core: pip install numba"
    ) from exc

log = logging.getLogger("lsdiff_env")

_PACKAGE = Path(__file__).resolve().parents[1]
COMPILE_SECONDS = "about 10 s on an idle core, a minute or more on a busy machine"


def _source_hash() -> str:
    digest = hashlib.sha1(numba.__version__.encode())
    for path in sorted(_PACKAGE.rglob("*.py")):
        digest.update(path.relative_to(_PACKAGE).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _default_root() -> str:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    if not os.path.isabs(xdg):  # unset, empty or relative: ignored (XDG base dir spec)
        xdg = os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(xdg, "lsdiff_env")


def _writable(folder: str) -> bool:
    """Whether ``folder`` exists (or can be made) and a file can be written in it."""
    if not os.path.isabs(folder):
        return False
    try:
        os.makedirs(folder, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError:
        return False
    return True


def cache_dir() -> str | None:
    """The folder numba caches the kernels in (None: no usable folder, no cache)."""
    name = f"numba-{_source_hash()}"
    preferred = os.path.join(_default_root(), name)
    if _writable(preferred):
        return preferred
    fallback = os.path.join(tempfile.gettempdir(), f"lsdiff_env-{os.getuid()}", name)
    if _writable(fallback):
        log.warning("lsdiff_env: cannot write the compile cache folder %s; caching in %s "
                    "instead (set NUMBA_CACHE_DIR to a writable folder to choose)",
                    preferred, fallback)
        return fallback
    log.warning("lsdiff_env: cannot write the compile cache folder %s nor %s; the kernels "
                "are compiled at every start (%s; set NUMBA_CACHE_DIR to a writable folder)",
                preferred, fallback, COMPILE_SECONDS)
    return None


CACHE_DIR = cache_dir()
if CACHE_DIR is not None:
    numba.config.CACHE_DIR = CACHE_DIR
_cold = CACHE_DIR is None or not any(Path(CACHE_DIR).iterdir())
_announced = False

if not os.environ.get("NUMBA_THREADING_LAYER"):
    numba.config.THREADING_LAYER = "workqueue"


def announce_compile() -> None:
    """Log once per process, at WARNING, that the kernels are being compiled, if the
    cache was empty at start (the first run after an install or an edit)."""
    global _announced
    if _cold and not _announced:
        _announced = True
        where = f"caching them in {CACHE_DIR}" if CACHE_DIR else "no cache"
        log.warning("lsdiff_env: compiling the vehicle and environment kernels (%s; %s); "
                    "later starts load them in well under a second. "
                    "`python -m lsdiff_env.precompile` does this ahead.", COMPILE_SECONDS, where)


def max_threads() -> int:
    """numba's thread pool size (``NUMBA_NUM_THREADS``, default: the CPU count)."""
    return int(numba.config.NUMBA_NUM_THREADS)


set_num_threads = numba.set_num_threads

_CACHE = CACHE_DIR is not None
jit = numba.njit(cache=_CACHE, nogil=True)
jit_parallel = numba.njit(cache=_CACHE, nogil=True, parallel=True)
prange = numba.prange

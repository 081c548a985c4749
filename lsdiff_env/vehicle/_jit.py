"""The one place that imports numba: kernels compiled (or loaded) on first use, a safe
cache location, and the thread settings of the parallel kernels.

``@jit`` and ``@jit_parallel`` wrap a function in a :class:`Kernel`; numba itself is
imported the first time a kernel is called from Python and no ahead-of-time compiled
version of it is at hand (:mod:`lsdiff_env.native`: the kernels a single environment
calls, built once into the cache folder, so that such a process never imports numba,
whose import and compiler set-up cost about 0.6 s).  At that point every kernel becomes a
numba dispatcher and the kernels' module globals are pointed at the dispatchers, so that
compiled code calls compiled code.

numba keys each cached kernel on the timestamp of its own source file only, so a kernel
that calls a function of another module keeps stale machine code when that module
changes.  We therefore point numba's cache at a folder named after a hash of the whole
package's source, under ``$NUMBA_CACHE_DIR``, else ``$XDG_CACHE_HOME/lsdiff_env`` (an
absolute path only, as the XDG spec asks), else ``~/.cache/lsdiff_env``: any edit gives a
fresh cache, an unchanged package starts from compiled code.  If that folder cannot be
written, the cache goes to the temporary folder, and if that fails too the kernels are
compiled in memory every start; either way one warning says so.

The parallel kernels prefer numba's ``omp`` threading layer, then ``workqueue``, unless
``NUMBA_THREADING_LAYER`` names one; OpenMP's idle threads spin for a bounded time
(``GOMP_SPINCOUNT``, set here unless the user set it or ``OMP_WAIT_POLICY``), see
:mod:`.threads` for the measurements behind both.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import logging
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

log = logging.getLogger("lsdiff_env")

_PACKAGE = Path(__file__).resolve().parents[1]
COMPILE_SECONDS = "about 10 s on an idle core, a minute or more on a busy machine"


def _source_hash() -> str:
    digest = hashlib.sha1(importlib.metadata.version("numba").encode())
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
_cold = CACHE_DIR is None or not any(Path(CACHE_DIR).iterdir())
_announced = False

GOMP_SPINCOUNT = "30000"  # about 0.1 ms of spinning before an idle OpenMP thread sleeps
ENV_SET: dict[str, str] = {}  # what this module put in os.environ (children inherit it)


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


class _Prange:
    """``numba.prange`` until numba is loaded (then the kernels' globals get the real one);
    ``range`` if called from Python."""

    def __call__(self, *args: int) -> range:
        return range(*args)


prange = _Prange()
_KERNELS: list[Kernel] = []
_numba: Any = None  # the numba module, once loaded


class Kernel:
    """A function numba compiles: called from Python, it runs the ahead-of-time compiled
    version if :mod:`lsdiff_env.native` has one for these argument types, else the numba
    dispatcher (loaded from the cache or compiled on first use)."""

    def __init__(self, py_func: Callable[..., Any], parallel: bool) -> None:
        self.py_func = py_func
        self.parallel = parallel
        self.__name__ = py_func.__name__
        self.__qualname__ = py_func.__qualname__
        self.__module__ = py_func.__module__
        self.__doc__ = py_func.__doc__
        self.__wrapped__ = py_func
        self._dispatcher: Any = None
        self._call: Callable[..., Any] = self._first_call
        _KERNELS.append(self)

    def __repr__(self) -> str:
        return f"<lsdiff_env kernel {self.__module__}.{self.__qualname__}>"

    def __call__(self, *args: Any) -> Any:
        return self._call(*args)

    def __reduce__(self) -> tuple[Any, ...]:  # pickled by reference, as a function is
        import importlib

        return getattr, (importlib.import_module(self.__module__), self.__name__)

    def _first_call(self, *args: Any) -> Any:
        from .. import native  # the ahead-of-time module (built once, then only loaded)

        fast = None if self.parallel else native.function(self)
        self._call = fast if fast is not None else self.dispatcher
        return self._call(*args)

    @property
    def dispatcher(self) -> Any:
        """The numba dispatcher (numba is loaded, and every kernel compiled, on first use)."""
        if self._dispatcher is None:
            load_numba()
        return self._dispatcher


def _make_dispatcher(kernel: Kernel) -> Any:
    return _numba.njit(cache=CACHE_DIR is not None, nogil=True,
                       parallel=kernel.parallel)(kernel.py_func)


def load_numba() -> Any:
    """Import and configure numba, make every kernel a dispatcher and point the kernels'
    module globals at the dispatchers (compiled code then calls compiled code); return
    numba.  Idempotent."""
    global _numba
    if _numba is not None:
        return _numba
    try:
        import numba
    except ImportError as exc:  # pragma: no cover - numba is a core dependency
        raise ImportError("lsdiff_env needs numba for its compiled vehicle core: "
                          "pip install numba") from exc

    if CACHE_DIR is not None:
        numba.config.CACHE_DIR = CACHE_DIR
    if not (os.environ.get("NUMBA_THREADING_LAYER")
            or os.environ.get("NUMBA_THREADING_LAYER_PRIORITY")):
        numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]
        if not (os.environ.get("GOMP_SPINCOUNT") or os.environ.get("OMP_WAIT_POLICY")):
            # read when libgomp loads, at the first parallel launch
            os.environ["GOMP_SPINCOUNT"] = ENV_SET["GOMP_SPINCOUNT"] = GOMP_SPINCOUNT
    _numba = numba
    announce_compile()
    for kernel in _KERNELS:
        kernel._dispatcher = _make_dispatcher(kernel)
    for namespace in {id(k.py_func.__globals__): k.py_func.__globals__
                      for k in _KERNELS}.values():
        _point_at_dispatchers(namespace)
    return numba


def _point_at_dispatchers(namespace: dict[str, Any]) -> None:
    for name, value in list(namespace.items()):
        if isinstance(value, Kernel):
            namespace[name] = value.dispatcher
        elif value is prange:
            namespace[name] = _numba.prange


def _kernel(parallel: bool) -> Callable[[Callable[..., Any]], Any]:
    def decorate(py_func: Callable[..., Any]) -> Any:
        kernel = Kernel(py_func, parallel)
        if _numba is None:
            return kernel
        kernel._dispatcher = _make_dispatcher(kernel)  # a module imported after numba
        _point_at_dispatchers(py_func.__globals__)
        return kernel._dispatcher
    return decorate


jit = _kernel(parallel=False)
jit_parallel = _kernel(parallel=True)


def max_threads() -> int:
    """numba's thread pool size (``NUMBA_NUM_THREADS``, default: the CPU count)."""
    return int(load_numba().config.NUMBA_NUM_THREADS)


def set_num_threads(k: int) -> None:
    """numba's thread count for the next parallel kernel call."""
    load_numba().set_num_threads(k)

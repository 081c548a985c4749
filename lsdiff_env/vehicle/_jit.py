"""The one place that imports numba: kernels compiled (or loaded) on first use, a safe
cache location, and the thread settings of the parallel kernels.

``@jit`` and ``@jit_parallel`` wrap a function in a :class:`Kernel`; numba itself is
imported the first time a kernel is called from Python and no ahead-of-time compiled
version of it is at hand (:mod:`lsdiff_env.native`, which registers itself with
:func:`use_ahead_of_time` when imported: the kernels a single environment calls, built once
into the cache folder, so that such a process never imports numba, whose import and
compiler set-up cost about 0.6 s).  At that point every kernel becomes a
numba dispatcher and the kernels' module globals are pointed at the dispatchers, so that
compiled code calls compiled code.

numba keys each cached kernel on the timestamp of its own source file only, so a kernel
that calls a function of another module keeps stale machine code when that module
changes, and a row layout read from a ``rows.toml`` is frozen into the kernels as
constants.  We therefore point numba's cache at a folder named after a hash of the whole
package's source and row files, under ``$NUMBA_CACHE_DIR``, else ``$XDG_CACHE_HOME/lsdiff_env`` (an
absolute path only, as the XDG spec asks), else ``~/.cache/lsdiff_env``: any edit gives a
fresh cache, an unchanged package starts from compiled code.  If that folder cannot be
written, the cache goes to the temporary folder, and if that fails too the kernels are
compiled in memory every start; either way one warning says so.

The parallel kernels prefer numba's ``omp`` threading layer, then ``workqueue``, unless
``NUMBA_THREADING_LAYER`` names one; OpenMP's idle threads spin for a bounded time
(``GOMP_SPINCOUNT``, set here unless the user set it or ``OMP_WAIT_POLICY``), see
:mod:`.threads` for the measurements behind both.

Compiling is logged (logger ``lsdiff_env.vehicle._jit``; the native module's build under
``lsdiff_env.native``) one stage at a time, each on its own line: numba reports every
compile that its cache could not serve, and each such compile of a kernel called from
Python logs a start line with what the kernel does and about how long numba takes for it
(WARNING for the kernels of :data:`SLOW_COMPILES`, INFO for the others), then a done line
(INFO) with the time it took.  The compiles of the kernels a stage calls belong to that
stage (DEBUG).  Nothing here configures logging: the caller's handlers show the lines
(a command line with a progress bar should route them around it, e.g. tqdm's
``logging_redirect_tqdm``).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import logging
import os
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

_PACKAGE = Path(__file__).resolve().parents[1]
#: how long compiling everything takes (``python -m lsdiff_env.precompile``, empty cache;
#: measured 65 s on a 2-core machine shared with other jobs, 137 s under a load of 6)
COMPILE_SECONDS = "about a minute in all, more on a busy machine"
#: the kernels whose numba compile takes long, by (module, name): what they do and about how
#: many seconds numba takes for them with the machine to itself (measured with an empty
#: cache on a 2-core machine shared with other jobs; a loaded machine took up to twice that)
SLOW_COMPILES: dict[tuple[str, str], tuple[str, int]] = {
    ("lsdiff_env.envs.kernel", "step_parallel"): ("the vector environment's parallel step", 25),
    ("lsdiff_env.envs.kernel", "step_serial"): ("the vector environment's serial step", 15),
    ("lsdiff_env.envs.kernel", "_lane_step"): ("one lane's environment step", 10),
    ("lsdiff_env.envs.kernel", "reset_lane_kernel"): ("an environment lane's reset", 5),
    ("lsdiff_env.vehicle.core", "advance"): ("the vehicle step of simulate and VehicleBatch", 8),
    ("lsdiff_env.vehicle.core", "advance_parallel"): ("VehicleBatch's parallel step", 6),
    ("lsdiff_env.analysis.steady_state", "residual"): ("the steady-state equations", 4),
}
#: a kernel not in :data:`SLOW_COMPILES`
QUICK_COMPILE = "a second or two"


def _source_hash() -> str:
    """A hash of numba's version, every module of the package and every data file (among
    them the row and lane layouts the kernels read as constants, :mod:`lsdiff_env.records`
    and ``envs/lanes.toml``)."""
    digest = hashlib.sha1(importlib.metadata.version("numba").encode())
    for path in sorted([*_PACKAGE.rglob("*.py"), *_PACKAGE.rglob("*.toml")]):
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
        log.warning("cannot write the compile cache folder %s; caching in %s "
                    "instead (set NUMBA_CACHE_DIR to a writable folder to choose)",
                    preferred, fallback)
        return fallback
    log.warning("cannot write the compile cache folder %s nor %s; the kernels "
                "are compiled at every start (%s; set NUMBA_CACHE_DIR to a writable folder)",
                preferred, fallback, COMPILE_SECONDS)
    return None


CACHE_DIR = cache_dir()
_cold = CACHE_DIR is None or not any(Path(CACHE_DIR).iterdir())
_noted = False

GOMP_SPINCOUNT = "30000"  # about 0.1 ms of spinning before an idle OpenMP thread sleeps
ENV_SET: dict[str, str] = {}  # what this module put in os.environ (children inherit it)


def first_run_note() -> str:
    """What the first compile stage of a process adds to its start line when the cache was
    empty at start (the first run after an install or an edit): where the compiled code
    goes and how to compile it all ahead; "" after the first call, or with a warm cache."""
    global _noted
    if _noted or not _cold:
        return ""
    _noted = True
    if CACHE_DIR is None:
        return (" (no writable cache folder: the kernels are compiled again at every start; "
                "set NUMBA_CACHE_DIR to a writable folder)")
    return (f" (first run with an empty cache, {CACHE_DIR}: later starts load the compiled "
            f"code in well under a second; `python -m lsdiff_env.precompile` compiles every "
            f"kernel ahead, {COMPILE_SECONDS})")


_stage = threading.local()  # depth: compile events inside the current one; quiet: in a stage


@contextmanager
def compile_stage(logger: logging.Logger, doing: str, expected: str, done: str,
                  level: int = logging.WARNING) -> Iterator[None]:
    """A compile stage of the block: a start line (``level``, WARNING where it carries
    :func:`first_run_note`) "``doing``: ``expected``" before it, a done line (INFO)
    "``done`` in N s" after it; the numba compiles of kernels inside it are logged at DEBUG
    only (they belong to the stage)."""
    note = first_run_note()
    logger.log(max(level, logging.WARNING) if note else level, "%s: %s%s", doing, expected,
               note)
    quiet = getattr(_stage, "quiet", 0)
    _stage.quiet = quiet + 1
    t0 = time.perf_counter()
    ok = False
    try:
        yield
        ok = True
    finally:
        _stage.quiet = quiet
        seconds = time.perf_counter() - t0
        if ok:
            logger.info("%s in %.1f s", done, seconds)
        else:
            logger.info("%s: failed after %.1f s", doing, seconds)


def _describe(kernel: Kernel) -> tuple[str, str, int]:
    """What ``kernel`` does, about how long numba takes for it, and the start line's level."""
    slow = SLOW_COMPILES.get((kernel.__module__, kernel.__name__))
    if slow is not None:
        return slow[0], f"about {slow[1]} s, more on a busy machine", logging.WARNING
    return "", QUICK_COMPILE, logging.INFO


def _compile_listener() -> Any:
    """A listener of numba's compile events (broadcast on a cache miss only): each outermost
    compile of a kernel, outside a :func:`compile_stage`, logs a start and a done line."""
    from numba.core import event

    class CompileLog(event.Listener):  # type: ignore[misc]
        def on_start(self, ev: Any) -> None:
            depth = getattr(_stage, "depth", 0)
            _stage.depth = depth + 1
            if depth:
                return
            kernel = _BY_FUNC.get(id(getattr(ev.data["dispatcher"], "py_func", None)))
            _stage.kernel, _stage.t0 = kernel, time.perf_counter()
            if kernel is None:
                return
            name = f"{kernel.__module__}.{kernel.__name__}"
            if getattr(_stage, "quiet", 0):
                log.debug("compiling %s with numba", name)
                return
            what, expected, level = _describe(kernel)
            note = first_run_note()  # the first run's note is worth a WARNING
            log.log(logging.WARNING if note else level, "compiling %s%s with numba: %s%s",
                    name, f" ({what})" if what else "", expected, note)

        def on_end(self, ev: Any) -> None:
            _stage.depth = getattr(_stage, "depth", 1) - 1
            kernel = getattr(_stage, "kernel", None)
            if _stage.depth or kernel is None:
                return
            _stage.kernel = None
            log.log(logging.DEBUG if getattr(_stage, "quiet", 0) else logging.INFO,
                    "compiled %s.%s in %.1f s", kernel.__module__, kernel.__name__,
                    time.perf_counter() - _stage.t0)

    listener = CompileLog()
    event.register("numba:compile", listener)
    return listener


class _Prange:
    """``numba.prange`` until numba is loaded (then the kernels' globals get the real one);
    ``range`` if called from Python."""

    def __call__(self, *args: int) -> range:
        return range(*args)


prange = _Prange()


def _no_ahead_of_time(kernel: Kernel) -> Callable[..., Any] | None:
    return None


_ahead_of_time: Callable[[Kernel], Callable[..., Any] | None] = _no_ahead_of_time


def use_ahead_of_time(lookup: Callable[[Kernel], Callable[..., Any] | None]) -> None:
    """Have each kernel's first call from Python ask ``lookup(kernel)`` for an ahead-of-time
    compiled version (None: the numba dispatcher); :mod:`lsdiff_env.native` registers itself
    here when imported, so this module imports nothing of the package."""
    global _ahead_of_time
    _ahead_of_time = lookup
_KERNELS: list[Kernel] = []
_BY_FUNC: dict[int, Kernel] = {}  # id(py_func) -> its kernel, for the compile events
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
        _BY_FUNC[id(py_func)] = self

    def __repr__(self) -> str:
        return f"<lsdiff_env kernel {self.__module__}.{self.__qualname__}>"

    def __call__(self, *args: Any) -> Any:
        return self._call(*args)

    def __reduce__(self) -> tuple[Any, ...]:  # pickled by reference, as a function is
        import importlib

        return getattr, (importlib.import_module(self.__module__), self.__name__)

    def _first_call(self, *args: Any) -> Any:
        self._resolve()
        return self._call(*args)

    def _resolve(self) -> None:
        if self._call == self._first_call:
            fast = None if self.parallel else _ahead_of_time(self)
            self._call = fast if fast is not None else self.dispatcher

    def entry(self, *args: Any) -> Callable[..., Any]:
        """What runs this kernel fastest for repeated calls with exactly ``args`` (the same
        objects every time, every argument given): the ahead-of-time compiled function
        itself when they fit its signature, checked here once instead of on every call;
        else the kernel.  For a caller that owns its arguments, such as a lane batch's
        arrays: it must ask again when it replaces one."""
        self._resolve()
        fits = getattr(self._call, "fits", None)
        direct = fits(*args) if fits is not None else None
        return direct if direct is not None else self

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
    _compile_listener()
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

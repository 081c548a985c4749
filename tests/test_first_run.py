"""A first run with an empty compile cache: each compile stage says what it does and about
how long it takes, once, through ``logging`` with one prefix, and the package leaves the
root logger (level, handlers) as the caller set it, so the caller's INFO lines still show.

Every check runs in a fresh process with ``NUMBA_CACHE_DIR`` set to an empty folder (the
package caches under it, :func:`lsdiff_env.vehicle._jit.cache_dir`). A full cold compile
takes a minute or more, so the native build runs with numba.pycc's compile replaced by a
stand-in that does what the real one does to logging (``Toolchain.verbose``'s setter, which
sets the root logger's level to WARNING, and setuptools' logging set-up, which adds root
handlers) and writes an empty module; the numba stage is a real compile of one small kernel.
"""

from __future__ import annotations

import json
import logging
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from lsdiff_env import native
from lsdiff_env.vehicle import _jit

ROOT = Path(__file__).resolve().parents[1]
FORMAT = "%(levelname)s %(name)s: %(message)s"

#: the caller's logging set-up (or none), then the root logger's state, as JSON
_PRELUDE = """\
import json, logging, sys
from pathlib import Path
if {configure}:
    logging.basicConfig(level=logging.INFO, format={format!r})
root = logging.getLogger()
def state():
    return {{"level": root.level, "handlers": [repr(h) for h in root.handlers],
             "ids": [id(h) for h in root.handlers], "filters": len(root.filters)}}
before = state()
"""

#: numba.pycc's compile replaced by what it does to logging, then the real build path
_FAKE_BUILD = """\
import setuptools.logging
from numba.pycc import CC
def compile(self):
    self._toolchain.verbose = self.verbose  # what CC.compile does first: root -> WARNING
    setuptools.logging.configure()  # basicConfig(DEBUG) with 2 handlers if root has none
    logging.getLogger().addHandler(logging.NullHandler())
    Path(self.output_dir, self.output_file).write_bytes(b"")
CC.compile = compile
from lsdiff_env import native
path = native.build()
logging.getLogger("caller").info("caller INFO after the build")
print(json.dumps({"before": before, "after": state(), "built": path.is_file()}))
"""

#: a real numba compile of one small kernel (a physics-only call: no native build)
_SMALL_KERNEL = """\
from lsdiff_env.vehicle import get_preset
assert get_preset("sports").tyres.front.friction(4000.0) > 0
logging.getLogger("caller").info("caller INFO after the compile")
print(json.dumps({"before": before, "after": state()}))
"""


def _fresh(body: str, cache: Path, configure: bool) -> tuple[dict, str]:
    """Run the prelude and ``body`` in a new process with an empty cache under ``cache``;
    return its JSON line and its stderr."""
    script = _PRELUDE.format(configure=configure, format=FORMAT) + body
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(cache),
           "LSDIFF_NATIVE": "1"}
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1]), out.stderr


def _single_prefix(stderr: str) -> None:
    assert "lsdiff_env: lsdiff_env" not in stderr
    for line in stderr.splitlines():
        if "lsdiff_env" in line.split(":", 1)[0]:
            assert not line.split(": ", 1)[1].startswith("lsdiff_env"), line


def test_native_build_keeps_the_callers_root_logger_and_logs_its_stage(tmp_path):
    result, err = _fresh(_FAKE_BUILD, tmp_path, configure=True)
    assert result["built"]
    assert result["after"] == result["before"]  # level INFO, the caller's one handler
    assert result["before"]["level"] == logging.INFO
    start = [ln for ln in err.splitlines() if ln.startswith("WARNING lsdiff_env.native: "
                                                            "building the native module")]
    done = [ln for ln in err.splitlines()
            if re.match(r"INFO lsdiff_env\.native: built the native module .* in \d+\.\d s$",
                        ln)]
    assert len(start) == 1 and len(done) == 1, err
    assert native.BUILD_SECONDS in start[0]  # the expected duration
    assert "first run with an empty cache" in start[0]  # once per process, on the first
    assert "INFO caller: caller INFO after the build" in err  # (c): INFO still shows
    assert "compilers.C" not in err and "gcc " not in err  # the C compiler's lines muted
    _single_prefix(err)


def test_native_build_leaves_an_unconfigured_root_logger_unconfigured(tmp_path):
    result, err = _fresh(_FAKE_BUILD, tmp_path, configure=False)
    assert result["after"] == result["before"]
    assert result["before"]["level"] == logging.WARNING and result["before"]["handlers"] == []
    # Python's last-resort handler prints the WARNING start line, bare
    assert sum(ln.startswith("building the native module") for ln in err.splitlines()) == 1
    assert "caller INFO" not in err
    _single_prefix(err)


def test_a_numba_compile_logs_its_stage_once_and_keeps_the_root_logger(tmp_path):
    result, err = _fresh(_SMALL_KERNEL, tmp_path, configure=True)
    assert result["after"] == result["before"]
    name = "lsdiff_env.vehicle.tyre.peak_friction"
    start = [ln for ln in err.splitlines() if f"compiling {name} with numba" in ln]
    done = [ln for ln in err.splitlines()
            if re.fullmatch(rf"INFO lsdiff_env\.vehicle\._jit: compiled {re.escape(name)} "
                            rf"in \d+\.\d s", ln)]
    assert len(start) == 1 and len(done) == 1, err
    # the first stage of a cold process carries the first-run note, at WARNING
    assert start[0].startswith("WARNING lsdiff_env.vehicle._jit: ")
    assert _jit.QUICK_COMPILE in start[0] and "first run with an empty cache" in start[0]
    assert "INFO caller: caller INFO after the compile" in err
    _single_prefix(err)


def test_logging_kept_undoes_level_handler_and_filter_changes():
    root = logging.getLogger()
    saved = (root.level, list(root.handlers), list(root.filters))
    mine = logging.NullHandler()
    with native._logging_kept():
        root.setLevel(logging.CRITICAL)
        root.addHandler(mine)
        root.addFilter(logging.Filter("nothing"))
        for handler in saved[1]:
            root.removeHandler(handler)
        assert logging.getLogger("compilers").getEffectiveLevel() >= logging.WARNING
    assert (root.level, root.handlers, root.filters) == saved


def test_compile_stage_logs_start_and_done_and_quiets_the_compiles_inside(caplog):
    logger = logging.getLogger("lsdiff_env.test_stage")
    with caplog.at_level(logging.DEBUG, logger="lsdiff_env"):
        with _jit.compile_stage(logger, "doing a thing", "about 3 s", "did the thing"):
            assert _jit._stage.quiet == 1
        with pytest.raises(RuntimeError), _jit.compile_stage(logger, "failing", "about 1 s",
                                                              "never"):
            raise RuntimeError("boom")
    lines = [(r.levelname, r.getMessage()) for r in caplog.records if r.name == logger.name]
    assert lines[0][1].startswith("doing a thing: about 3 s")
    assert lines[0][0] in ("INFO", "WARNING")
    assert re.fullmatch(r"did the thing in \d+\.\d s", lines[1][1]) and lines[1][0] == "INFO"
    assert lines[2][1].startswith("failing: about 1 s")
    assert re.fullmatch(r"failing: failed after \d+\.\d s", lines[3][1])
    assert len(lines) == 4 and getattr(_jit._stage, "quiet", 0) == 0


def test_every_slow_kernel_is_a_kernel():
    """:data:`SLOW_COMPILES` names kernels that exist (a rename would silently drop them)."""
    import importlib

    for module, name in _jit.SLOW_COMPILES:
        assert hasattr(importlib.import_module(module), name), (module, name)

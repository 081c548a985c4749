"""Where a result came from: the package, its git commit, the libraries and the command.

Written into every ``results.json`` (``provenance``) so that a number read later, or on
another machine, says what produced it. Nothing here depends on the time or the host's
load, so two runs of the same command on the same installation give the same object.
"""

from __future__ import annotations

import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

#: the distributions whose versions a result records (None where not installed)
LIBRARIES = ("numpy", "numba", "scipy", "gymnasium", "torch", "stable-baselines3")
_ROOT = Path(__file__).resolve().parents[2]


def _version(distribution: str) -> str | None:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def git_commit(root: Path = _ROOT) -> str:
    """The checkout's commit (``+dirty`` when tracked files differ from it), or
    ``"unknown"`` for an installed package or where git is missing."""
    if not (root / ".git").exists():
        return "unknown"
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], check=True,
                              capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                "--untracked-files=no"], check=True, capture_output=True,
                               text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def provenance(command: str) -> dict[str, Any]:
    """``{"package": "lsdiff-env", "version", "git_commit", "python", LIBRARY: version,
    "command"}`` for a run of ``command``."""
    return {"package": "lsdiff-env", "version": _version("lsdiff-env") or "unknown",
            "git_commit": git_commit(), "python": platform.python_version(),
            **{lib: _version(lib) for lib in LIBRARIES}, "command": command}

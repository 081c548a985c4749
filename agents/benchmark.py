"""The benchmark's public entry points: :func:`evaluate` for notebooks and scripts, and
:func:`main`, the ``lsdiff-bench`` command line (``python -m agents.benchmark``). Both live
in :mod:`agents.bench`, the benchmark's home."""

from __future__ import annotations

import sys

from agents.bench.cli import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())

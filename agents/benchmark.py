"""The benchmark's public entry points: :func:`evaluate` for notebooks and scripts, and
:func:`main`, the ``lsdiff-bench`` command line (``python -m agents.benchmark``). Both live
in :mod:`agents.bench`, the benchmark's home.

Example::

    from agents.benchmark import evaluate

    results = evaluate({"sm": "state_machine", "mine": lambda obs: obs[:, :1] * 0.0},
                       envs=["LSDiffCorner-v0"], episodes=20, seed=0, out="runs/mine")
    results["paired"]["suite"]["mine"]["score"]   # mean_diff and ci95 against "sm"
"""

from __future__ import annotations

import sys

from agents.bench.cli import main
from agents.bench.evaluate import IncompleteRunError, evaluate

__all__ = ["IncompleteRunError", "evaluate", "main"]

if __name__ == "__main__":
    sys.exit(main())

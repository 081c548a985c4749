"""The headroom oracle cut into tasks (``benchmarks/headroom.py --executor``): tuning seeds
in tasks of ``TUNE_CHUNK`` (their candidates batch as lanes, and narrow batches cost CPU),
evaluation seeds in tasks of ``--chunk``, and the result is the one-task run's whatever the
cut and the order the tasks finish in. Runs in this process
(:class:`ray_cluster.ShuffledExecutor`), no Ray needed.
"""

from __future__ import annotations

import json
from typing import Any

from ray_cluster import ShuffledExecutor

from agents.bench.executors import LocalExecutor, Task
from agents.bench.headroom import CONSTANT_GRID, TUNE_CHUNK, run_headroom
from agents.bench.suite import eval_seeds

ENV = "LSDiffCornerExit-v0"


class _Recording(ShuffledExecutor):
    """The shuffling executor with a chunk, keeping every task it was given."""

    def __init__(self, chunk: int) -> None:
        self.chunk = chunk
        self.tasks: list[Task] = []

    def run(self, tasks: Any, bar: Any = None) -> Any:
        self.tasks += list(tasks)
        return super().run(tasks, bar)


def _oracle(executor: Any) -> str:
    """A short oracle on 2 evaluation seeds and TUNE_CHUNK + 2 tuning seeds, as JSON."""
    out = run_headroom(executor, [ENV], eval_seeds(0, 2), list(range(TUNE_CHUNK + 2)),
                       budget=len(CONSTANT_GRID) + 6, knots=3, restarts=1, popsize=6,
                       oracle_base="best", bar=None)
    return json.dumps(out, sort_keys=True)


def test_tuning_seeds_go_in_tasks_of_tune_chunk_and_the_result_is_the_one_task_runs() -> None:
    ex = _Recording(chunk=1)
    assert _oracle(ex) == _oracle(LocalExecutor())
    tuning = sorted(len(t.seeds) for t in ex.tasks if "tuning" in t.label)
    evaluation = [len(t.seeds) for t in ex.tasks if "tuning" not in t.label]
    assert tuning == [2, TUNE_CHUNK]  # not 32 tasks of one seed
    assert evaluation == [1, 1]

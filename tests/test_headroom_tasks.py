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
#: the smallest oracle search: the constants and one population
TINY = {"budget": len(CONSTANT_GRID) + 6, "knots": 3, "restarts": 1, "popsize": 6,
        "oracle_base": "best", "bar": None}


class _Recording(ShuffledExecutor):
    """The shuffling executor with a chunk, keeping every task it was given and, in order,
    each finished task's key with the keys of the follow-ups it released."""

    def __init__(self, chunk: int) -> None:
        self.chunk = chunk
        self.tasks: list[Task] = []
        self.events: list[tuple[Any, list[Any]]] = []

    def run(self, tasks: Any, bar: Any = None, then: Any = None) -> Any:
        self.tasks += list(tasks)

        def recorded(out: Any) -> list[Task]:
            new = list(then(out)) if then is not None else []
            self.tasks += new
            self.events.append((out.task.key, [t.key for t in new]))
            return new

        return super().run(tasks, bar, recorded)


def _oracle(executor: Any) -> str:
    """A short oracle on 2 evaluation seeds and TUNE_CHUNK + 2 tuning seeds, as JSON."""
    out = run_headroom(executor, [ENV], eval_seeds(0, 2), list(range(TUNE_CHUNK + 2)), **TINY)
    return json.dumps(out, sort_keys=True)


def test_tuning_seeds_go_in_tasks_of_tune_chunk_and_the_result_is_the_one_task_runs() -> None:
    ex = _Recording(chunk=1)
    assert _oracle(ex) == _oracle(LocalExecutor())
    tuning = sorted(len(t.seeds) for t in ex.tasks if "tuning" in t.label)
    evaluation = [len(t.seeds) for t in ex.tasks if "tuning" not in t.label]
    assert tuning == [2, TUNE_CHUNK]  # not 32 tasks of one seed
    assert evaluation == [1, 1]


def test_an_ids_evaluation_is_released_when_its_own_tuning_is_done() -> None:
    """The evaluation tasks of an id are handed out with the outcome of its last tuning
    task, not after every id's tuning (no barrier between the phases)."""
    ex = _Recording(chunk=1)
    ids = [ENV, "LSDiffHairpin-v0"]
    run_headroom(ex, ids, eval_seeds(0, 1), [0, 1], **TINY)
    finished = [key for key, _ in ex.events]
    assert finished[:2] in ([("tune", 0, 0), ("tune", 1, 0)], [("tune", 1, 0), ("tune", 0, 0)])
    first, released = ex.events[0]
    assert released == [("eval", first[1], 0)]  # before the other id's tuning finished

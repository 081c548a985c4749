"""``benchmarks/tune_controllers.py --executor`` (agents.bench.tuning on
agents.bench.executors): the threshold grids and the state machine's CMA-ES cut into (env
id, seed chunk) tasks give the local run's files byte for byte, whatever the chunk and the
order the tasks finish in; the per-id searches stepped together are the searches alone;
and a short run on a two-node Ray cluster writes the local files too
(:func:`tuning_on_two_nodes`, a step of tests/test_ray.py's cluster test).

The chunked runs use :class:`ray_cluster.ShuffledExecutor` (in this process, the tasks in a
shuffled order, as a cluster might finish them), so they need no Ray.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from ray_cluster import ShuffledExecutor

from agents.bench import tuning
from agents.bench.executors import Task, executor_from_flags
from agents.state_machine import StateMachineParams

IDS = ["LSDiffCorner-v0", "LSDiffHairpin-v0"]
#: a short run of everything: both threshold rules on a grid of 2, the state machine's
#: CMA-ES with 2 generations of 2 candidates, 2 ids x 3 seeds
ALL = ["--envs", ",".join(IDS), "--seeds", "3", "--budget", "4", "--popsize", "2",
       "--throttle-grid", "0.1,0.3", "--no-progress"]
#: the per-id calibration of the state machine, from a state_machine.json in the folder
PER_ID = ["--controller", "state_machine", "--per-id", "--envs", ",".join(IDS), "--seeds",
          "2", "--budget", "4", "--popsize", "2", "--no-progress"]
#: the files the two runs write
FILES = ["phase_rule.json", "slip_feedback.json", "state_machine.json"]


class _Recording(ShuffledExecutor):
    """The shuffling executor, keeping every batch of tasks it was given."""

    def __init__(self, chunk: int) -> None:
        self.chunk = chunk
        self.runs: list[list[Task]] = []

    def run(self, tasks: Any, bar: Any = None, then: Any = None) -> Any:
        self.runs.append(list(tasks))
        return super().run(tasks, bar, then)


def _tune(argv: list[str], out: Path, capsys: pytest.CaptureFixture[str],
          names: list[str]) -> tuple[dict[str, bytes], list[str]]:
    """Run the command line into ``out``: the bytes of the files ``names`` (then removed,
    so that the next run starts from the same folder) and its stdout without the time."""
    capsys.readouterr()
    assert tuning.main([*argv, "--out-dir", str(out)]) == 0
    files = {name: (out / name).read_bytes() for name in names}
    for name in names:
        (out / name).unlink()
    return files, capsys.readouterr().out.splitlines()[:-1]


def _with(monkeypatch: pytest.MonkeyPatch, executor: Any) -> None:
    """The command line's ``--executor ray`` gives ``executor``."""
    monkeypatch.setattr(tuning, "executor_from_flags", lambda ap, args: executor)


@pytest.mark.parametrize("chunk", [1, 2])
def test_chunked_tuning_in_any_order_writes_the_local_files(
        chunk: int, tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    local = _tune(ALL, tmp_path, capsys, FILES)
    ex = _Recording(chunk)
    _with(monkeypatch, ex)
    # the executor flags are not recorded: the command in the files is the local one
    assert _tune([*ALL, "--executor", "ray", "--chunk", str(chunk)], tmp_path, capsys,
                 FILES) == local
    parts = -(-3 // chunk)  # seed chunks of each id
    # one fan-out for both rules' grids, one for the start, one per generation
    assert [len(run) for run in ex.runs] == [2 * len(IDS) * parts] + [len(IDS) * parts] * 3
    first = ex.runs[0][0]
    assert first.key == (0, 0, 0) and first.seeds == tuple(range(chunk))
    assert first.episodes == 2 * chunk  # the grid's 2 thresholds on the chunk's seeds
    assert ex.runs[2][0].label.startswith("state_machine generation 1 LSDiffCorner-v0 seed")


def test_chunked_per_id_calibration_writes_the_local_file(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    start = StateMachineParams(throttle_on=0.35, throttle_off=0.2)
    (tmp_path / "state_machine.json").write_text(json.dumps({"params": start.to_dict()}))
    local = _tune(PER_ID, tmp_path, capsys, ["state_machine_per_id.json"])
    ex = _Recording(1)
    _with(monkeypatch, ex)
    assert _tune([*PER_ID, "--executor", "ray", "--chunk", "1"], tmp_path, capsys,
                 ["state_machine_per_id.json"]) == local
    # both ids' searches step together: every fan-out holds both ids' seed chunks
    assert [len(run) for run in ex.runs] == [len(IDS) * 2] * 3
    assert {t.env_id for t in ex.runs[1]} == set(IDS)


def test_searches_stepped_together_are_the_searches_alone() -> None:
    """cma draws from numpy's global random state: each search keeps its own, and the
    caller's is left as it was."""
    kw: dict[str, Any] = {"seeds": [0, 1], "budget": 6, "popsize": 3, "cma_seed": 2,
                          "bar": None}
    np.random.seed(0)
    before = np.random.get_state()
    together = tuning.tune_state_machines([([e], None) for e in IDS], **kw)
    after = np.random.get_state()
    assert before[0] == after[0] and np.array_equal(before[1], after[1])
    assert before[2:] == after[2:]
    alone = [tuning.tune_state_machine([e], **kw) for e in IDS]
    assert together == alone
    assert together[0]["history"] != together[1]["history"]  # two searches, not one twice


def tuning_on_two_nodes(address: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                        monkeypatch: pytest.MonkeyPatch) -> None:
    """One id, 2 seeds, tasks of 1 seed on the cluster at ``address``: the files are the
    local run's, and the tasks ran on both nodes (a step of tests/test_ray.py's cluster
    test: one cluster per test session, since Ray keeps the first cluster a process
    connects to)."""
    argv = ["--envs", IDS[0], "--seeds", "2", "--budget", "2", "--popsize", "2",
            "--throttle-grid", "0.1,0.3", "--no-progress"]
    tmp_path.mkdir(parents=True, exist_ok=True)
    local = _tune(argv, tmp_path, capsys, FILES)
    made: list[Any] = []

    def keep(ap: Any, args: Any) -> Any:
        made.append(executor_from_flags(ap, args))
        return made[-1]

    monkeypatch.setattr(tuning, "executor_from_flags", keep)
    assert _tune([*argv, "--executor", "ray", "--address", address, "--chunk", "1"],
                 tmp_path, capsys, FILES) == local
    log = made[0].task_log
    assert len(log) == 2 * 2 + 2 + 2  # the grids (2 rules x 2 seeds), the start, 1 generation
    assert len({o.node_id for o in log}) == 2, "every task ran on one node"

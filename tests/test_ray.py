"""``--executor ray`` (agents.bench.executors): a two-node Ray cluster on this machine gives
the local run's results byte for byte, with tasks on both nodes; a worker that dies is
retried and logged, a task that fails for good stops the run with its id and seeds; an
unreachable address and a missing Ray give clear errors.

The cluster tests are one test function on one module-scoped cluster (``cluster``, from
``tests/ray_cluster.py``: two ``ray start --block`` processes, each in its own process
group, one CPU each, their temp folder under /tmp and the token of the run in the
environment, nothing under the home folder), so that ``pytest -n 2`` starts one cluster,
not one per xdist worker. Skipped without Ray.
"""

from __future__ import annotations

import json
import logging
import os
import re
import secrets
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from ray_cluster import (  # noqa: F401 - two_node_cluster: the fixture ``cluster``
    CRASH_DIR_VAR,
    Cluster,
    ShuffledExecutor,
    free_port,
    needs_ray,
    two_node_cluster,
)
from test_tuning_executor import tuning_on_two_nodes

from agents.bench import headroom
from agents.bench.cli import main as bench_main
from agents.bench.evaluate import IncompleteRunError, evaluate, resolve_specs
from agents.bench.executors import (
    ClusterUnreachableError,
    RayExecutor,
    import_ray,
    missing_package_message,
    run_suite_tasks,
    strip_executor_flags,
    suite_chunk,
)
from agents.bench.oracle import CONSTANT_GRID
from agents.registry import make_controller

IDS = ["LSDiffCorner-v0", "LSDiffHairpin-v0"]
CONTROLLERS = ["open", "state_machine"]


# -- controllers that kill their worker (on the cluster only: the driver builds them too) ---

def crash_once(env_id: str | None = None, token: str = "") -> Any:
    """The open differential; on the cluster, the first build for ``token`` and ``env_id``
    kills its worker process (Ray retries the task, and the retry finds the marker)."""
    crash_dir = os.environ.get(CRASH_DIR_VAR)
    if crash_dir:
        marker = Path(crash_dir) / f"{token}-{env_id}"
        if not marker.exists():
            marker.touch()
            os._exit(1)
    return make_controller("open")


def always_crash(env_id: str | None = None, doomed: str = "") -> Any:
    """The open differential, whose build on the cluster kills the worker on id ``doomed``."""
    if os.environ.get(CRASH_DIR_VAR) and env_id == doomed:
        os._exit(1)
    return make_controller("open")


# -- the cluster test -------------------------------------------------------------------------

def _bench_on_two_nodes(ex: RayExecutor, tmp: Path) -> None:
    """2 ids x 4 episodes in tasks of 2 seeds: results.json is the local run's, and the
    tasks ran on both nodes."""
    address = ex.resolved_address
    kw: dict[str, Any] = {"envs": IDS, "episodes": 4, "plots": False, "progress": False}
    evaluate(CONTROLLERS, out=tmp / "local", **kw)
    evaluate(CONTROLLERS, out=tmp / "ray", executor=ex, **kw)
    nodes = {o.node_id for o in ex.task_log}
    assert len(ex.task_log) == 4 and None not in nodes  # 2 ids x 2 chunks of 2 seeds
    assert len(nodes) == 2, f"every task ran on one node: {nodes}"
    assert set(ex.warmed) == nodes  # the compile cache warmed once per node
    for name in ("results.json", "summary.md"):
        assert (tmp / "ray" / name).read_bytes() == (tmp / "local" / name).read_bytes(), name
    # a controller given as a Python object that pickles reaches the workers as it is
    mine = {"mine": make_controller("phase_rule", throttle_on=0.5)}
    one: dict[str, Any] = {**kw, "envs": IDS[:1], "episodes": 2}
    assert evaluate(mine, executor=ex, **one)["episodes"] == evaluate(mine, **one)["episodes"]
    # the command line: the same folder, local then Ray; the executor flags are not recorded
    argv = ["--controllers", ",".join(CONTROLLERS), "--envs", ",".join(IDS), "--episodes",
            "4", "--out", str(tmp / "cli"), "--no-plots", "--no-progress"]
    assert bench_main(argv) == 0
    local = (tmp / "cli" / "results.json").read_bytes()
    assert bench_main(argv + ["--executor", "ray", "--address", address, "--chunk", "2"]) == 0
    assert (tmp / "cli" / "results.json").read_bytes() == local


def _mpc_on_two_nodes(ex: RayExecutor, tmp: Path) -> None:
    """The model-predictive controller (cheap settings) in tasks of 1 seed: the local
    results, byte for byte (its forks and estimator bank are built inside the worker)."""
    ctrl = ["mpc", "state_machine"]
    kw: dict[str, Any] = {"envs": IDS[1:], "episodes": 2, "plots": False, "progress": False,
                          "controller_args": {"mpc": {"candidates": 7,
                                                      "replan_interval": 0.6}}}
    evaluate(ctrl, out=tmp / "mpc-local", **kw)
    with RayExecutor(address=ex.resolved_address, chunk=1) as one_seed:
        evaluate(ctrl, out=tmp / "mpc-ray", executor=one_seed, **kw)
        assert len(one_seed.task_log) == 2
    assert ((tmp / "mpc-ray" / "results.json").read_bytes()
            == (tmp / "mpc-local" / "results.json").read_bytes())


def _headroom_on_two_nodes(address: str, tmp: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A short oracle (2 seeds in tasks of 1 seed, the 2 tuning seeds in one task): the
    same JSON."""
    argv = ["--env", IDS[0], "--seeds", "0:2", "--tune-seeds", "0:2", "--budget",
            str(len(CONSTANT_GRID) + 8), "--knots", "3", "--restarts", "1", "--popsize", "8",
            "--random", "3", "--json", str(tmp / "headroom.json"), "--no-progress"]
    capsys.readouterr()
    assert headroom.main(argv) == 0
    local_line = capsys.readouterr().out.strip().splitlines()[-1]
    local_file = (tmp / "headroom.json").read_bytes()
    assert headroom.main(argv + ["--executor", "ray", "--address", address, "--chunk",
                                 "1"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == local_line
    assert (tmp / "headroom.json").read_bytes() == local_file


def _worker_death_is_retried(address: str, tmp: Path, caplog: pytest.LogCaptureFixture) -> None:
    """A worker killed mid-task: Ray retries it, the log says so, the results are whole."""
    token = secrets.token_hex(4)
    ctrl = {"crashy": "test_ray:crash_once", "state_machine": "state_machine"}
    kw: dict[str, Any] = {"envs": IDS[:1], "episodes": 2, "plots": False, "progress": False,
                          "controller_args": {"crashy": {"token": token}}}
    evaluate(ctrl, out=tmp / "retry-local", **kw)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="agents.bench.executors"), \
            RayExecutor(address=address, chunk=2, max_retries=2) as ex:
        evaluate(ctrl, out=tmp / "retry-ray", executor=ex, **kw)
    assert [o.attempts for o in ex.task_log] == [2]
    assert "was retried: it ran 2 times" in caplog.text
    assert ((tmp / "retry-ray" / "results.json").read_bytes()
            == (tmp / "retry-local" / "results.json").read_bytes())


def _task_failing_for_good(address: str, tmp: Path) -> None:
    """A task whose worker dies at every attempt stops the run with its id and seeds; the
    ids before it are kept, marked incomplete."""
    ctrl = {"doomed": "test_ray:always_crash", "state_machine": "state_machine"}
    with RayExecutor(address=address, chunk=2, max_retries=1) as ex, \
            pytest.raises(IncompleteRunError, match=rf"{IDS[1]} seeds \d+\.\.\d+") as info:
        evaluate(ctrl, envs=IDS, episodes=2, plots=False, progress=False,
                 controller_args={"doomed": {"doomed": IDS[1]}}, out=tmp / "doomed",
                 executor=ex)
    res = info.value.results
    assert not res["complete"] and res["env_ids_completed"] == [IDS[0]]
    assert res["error"]["env_id"] == IDS[1] and len(res["error"]["seeds"]) == 2
    assert "after 2 attempts" in res["error"]["message"]
    assert {e["env_id"] for e in res["episodes"]} == {IDS[0]} and len(res["episodes"]) == 4
    written = json.loads((tmp / "doomed" / "results.json").read_text())
    assert written["complete"] is False


@needs_ray
def test_two_node_cluster(cluster: Cluster, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                          caplog: pytest.LogCaptureFixture,
                          monkeypatch: pytest.MonkeyPatch) -> None:
    """lsdiff-bench (rules and mpc), headroom.py and the controller tuning on the two nodes
    give the local bytes; retries and failures (one cluster for all of it, see the module
    docstring)."""
    with RayExecutor(address=cluster.address, chunk=2) as ex:
        # the first connects (and warms each node); the others share its connection, and
        # its workers: each run of a fresh connection pays the workers' start
        _bench_on_two_nodes(ex, tmp_path)
        _mpc_on_two_nodes(ex, tmp_path)
        _headroom_on_two_nodes(cluster.address, tmp_path, capsys)
        tuning_on_two_nodes(cluster.address, tmp_path / "tuning", capsys, monkeypatch)
        _worker_death_is_retried(cluster.address, tmp_path, caplog)
        _task_failing_for_good(cluster.address, tmp_path)


# -- the merge, without Ray: any chunking, any finishing order ------------------------------

@pytest.mark.parametrize("chunk", [1, 3])
def test_chunked_tasks_in_any_order_give_the_local_records(chunk: int) -> None:
    from agents.bench.evaluate import resolve_specs, run_suite
    from agents.bench.specs import build_controller
    from agents.bench.suite import eval_seeds

    specs = resolve_specs(CONTROLLERS)
    seeds = eval_seeds(0, 4)
    built = {e: {s.display: build_controller(s, e, {}) for s in specs} for e in IDS}
    local, error = run_suite(built, IDS, seeds, progress=False)
    assert error is None
    run = run_suite_tasks(ShuffledExecutor(), specs, {}, IDS, seeds, chunk=chunk)
    assert run.error is None and run.records == local
    assert len(run.outcomes) == len(IDS) * -(-len(seeds) // chunk)


def test_default_chunk_keeps_ids_whole_while_every_slot_gets_four_tasks() -> None:
    """No --chunk: the 13 suite ids on 2 CPUs are a task each; 4 ids on 2 CPUs, half an id
    (8 tasks); a cluster of 64 CPUs cuts every id of the suite into 20 tasks of 3 seeds;
    never a chunk of 0."""
    assert suite_chunk(60, 13, 2) == 60
    assert suite_chunk(60, 4, 2) == 30
    assert suite_chunk(60, 13, 64) == 3
    assert suite_chunk(1, 1, 64) == 1
    run = run_suite_tasks(ShuffledExecutor(), resolve_specs(CONTROLLERS), {}, IDS,
                          [0, 1, 2, 3, 4])  # 2 ids on the shuffler's 1 slot: 2 tasks each
    assert sorted(len(o.task.seeds) for o in run.outcomes) == [2, 2, 3, 3]


# -- bad input --------------------------------------------------------------------------------

def _usage_error(argv: list[str], capsys: pytest.CaptureFixture[str], main: Any = bench_main
                 ) -> str:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    return capsys.readouterr().err.split("error:", 1)[1]


BENCH = ["--controllers", "open", "--envs", IDS[0], "--episodes", "1", "--no-plots",
         "--no-progress"]


@needs_ray
def test_unreachable_address_is_a_clear_error_within_30_s(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    closed = free_port()  # nothing listens there
    t0 = time.monotonic()
    err = _usage_error(BENCH + ["--out", str(tmp_path), "--executor", "ray", "--address",
                                f"127.0.0.1:{closed}"], capsys)
    assert "nothing answers at 127.0.0.1" in err and "Connection refused" in err
    # a port that accepts connections and then says nothing (ray.init would wait minutes)
    with socket.socket() as deaf:
        deaf.bind(("127.0.0.1", 0))
        deaf.listen(8)
        held: list[Any] = []
        threading.Thread(target=lambda: held.append(deaf.accept()), daemon=True).start()
        err = _usage_error(["--env", IDS[0], "--executor", "ray", "--address",
                            f"127.0.0.1:{deaf.getsockname()[1]}", "--no-progress"], capsys,
                           headroom.main)
    assert "does not answer as a Ray cluster" in err
    assert time.monotonic() - t0 < 30
    with pytest.raises(ClusterUnreachableError, match="ray://127.0.0.1"):
        RayExecutor(address=f"ray://127.0.0.1:{closed}").check()


def test_missing_ray_names_the_extra(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(ImportError, match=re.escape('pip install -e ".[ray]"')):
        import_ray()
    with pytest.raises(ImportError, match=re.escape('pip install -e ".[ray]"')):
        evaluate(["open"], envs=IDS[:1], episodes=1, executor="ray", plots=False,
                 progress=False)
    err = _usage_error(BENCH + ["--out", str(tmp_path), "--executor", "ray"], capsys)
    assert '.[ray]' in err
    evaluate(["open"], envs=IDS[:1], episodes=1, plots=False, progress=False)  # local: fine


def test_executor_flags_are_checked_and_not_recorded(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    assert "--address and --chunk are for --executor ray" in _usage_error(
        BENCH + ["--out", str(tmp_path), "--chunk", "2"], capsys)
    assert "--chunk 0" in _usage_error(
        BENCH + ["--out", str(tmp_path), "--executor", "ray", "--chunk", "0"], capsys)
    assert strip_executor_flags(["--episodes", "4", "--executor", "ray", "--address=h:1",
                                 "--chunk", "2", "--out", "x"]) == [
        "--episodes", "4", "--out", "x"]


def test_a_node_without_the_package_says_to_install_it() -> None:
    message = missing_package_message("10.0.0.1:6379", [
        {"node_id": "ab" * 28, "host": "worker-1", "python": "/usr/bin/python3",
         "missing": "lsdiff_env: ModuleNotFoundError: No module named 'lsdiff_env'"}])
    assert "cannot import lsdiff-env" in message and "Install the package on every node" in message
    assert "worker-1" in message and "No module named 'lsdiff_env'" in message


@needs_ray
def test_an_unpicklable_object_controller_is_refused_with_ray() -> None:
    from agents.bench.specs import SpecError

    lock = threading.Lock()

    def policy(obs: Any, _lock: Any = lock) -> Any:  # holds a lock: cannot be pickled
        return obs[:, :1] * 0.0

    with pytest.raises(SpecError, match="cannot be pickled.*executor='local'"):
        evaluate({"mine": policy}, envs=IDS[:1], episodes=1, executor="ray", plots=False,
                 progress=False)

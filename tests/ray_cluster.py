"""The two-node Ray cluster of the executor tests (``tests/test_ray.py``,
``tests/test_tuning_executor.py``) and an in-process executor that finishes its tasks in a
shuffled order.

A test module gets the module-scoped fixture ``cluster`` by importing
:func:`two_node_cluster`: two ``ray start --block`` processes, each in its own process
group, one CPU each, their temp folder under /tmp and the token of the run in the
environment, nothing under the home folder; the workers have this folder and the checkout
on ``PYTHONPATH`` (a controller spec ``test_module:attr`` imports there) and
:data:`CRASH_DIR_VAR` in their environment. Skipped without Ray.
"""

from __future__ import annotations

import fcntl
import importlib.util
import os
import random
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from agents.bench.executors import LocalExecutor

HAVE_RAY = importlib.util.find_spec("ray") is not None
#: the token of every cluster this test process starts: Ray keeps the first token a process
#: connects with, so a second cluster with a token of its own would refuse it
SESSION_TOKEN = secrets.token_hex(32)
#: the lock that keeps two clusters of the tests from running at once
CLUSTER_LOCK = Path(tempfile.gettempdir()) / "lsdiff-env-test-ray-cluster.lock"
needs_ray = pytest.mark.skipif(not HAVE_RAY, reason='needs Ray: pip install -e ".[ray]"')
ROOT = Path(__file__).resolve().parents[1]
CRASH_DIR_VAR = "LSDIFF_TEST_CRASH_DIR"  # set on the cluster's nodes only


# -- the cluster ------------------------------------------------------------------------------

def free_port() -> int:
    """A TCP port of 127.0.0.1 that nothing listens on (now)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (from /proc), children first found first."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


class Cluster:
    """A head and a worker node (``ray start --block``), stopped by :meth:`stop`: SIGTERM
    to each ``ray start`` process group, then SIGKILL to whatever of the processes they
    started (found by parent id, workers included) is left."""

    def __init__(self, tmp: Path, env: dict[str, str]) -> None:
        self.tmp, self.env = tmp, env
        self.procs: list[subprocess.Popen[bytes]] = []
        self.pids: set[int] = set()
        self.address = ""

    def _start(self, name: str, *args: str) -> subprocess.Popen[bytes]:
        log = open(self.tmp / f"{name}.log", "wb")  # noqa: SIM115 - kept open by the child
        proc = subprocess.Popen([sys.executable, "-m", "ray.scripts.scripts", "start",
                                 "--block", "--disable-usage-stats", "--num-cpus=1",
                                 "--dashboard-agent-listen-port=0", "--metrics-export-port=0",
                                 *args], stdout=log, stderr=subprocess.STDOUT, env=self.env,
                                start_new_session=True)
        self.procs.append(proc)
        return proc

    def _log(self, name: str) -> str:
        return (self.tmp / f"{name}.log").read_text(errors="replace")

    def start(self, timeout: float = 120.0) -> None:
        t0 = time.monotonic()
        head = self._start("head", "--head", "--port=0", "--include-dashboard=false",
                           f"--ray-client-server-port={free_port()}",
                           f"--temp-dir={self.tmp / 'ray'}")
        while not self.address:
            match = re.search(r"--address='([^']+)'", self._log("head"))
            if match:
                self.address = match.group(1)
            elif head.poll() is not None or time.monotonic() - t0 > timeout:
                raise RuntimeError(f"the head node did not start:\n{self._log('head')[-3000:]}")
            time.sleep(0.3)
        node = self._start("node", f"--address={self.address}")
        import ray

        ray.init(address=self.address, log_to_driver=False)
        try:
            while len([n for n in ray.nodes() if n["Alive"]]) < 2:
                if node.poll() is not None or time.monotonic() - t0 > timeout:
                    raise RuntimeError(f"the second node did not join:\n"
                                       f"{self._log('node')[-3000:]}")
                time.sleep(0.5)
        finally:
            ray.shutdown()

    def stop(self) -> None:
        for proc in self.procs:  # note every process now, before the tree falls apart
            self.pids.update(_descendants(proc.pid))
        for proc in self.procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        deadline = time.monotonic() + 3  # no need to drain: nothing is left to run
        for proc in self.procs:
            try:
                proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(10)
        for pid in self.pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass


@pytest.fixture(scope="module", name="cluster")
def two_node_cluster() -> Iterator[Cluster]:
    """A two-node Ray cluster on this machine, with the checkout and this folder on the
    workers' PYTHONPATH and the process's token (no ~/.ray); the fixture ``cluster`` of a test
    module that imports it (each such module starts its own)."""
    if not HAVE_RAY:
        pytest.skip('needs Ray: pip install -e ".[ray]"')
    # one cluster at a time on the machine: two at once (pytest -n 2 running two modules
    # that use it) fail each other's authentication
    lock = open(CLUSTER_LOCK, "w")  # noqa: SIM115 - held for the fixture's lifetime
    fcntl.flock(lock, fcntl.LOCK_EX)
    try:
        yield from _cluster()
    finally:
        fcntl.flock(lock, fcntl.LOCK_UN)
        lock.close()


def _cluster() -> Iterator[Cluster]:
    tmp = Path(tempfile.mkdtemp(prefix="lsray", dir="/tmp"))  # short: Unix socket paths
    (tmp / "crash").mkdir()
    token = SESSION_TOKEN
    env = {**os.environ, "RAY_AUTH_TOKEN": token, "RAY_USAGE_STATS_ENABLED": "0",
           CRASH_DIR_VAR: str(tmp / "crash"),
           "PYTHONPATH": os.pathsep.join([str(ROOT / "tests"), str(ROOT),
                                          os.environ.get("PYTHONPATH", "")])}
    env.pop("RAY_ADDRESS", None)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RAY_AUTH_TOKEN", token)  # this process connects with the same token
        mp.setenv("RAY_USAGE_STATS_ENABLED", "0")
        mp.delenv("RAY_ADDRESS", raising=False)
        mp.delenv("RAY_AUTH_TOKEN_PATH", raising=False)
        c = Cluster(tmp, env)
        try:
            c.start()
            yield c
        finally:
            c.stop()
            shutil.rmtree(tmp, ignore_errors=True)


class ShuffledExecutor(LocalExecutor):
    """Runs the tasks in this process, in a fixed shuffled order (as a cluster might
    finish them)."""

    name = "shuffled"

    def run(self, tasks: Any, bar: Any = None, then: Any = None) -> Any:
        order = list(tasks)
        random.Random(3).shuffle(order)
        return super().run(order, bar, then)

"""Where the benchmark's heavy work runs: in this process (``local``, the default) or as
tasks on a Ray cluster (``ray``); ``lsdiff-bench --executor`` and ``benchmarks/headroom.py
--executor`` pick one, :func:`agents.bench.evaluate.evaluate` takes ``executor=``.

``local`` is the embedded path: nothing here imports Ray, one process plays each id's
episodes as the lanes of one vector env. ``ray`` cuts the work into tasks by (env id, seed
chunk), ``chunk`` seeds each (for ``lsdiff-bench`` :func:`suite_chunk` by default; the oracle's
``headroom.py`` uses :data:`agents.bench.headroom.DEFAULT_CHUNK`, a seed there costing its
whole search budget), and sends each task the controller *specs* (never an environment
or a built controller: every task builds its own environment and controllers inside the
worker). Each id's episodes are the same with any chunking (a lane of the vector env
plays exactly the episode a single env plays), and the merged records are sorted into the
local order, so ``results.json`` is byte for byte the local run's whatever the number of
workers or the order the tasks finish in.

A Ray session (:class:`RayExecutor`):

1. connects to ``address`` (default: Ray's own ``RAY_ADDRESS``, else a local Ray started
   for the run, ``"local"``), after checking with a plain TCP connection that something
   answers there (``connect_timeout`` seconds; ``ray.init`` has no timeout of its own and
   waits for a cluster that is not there);
2. runs one task on every node (:func:`lsdiff_env.precompile.precompile`, pinned with a
   node-affinity strategy) that warms the node's compile cache before the fan-out and
   checks that the package imports there: a node without it stops the run with the
   command that installs it;
3. submits every task (``num_cpus=cpus_per_task``, ``max_retries``, the ``SPREAD``
   strategy) with the thread settings of its CPUs: Ray sets ``OMP_NUM_THREADS`` per task
   but neither numba's nor torch's, so every task gets
   ``runtime_env={"env_vars": {"NUMBA_NUM_THREADS": k, "LSDIFF_NUM_THREADS": k,
   "OMP_NUM_THREADS": k}}`` and calls ``torch.set_num_threads(k)`` itself;
4. collects the results as they finish (``ray.wait``), updating the progress bar by the
   episodes each task played. A worker that dies is retried by Ray (``max_retries``) and
   the driver logs each retried task (WARNING, logger ``agents.bench.executors``); a task
   that fails for good stops the run, naming its id and seeds.

When this process started the Ray instance (``"local"``) and the package comes from a
checkout, the workers get the checkout on ``PYTHONPATH``; a task runs in the driver's
working folder where that folder exists on its node (relative controller paths then mean
the same). On another cluster, install the package (with the extras the controllers need)
on every node at the same version as here.
"""

from __future__ import annotations

import argparse
import logging
import os
import socket
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import import_module
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

#: the executors ``--executor`` accepts
EXECUTORS = ("local", "ray")
#: tasks per worker slot that ``lsdiff-bench``'s tasks aim for when no chunk is given
#: (:func:`suite_chunk`)
TASKS_PER_SLOT = 4
#: seconds to wait for something to answer at a Ray address before giving up
CONNECT_TIMEOUT = 10.0
#: Ray's own default of retries of a task whose worker died
DEFAULT_MAX_RETRIES = 3
#: how to install Ray with the package
RAY_EXTRA = 'pip install -e ".[ray]" in the lsdiff-env checkout (or pip install "lsdiff-env[ray]")'
#: the packages a worker must import
PACKAGES = ("lsdiff_env", "agents")
#: the nodes warmed in this driver's Ray job (node id -> the warm-up's report): executors
#: that share a connection warm each node once
_WARMED: dict[str, dict[str, dict[str, Any]]] = {}
#: the command-line flags that choose where work runs and not what it computes: left out of
#: the command a result records, so a Ray run's record is the local run's
EXECUTOR_FLAGS = ("--executor", "--address", "--chunk")


class ExecutorError(RuntimeError):
    """The executor could not run the work: an unreachable cluster, a node without the
    package, a task that failed for good; the message says which and how to fix it."""


class ClusterUnreachableError(ExecutorError):
    """Nothing answers at the Ray address."""


def import_optional(module: str, purpose: str, extra: str) -> Any:
    """``module`` (``"ray"``, ``"ray.tune"``), or an ImportError that says what needs it
    (``purpose``) and how to install it (``extra``)."""
    try:
        import_module(module.partition(".")[0])  # the package first: a cached submodule
        return import_module(module)              # says nothing of it
    except ImportError as err:
        raise ImportError(f"{purpose} needs {module}, which is not installed ({err}): "
                          f"{extra}") from err


def import_ray() -> Any:
    """The ``ray`` module, or an ImportError that names the extra to install."""
    return import_optional("ray", "--executor ray (executor='ray')", RAY_EXTRA)


def worker_env_vars(k: int, started_here: bool) -> dict[str, str]:
    """The environment of a Ray task or trial with ``k`` CPUs: numba's, the package's and
    OpenMP's thread counts (Ray sets only OpenMP's), and the checkout on ``PYTHONPATH``
    when this process started the Ray instance from a checkout."""
    env = {var: str(k) for var in ("NUMBA_NUM_THREADS", "LSDIFF_NUM_THREADS",
                                   "OMP_NUM_THREADS")}
    root = _package_root()
    if root is not None and started_here:
        env["PYTHONPATH"] = f"{root}{os.pathsep}${{PYTHONPATH}}"
    return env


def strip_executor_flags(argv: Sequence[str]) -> list[str]:
    """``argv`` without :data:`EXECUTOR_FLAGS` and their values (``--flag VALUE`` and
    ``--flag=VALUE``): the command a result records is the same for every executor."""
    out, skip = [], False
    for arg in argv:
        if skip:
            skip = False
            continue
        name = arg.split("=", 1)[0]
        if name in EXECUTOR_FLAGS:
            skip = "=" not in arg
            continue
        out.append(arg)
    return out


class Progress:
    """Counts the episodes a task plays (``update(n)``, as a tqdm bar is told)."""

    def __init__(self) -> None:
        self.n = 0

    def update(self, n: int = 1) -> None:
        self.n += int(n)


@dataclass(frozen=True)
class Task:
    """One unit of work: ``fn(*args, progress=...)`` with ``fn`` a module-level function
    (pickled by reference, so the worker imports it from the installed package).

    :param key: its identity, ordered as the local run orders the work.
    :param label: what the log and errors call it (``"LSDiffCorner-v0 seeds 1..20"``).
    :param env_id, seeds: the id and seeds it plays (named when it fails).
    :param episodes: the episodes it plays, for the progress bar (0: unknown).
    """

    key: tuple[Any, ...]
    fn: Callable[..., Any]
    args: tuple[Any, ...]
    label: str
    env_id: str
    seeds: tuple[int, ...]
    episodes: int = 0


@dataclass
class Outcome:
    """What became of a :class:`Task`: its ``value`` or its ``error``, the node and
    process it ran on, how many times it ran, its seconds in the worker (wall and CPU
    time of the worker process) and the episodes it played."""

    task: Task
    value: Any = None
    error: BaseException | None = None
    node_id: str | None = None
    pid: int | None = None
    attempts: int = 1
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    episodes: int = 0


def seed_text(seeds: Sequence[int]) -> str:
    """``"seed 5"`` or ``"seeds 5..9"``."""
    seeds = list(seeds)
    return f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {seeds[0]}..{seeds[-1]}"


def suite_chunk(n_seeds: int, n_ids: int, slots: int) -> int:
    """Seeds per ``lsdiff-bench`` task when none is given: each id's seeds in as few tasks
    as still give every worker slot :data:`TASKS_PER_SLOT` tasks.

    A task plays its seeds as the lanes of one vector env, so wide tasks cost less CPU per
    episode (on a 2-core machine, tasks of 30 of an id's 60 seeds spent 23 % more CPU
    than the whole id in one, docs/cluster.md); enough tasks per slot keep the workers
    evenly busy to the end.  4 ids x 60 seeds on 2 slots: 30; the 13 suite ids: 60.
    """
    per_id = max(1, -(-TASKS_PER_SLOT * slots // max(n_ids, 1)))
    return max(1, -(-n_seeds // per_id))


def chunks(seeds: Sequence[int], size: int | None) -> list[list[int]]:
    """``seeds`` cut into consecutive chunks of ``size`` (None: one chunk)."""
    seeds = [int(s) for s in seeds]
    if size is None:
        return [seeds]
    return [seeds[i:i + size] for i in range(0, len(seeds), size)]


class _Run:
    """The outcomes of a batch of tasks as they finish; :meth:`cancel` drops the tasks not
    yet finished that a predicate picks."""

    def __init__(self, outcomes: Iterator[Outcome], cancel: Callable[[Callable[[Task], bool]],
                                                                     None]) -> None:
        self._outcomes, self._cancel = outcomes, cancel

    def __iter__(self) -> Iterator[Outcome]:
        return self._outcomes

    def cancel(self, which: Callable[[Task], bool]) -> None:
        self._cancel(which)


#: follow-up tasks of a finished task: ``then(outcome) -> tasks to run next``
Then = Callable[["Outcome"], Sequence[Task]]


class LocalExecutor:
    """Runs every task in this process, in order; the bar is told of every episode."""

    name = "local"
    chunk: int | None = None  # the local path plays all of an id's seeds in one batch
    slots = 1  # one task at a time

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def check(self) -> None:
        """Nothing to check: the local path needs nothing beyond the package."""

    def check_specs(self, specs: Sequence[Any]) -> None:
        """Every spec runs locally, Python objects included."""

    def run(self, tasks: Sequence[Task], bar: Any = None, then: Then | None = None) -> _Run:
        """Run ``tasks`` one after the other, then the follow-ups ``then`` gives for each
        finished one (in the order they were given); an exception ends that task's
        outcome."""
        dropped: list[Callable[[Task], bool]] = []
        queue = list(tasks)

        def outcomes() -> Iterator[Outcome]:
            while queue:
                task = queue.pop(0)
                if any(which(task) for which in dropped):
                    continue
                counter = bar if bar is not None else Progress()
                t0, c0 = time.perf_counter(), time.process_time()
                try:
                    value = task.fn(*task.args, progress=counter)
                except Exception as err:  # a task's failure is its outcome
                    yield Outcome(task, error=err, pid=os.getpid(),
                                  seconds=time.perf_counter() - t0,
                                  cpu_seconds=time.process_time() - c0)
                    continue
                out = Outcome(task, value=value, pid=os.getpid(),
                              seconds=time.perf_counter() - t0,
                              cpu_seconds=time.process_time() - c0)
                if then is not None:
                    queue.extend(then(out))
                yield out

        return _Run(outcomes(), dropped.append)


def _package_root() -> Path | None:
    """The checkout the package is imported from (None: an installed package)."""
    root = Path(__file__).resolve().parents[2]
    return root if (root / "pyproject.toml").is_file() and (root / "lsdiff_env").is_dir() \
        else None


def _host_port(address: str) -> tuple[str, int] | None:
    """``(host, port)`` of ``host:port`` or ``ray://host:port`` (None: no port given)."""
    rest = address.split("://", 1)[1] if "://" in address else address
    host, sep, port = rest.rpartition(":")
    if not sep or not port.isdigit() or not host:
        return None
    return host.strip("[]"), int(port)


_HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])


def probe_address(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Raise :class:`ClusterUnreachableError` unless a gRPC server (a Ray head's GCS, or a
    Ray Client server for ``ray://``) answers at ``address``'s host and port within
    ``timeout`` seconds: the TCP connection opens and an HTTP/2 SETTINGS frame comes back
    for the HTTP/2 preface. ``ray.init`` has no timeout, and waits (minutes) for a GCS at
    a port that does not answer or answers something else. ``auto``, ``local`` and
    addresses without a port are left to Ray."""
    hp = _host_port(address)
    if hp is None:
        return
    hint = (f"Start a cluster there (ray start --head --port={hp[1]}), give the head node's "
            f"address as --address HOST:PORT (ray start --head prints it; ray://HOST:10001 "
            f"for Ray Client), or leave --address and RAY_ADDRESS unset to start a local Ray "
            f"for the run")
    deadline = time.monotonic() + timeout
    header, connected = b"", False
    try:
        with socket.create_connection(hp, timeout=timeout) as conn:
            connected = True
            conn.sendall(_HTTP2_PREFACE)
            while len(header) < 9:
                conn.settimeout(max(0.01, deadline - time.monotonic()))
                data = conn.recv(9 - len(header))
                if not data:
                    break
                header += data
    except OSError as err:
        why = "timed out" if isinstance(err, TimeoutError | socket.timeout) else (
            err.strerror or str(err))
        if connected:
            header = b""  # connected, then silence or a reset: not a Ray cluster
        else:
            raise ClusterUnreachableError(
                f"Ray address {address!r}: nothing answers at {hp[0]}:{hp[1]} ({why}; "
                f"waited up to {timeout:g} s). {hint}") from None
    if len(header) < 9 or header[3] != 4:  # an HTTP/2 frame of type SETTINGS
        raise ClusterUnreachableError(
            f"Ray address {address!r}: {hp[0]}:{hp[1]} accepts connections but does not "
            f"answer as a Ray cluster (no gRPC/HTTP2 reply within {timeout:g} s): is it the "
            f"head node's GCS port (6379 by default; ray://...:10001 for Ray Client)? {hint}")


def _make_warm() -> Callable[..., dict[str, Any]]:
    """The per-node warm-up, defined here so that it is pickled by value: it runs, and
    reports a missing package, on a worker that cannot import ``agents``."""

    def warm(packages: Sequence[str], threads: int, cwd: str) -> dict[str, Any]:
        import importlib
        import os as _os
        import socket as _socket
        import time as _time

        import ray as _ray

        info = {"node_id": _ray.get_runtime_context().get_node_id(),
                "host": _socket.gethostname(), "python": sys.executable, "missing": None}
        for name in packages:
            try:
                importlib.import_module(name)
            except ImportError as err:
                info["missing"] = f"{name}: {type(err).__name__}: {err}"
                return info
        from agents.bench.executors import apply_threads
        from lsdiff_env.precompile import precompile

        apply_threads(threads)
        t0 = _time.perf_counter()
        here = _os.getcwd()
        try:
            if cwd and _os.path.isdir(cwd):
                _os.chdir(cwd)
            precompile()
        finally:
            _os.chdir(here)
        info["seconds"] = _time.perf_counter() - t0
        return info

    return warm


def task_attempt() -> int:
    """The running Ray task's attempt, from 1: Ray numbers a task's runs from 0 and adds
    one at each retry. Read from the worker itself, so that the task does not wait on
    anything as it starts (a task blocked in ``ray.get`` hands its CPU back, and Ray
    starts another task on it)."""
    from ray._private.worker import global_worker

    return int(global_worker.core_worker.get_current_task_attempt_number()) + 1


def apply_threads(k: int) -> None:
    """torch's intra-op threads to ``k`` where torch is imported (numba's and OpenMP's
    come from the task's environment variables, read as the worker starts)."""
    torch = sys.modules.get("torch")
    if torch is not None and torch.get_num_threads() != k:
        torch.set_num_threads(k)


def run_task(fn: Callable[..., Any], args: tuple[Any, ...], threads: int,
             cwd: str) -> dict[str, Any]:
    """A task in a Ray worker: set the threads, run in the driver's folder where it exists
    here, and report the node, the process, the attempt and the episodes (an exception
    leaves with its attempt as ``lsdiff_attempt``)."""
    import ray

    attempt = task_attempt()
    apply_threads(threads)
    here = os.getcwd()
    counter = Progress()
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        if cwd and os.path.isdir(cwd):
            os.chdir(cwd)
        value = fn(*args, progress=counter)
    except Exception as err:
        err.lsdiff_attempt = attempt  # type: ignore[attr-defined]
        raise
    finally:
        os.chdir(here)
    return {"value": value, "node_id": ray.get_runtime_context().get_node_id(),
            "pid": os.getpid(), "attempt": attempt, "seconds": time.perf_counter() - t0,
            "cpu_seconds": time.process_time() - c0, "episodes": counter.n}


class RayExecutor:
    """Runs tasks on a Ray cluster (see the module docstring).

    :param address: the cluster (``host:port`` of the head's GCS, ``ray://host:port``,
        ``auto``); None: ``RAY_ADDRESS``, else ``"local"``: a Ray started for the run.
    :param chunk: seeds per task (None: the caller's default, e.g. :func:`suite_chunk`).
    :param cpus_per_task: ``num_cpus`` of every task, and its thread count.
    :param num_cpus: CPUs of a local Ray started here (None: every core).
    :param max_retries: Ray's retries of a task whose worker died.
    :param connect_timeout: seconds the address check waits.
    :param init_kwargs: more keyword arguments of ``ray.init`` (e.g. ``_temp_dir``).

    A context manager: entering connects (once, re-entrant) and warms every node; leaving
    shuts down a Ray instance this executor started or connected to. ``task_log`` keeps
    an :class:`Outcome` of every task it ran (node id, process, attempts, seconds).
    """

    name = "ray"

    def __init__(self, address: str | None = None, chunk: int | None = None,
                 cpus_per_task: int = 1, num_cpus: int | None = None,
                 max_retries: int = DEFAULT_MAX_RETRIES,
                 connect_timeout: float = CONNECT_TIMEOUT,
                 init_kwargs: Mapping[str, Any] | None = None) -> None:
        for label, value, low in (("chunk", chunk, 1), ("cpus_per_task", cpus_per_task, 1),
                                  ("num_cpus", num_cpus, 1), ("max_retries", max_retries, 0)):
            if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                      or value < low):
                raise ValueError(f"{label} = {value!r}: expected an integer >= {low}")
        self.address = address
        self.chunk = chunk
        self.cpus_per_task = cpus_per_task
        self.num_cpus = num_cpus
        self.max_retries = max_retries
        self.connect_timeout = connect_timeout
        self.init_kwargs = dict(init_kwargs or {})
        self.task_log: list[Outcome] = []
        self.warmed: dict[str, dict[str, Any]] = {}  # node id -> the warm-up's report
        self._depth = 0
        self._owned = False
        self._remote: Any = None

    # -- the session ----------------------------------------------------------------------

    @property
    def resolved_address(self) -> str:
        """The address connected to: ``address``, else ``RAY_ADDRESS``, else ``"local"``."""
        return self.address or os.environ.get("RAY_ADDRESS") or "local"

    def check(self) -> None:
        """Fail fast, before anything is built: Ray is installed (ImportError naming the
        extra) and something answers at the address (:class:`ClusterUnreachableError`)."""
        ray = import_ray()
        if not ray.is_initialized() and self.resolved_address not in ("local", "auto"):
            probe_address(self.resolved_address, self.connect_timeout)

    def check_specs(self, specs: Sequence[Any]) -> None:
        """A controller given as a Python object must pickle to reach the workers."""
        from agents.bench.specs import SpecError

        ray = import_ray()
        for spec in specs:
            if spec.kind != "object":
                continue
            try:
                ray.cloudpickle.dumps(spec.obj)
            except Exception as err:  # whatever pickling raises
                raise SpecError(
                    f"controller {spec.display!r} is a Python object ({spec.target}) that "
                    f"cannot be pickled ({type(err).__name__}: {err}); with executor 'ray' "
                    f"every worker builds its own controllers: name it by a spec "
                    f"(module.path:attr of a factory, a built-in, sb3:/onnx:/torchscript: "
                    f"PATH), make it picklable, or run with executor='local'") from err

    def env_vars(self) -> dict[str, str]:
        """The environment of every task (:func:`worker_env_vars`)."""
        return worker_env_vars(self.cpus_per_task, self._started_here)

    @property
    def slots(self) -> int:
        """Tasks the cluster runs at once: its CPUs over ``cpus_per_task`` (at least 1)."""
        import ray

        cpus = ray.cluster_resources().get("CPU", 0) if ray.is_initialized() else 0
        return max(1, int(cpus // self.cpus_per_task))

    @property
    def _started_here(self) -> bool:
        return self.resolved_address == "local"

    def __enter__(self) -> RayExecutor:
        if self._depth == 0:
            self._connect()
        self._depth += 1
        return self

    def __exit__(self, *exc: object) -> None:
        self._depth -= 1
        if self._depth == 0:
            self.close()

    def close(self) -> None:
        """Shut down the Ray connection if this executor made it."""
        import ray

        if self._owned:
            _WARMED.pop(ray.get_runtime_context().get_job_id(), None)
            ray.shutdown()
        self._owned, self._remote = False, None

    def _connect(self) -> None:
        ray = import_ray()
        if ray.is_initialized():
            self._owned = False
        else:
            address = self.resolved_address
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": True,
                                      **self.init_kwargs}
            if address == "local":
                kwargs.setdefault("num_cpus", self.num_cpus)
            else:
                probe_address(address, self.connect_timeout)
            t0 = time.perf_counter()
            init_ray(ray, address, kwargs)
            self._owned = True
            log.info("ray: connected to %s in %.1f s (%s CPUs)",
                     "a local Ray started for the run" if address == "local" else address,
                     time.perf_counter() - t0, ray.cluster_resources().get("CPU", 0))
        self._remote = ray.remote(run_task)
        try:
            self._warm_nodes()
        except BaseException:
            self.close()
            raise

    def _warm_nodes(self) -> None:
        """The warm-up task on every alive node with the CPUs of a task, in parallel."""
        import ray
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        job = ray.get_runtime_context().get_job_id()
        self.warmed = _WARMED.setdefault(job, {})
        nodes = [n for n in ray.nodes() if n.get("Alive")
                 and n.get("Resources", {}).get("CPU", 0) >= self.cpus_per_task
                 and n["NodeID"] not in self.warmed]
        if not nodes and not self.warmed:
            raise ExecutorError(f"the Ray cluster at {self.resolved_address!r} has no alive "
                                f"node with {self.cpus_per_task} CPU(s) for a task")
        if not nodes:
            return
        warm = ray.remote(_make_warm())
        t0 = time.perf_counter()
        refs = [warm.options(
            num_cpus=self.cpus_per_task, runtime_env={"env_vars": self.env_vars()},
            scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False),
            name="lsdiff-warm").remote(PACKAGES, self.cpus_per_task, os.getcwd())
            for n in nodes]
        log.info("ray: warming the compile cache on %d node(s)", len(refs))
        reports = ray.get(refs)
        missing = [r for r in reports if r["missing"]]
        if missing:
            raise ExecutorError(missing_package_message(self.resolved_address, missing))
        for r in reports:
            self.warmed[r["node_id"]] = r
        log.info("ray: %d node(s) ready in %.1f s", len(reports), time.perf_counter() - t0)

    # -- running tasks ---------------------------------------------------------------------

    def run(self, tasks: Sequence[Task], bar: Any = None, then: Then | None = None) -> _Run:
        """Submit ``tasks`` and yield their :class:`Outcome` as they finish (the bar is
        told of each finished task's episodes); the follow-ups ``then`` gives for a task
        that succeeded are submitted at once, so that work which needs one task's value
        does not wait for the whole batch."""
        import ray

        if self._remote is None:
            raise RuntimeError("RayExecutor.run outside its session: use `with executor:`")
        cwd = os.getcwd()
        options = {"num_cpus": self.cpus_per_task, "max_retries": self.max_retries,
                   "retry_exceptions": False, "scheduling_strategy": "SPREAD",
                   "runtime_env": {"env_vars": self.env_vars()}}
        refs: dict[Any, Task] = {}
        pending: list[Any] = []

        def submit(batch: Iterable[Task]) -> None:
            for task in batch:
                ref = self._remote.options(name=f"lsdiff {task.label}", **options).remote(
                    task.fn, task.args, self.cpus_per_task, cwd)
                refs[ref] = task
                pending.append(ref)

        submit(tasks)

        def cancel(which: Callable[[Task], bool]) -> None:
            for ref in [r for r in pending if which(refs[r])]:
                pending.remove(ref)
                try:
                    ray.cancel(ref)
                except Exception:  # already finished or gone: nothing to cancel
                    log.debug("ray: cancel of %s failed", refs[ref].label)

        def outcomes() -> Iterator[Outcome]:
            try:
                while pending:
                    done, _ = ray.wait(pending, num_returns=1)
                    for ref in done:
                        pending.remove(ref)
                        out = self._outcome(refs[ref], ref, bar)
                        if then is not None and out.error is None:
                            submit(then(out))
                        yield out
            finally:
                cancel(lambda task: True)

        return _Run(outcomes(), cancel)

    def _outcome(self, task: Task, ref: Any, bar: Any) -> Outcome:
        import ray

        try:
            res = ray.get(ref)
        except ray.exceptions.RayError as err:
            cause = err.cause if isinstance(err, ray.exceptions.RayTaskError) else err
            # the task's own exception carries its attempt; a task whose worker died at
            # every attempt has used them all
            died = (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError,
                    ray.exceptions.OutOfMemoryError)
            attempts = getattr(cause, "lsdiff_attempt",
                               self.max_retries + 1 if isinstance(err, died) else 1)
            out = Outcome(task, error=cause if isinstance(cause, BaseException) else err,
                          attempts=attempts)
            if attempts > 1:
                log.warning("ray: task %s ran %d times (its worker died and Ray retried it, "
                            "max_retries=%d) and failed", task.label, attempts,
                            self.max_retries)
        else:
            out = Outcome(task, value=res["value"], node_id=res["node_id"], pid=res["pid"],
                          attempts=res["attempt"], seconds=res["seconds"],
                          cpu_seconds=res["cpu_seconds"], episodes=res["episodes"])
            if out.attempts > 1:
                log.warning("ray: task %s was retried: it ran %d times (a worker died; "
                            "max_retries=%d)", task.label, out.attempts, self.max_retries)
            if bar is not None and out.episodes:
                bar.update(out.episodes)
        self.task_log.append(out)
        return out


def failure_text(err: BaseException) -> str:
    """``Type: message`` of a task's error, with the fix where a worker could not import
    the package (a node that joined after the warm-up, without it)."""
    text = f"{type(err).__name__}: {err}"
    if any(f"No module named '{name}" in text for name in PACKAGES):
        text += (" -- a node of the cluster lacks lsdiff-env: install it on every node "
                 "(see docs/cluster.md)")
    return text


def init_ray(ray: Any, address: str, kwargs: dict[str, Any]) -> None:
    """``ray.init(address=address, **kwargs)``, whatever it raises turned into a
    :class:`ClusterUnreachableError` naming the address (``"local"``: a Ray started here)."""
    try:
        ray.init(address=address, **kwargs)
    except Exception as err:  # whatever ray.init raises: name the address
        what = "cannot start a local Ray" if address == "local" else "cannot connect"
        raise ClusterUnreachableError(f"Ray address {address!r}: {what} "
                                      f"({type(err).__name__}: {err})") from err


def task_values(run: Iterable[Outcome], what: str) -> dict[tuple[Any, ...], Any]:
    """The value of every task of ``run`` by key, for a command whose work is all or
    nothing (``what`` names it in the error): the first failure stops the run, a local
    task's own exception raised as it is, a Ray task's as :class:`ExecutorError` naming
    its id and seeds (and the attempts, where its worker died each time)."""
    values = {}
    for out in run:
        if out.error is not None:
            if out.node_id is None and out.pid == os.getpid():
                raise out.error  # a local task: its own exception
            retried = (f" after {out.attempts} attempts (its worker died each time)"
                       if out.attempts > 1 else "")
            raise ExecutorError(f"{what}: the task {out.task.label} failed{retried}: "
                                f"{failure_text(out.error)}") from out.error
        values[out.task.key] = out.value
    return values


def missing_package_message(address: str, reports: Sequence[Mapping[str, Any]]) -> str:
    """The error for nodes whose workers cannot import the package."""
    where = "; ".join(f"node {r['node_id'][:12]} ({r['host']}, {r['python']}): {r['missing']}"
                      for r in reports)
    return (f"--executor ray: the workers of the Ray cluster at {address!r} cannot import "
            f"lsdiff-env ({where}). Install the package on every node, at the version here "
            f"and with the extras the controllers need (e.g. pip install \"lsdiff-env[rl]\", "
            f"or pip install -e . in a checkout at the same path; in a cluster-launcher YAML, "
            f"under setup_commands), see docs/cluster.md")


def add_executor_flags(ap: argparse.ArgumentParser, chunk_help: str) -> None:
    """``--executor``, ``--address`` and ``--chunk`` on a command line's parser (the
    benchmark's and the oracle's); ``chunk_help`` says what a task's seeds are."""
    ap.add_argument("--executor", choices=EXECUTORS, default="local",
                    help="where the work runs: local (this process, the default) or ray "
                         "(tasks of --chunk seeds of one id on a Ray cluster; needs the ray "
                         "extra; the results are the same, see docs/cluster.md)")
    ap.add_argument("--address", default=None, metavar="ADDR",
                    help="with --executor ray: the cluster (HOST:PORT of the head node, "
                         "ray://HOST:PORT, auto; default: RAY_ADDRESS, else a local Ray "
                         "started for the run)")
    ap.add_argument("--chunk", type=int, default=None, metavar="N",
                    help=f"with --executor ray: seeds per task ({chunk_help})")


def executor_from_flags(ap: argparse.ArgumentParser,
                        args: argparse.Namespace) -> LocalExecutor | RayExecutor:
    """The executor :func:`add_executor_flags`' flags name; a usage error for
    ``--address`` or ``--chunk`` without ``--executor ray`` or a chunk below 1."""
    if args.executor == "local" and (args.address is not None or args.chunk is not None):
        ap.error("--address and --chunk are for --executor ray")
    if args.chunk is not None and args.chunk < 1:
        ap.error(f"--chunk {args.chunk}: expected an integer >= 1")
    return make_executor(args.executor, address=args.address, chunk=args.chunk)


def make_executor(executor: str | LocalExecutor | RayExecutor | None = "local",
                  address: str | None = None, chunk: int | None = None
                  ) -> LocalExecutor | RayExecutor:
    """The executor named ``executor`` (``"local"`` or ``"ray"``; an executor object is
    returned as it is). ``address`` and ``chunk`` are for ``"ray"``."""
    if executor is None or executor == "local":
        if address is not None:
            raise ValueError(f"address {address!r} is for executor 'ray', not 'local'")
        return LocalExecutor()
    if executor == "ray":
        return RayExecutor(address=address, chunk=chunk)
    if isinstance(executor, LocalExecutor | RayExecutor):
        if address is not None:
            raise ValueError("address: give it to the RayExecutor itself "
                             "(RayExecutor(address=...))")
        return executor
    raise ValueError(f"executor = {executor!r}: expected one of {', '.join(EXECUTORS)} or an "
                     f"executor object")


def noop_task(progress: Any = None) -> None:
    """A task that does nothing: what ``benchmarks/ray_speedup.py`` times as the overhead
    of a task."""


# -- the benchmark's tasks (lsdiff-bench) ----------------------------------------------------

def episode_records(env_id: str, names: Sequence[str],
                    infos: Sequence[Sequence[Mapping[str, Any]]]) -> list[dict[str, Any]]:
    """The ``results.json`` episode records of :func:`agents.bench.rollout.run_episodes`'s
    final infos (``infos[g]``: controller ``names[g]``'s episodes)."""
    from agents.bench.stats import METRICS

    return [{"env_id": env_id, "controller": name, "seed": fi["seed"],
             "outcome": str(fi["outcome"]), **{m: float(fi[m]) for m in METRICS}}
            for name, runs in zip(names, infos, strict=True) for fi in runs]


def suite_task(env_id: str, specs: Sequence[Any], controller_args: Mapping[str, Any],
               seeds: Sequence[int], progress: Any = None) -> dict[str, Any]:
    """One (id, seed chunk) of ``lsdiff-bench`` in a worker: builds every controller from
    its spec for ``env_id`` and plays them on ``seeds``. A controller's error is returned
    (with the episodes that finished), not raised: it is not the worker's fault, and Ray
    must not retry it."""
    from agents.bench.rollout import ControllerError, run_episodes
    from agents.bench.specs import build_controller

    names = [s.display for s in specs]
    ctrls = [build_controller(s, env_id, controller_args.get(s.display, {})) for s in specs]
    threads = os.environ.get("LSDIFF_NUM_THREADS", "")
    if threads.isdigit():  # a controller that imported torch: its threads are the task's
        apply_threads(int(threads))
    try:
        infos = run_episodes(ctrls, env_id, seeds, progress=progress, names=names)
    except ControllerError as err:
        return {"records": episode_records(env_id, names, err.finished),
                "error": {"message": str(err), "controller": err.controller,
                          "seeds": list(err.seeds)}}
    return {"records": episode_records(env_id, names, infos), "error": None}


def _shipped(spec: Any) -> Any:
    """The spec a worker builds from: a file path made absolute (the worker may run in
    another folder); everything else as it is."""
    from agents.bench.specs import FILE_KINDS

    if spec.kind in FILE_KINDS and not os.path.isabs(spec.target) \
            and os.path.exists(spec.target):
        return type(spec)(spec.display, spec.kind, os.path.abspath(spec.target), spec.obj)
    return spec


@dataclass
class SuiteRun:
    """What :func:`run_suite_tasks` returns: the records in the local order and the error
    that stopped the run (``(message, controller, env_id, seeds)``; None if complete)."""

    records: list[dict[str, Any]]
    error: tuple[str, str, str, list[int]] | None = None
    outcomes: list[Outcome] = field(default_factory=list)


def run_suite_tasks(executor: RayExecutor | LocalExecutor, specs: Sequence[Any],
                    controller_args: Mapping[str, Mapping[str, Any]], env_ids: Sequence[str],
                    seeds: Sequence[int], bar: Any = None,
                    chunk: int | None = None) -> SuiteRun:
    """Every controller on every id's ``seeds`` as (id, seed chunk) tasks.

    The records come back sorted into the local order (id, controller, seed). A task that
    fails stops the run: the tasks of later ids (and the unfinished ones of its id) are
    cancelled, those of earlier ids finish, so what is kept is what the local run keeps:
    every earlier id complete, and the episodes of the failing id that had finished. The
    error of the earliest failing id is the run's.
    """
    executor.check_specs(specs)
    chunk = (chunk or executor.chunk
             or suite_chunk(len(seeds), len(env_ids), executor.slots))
    names = [s.display for s in specs]
    shipped = [_shipped(s) for s in specs]
    kwargs = {n: dict(controller_args.get(n, {})) for n in names}
    tasks = [Task(key=(i, k), fn=suite_task, args=(env_id, shipped, kwargs, part),
                  label=f"{env_id} {seed_text(part)}", env_id=env_id, seeds=tuple(part),
                  episodes=len(names) * len(part))
             for i, env_id in enumerate(env_ids)
             for k, part in enumerate(chunks(seeds, chunk))]
    done: list[tuple[Outcome, list[dict[str, Any]]]] = []
    error: tuple[int, int, tuple[str, str, str, list[int]]] | None = None
    run = executor.run(tasks, bar)
    for out in run:
        i, k = out.task.key
        if error is not None and i > error[0]:
            continue  # finished before the cancel reached it: a later id than the error's
        failure = None
        if out.error is not None:
            failure = (f"{out.task.label}: the task failed"
                       + (f" after {out.attempts} attempts (its worker died each time; "
                          f"max_retries={getattr(executor, 'max_retries', 0)})"
                          if out.attempts > 1 else "")
                       + f": {failure_text(out.error)}",
                       ", ".join(names), out.task.env_id, list(out.task.seeds))
        else:
            done.append((out, out.value["records"]))
            if out.value["error"] is not None:
                e = out.value["error"]
                failure = (e["message"], e["controller"], out.task.env_id, e["seeds"])
        if failure is not None and (error is None or (i, k) < error[:2]):
            error = (i, k, failure)
            run.cancel(lambda task, i=i: task.key[0] >= i)
    order = {(e, n): (a, b) for a, e in enumerate(env_ids) for b, n in enumerate(names)}
    position = {s: j for j, s in enumerate(int(s) for s in seeds)}
    records = [r for out, recs in done for r in recs
               if error is None or out.task.key[0] <= error[0]]
    records.sort(key=lambda r: (*order[r["env_id"], r["controller"]], position[r["seed"]]))
    return SuiteRun(records, None if error is None else error[2], [o for o, _ in done])

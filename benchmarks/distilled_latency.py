"""Forward-pass latency of ``mpc_distilled``'s network: one observation, batch 1, one thread.

::

    python benchmarks/distilled_latency.py [--path agents/pretrained/mpc_distilled]
        [--calls 20000] [--repeats 5]

Times, on one feature row (the network's input: the observation history, see
:mod:`agents.mpc.distilled`), each of

- ``onnx``: ``model.onnx`` in onnxruntime with ``intra_op_num_threads = 1`` and
  ``inter_op_num_threads = 1`` (the exported network, the issue's budget of 0.1 ms);
- ``numpy``: :meth:`MLPNetwork.outputs` from ``weights.npz`` (the forward pass the
  controller runs);
- ``controller``: a whole :meth:`DistilledController.predict` of one observation (the
  history's update, input checks, the state machine beside a residual or option network,
  and the network at a decision),

and prints the median over ``calls`` calls in µs (the best median of ``repeats`` rounds,
each round's median in brackets). NumPy's BLAS is held to one thread by setting
``OMP_NUM_THREADS`` etc. to 1 before NumPy is imported (unless the caller set them).
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

#: the issue's budget for one forward pass, µs
BUDGET_US = 100.0


def median_us(fn: Callable[[], object], calls: int) -> float:
    """Median wall time of ``fn()`` over ``calls`` calls, µs (after 100 warm-up calls)."""
    for _ in range(100):
        fn()
    times = np.empty(calls)
    clock = time.perf_counter_ns
    for i in range(calls):
        t0 = clock()
        fn()
        times[i] = clock() - t0
    return float(np.median(times)) / 1e3


def onnx_session(path: Path) -> object:
    """An onnxruntime session of ``path`` on one thread (intra- and inter-op)."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    return ort.InferenceSession(str(path), sess_options=opts,
                                providers=["CPUExecutionProvider"])


def workloads(folder: Path) -> dict[str, Callable[[], object]]:
    """The timed calls on one feature row of the network in ``folder``, by name."""
    from agents.mpc.distilled import ONNX_FILE, DistilledController
    from lsdiff_env.envs import OBS_NAMES

    ctrl = DistilledController(path=folder)
    net = ctrl.network
    rng = np.random.default_rng(0)
    x = (net.mean + net.scale * rng.standard_normal(net.n_features)).reshape(1, -1)
    x32 = x.astype(np.float32)
    session = onnx_session(folder / ONNX_FILE)
    name = session.get_inputs()[0].name
    obs = x[0, :len(OBS_NAMES)]
    state = ctrl.initial_state(1)
    return {"onnx": lambda: session.run(None, {name: x32}),
            "numpy": lambda: net.outputs(x),
            "controller": lambda: ctrl.predict(obs, state)}


def main(argv: list[str] | None = None) -> int:
    """Time the workloads and print a table (µs)."""
    from agents.mpc.distilled import DEFAULT_PATH

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--path", type=Path, default=DEFAULT_PATH, help="the network's folder")
    p.add_argument("--calls", type=int, default=20_000, help="timed calls per round")
    p.add_argument("--repeats", type=int, default=5, help="rounds (the best median wins)")
    args = p.parse_args(argv)
    print(f"mpc_distilled forward pass, batch 1, one thread ({args.path}); budget "
          f"{BUDGET_US:.0f} µs")
    print(f"{'path':<12} {'median µs':>10}  rounds")
    for label, fn in workloads(args.path).items():
        rounds = [median_us(fn, args.calls) for _ in range(args.repeats)]
        print(f"{label:<12} {min(rounds):>10.1f}  [{', '.join(f'{r:.1f}' for r in rounds)}]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

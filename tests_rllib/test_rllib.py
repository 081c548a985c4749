"""RLlib's PPO (``examples/rllib_ppo.py``) trains on LSDiffCorner-v0 on RLlib's current API
stack, with its environment registered in every worker, and its export plays in
``lsdiff-bench`` as ``torchscript:PATH`` (and ``onnx:PATH`` where onnx is installed).

Outside ``tests/`` on purpose: ``ray[rllib]`` 2.61 pins ``gymnasium==1.2.2``, so these run
in a virtual environment of their own (``ci/rllib.sh`` builds it and runs them); the main
suite never collects them. Skipped where RLlib is not installed.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("ray.rllib")
pytest.importorskip("torch")

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "rllib_ppo.py"
ENV_ID = "LSDiffCorner-v0"
# 2 iterations of 1,024 steps from one EnvRunner of 2 envs: each env plays past an episode
TINY = ["--iterations", "2", "--num-env-runners", "1", "--num-envs-per-env-runner", "2",
        "--train-batch-size", "1024", "--minibatch-size", "128", "--num-epochs", "2",
        "--hidden", "32,32", "--num-cpus", "2", "--seed", "0"]


def _env(ray_tmp: Path) -> dict[str, str]:
    return {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_TMPDIR": str(ray_tmp),
            "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get(
                "PYTHONPATH", "")) if p)}


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """One run of the example: 2 iterations, exported as TorchScript (and ONNX if onnx is
    installed)."""
    out = tmp_path_factory.mktemp("rllib")
    ray_tmp = Path(tempfile.mkdtemp(prefix="rl", dir="/tmp"))  # short: Ray's socket paths
    exports = [out / "policy.pt"]
    try:
        import onnx  # noqa: F401
        import onnxruntime  # noqa: F401

        exports.append(out / "policy.onnx")
    except ImportError:
        pass
    cmd = [sys.executable, str(EXAMPLE), *TINY, "--json", str(out / "run.json")]
    for path in exports:
        cmd += ["--export", str(path)]
    try:
        proc = subprocess.run(cmd, cwd=out, env=_env(ray_tmp), capture_output=True, text=True,
                              timeout=600)
        assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-6000:]
        yield {"out": out, "exports": exports, "stdout": proc.stdout,
               "run": json.loads((out / "run.json").read_text()), "ray_tmp": ray_tmp}
    finally:
        shutil.rmtree(ray_tmp, ignore_errors=True)


def test_ppo_trains_on_the_new_api_stack(trained: dict[str, Any]) -> None:
    run = trained["run"]
    assert run["env_id"] == ENV_ID
    steps = [it["env_steps"] for it in run["iterations"]]
    assert steps == [1024, 2048], steps
    assert "iteration 2: 2048 env steps" in trained["stdout"]
    # each of the 2 envs played 1,024 steps: past the end of an episode (~550 steps)
    last = run["iterations"][-1]
    assert last["episodes"] >= 1 and np.isfinite(last["episode_return_mean"])


def test_export_is_the_rlmodules_deterministic_policy(trained: dict[str, Any]) -> None:
    from agents.loaders import load_onnx, load_torchscript
    from lsdiff_env.envs import OBS_NAMES

    checks = {Path(c["path"]).suffix: c for c in trained["run"]["exports"]}
    assert set(checks) == {p.suffix for p in trained["exports"]}
    for check in checks.values():
        # the example compared the file with the RLModule after RLlib's MeanStdFilter
        assert check["shape"] == [256, 1] and check["max_abs_diff"] < 1e-5, check
        assert -1.0 <= check["actions_range"][0] <= check["actions_range"][1] <= 1.0
    obs = np.random.default_rng(0).normal(size=(5, len(OBS_NAMES))) * 50.0  # raw units
    for path in trained["exports"]:
        ctrl = load_torchscript(path) if path.suffix == ".pt" else load_onnx(path)
        action, _ = ctrl.predict(obs.astype(np.float32))
        assert action.shape == (5, 1) and np.all(np.abs(action) <= 1.0)
        single, _ = ctrl.predict(obs[0].astype(np.float32))
        np.testing.assert_allclose(single.reshape(1), action[0], rtol=1e-5, atol=1e-6)


def test_lsdiff_bench_plays_the_export(trained: dict[str, Any]) -> None:
    out = trained["out"] / "bench"
    script = Path(sys.executable).with_name("lsdiff-bench")
    runner = [str(script)] if script.exists() else [sys.executable, "-c",
                                                   "import sys; from agents.bench.cli import "
                                                   "main; sys.exit(main())"]
    specs = ",".join(["open"] + [f"rl{p.suffix.replace('.', '_')}="
                                 f"{'torchscript' if p.suffix == '.pt' else 'onnx'}:{p}"
                                 for p in trained["exports"]])
    cmd = [*runner, "--controllers", specs, "--episodes", "1", "--envs", ENV_ID,
           "--no-plots", "--no-progress", "--out", str(out)]
    proc = subprocess.run(cmd, cwd=trained["out"], env=_env(trained["ray_tmp"]),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    results = json.loads((out / "results.json").read_text())
    assert results["complete"] and results["config"]["env_ids"] == [ENV_ID]
    scores = {name: s["score"]["mean"] for name, s in results["summary"].items()}
    assert "rl_pt" in scores and all(np.isfinite(v) for v in scores.values()), scores
    if "rl_onnx" in scores:  # the same policy in both formats
        assert scores["rl_onnx"] == pytest.approx(scores["rl_pt"], abs=1e-3)
    print(f"lsdiff-bench scores (1 episode of {ENV_ID}): {scores}")

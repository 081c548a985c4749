"""Benchmarking anyone's controller: every spec kind of ``agents.bench.specs`` end to end
through ``lsdiff-bench`` and ``agents.benchmark.evaluate``, each bad case with its message,
and a controller that fails mid-run (its partial results written, marked incomplete)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from agents.bench.specs import SpecError, parse_spec
from agents.bench.suite import eval_seeds
from agents.benchmark import IncompleteRunError, evaluate, main
from agents.registry import list_controllers

ENV = "LSDiffHairpin-v0"
ROOT = Path(__file__).resolve().parents[1]

POLICIES = '''
import numpy as np
from agents.registry import make_controller


def half(obs):                       # a plain callable: a batch in, n actions out
    return np.zeros(len(obs))


class Constant:                      # a class with predict: made with --controller-arg
    def __init__(self, share=0.0):
        self.action = 2.0 * share - 1.0

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.full((len(obs), 1), self.action, dtype=np.float32), state


def tuned_state_machine(env_id):     # a factory that takes the id being run
    return make_controller("state_machine", env_id=env_id)


def wrong_shape(obs):
    return np.zeros((len(obs), 2))


def too_big(obs):
    return np.full(len(obs), 1.5)


class NanLater:                      # on LSDiffCorner-v0: fine at first, NaN after 50 calls
    def __init__(self, env_id):
        self.calls, self.bad = 0, env_id == "LSDiffCorner-v0"

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        value = np.nan if self.bad and self.calls > 50 else 0.0
        return np.full((len(obs), 1), value, dtype=np.float32), state


class Raises:                        # passes the check, raises in the run
    def __init__(self):
        self.calls = 0

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        if self.calls > 10:
            raise RuntimeError("boom")
        return np.zeros((len(obs), 1), dtype=np.float32), state


class WrongObservation:
    class observation_space:         # as a policy trained on another env declares it
        shape = (7,)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(obs), 1), dtype=np.float32), state


instance = Constant(0.5)
'''


@pytest.fixture()
def policies(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """A user's module on sys.path (a temporary folder), its name returned."""
    (tmp_path / "my_policies.py").write_text(POLICIES)
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("my_policies", None)
    return "my_policies"


def _bench(out: Path, controllers: str, *extra: str, episodes: int = 2) -> dict[str, Any]:
    assert main(["--controllers", controllers, "--episodes", str(episodes), "--envs", ENV,
                 "--out", str(out), "--no-progress", "--no-plots", *extra]) == 0
    return json.loads((out / "results.json").read_text())


def test_module_specs_end_to_end(tmp_path: Path, policies: str) -> None:
    """A callable, a class with --controller-arg, an instance and a factory taking env_id,
    with display names; each plays the built-in it equals episode for episode."""
    res = _bench(tmp_path, f"passive,half={policies}:half,const={policies}:Constant,"
                           f"inst={policies}:instance,sm={policies}:tuned_state_machine,"
                           f"state_machine", "--controller-arg", "const:share=0.5",
                           "--controller-arg", "passive:share=0.5")
    assert res["config"]["names"] == ["passive", "half", "const", "inst", "sm",
                                      "state_machine"]
    assert res["config"]["controllers"][1] == f"half={policies}:half"
    by = {c: [e["score"] for e in res["episodes"] if e["controller"] == c]
          for c in res["config"]["names"]}
    # action 0 is p = p_max / 2: the passive controller at share 0.5, episode for episode
    assert by["half"] == by["const"] == by["inst"] == by["passive"]
    # the factory got the id, so it is the calibrated state machine
    assert by["sm"] == by["state_machine"]


def _doc_block(after: str) -> str:
    """The indented code block that follows the line ending with ``after`` in
    docs/your-policy.md."""
    lines = (ROOT / "docs" / "your-policy.md").read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.rstrip().endswith(after)) + 2
    block = []
    for line in lines[start:]:
        if line and not line.startswith("    "):
            break
        block.append(line[4:])
    return "\n".join(block).strip() + "\n"


def test_the_documented_entry_point_plugin_through_a_fresh_cli(tmp_path: Path) -> None:
    """docs/your-policy.md's plugin, as written there, installed as a distribution (its
    dist-info with the entry point), found by name by lsdiff-bench in a fresh process."""
    site = tmp_path / "site"
    (site / "my_lsd").mkdir(parents=True)
    (site / "my_lsd" / "__init__.py").write_text("")
    (site / "my_lsd" / "control.py").write_text(_doc_block("in `my_lsd/control.py`:"))
    toml = _doc_block("In its `pyproject.toml`:")
    group, entry = toml.splitlines()[0], toml.splitlines()[1]
    assert group == '[project.entry-points."lsdiff_env.controllers"]'
    name, target = (part.strip().strip('"') for part in entry.split("="))
    dist = site / "my_lsd-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-lsd\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(f"[lsdiff_env.controllers]\n{name} = {target}\n")
    env = {**os.environ, "PYTHONPATH": f"{site}{os.pathsep}{ROOT}"}
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "agents.benchmark", "--controllers",
                           f"open,{name}", "--episodes", "1", "--envs", ENV, "--out",
                           str(out), "--no-progress", "--no-plots"], capture_output=True,
                          text=True, env=env, cwd=tmp_path, timeout=600)
    assert done.returncode == 0, done.stderr
    res = json.loads((out / "results.json").read_text())
    assert res["complete"] and res["config"]["names"] == ["open", "my_lsd"]
    assert res["summary"]["my_lsd"]["mean_p"]["mean"] > 0.0  # it used the clutch
    help_text = subprocess.run([sys.executable, "-m", "agents.benchmark", "--help"],
                               capture_output=True, text=True, env=env, timeout=120).stdout
    assert "lsdiff_env.controllers" in help_text


def test_evaluate_takes_python_objects(tmp_path: Path) -> None:
    """The notebook API: objects and specs by display name, the same files written."""
    res = evaluate({"zero": lambda obs: np.zeros(len(obs)), "passive": "passive"},
                   envs=[ENV], episodes=2, seed=1, out=tmp_path, plots=False, progress=False,
                   controller_args={"passive": {"share": 0.5}})
    assert (tmp_path / "summary.md").exists()
    assert json.loads((tmp_path / "results.json").read_text()) == res
    assert res["config"]["seeds"] == eval_seeds(1, 2)
    assert res["paired"]["reference"] == "zero"
    assert res["paired"]["suite"]["passive"]["score"]["mean_diff"] == 0.0
    assert res["provenance"]["command"].startswith("agents.benchmark.evaluate(")


@pytest.mark.parametrize(("spec", "message"), [
    ("{m}:wrong_shape", "actions of shape (2, 2)"),
    ("{m}:too_big", "action 1.5 is not a finite value in [-1, 1]"),
    ("{m}:WrongObservation", "expects observations of size 7"),
    ("{m}:missing", "has no attribute 'missing'"),
    ("no_such_module_xyz:policy", "cannot import 'no_such_module_xyz'"),
    ("not_a_controller", "unknown controller 'not_a_controller'"),
    ("bad=", "names nothing"),
    ("sb3:", "no path after 'sb3:'"),
    ("{m}:instance", "is not a factory"),  # with a --controller-arg below
])
def test_bad_controllers_are_refused_before_the_first_episode(
        tmp_path: Path, policies: str, capsys: pytest.CaptureFixture[str], spec: str,
        message: str) -> None:
    spec = spec.format(m=policies)
    extra = ["--controller-arg", f"{spec}:share=0.2"] if spec.endswith(":instance") else []
    with pytest.raises(SystemExit) as exc:
        main(["--controllers", spec, "--episodes", "1", "--envs", ENV, "--out",
              str(tmp_path / "out"), "--no-progress", *extra])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert not (tmp_path / "out").exists()  # nothing was run


def test_check_names_the_controller_id_and_seed(tmp_path: Path, policies: str) -> None:
    with pytest.raises(SpecError) as exc:
        evaluate([f"big={policies}:too_big"], envs=[ENV], episodes=1, seed=5, plots=False,
                 progress=False)
    text = str(exc.value)
    assert "'big'" in text and ENV in text and f"seed {eval_seeds(5, 1)[0]}" in text


@pytest.mark.parametrize(("attr", "message"), [
    ("NanLater", "action nan is not a finite value"),
    ("Raises", "RuntimeError: boom"),
])
def test_a_controller_failing_mid_run_keeps_what_was_measured(
        tmp_path: Path, policies: str, capsys: pytest.CaptureFixture[str], attr: str,
        message: str) -> None:
    """The run stops with the controller's name, id and seed; results.json holds the
    episodes that finished (the first id's, complete) and says it is incomplete."""
    out = tmp_path / "out"
    code = main(["--controllers", f"open,bad={policies}:{attr}", "--episodes", "2",
                 "--envs", f"LSDiffCorner-v0,{ENV}", "--out", str(out), "--no-progress",
                 "--no-plots"])
    assert code == 1
    err = capsys.readouterr().err
    assert message in err and "'bad'" in err and "LSDiffCorner-v0" in err
    assert "marked incomplete" in err
    res = json.loads((out / "results.json").read_text())
    assert res["complete"] is False and res["env_ids_completed"] == []
    assert res["error"]["controller"] == "bad" and res["error"]["env_id"] == "LSDiffCorner-v0"
    assert set(res["error"]["seeds"]) <= set(eval_seeds(0, 2))


def test_a_failure_on_a_later_id_keeps_the_earlier_ids(tmp_path: Path, policies: str) -> None:
    with pytest.raises(IncompleteRunError) as exc:
        evaluate({"open": "open", "bad": f"{policies}:NanLater"}, envs=[ENV, "LSDiffCorner-v0"],
                 episodes=2, out=tmp_path, plots=False, progress=False)
    res = json.loads((tmp_path / "results.json").read_text())
    assert res == exc.value.results
    assert res["complete"] is False and res["env_ids_completed"] == [ENV]
    assert res["error"]["env_id"] == "LSDiffCorner-v0"
    # the completed id's episodes and statistics are all there
    assert sum(e["env_id"] == ENV for e in res["episodes"]) == 4
    assert set(res["summary"]) == {"open", "bad"} and list(res["by_env"]) == [ENV]
    assert res["summary"]["bad"]["score"]["mean"] is not None


def test_spec_parsing() -> None:
    builtins = list_controllers()
    assert parse_spec("ppo", builtins).kind == "builtin"
    s = parse_spec("mine=pkg.mod:attr", builtins)
    assert (s.display, s.kind, s.target, s.text) == ("mine", "module", "pkg.mod:attr",
                                                     "mine=pkg.mod:attr")
    s = parse_spec("sac=sb3:runs/sac/model.zip", builtins)
    assert (s.display, s.kind, s.target) == ("sac", "sb3", "runs/sac/model.zip")
    assert parse_spec("onnx:a=b.onnx", builtins).target == "a=b.onnx"
    with pytest.raises(SpecError, match="module.path:attr"):
        parse_spec("a b:c", builtins)


def test_two_variants_of_one_controller_by_display_name(tmp_path: Path) -> None:
    res = _bench(tmp_path, "a=passive,b=passive", "--controller-arg", "a:share=0.1",
                 "--controller-arg", "b:share=0.6")
    assert res["config"]["controller_args"] == {"a": {"share": 0.1}, "b": {"share": 0.6}}
    assert res["summary"]["a"]["mean_p"]["mean"] < res["summary"]["b"]["mean_p"]["mean"]
    with pytest.raises(SystemExit):
        main(["--controllers", "passive,passive", "--episodes", "1", "--out",
              str(tmp_path / "x")])


def test_loading_code_is_said_to_run_code() -> None:
    import agents.bench.specs as specs

    assert "runs code" in textwrap.dedent(specs.__doc__)

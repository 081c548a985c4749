"""agents.loaders: stable-baselines3 zips (bare, train.py and rl-zoo3 folders), ONNX and
TorchScript policies, and examples/cleanrl_ppo.py's exports, as controllers.

Every model is tiny and trained for a few hundred steps at most: the file runs in well
under a minute on a busy 2-core machine.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")

from stable_baselines3 import PPO, SAC  # noqa: E402
from stable_baselines3.common.vec_env import VecNormalize  # noqa: E402

from agents.base import Controller  # noqa: E402
from agents.bench.rollout import run_episodes  # noqa: E402
from agents.benchmark import main as benchmark_main  # noqa: E402
from agents.loaders import (  # noqa: E402
    SB3_ALGORITHMS,
    SB3Controller,
    detect_sb3_algorithm,
    load_onnx,
    load_sb3,
    load_torchscript,
)
from agents.ppo import ModelDirError, PPOController, write_manifest  # noqa: E402
from agents.vec_env import make_sb3_vec_env, make_suite_vec_env  # noqa: E402
from lsdiff_env.envs.kernel import NOBS as N_OBS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "LSDiffCorner-v0"
TINY_NET = {"net_arch": [16]}
# torch 2.13 deprecates TorchScript; these tests write TorchScript files on purpose
pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.script` is deprecated")


@pytest.fixture(scope="module", autouse=True)
def _one_torch_thread(thread_settings_kept):
    """Tiny networks on a busy machine: one torch thread (put back after the module)."""
    with thread_settings_kept():
        torch.set_num_threads(1)
        yield


@pytest.fixture(scope="module")
def real_obs() -> np.ndarray:
    """Observations of real states: 4 seeded lanes, after 0, 10 and 25 steps."""
    venv = gym.make_vec(ENV_ID, num_envs=4, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=11)
    rows = [obs]
    rng = np.random.default_rng(0)
    for k in range(25):
        obs, *_ = venv.step(rng.uniform(-1, 1, (4, 1)).astype(np.float32))
        if k in (9, 24):
            rows.append(obs)
    venv.close()
    return np.concatenate(rows).astype(np.float32)


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A SAC zip (no statistics) and a PPO zip with its VecNormalize pickle beside it."""
    root = tmp_path_factory.mktemp("sb3")
    sac = SAC("MlpPolicy", gym.make(ENV_ID), buffer_size=300, learning_starts=150,
              batch_size=32, policy_kwargs={"net_arch": [16, 16]}, seed=0)
    sac.learn(200)
    (root / "sac").mkdir()
    sac.save(root / "sac" / "sac.zip")

    venv = VecNormalize(make_sb3_vec_env(ENV_ID, n_envs=2, seed=0))
    ppo = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1,
              policy_kwargs=TINY_NET, seed=0)
    ppo.learn(64)
    (root / "ppo").mkdir()
    ppo.save(root / "ppo" / "ppo.zip")
    venv.save(root / "ppo" / "vecnormalize.pkl")
    venv.close()
    return {"sac": root / "sac" / "sac.zip", "ppo": root / "ppo" / "ppo.zip"}


def _expected_ppo(models: dict[str, Path], obs: np.ndarray) -> np.ndarray:
    """The PPO model's own deterministic actions on VecNormalize-normalised observations."""
    stats = VecNormalize.load(str(models["ppo"].parent / "vecnormalize.pkl"),
                              make_sb3_vec_env(ENV_ID, n_envs=1))
    model = PPO.load(models["ppo"], device="cpu")
    return model.predict(stats.normalize_obs(obs), deterministic=True)[0]


# ----------------------------------------------------------------------------------------
# stable-baselines3
def test_sac_zip(models: dict[str, Path], real_obs: np.ndarray) -> None:
    ctrl = load_sb3(models["sac"])
    assert isinstance(ctrl, Controller) and isinstance(ctrl, SB3Controller)
    assert ctrl.algorithm == "SAC" and ctrl.vec_normalize is None
    action, state = ctrl.predict(real_obs)
    assert action.shape == (len(real_obs), 1) and action.dtype == np.float32
    assert state is None and np.all(np.abs(action) <= 1.0)
    again, _ = ctrl.predict(real_obs)
    np.testing.assert_array_equal(action, again)  # deterministic by default
    own = SAC.load(models["sac"], device="cpu").predict(real_obs, deterministic=True)[0]
    np.testing.assert_allclose(action, own, rtol=0, atol=1e-6)
    single, _ = ctrl.predict(real_obs[0])
    assert single.shape == (1,)
    np.testing.assert_allclose(single, action[0], atol=1e-6)
    torch.manual_seed(0)
    sampled, _ = ctrl.predict(real_obs, deterministic=False)
    assert np.all(np.abs(sampled) <= 1.0) and not np.array_equal(sampled, action)


def test_ppo_zip_applies_vecnormalize(models: dict[str, Path], real_obs: np.ndarray) -> None:
    ctrl = load_sb3(models["ppo"])
    assert ctrl.algorithm == "PPO" and ctrl.vec_normalize is not None
    action, _ = ctrl.predict(real_obs)
    np.testing.assert_array_equal(action, _expected_ppo(models, real_obs))
    raw = PPO.load(models["ppo"], device="cpu").predict(real_obs, deterministic=True)[0]
    assert not np.array_equal(action, raw)  # the statistics were applied
    # a copy of the zip without its statistics plays the raw observations
    bare = models["ppo"].parent.parent / "bare.zip"
    shutil.copy(models["ppo"], bare)
    np.testing.assert_array_equal(load_sb3(bare).predict(real_obs)[0], raw)


def test_rl_zoo3_layout(models: dict[str, Path], real_obs: np.ndarray,
                        tmp_path: Path) -> None:
    run = tmp_path / "logs" / "ppo" / f"{ENV_ID}_1"
    (run / ENV_ID).mkdir(parents=True)
    shutil.copy(models["ppo"], run / f"{ENV_ID}.zip")
    shutil.copy(models["ppo"].parent / "vecnormalize.pkl", run / ENV_ID / "vecnormalize.pkl")
    (run / ENV_ID / "args.yml").write_text("- - algo\n  - ppo\n")
    expected = _expected_ppo(models, real_obs)

    ctrl = load_sb3(run)
    assert ctrl.path == run / f"{ENV_ID}.zip" and ctrl.vec_normalize is not None
    np.testing.assert_array_equal(ctrl.predict(real_obs)[0], expected)
    with pytest.raises(FileNotFoundError, match="best_model.zip"):
        load_sb3(run, best=True)
    shutil.copy(models["sac"], run / "best_model.zip")
    best = load_sb3(run, best=True)
    assert best.algorithm == "SAC" and best.path.name == "best_model.zip"
    assert best.vec_normalize is not None  # the run's statistics
    # only best_model.zip: the folder falls back to it; a zip passed itself finds the stats
    (run / f"{ENV_ID}.zip").unlink()
    shutil.copy(models["ppo"], run / "best_model.zip")
    np.testing.assert_array_equal(load_sb3(run).predict(real_obs)[0], expected)
    np.testing.assert_array_equal(load_sb3(run / "best_model.zip").predict(real_obs)[0],
                                  expected)


def test_train_py_run_folder(models: dict[str, Path], real_obs: np.ndarray,
                             tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(models["ppo"], run / "model.zip")
    shutil.copy(models["ppo"].parent / "vecnormalize.pkl", run / "vecnormalize.pkl")
    write_manifest(run)
    ctrl = load_sb3(run)
    assert isinstance(ctrl, SB3Controller)
    np.testing.assert_array_equal(ctrl.predict(real_obs)[0], _expected_ppo(models, real_obs))
    manifest = json.loads((run / "manifest.json").read_text())
    manifest["sha256"]["model.zip"] = "0" * 64
    (run / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ModelDirError, match="SHA-256"):
        load_sb3(run)


def test_residual_run_folder_is_a_ppo_controller(real_obs: np.ndarray, tmp_path: Path) -> None:
    venv = VecNormalize(make_suite_vec_env([ENV_ID], n_envs=2, seed=0, residual="state_machine"))
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1,
                policy_kwargs=TINY_NET, seed=0)
    model.learn(32)
    model.save(tmp_path / "model.zip")
    venv.save(tmp_path / "vecnormalize.pkl")
    venv.close()
    write_manifest(tmp_path, base="state_machine")
    ctrl = load_sb3(tmp_path, env_id=ENV_ID)
    assert isinstance(ctrl, PPOController) and ctrl.base_name == "state_machine"
    action, _ = ctrl.predict(real_obs)
    assert action.shape == (len(real_obs), 1) and np.all(np.abs(action) <= 1.0)
    # the bare zip, without the manifest that names the base, is refused with a hint
    bare = tmp_path / "bare" / "residual.zip"
    bare.parent.mkdir()
    shutil.copy(tmp_path / "model.zip", bare)
    with pytest.raises(ValueError, match="residual"):
        load_sb3(bare)


def test_recurrent_ppo_carries_and_resets_its_lstm_state(real_obs: np.ndarray,
                                                         tmp_path: Path) -> None:
    sb3_contrib = pytest.importorskip("sb3_contrib")
    model = sb3_contrib.RecurrentPPO(
        "MlpLstmPolicy", make_sb3_vec_env(ENV_ID, n_envs=2, seed=0), n_steps=16,
        batch_size=32, n_epochs=1, seed=0,
        policy_kwargs={"lstm_hidden_size": 8, "net_arch": [8]})
    model.learn(32)
    model.save(tmp_path / "rppo.zip")
    ctrl = load_sb3(tmp_path / "rppo.zip")
    assert ctrl.algorithm == "RecurrentPPO"
    obs = real_obs[:4]
    first, state = ctrl.predict(obs)
    assert [s.shape for s in state] == [(1, 4, 8), (1, 4, 8)]
    own, own_state = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(first, own, atol=1e-6)
    second, _ = ctrl.predict(obs, state, np.zeros(4, dtype=bool))
    own2, _ = model.predict(obs, own_state, np.zeros(4, dtype=bool), deterministic=True)
    np.testing.assert_allclose(second, own2, atol=1e-6)  # the state was carried
    assert not np.array_equal(second, first)
    restart = np.array([True, False, True, False])
    mixed, _ = ctrl.predict(obs, state, restart)
    np.testing.assert_array_equal(mixed[restart], first[restart])  # reset lanes start afresh
    np.testing.assert_array_equal(mixed[~restart], second[~restart])


@pytest.mark.parametrize(("data", "expected"), [
    ({"policy_class": {"__module__": "stable_baselines3.common.policies"},
      "clip_range": {}, "n_epochs": 10}, "PPO"),
    ({"policy_class": {"__module__": "stable_baselines3.common.policies"},
      "n_steps": 5, "vf_coef": 0.5, "gae_lambda": 1.0}, "A2C"),
    ({"policy_class": {"__module__": "stable_baselines3.common.policies"},
      "cg_max_steps": 15, "n_steps": 5, "vf_coef": 0.5, "gae_lambda": 1.0}, "TRPO"),
    ({"policy_class": {"__module__": "stable_baselines3.sac.policies"}}, "SAC"),
    ({"policy_class": {"__module__": "stable_baselines3.td3.policies"},
      "policy_delay": 2, "target_noise_clip": 0.5}, "TD3"),
    ({"policy_class": {"__module__": "stable_baselines3.td3.policies"},
      "policy_delay": 1, "target_noise_clip": 0.0}, "DDPG"),
    ({"policy_class": {"__module__": "sb3_contrib.tqc.policies"}}, "TQC"),
    ({"policy_class": {"__module__": "sb3_contrib.common.recurrent.policies"}},
     "RecurrentPPO"),
    ({"policy_class": {"__module__": "my_project.policies"}, "target_entropy": "auto",
      "ent_coef": "auto", "buffer_size": 10}, "SAC"),
    ({"policy_class": {"__module__": "my_project.policies"}}, None),
])
def test_detect_sb3_algorithm(data: dict, expected: str | None) -> None:
    assert detect_sb3_algorithm(data) == expected


# ----------------------------------------------------------------------------------------
# ONNX and TorchScript
class _Tiny(torch.nn.Module):
    """A hand-built policy: an offset, one hidden layer, 1.5 tanh (so clipping shows)."""

    def __init__(self, n_in: int = N_OBS, flat: bool = False) -> None:
        super().__init__()
        gen = torch.Generator().manual_seed(0)
        self.register_buffer("offset", torch.linspace(-0.1, 0.1, n_in))
        self.hidden = torch.nn.Linear(n_in, 8)
        self.out = torch.nn.Linear(8, 1)
        with torch.no_grad():
            for p in self.parameters():
                p.copy_(torch.randn(p.shape, generator=gen))
        self.flat = flat

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        a = 1.5 * torch.tanh(self.out(torch.tanh(self.hidden(obs - self.offset))))
        return a.reshape(-1) if self.flat else a


def _export_onnx(module: torch.nn.Module, path: Path, n_in: int = N_OBS,
                 dynamic: bool = True) -> Path:
    pytest.importorskip("onnx")
    kwargs = {"input_names": ["obs"], "output_names": ["action"], "dynamo": False}
    if dynamic:
        kwargs["dynamic_axes"] = {"obs": {0: "n"}, "action": {0: "n"}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(module, (torch.zeros(1 if not dynamic else 2, n_in),), str(path),
                          **kwargs)
    return path


def _module_actions(module: torch.nn.Module, obs: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        out = module(torch.as_tensor(obs, dtype=torch.float32)).numpy().reshape(-1, 1)
    return np.clip(out, -1.0, 1.0)


def test_torchscript_and_onnx_play_the_module(real_obs: np.ndarray, tmp_path: Path) -> None:
    pytest.importorskip("onnxruntime")
    module = _Tiny().eval()
    expected = _module_actions(module, real_obs)
    assert (np.abs(expected) == 1.0).any() and (np.abs(expected) < 1.0).any()
    torch.jit.script(module).save(str(tmp_path / "tiny.pt"))
    _export_onnx(module, tmp_path / "tiny.onnx")
    ts, ox = load_torchscript(tmp_path / "tiny.pt"), load_onnx(tmp_path / "tiny.onnx")
    threads = torch.get_num_threads()
    for ctrl in (ts, ox):
        action, state = ctrl.predict(real_obs)
        assert action.shape == (len(real_obs), 1) and action.dtype == np.float32
        assert state is None
        np.testing.assert_allclose(action, expected, rtol=0, atol=1e-5)
        assert ctrl.predict(real_obs[0])[0].shape == (1,)
    assert torch.get_num_threads() == threads  # restored after each call
    # an (n,) output and a graph exported for a fixed batch of 1 play the same
    flat = _Tiny(flat=True).eval()
    torch.jit.script(flat).save(str(tmp_path / "flat.pt"))
    np.testing.assert_allclose(load_torchscript(tmp_path / "flat.pt").predict(real_obs)[0],
                               expected, atol=1e-5)
    _export_onnx(module, tmp_path / "fixed.onnx", dynamic=False)
    np.testing.assert_allclose(load_onnx(tmp_path / "fixed.onnx").predict(real_obs)[0],
                               expected, atol=1e-5)


def test_cleanrl_example_exports_play_an_episode(tmp_path: Path) -> None:
    pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    pt, onnx_path = tmp_path / "policy.pt", tmp_path / "policy.onnx"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "cleanrl_ppo.py"), "--total-timesteps",
         "2048", "--num-envs", "8", "--num-steps", "64", "--update-epochs", "2",
         "--num-minibatches", "4", "--seed", "0", "--log-every", "2", "--export", str(pt),
         "--export", str(onnx_path)],
        capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "steps/s" in proc.stdout and "mean episode return" in proc.stdout
    ts, ox = load_torchscript(pt), load_onnx(onnx_path)
    obs = gym.make(ENV_ID).reset(seed=3)[0]
    np.testing.assert_allclose(ts.predict(obs)[0], ox.predict(obs)[0], atol=1e-5)
    # the exports benchmarked by lsdiff-bench, beside a built-in
    res = _bench(tmp_path / "bench", f"open,ts=torchscript:{pt},ox=onnx:{onnx_path}")
    assert res["complete"] and res["config"]["names"] == ["open", "ts", "ox"]
    for name in ("ts", "ox"):
        [episode] = [e for e in res["episodes"] if e["controller"] == name]
        assert episode["outcome"] and np.isfinite(episode["score"])


def _bench(out: Path, controllers: str) -> dict:
    """One episode of ``controllers`` (specs) on ENV_ID through the lsdiff-bench CLI."""
    assert benchmark_main(["--controllers", controllers, "--episodes", "1", "--envs", ENV_ID,
                           "--out", str(out), "--no-progress", "--no-plots"]) == 0
    return json.loads((out / "results.json").read_text())


def test_sb3_sac_zip_through_lsdiff_bench(models: dict[str, Path], tmp_path: Path) -> None:
    """sb3:PATH end to end: a SAC zip benchmarked beside the state machine; its episode is
    the one the loaded controller plays alone."""
    res = _bench(tmp_path, f"state_machine,sac=sb3:{models['sac']}")
    assert res["complete"] and res["config"]["controllers"][1] == f"sac=sb3:{models['sac']}"
    [episode] = [e for e in res["episodes"] if e["controller"] == "sac"]
    [[alone]] = run_episodes([load_sb3(models["sac"])], ENV_ID, res["config"]["seeds"])
    assert episode["score"] == alone["score"] and episode["outcome"] == alone["outcome"]


def test_cleanrl_example_rejects_an_unknown_export_suffix(
        capsys: pytest.CaptureFixture[str]) -> None:
    spec = importlib.util.spec_from_file_location("cleanrl_ppo",
                                                  ROOT / "examples" / "cleanrl_ppo.py")
    example = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = example  # a dataclass looks its module up there
    spec.loader.exec_module(example)
    assert example.parse_args(["--export", "p.onnx", "--export", "p.pt"]).export == [
        Path("p.onnx"), Path("p.pt")]
    with pytest.raises(SystemExit) as exc:
        example.parse_args(["--export", "policy.pkl"])
    assert exc.value.code == 2 and ".pt (TorchScript) or .onnx" in capsys.readouterr().err


# ----------------------------------------------------------------------------------------
# bad files
def test_missing_files(tmp_path: Path) -> None:
    missing = tmp_path / "nope.zip"
    for load in (load_sb3, load_onnx, load_torchscript):
        with pytest.raises(FileNotFoundError, match="nope.zip"):
            load(missing)
    with pytest.raises(FileNotFoundError, match="holds no model"):
        load_sb3(tmp_path)


def _fake_sb3_zip(path: Path, data: dict) -> Path:
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data", json.dumps(data))
    return path


def test_not_an_sb3_zip(tmp_path: Path, models: dict[str, Path]) -> None:
    text = tmp_path / "model.txt"
    text.write_text("hello")
    torch.jit.script(_Tiny()).save(str(tmp_path / "tiny.pt"))  # a zip, but not SB3's
    unknown = _fake_sb3_zip(tmp_path / "unknown.zip",
                            {"policy_class": {"__module__": "my_project.policies"}})
    dqn = _fake_sb3_zip(tmp_path / "dqn.zip",
                        {"policy_class": {"__module__": "stable_baselines3.dqn.policies"}})
    for path, algorithm, message in (
            (text, None, "model.txt is not a zip file"),
            (tmp_path / "tiny.pt", None, "not a stable-baselines3 model zip.*no 'data'"),
            (unknown, None, "cannot tell which algorithm.*PPO, A2C, SAC"),
            (unknown, "Foo", "'Foo' is not known.*TD3, DDPG"),
            (dqn, None, "DQN model, a discrete-action algorithm"),
            (dqn, "PPO", "dqn.zip: stable-baselines3 cannot load it")):
        with pytest.raises(ValueError, match=message):
            load_sb3(path, algorithm=algorithm)
    assert set(SB3_ALGORITHMS) >= {"PPO", "A2C", "SAC", "TD3", "DDPG", "TQC", "TRPO"}


def test_sb3_model_of_another_env(tmp_path: Path) -> None:
    PPO("MlpPolicy", gym.make("Pendulum-v1"), n_steps=16, batch_size=16,
        policy_kwargs=TINY_NET).save(tmp_path / "pendulum.zip")
    with pytest.raises(ValueError, match=rf"pendulum.zip: the model takes observations.*"
                                         rf"\({N_OBS},\)"):
        load_sb3(tmp_path / "pendulum.zip")


def test_missing_sb3_contrib(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    tqc = _fake_sb3_zip(tmp_path / "tqc.zip",
                        {"policy_class": {"__module__": "sb3_contrib.tqc.policies"}})
    monkeypatch.setitem(sys.modules, "sb3_contrib", None)
    with pytest.raises(ImportError, match="pip install sb3-contrib"):
        load_sb3(tqc)


def test_onnx_bad_files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("onnxruntime")
    narrow = _export_onnx(_Tiny(n_in=5), tmp_path / "narrow.onnx", n_in=5)
    with pytest.raises(ValueError, match=rf"narrow.onnx.*width 5.*have {N_OBS}"):
        load_onnx(narrow)
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a protobuf at all")
    with pytest.raises(ValueError, match="junk.onnx is not an ONNX model"):
        load_onnx(junk)
    with pytest.raises(ValueError, match="is a folder"):
        load_onnx(tmp_path)
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # as if it were not installed
    with pytest.raises(ImportError, match=r'pip install -e "\.\[onnx\]"'):
        load_onnx(narrow)


def test_torchscript_bad_files(tmp_path: Path) -> None:
    torch.jit.script(_Tiny(n_in=5)).save(str(tmp_path / "narrow.pt"))
    with pytest.raises(ValueError, match=rf"narrow.pt: the module fails on an observation "
                                         rf"batch \(2, {N_OBS}\)"):
        load_torchscript(tmp_path / "narrow.pt")
    torch.save(_Tiny().state_dict(), tmp_path / "state_dict.pt")
    with pytest.raises(ValueError, match="state_dict.pt is not a TorchScript module"):
        load_torchscript(tmp_path / "state_dict.pt")
    with pytest.raises(ValueError, match="threads"):
        load_torchscript(tmp_path / "narrow.pt", threads=0)

"""Public entry points no other test pins down: the package's lazy top level, the score,
the shipped PPO model, the linear bicycle signals and the precompile command."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import lsdiff_env
from lsdiff_env import FAILURE_SCORE, episode_score, get_preset


def test_import_is_lazy_and_every_public_name_resolves() -> None:
    # a fresh process: `import lsdiff_env` loads neither numba nor the vehicle package
    code = ("import sys, lsdiff_env; "
            "print(sorted(m for m in ('numba', 'lsdiff_env.vehicle', 'gymnasium.vector') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert "numba" not in out and "lsdiff_env.vehicle" not in out, out
    for name in lsdiff_env.__all__:
        assert getattr(lsdiff_env, name) is not None, name
    with pytest.raises(AttributeError, match="no_such_name"):
        lsdiff_env.no_such_name  # noqa: B018


@pytest.mark.parametrize("outcome", ["spin", "off_track", "stalled", "timeout"])
def test_score_of_a_failed_episode_is_the_failure_score(outcome: str) -> None:
    # a car that does not reach the exit line has no exit speed, whatever it was doing
    assert episode_score({"outcome": outcome, "exit_speed": 31.0}) == FAILURE_SCORE == 0.0


def test_score_of_a_finished_episode_is_its_exit_speed_and_bad_infos_are_refused() -> None:
    assert episode_score({"outcome": "exit", "exit_speed": 27.25}) == 27.25
    with pytest.raises(ValueError, match="exit_speed"):
        episode_score({"outcome": "exit"})
    with pytest.raises(ValueError, match="outcome"):
        episode_score({"exit_speed": 20.0})
    with pytest.raises(ValueError, match="not finite"):
        episode_score({"outcome": "exit", "exit_speed": math.nan})


def test_understeer_gradient_is_the_thesis_linear_k0() -> None:
    # K = m (a2/C1 - a1/C2) / l is the linear understeer gradient K0 of [1.53]
    from agents.signals import understeer_gradient
    from lsdiff_env.analysis import linear_coefficients

    for preset in ("compact", "sports"):
        car = get_preset(preset)
        assert understeer_gradient(car) == pytest.approx(linear_coefficients(car)["K0"],
                                                         rel=1e-9)


def test_bicycle_yaw_rate_is_u_delta_over_l_plus_k_u2() -> None:
    # the handling diagram [1.52] without the differential's terms (G = F = 0):
    # delta = l/R + K0 ay with ay = u^2/R, so r = u/R = u delta / (l + K0 u^2)
    from agents.signals import Signals, bicycle_yaw_rate, understeer_gradient

    car = get_preset("compact")
    k, l = understeer_gradient(car), car.chassis.l  # noqa: E741
    u = np.array([5.0, 20.0, 40.0])
    steer = np.array([0.05, 0.02, -0.01])
    zeros = {f.name: np.zeros(3) for f in dataclasses.fields(Signals)}
    sig = Signals(**{**zeros, "u": u, "steer": steer})
    np.testing.assert_allclose(bicycle_yaw_rate(sig, car), u * steer / (l + k * u**2),
                               rtol=1e-12)
    # understeer (K > 0): the yaw rate per steer falls below the kinematic u / l
    assert k > 0 and np.all(np.abs(bicycle_yaw_rate(sig, car)) < np.abs(u * steer / l))


@pytest.mark.parametrize(("name", "residual"), [("ppo", False), ("ppo_residual", True)])
def test_the_shipped_models_pass_their_checksum_and_act(name: str, residual: bool) -> None:
    """``ppo`` is a policy trained from scratch, ``ppo_residual`` one over the state
    machine; each ships with its checksum, command and learning curve."""
    pytest.importorskip("stable_baselines3")
    import agents
    from agents.ppo import check_model_dir

    ppo = agents.make_controller(name, env_id="LSDiffCorner-v0")
    check_model_dir(ppo.path, require_manifest=True)
    assert (ppo.base_name == "state_machine") == residual
    info = json.loads((ppo.path / "training.json").read_text())
    assert info["num_timesteps"] > 0 and info["wall_time_s"] > 0 and "command" in info
    assert (ppo.path / "learning_curve.png").is_file()
    from lsdiff_env.envs import OBS_NAMES

    obs = np.zeros((3, len(OBS_NAMES)), np.float32)
    actions, _ = ppo.predict(obs)
    assert actions.shape == (3, 1) and np.all(np.abs(actions) <= 1.0)


def test_precompile_command_reports_the_cache() -> None:
    out = subprocess.run([sys.executable, "-m", "lsdiff_env.precompile"], capture_output=True,
                         text=True, timeout=600, check=True).stdout
    assert "kernels ready in" in out and "cache:" in out and "native module:" in out
    help_text = subprocess.run([sys.executable, "-m", "lsdiff_env.precompile", "--help"],
                               capture_output=True, text=True, check=True).stdout
    assert "usage" in help_text

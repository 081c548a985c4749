"""The oracle (agents.bench.oracle) and benchmarks/headroom.py, on short scenarios."""

from __future__ import annotations

import json
import math
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from scipy import stats

from agents.bench import headroom
from agents.bench.oracle import (
    CONSTANT_GRID,
    Episodes,
    LaneRunner,
    optimise_schedule,
    optimise_shared_schedule,
    run_episodes,
    schedule_policy,
    search_fitness,
    shared_policy,
)

ENV = "LSDiffCorner-v0"
# a short corner: fixed radius and angle, exit line close after it (short episodes)
SHORT = {"radius": 35.0, "turn_angle": 1.0, "exit_distance": 15.0, "direction": "left"}
SEED = 3
POP = 8  # a small CMA population keeps the tests fast


def test_schedule_interpolates_per_lane() -> None:
    stations = np.array([0.0, 10.0, 30.0])
    policy = schedule_policy(stations, np.array([[0.0, 1.0, 0.0], [1.0, 1.0, 0.5]]))
    share = policy(np.zeros((2, 23)), np.array([5.0, 40.0]))
    np.testing.assert_allclose(share, [0.5, 0.5])  # lane 0 half way up, lane 1 past the end
    residual = schedule_policy(stations, np.array([-0.25, 0.0, 0.0]),
                               base=lambda obs: np.full(len(obs), 0.5))
    np.testing.assert_allclose(residual(np.zeros((1, 23)), np.array([0.0])), [0.25])


def test_finds_the_brute_force_optimum_of_a_two_knot_schedule() -> None:
    """Two knots: the oracle matches a 7 x 7 brute-force grid of schedules (or beats it)."""
    with LaneRunner(ENV, SHORT) as runner:
        stations = np.linspace(0.0, runner.exit_distance(SEED), 2)
        levels = np.linspace(0.0, 1.0, 7)
        grid = np.array([(a, b) for a in levels for b in levels])
        brute = runner.run([SEED] * len(grid), schedule_policy(stations, grid)).score
    result = optimise_schedule(ENV, SEED, SHORT, budget=len(CONSTANT_GRID) + 8 * POP, knots=2,
                               restarts=2, popsize=POP)
    assert brute.max() - brute.min() > 0.05  # the schedule matters in this scenario
    assert result.score >= brute.max() - 0.01
    assert result.outcome == "exit" and result.score == pytest.approx(result.exit_speed)
    np.testing.assert_allclose(result.stations, stations)
    # the returned schedule replays to its score
    replay = run_episodes(ENV, [SEED], schedule_policy(result.stations, result.knots), SHORT)
    assert replay.score[0] == pytest.approx(result.score, abs=1e-9)


def test_never_below_the_best_constant_and_budget_respected() -> None:
    budget = len(CONSTANT_GRID) + POP + 5  # room for exactly one population
    result = optimise_schedule(ENV, SEED, SHORT, budget=budget, knots=6, restarts=1,
                               popsize=POP)
    constants = run_episodes(ENV, [SEED] * len(CONSTANT_GRID),
                             lambda obs, s: np.asarray(CONSTANT_GRID), SHORT).score
    assert result.best_constant_score == pytest.approx(constants.max(), abs=1e-9)
    assert result.best_constant == CONSTANT_GRID[int(np.argmax(constants))]
    assert result.score >= constants.max()
    assert result.evaluations == len(CONSTANT_GRID) + POP <= budget
    used = [u for u, _ in result.history]
    best = [b for _, b in result.history]
    assert used[-1] == result.evaluations and np.all(np.diff(used) > 0)
    assert np.all(np.diff(best) >= 0) and best[-1] == result.score


def test_search_fitness_ranks_failures_by_the_road_covered_below_every_finish() -> None:
    eps = Episodes(score=np.array([20.0, 0.0, 0.0, 5.0]),
                   exit_speed=np.array([20.0, 15.0, 12.0, 5.0]),
                   outcome=np.array(["exit", "spin", "off_track", "exit"]),
                   travelled=np.array([200.0, 150.0, 50.0, 200.0]))
    fitness = search_fitness(eps, 200.0)
    np.testing.assert_allclose(fitness, [20.0, -0.25, -0.75, 5.0])
    assert list(np.argsort(-fitness)) == [0, 3, 1, 2]


def test_a_seed_every_schedule_fails_keeps_the_furthest_failure() -> None:
    """A damp S-bend on the power (tuning seed 16) that the road driver spins whatever the
    clutch does: the score is 0, and the schedule kept is the one that got furthest, so a
    longer search would climb from there instead of from an arbitrary failure."""
    env, seed = "LSDiffPowerChicane-v0", 16
    result = optimise_schedule(env, seed, budget=len(CONSTANT_GRID) + POP, knots=4,
                               restarts=1, popsize=POP)
    assert result.outcome != "exit" and result.score == 0.0 == result.best_constant_score
    with LaneRunner(env) as runner:
        constants = runner.run([seed] * len(CONSTANT_GRID),
                               lambda obs, s: np.asarray(CONSTANT_GRID))
        kept = runner.run([seed], schedule_policy(result.stations, result.knots))
    assert not constants.finished.any()
    assert kept.travelled[0] >= constants.travelled.max() - 1e-9
    assert kept.travelled[0] < result.stations[-1]


def test_residual_schedule_is_never_below_its_base_rule() -> None:
    def base(obs: np.ndarray) -> np.ndarray:
        return np.full(len(obs), 0.3)

    result = optimise_schedule(ENV, SEED, SHORT, budget=len(CONSTANT_GRID) + POP, knots=4,
                               restarts=1, popsize=POP, base=base)
    plain = run_episodes(ENV, [SEED], lambda obs, s: base(obs), SHORT).score[0]
    assert result.residual and result.knots.min() >= -1.0 and result.knots.max() <= 1.0
    assert result.score >= plain


class _CountingBase:
    """A stateful base: remembers how many steps it has seen since its last start."""

    def __init__(self) -> None:
        self.starts: list[int] = []
        self.steps = 0

    def start(self, n: int) -> None:
        self.starts.append(n)
        self.steps = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.steps += 1
        return np.full(len(obs), 0.3 if self.steps < 50 else 0.8)


def test_a_stateful_base_starts_afresh_with_every_batch_of_episodes() -> None:
    base = _CountingBase()
    result = optimise_schedule(ENV, SEED, SHORT, budget=len(CONSTANT_GRID) + POP, knots=4,
                               restarts=1, popsize=POP, base=base)
    assert base.starts and set(base.starts) <= {len(CONSTANT_GRID), POP, 1}
    fresh = _CountingBase()
    plain = run_episodes(ENV, [SEED], schedule_policy(np.array([0.0, 1.0]), np.zeros(2), fresh),
                         SHORT).score[0]
    assert fresh.starts == [1]
    assert result.score >= plain  # residual 0 is the base itself, started afresh


def test_same_rng_seed_same_result() -> None:
    kwargs = dict(budget=len(CONSTANT_GRID) + 2 * POP, knots=4, restarts=2, popsize=POP)
    a = optimise_schedule(ENV, SEED, SHORT, rng_seed=7, **kwargs)
    b = optimise_schedule(ENV, SEED, SHORT, rng_seed=7, **kwargs)
    np.testing.assert_array_equal(a.knots, b.knots)
    assert a.score == b.score and a.history == b.history


@pytest.mark.parametrize("kwargs, match", [
    ({"budget": 10}, "budget"),
    ({"knots": 1}, "knots"),
    ({"restarts": 0}, "restarts"),
    ({"popsize": 1}, "popsize"),
    ({"seed": -1}, "seed"),
    ({"rng_seed": 1.5}, "rng_seed"),
    ({"base": 0.5}, "base"),
    ({"options": [1, 2]}, "options"),
])
def test_bad_arguments_raise_clear_errors(kwargs: dict, match: str) -> None:
    args = {"env_id": ENV, "seed": SEED, **kwargs}
    with pytest.raises(ValueError, match=match):
        optimise_schedule(**args)


def test_shared_schedule_is_one_schedule_for_every_seed_and_replays_to_its_mean() -> None:
    """The seed-blind oracle: never below the best constant over the seeds, and its
    schedule, placed along each seed's own road, replays to the mean score it reports."""
    seeds = [3, 4, 5]
    budget = len(CONSTANT_GRID) + 2 * POP
    result = optimise_shared_schedule(ENV, seeds, SHORT, budget=budget, knots=3, popsize=POP)
    with LaneRunner(ENV, SHORT) as runner:
        lengths = np.array([runner.exit_distance(s) for s in seeds])
        constants = [runner.run(seeds, shared_policy(result.fractions, lengths,
                                                     np.full(3, c))).score.mean()
                     for c in CONSTANT_GRID]
        replay = runner.run(seeds, result.policy(lengths))
    assert result.evaluations <= budget and result.seeds == tuple(seeds)
    assert result.score >= max(constants) - 1e-9
    assert replay.score.mean() == pytest.approx(result.score, abs=1e-9)
    assert result.finished == pytest.approx(replay.finished.mean())
    with pytest.raises(ValueError, match="seeds is empty"):
        optimise_shared_schedule(ENV, [], SHORT)
    with pytest.raises(ValueError, match="budget"):
        optimise_shared_schedule(ENV, seeds, SHORT, budget=5)
    with pytest.raises(ValueError, match="sigma"):
        optimise_shared_schedule(ENV, seeds, SHORT, sigma=0.0)


def test_unknown_env_id_is_named() -> None:
    with pytest.raises(gymnasium.error.NameNotFound, match="`NoSuchCorner` doesn't exist"):
        optimise_schedule("NoSuchCorner-v0", SEED)


def test_headroom_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "headroom.json"
    assert headroom.main(_small_headroom("best", "0:1", "--json", str(out))) == 0
    stdout = capsys.readouterr().out
    assert "| oracle |" in stdout and "headroom, oracle minus" in stdout
    line = json.loads(stdout.strip().splitlines()[-1])
    assert line == json.loads(out.read_text())
    res = line["envs"][ENV]
    assert res["seeds"] == [1_000_000, 1_000_001] and res["tune_seeds"] == [0]
    assert res["budget"] == len(CONSTANT_GRID) + POP and res["popsize"] == POP
    names = {"open", "locked", "best constant", "clairvoyant constant", "phase rule",
             "slip feedback", "state machine", "oracle"}
    assert set(res["score_mean"]) == names
    assert res["best_simple_rule"] in ("best constant", "phase rule", "slip feedback")
    assert res["best_simple_rule_mean_score"] == max(
        res["score_mean"][n] for n in ("best constant", "phase rule", "slip feedback"))
    # by default the oracle sits on the closed-loop rule best on the tuning seeds, and its
    # residual 0 is that rule itself
    assert res["oracle_base"] == "best"
    picks = res["oracle_base_scores"]
    assert set(picks) == {"phase rule", "slip feedback", "state machine"}
    assert res["oracle_base_rule"] == max(picks, key=picks.__getitem__)
    assert res["oracle_mean_score"] >= res["score_mean"][res["oracle_base_rule"]]
    assert res["score_mean"]["clairvoyant constant"] >= max(
        res["score_mean"][n] for n in ("open", "locked", "best constant"))
    h = res["headroom"]
    assert h["n"] == 2 and math.isclose(
        h["mps"], res["oracle_mean_score"] - res["best_simple_rule_mean_score"], abs_tol=1e-9)
    assert h["ci95_mps"][0] <= h["mps"] <= h["ci95_mps"][1]
    f = res["feedback_over_phase"]  # does state feedback beat the phase alone?
    assert math.isclose(f["mps"], res["score_mean"]["slip feedback"]
                        - res["score_mean"]["phase rule"], abs_tol=1e-9)
    assert "slip feedback minus phase rule" in stdout
    # lsdiff-bench --oracle reads exactly this file
    from agents.bench.oracle_file import read_oracle
    from agents.bench.suite import eval_seeds
    entry = read_oracle(out, [ENV], eval_seeds(0, 2))[ENV]
    assert entry["oracle_score"] == res["oracle_mean_score"]
    assert entry["best_rule"] == res["best_simple_rule"].replace(" ", "_")


def test_suite_mean_headroom_pools_the_per_id_standard_errors() -> None:
    t = stats.t.ppf(0.975, 59)
    # two ids of 60 seeds: +1 % with standard error 0.5, +3 % with standard error 1.0
    out = {"A": {"headroom": {"n": 60, "pct": 1.0, "ci95_pct": [1.0 - 0.5 * t, 1.0 + 0.5 * t]}},
           "B": {"headroom": {"n": 60, "pct": 3.0, "ci95_pct": [3.0 - t, 3.0 + t]}}}
    m = headroom.suite_mean(out, "headroom")
    assert m["ids"] == 2 and m["pct"] == pytest.approx(2.0)
    half = 1.96 * math.sqrt(0.5 ** 2 + 1.0 ** 2) / 2.0
    assert m["ci95_pct"] == pytest.approx([2.0 - half, 2.0 + half])
    out["B"]["headroom"]["n"] = 1  # one seed has no standard error: no interval either
    assert math.isnan(headroom.suite_mean(out, "headroom")["pct"])


def _usage_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Run headroom.py on bad flags: argparse's usage error (exit status 2); returns the
    message after "error:" (the usage line before it names every flag, so it proves nothing)."""
    with pytest.raises(SystemExit) as exit_info:
        headroom.main(argv + ["--no-progress"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "error:" in err
    return err.split("error:", 1)[1]


@pytest.mark.parametrize("argv, match", [
    (["--seeds", "5:2"], "--seeds '5:2': expected 0 <= A < B"),
    (["--env", "Nope-v0"], "--env 'Nope-v0': unknown id(s) Nope-v0"),
    (["--budget", "3"], "--budget 3: the oracle needs at least"),
])
def test_headroom_bad_flags(argv: list[str], match: str,
                            capsys: pytest.CaptureFixture[str]) -> None:
    assert match in _usage_error(argv, capsys)


def _small_headroom(base: str, tune: str = "0:1", *extra: str) -> list[str]:
    """headroom.py's flags for a quick run: 2 evaluation seeds, the smallest oracle."""
    return ["--env", ENV, "--seeds", "0:2", "--tune-seeds", tune, "--budget",
            str(len(CONSTANT_GRID) + POP), "--restarts", "1", "--popsize", str(POP),
            "--oracle-base", base, *extra, "--no-progress"]


@pytest.mark.parametrize("base, rules", [
    ("state_machine", ["state machine"]),
    ("all", ["phase rule", "slip feedback", "state machine"]),  # a search on each, per seed
])
def test_headroom_oracle_never_below_its_base_rules(base: str, rules: list[str],
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert headroom.main(_small_headroom(base)) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["envs"][ENV]
    assert res["oracle_base"] == base and res["oracle_base_rule"] == " + ".join(rules)
    assert res["oracle_mean_score"] >= max(res["score_mean"][n] for n in rules)


def test_headroom_best_random_is_selection_on_the_base_rule(
        capsys: pytest.CaptureFixture[str]) -> None:
    argv = _small_headroom("state_machine", "0:1", "--random", "6", "--random-amplitude", "0.1")
    assert headroom.main(argv) == 0
    stdout = capsys.readouterr().out
    assert "best of 6 random residuals (+-0.1)" in stdout and "| best random |" in stdout
    res = json.loads(stdout.strip().splitlines()[-1])["envs"][ENV]
    assert res["random"] == {"n": 6, "amplitude": 0.1}
    # the zero residual (the rule itself) is among the draws: never below the rule
    assert res["score_mean"]["best random"] >= res["score_mean"]["state machine"] - 1e-9
    room = res["random_headroom"]
    assert math.isclose(room["mps"], res["score_mean"]["best random"]
                        - res["best_simple_rule_mean_score"], abs_tol=1e-9)
    if res["headroom"]["mps"] > 0:
        assert math.isclose(res["random_share_of_headroom"],
                            room["mps"] / res["headroom"]["mps"], rel_tol=1e-9)
    # the draws come from the seed: the same run gives the same line
    assert headroom.main(argv) == 0
    again = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["envs"][ENV]
    assert again["score_mean"]["best random"] == res["score_mean"]["best random"]


def test_headroom_shared_schedule_is_fitted_on_tuning_seeds_and_played_on_the_others(
        capsys: pytest.CaptureFixture[str]) -> None:
    shared = len(CONSTANT_GRID) + 16
    argv = _small_headroom("state_machine", "0:2", "--shared", str(shared), "--shared-seeds",
                           "2", "--shared-sigma", "0.05", "--knots", "4")
    assert headroom.main(argv) == 0
    stdout = capsys.readouterr().out
    assert "| shared schedule |" in stdout and "one shared schedule (fitted on 2" in stdout
    res = json.loads(stdout.strip().splitlines()[-1])["envs"][ENV]
    fitted = res["shared"]
    assert fitted["fit_seeds"] == [0, 1] and fitted["base"] == "state machine"
    assert fitted["budget"] == shared and fitted["sigma"] == 0.05 and len(fitted["knots"]) == 4
    assert all(-1.0 <= k <= 1.0 for k in fitted["knots"])
    # played on the evaluation seeds: its difference from its base is over those
    assert res["shared_over_base"]["n"] == 2
    assert math.isclose(res["shared_over_base"]["mps"], res["score_mean"]["shared schedule"]
                        - res["score_mean"]["state machine"], abs_tol=1e-9)
    assert math.isclose(res["shared_headroom"]["mps"], res["score_mean"]["shared schedule"]
                        - res["best_simple_rule_mean_score"], abs_tol=1e-9)


@pytest.mark.parametrize("argv, match", [
    (["--random", "4", "--random-amplitude", "0"],
     "--random 4 --random-amplitude 0.0: expected N >= 0 and 0 < A <= 1"),
    (["--random", "4", "--oracle-base", "none"], "needs an --oracle-base other than none"),
    (["--shared", "5"], "--shared 5 --shared-seeds 30: expected a budget of at least"),
    (["--shared", "40", "--shared-seeds", "0"],
     "--shared 40 --shared-seeds 0: expected a budget of at least"),
    (["--shared", "40", "--shared-sigma", "0"], "--shared-sigma 0.0: expected 0 < S <= 1"),
])
def test_headroom_random_flags(argv: list[str], match: str,
                               capsys: pytest.CaptureFixture[str]) -> None:
    assert match in _usage_error(argv, capsys)

"""``lsdiff-bench`` (agents.bench.cli): the CLI end to end, results.json, statistics, errors."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats

from agents.base import OBS_INDEX, Controller, share_to_action
from agents.bench import cli as benchmark
from agents.bench import oracle_file
from agents.bench import stats as bench_stats
from agents.bench.plots import record_telemetry
from agents.bench.rollout import run_episodes
from agents.bench.suite import eval_seeds
from lsdiff_env import episode_score

ENVS = "LSDiffCorner-v0,LSDiffHairpin-v0"
PNG = b"\x89PNG"


class Constant(Controller):
    """p / p_max fixed."""

    def __init__(self, share: float = 0.0) -> None:
        self.share = share

    def act(self, obs: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        return share_to_action(np.full(obs.shape[0], self.share)), state


class ThrottleLock(Controller):
    """Stateful: locks after the throttle has been above 0.3 for ``dwell`` steps; the test
    exercises the state and ``episode_start`` passing."""

    def __init__(self, dwell: int = 5) -> None:
        self.dwell = dwell

    def initial_state(self, n: int) -> np.ndarray:
        return np.zeros(n)

    def reset_lanes(self, state: np.ndarray, lanes: np.ndarray) -> np.ndarray:
        state = state.copy()
        state[lanes] = 0.0
        return state

    def act(self, obs: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        on = obs[:, OBS_INDEX["throttle"]] > 0.3
        state = np.where(on, state + 1.0, 0.0)
        return share_to_action((state >= self.dwell).astype(float)), state


#: the stateful controller above, as a user's module:attr spec with a display name
THROTTLE_LOCK = "throttle_lock=test_benchmark:ThrottleLock"


def _run(out: Path, *extra: str, controllers: str = "open,locked,phase_rule", envs: str = ENVS,
         episodes: int = 3) -> dict[str, Any]:
    code = benchmark.main(["--controllers", controllers, "--episodes", str(episodes),
                           "--envs", envs, "--out", str(out), "--no-progress", *extra])
    assert code == 0
    return json.loads((out / "results.json").read_text())


def test_cli_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    res = _run(tmp_path, "--seed", "7", "--reference", "open")
    stdout = capsys.readouterr().out
    names, env_ids, seeds = ["open", "locked", "phase_rule"], ENVS.split(","), eval_seeds(7, 3)

    # summary: exactly the documented schema
    assert list(res["summary"]) == names
    for s in res["summary"].values():
        assert set(s) == {"success_rate", *bench_stats.METRICS}
        assert 0.0 <= s["success_rate"] <= 1.0
        for m in bench_stats.METRICS:
            assert set(s[m]) == {"mean", "ci95"}
            lo, hi = s[m]["ci95"]
            assert lo <= s[m]["mean"] <= hi
    # episodes: every controller on the same (id, seed) pairs, score from episode_score
    eps = res["episodes"]
    assert len(eps) == len(names) * len(env_ids) * len(seeds)
    # the summary's interval by hand: Student t over the episodes' scores
    from scipy import stats

    x = np.array([e["score"] for e in eps if e["controller"] == "locked"])
    half = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
    assert res["summary"]["locked"]["score"]["mean"] == pytest.approx(x.mean())
    assert res["summary"]["locked"]["score"]["ci95"] == pytest.approx(
        [x.mean() - half, x.mean() + half])
    for name in names:
        assert [(e["env_id"], e["seed"]) for e in eps if e["controller"] == name] == [
            (env_id, seed) for env_id in env_ids for seed in seeds]
    for e in eps:
        assert e["score"] == episode_score(e)
        assert 0.0 <= e["mean_p"] <= 1.0 and e["clutch_heat"] >= 0.0
    locked = [e["mean_p"] for e in eps if e["controller"] == "locked"]
    assert min(locked) > 0.9  # the actuator lag only: applied p, not the command
    assert max(e["mean_p"] for e in eps if e["controller"] == "open") == 0.0
    # the summary is the mean of the episodes
    open_scores = [e["score"] for e in eps if e["controller"] == "open"]
    assert res["summary"]["open"]["score"]["mean"] == pytest.approx(np.mean(open_scores))
    # paired: the reference is not compared with itself; shares are shares
    assert res["paired"]["reference"] == "open"
    assert set(res["paired"]["suite"]) == {"locked", "phase_rule"}
    for p in res["paired"]["suite"].values():
        assert p["score"]["n"] == len(env_ids) * len(seeds)
        assert p["score"]["better"] + p["score"]["worse"] <= 1.0
        assert p["mean_p"]["better"] is None
    assert set(res["by_env"]) == set(env_ids)
    assert res["config"]["seeds"] == seeds and res["config"]["names"] == names
    # table on stdout and in summary.md; the plots are PNGs
    assert "| phase_rule |" in stdout and "(reference)" in stdout
    assert max(len(line) for line in stdout.splitlines()) <= 100  # --wide for every metric
    summary = (tmp_path / "summary.md").read_text()
    assert "| phase_rule |" in summary and "yaw_rate_rms_error" in summary
    for png in ("metrics.png", "telemetry.png"):
        assert (tmp_path / png).read_bytes()[:4] == PNG


def _single_env_episode(env_id: str, controller: Controller, seed: int) -> dict[str, Any]:
    """Final info and return of one single-env episode."""
    env = gym.make(env_id)
    obs, _ = env.reset(seed=seed)
    ret, state, start, done = 0.0, None, True, False
    while not done:
        action, state = controller.predict(obs, state, np.array([start]))
        obs, reward, terminated, truncated, info = env.step(action)
        ret, start, done = ret + reward, False, terminated or truncated
    env.close()
    return {**info, "return": ret}


def test_vector_episodes_equal_single_env_episodes(tmp_path: Path) -> None:
    """A lane plays the single env's episode of its seed: same outcome, return, mean p
    and clutch heat; the telemetry replays it too."""
    res = _run(tmp_path, "--no-plots", "--controller-arg", "passive:share=0.3",
               controllers=f"{THROTTLE_LOCK},passive", envs="LSDiffHairpin-v0", episodes=2)
    from agents.registry import make_controller as registry

    make = {"throttle_lock": ThrottleLock, "passive": lambda: registry("passive", share=0.3)}
    for e in res["episodes"]:
        single = _single_env_episode(e["env_id"], make[e["controller"]](), e["seed"])
        assert single["outcome"] == e["outcome"]
        for key in ("return", "mean_p", "clutch_heat"):
            assert e[key] == pytest.approx(single[key], rel=1e-9, abs=1e-12), key
        tr = record_telemetry(e["env_id"], make[e["controller"]](), e["seed"])
        assert tr["outcome"] == e["outcome"] and np.mean(tr["p"]) == pytest.approx(e["mean_p"])
        assert np.all(np.diff(tr["s"]) >= -1e-9) and len(tr["speed"]) == len(tr["x"])
    assert max(e["clutch_heat"] for e in res["episodes"] if e["controller"] == "passive") > 0


class Recorder(Constant):
    """Open, recording each call's ``episode_start`` and distance to the exit line."""

    def __init__(self) -> None:
        super().__init__(0.0)
        self.calls: list[tuple[np.ndarray, np.ndarray]] = []

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation)
        self.calls.append((np.array(episode_start, dtype=bool),
                           obs[:, OBS_INDEX["distance_to_exit"]].copy()))
        return super().predict(observation, state, episode_start, deterministic)


def test_episode_start_marks_first_observations() -> None:
    rec = Recorder()
    seeds = eval_seeds(0, 3)
    [records] = run_episodes(rec, "LSDiffHairpin-v0", seeds)
    assert [r["seed"] for r in records] == seeds
    assert rec.calls[0][0].all()
    restarts = 0
    for (_, before), (start, now) in zip(rec.calls, rec.calls[1:], strict=False):
        # a marked lane shows a new episode's first observation (back at the start); the
        # others moved on towards the exit line
        assert np.all(now[start] > before[start] + 0.1)
        assert np.all(now[~start] <= before[~start] + 1e-6)
        restarts += int(start.sum())
    assert restarts >= 1  # lanes finish at different steps


def test_same_seed_same_json_and_oracle_headroom(tmp_path: Path) -> None:
    seeds = eval_seeds(3, 2)
    oracle = {"benchmark": "headroom",  # the fields benchmarks/headroom.py writes
              "envs": {"LSDiffCorner-v0": {"seeds": list(seeds), "oracle_mean_score": 40.0,
                                           "best_simple_rule_mean_score": 20.0,
                                           "best_simple_rule": "open"}}}
    (tmp_path / "oracle.json").write_text("log line\n" + json.dumps(oracle) + "\n")
    args = ("--seed", "3", "--no-plots", "--oracle", str(tmp_path / "oracle.json"))
    kw = {"controllers": "open,passive", "envs": "LSDiffCorner-v0", "episodes": 2}
    first = _run(tmp_path / "a", *args, "--controller-arg", "passive:share=0.3", **kw)
    first_bytes = (tmp_path / "a" / "results.json").read_bytes()
    _run(tmp_path / "a", *args, "--controller-arg", "passive:share=0.3", **kw)  # the same command
    assert (tmp_path / "a" / "results.json").read_bytes() == first_bytes
    assert first["provenance"]["command"].startswith("lsdiff-bench --controllers open,passive")
    other = _run(tmp_path / "c", "--seed", "4", "--no-plots", **kw)
    assert other["episodes"] != first["episodes"]
    # reference defaults to the first listed when state_machine is not run
    assert first["paired"]["reference"] == "open"
    assert first["config"]["controller_args"]["passive"] == {"share": 0.3}
    # the best rule ("open") was run: the gain is paired per episode
    h = first["headroom"]["controllers"]["passive"]["by_env"]["LSDiffCorner-v0"]
    env = first["by_env"]["LSDiffCorner-v0"]
    gain = env["passive"]["score"]["mean"] - env["open"]["score"]["mean"]
    # the room over the same rule episodes as the gain, not the file's 20 m/s
    room = 40.0 - env["open"]["score"]["mean"]
    assert h["interval"] == "paired" and h["headroom"] == pytest.approx(room)
    assert h["share"] == pytest.approx(gain / room)
    assert first["headroom"]["controllers"]["passive"]["suite"]["share"] == pytest.approx(
        h["share"])
    # a best rule that was not run: the controller's mean against the file's rule score
    unpaired = bench_stats.headroom(first["episodes"], ["passive"], ["LSDiffCorner-v0"],
                                  {"LSDiffCorner-v0": {"oracle_score": 40.0,
                                                       "best_rule_score": 20.0,
                                                       "best_rule": "phase_rule"}})
    h = unpaired["passive"]["by_env"]["LSDiffCorner-v0"]
    assert h["interval"] == "unpaired"
    assert h["share"] == pytest.approx((env["passive"]["score"]["mean"] - 20.0) / 20.0)


def test_headroom_interval_carries_each_ids_headroom_uncertainty() -> None:
    # two ids, the best rule ("open") run: per id and over the suite, the share's
    # interval is Fieller's with the headroom's half-width, which over the suite adds in
    # squares over the (independent) ids: sqrt(0.3^2 + 0.4^2) / 2 = 0.25
    episodes = [{"env_id": e, "controller": c, "seed": k, "outcome": "exit",
                 "score": base + bonus + 0.1 * k}
                for e, base in (("A", 20.0), ("B", 30.0))
                for c, bonus in (("open", 0.0), ("mine", 1.0 + 0.05 * (e == "B")))
                for k in range(4)]
    for ep in episodes:  # a noisy gain: the mine - open differences are not all equal
        if ep["controller"] == "mine" and ep["seed"] == 1:
            ep["score"] += 0.4
    oracle = {"A": {"oracle_score": 22.15, "best_rule_score": 20.15, "best_rule": "open",
                    "headroom_half": 0.3},
              "B": {"oracle_score": 33.15, "best_rule_score": 30.15, "best_rule": "open",
                    "headroom_half": 0.4}}
    out = bench_stats.headroom(episodes, ["open", "mine"], ["A", "B"], oracle)["mine"]
    assert out["suite"]["interval"] == "paired"
    for ids, share, half in ((["A"], out["by_env"]["A"], 0.3), (["B"], out["by_env"]["B"], 0.4),
                             (["A", "B"], out["suite"], 0.25)):
        mine = [e["score"] for e in episodes if e["controller"] == "mine" and e["env_id"] in ids]
        rule = [e["score"] for e in episodes if e["controller"] == "open" and e["env_id"] in ids]
        gain = bench_stats.paired_difference(mine, rule, 1)
        room = float(np.mean([oracle[e]["oracle_score"] for e in ids]) - np.mean(rule))
        expected = bench_stats.headroom_share({"mean": gain["mean_diff"], "ci95": gain["ci95"]},
                                              room, half)
        assert share["headroom_ci95"] == pytest.approx([room - half, room + half])
        assert share["ci95"] == pytest.approx(expected["ci95"])
        fixed = [v / room for v in gain["ci95"]]
        assert share["ci95"][0] < fixed[0] and share["ci95"][1] > fixed[1]


def test_paired_fieller_interval_is_the_set_of_ratios_the_t_test_keeps() -> None:
    # per-episode gains and headrooms, correlated: the interval is every theta for which
    # the paired t-test of g_i - theta room_i does not reject a mean of 0
    rng = np.random.default_rng(0)
    room_i = 2.0 + rng.normal(0.0, 1.0, 40)
    g_i = 0.4 * room_i + rng.normal(0.0, 0.3, 40)
    gain = bench_stats.mean_ci(g_i)
    h = bench_stats.headroom_share(gain, float(room_i.mean()), pairs=(g_i, room_i))
    assert h["interval_kind"] == "fieller paired"
    kept = [th for th in np.linspace(0.0, 1.0, 20001)
            if stats.ttest_1samp(g_i - th * room_i, 0.0).pvalue >= 0.05]
    assert h["ci95"] == pytest.approx([kept[0], kept[-1]], abs=1e-4)
    assert h["ci95"][0] < h["share"] < h["ci95"][1]
    # the covariance counts: the same data shuffled (independent) give a wider interval
    wide = bench_stats.headroom_share(gain, float(room_i.mean()),
                                      pairs=(g_i, rng.permutation(room_i)))
    assert wide["ci95"][1] - wide["ci95"][0] > 1.5 * (h["ci95"][1] - h["ci95"][0])


def test_read_oracle_takes_the_headroom_interval(tmp_path: Path) -> None:
    seeds = eval_seeds(0, 2)
    entry = {"seeds": list(seeds), "oracle_mean_score": 30.0,
             "best_simple_rule_mean_score": 29.0, "best_simple_rule": "slip feedback",
             "headroom": {"n": 2, "mps": 1.0, "ci95_mps": [0.4, 1.6]}}
    path = tmp_path / "oracle.json"
    path.write_text(json.dumps({"envs": {"LSDiffCorner-v0": entry}}))
    row = oracle_file.read_oracle(path, ["LSDiffCorner-v0"], seeds)["LSDiffCorner-v0"]
    assert row["headroom_half"] == pytest.approx(0.6) and row["best_rule"] == "slip_feedback"
    assert row["oracle_scores"] is None and row["seeds"] == list(seeds)
    path.write_text(json.dumps({"envs": {"LSDiffCorner-v0": {**entry,
                                                             "oracle_scores": [30.5, 29.5]}}}))
    row = oracle_file.read_oracle(path, ["LSDiffCorner-v0"], seeds)["LSDiffCorner-v0"]
    assert row["oracle_scores"] == [30.5, 29.5]
    path.write_text(json.dumps({"envs": {"LSDiffCorner-v0": {**entry, "oracle_scores": [1.0]}}}))
    with pytest.raises(ValueError, match="oracle_scores"):
        oracle_file.read_oracle(path, ["LSDiffCorner-v0"], seeds)
    path.write_text(json.dumps({"envs": {"LSDiffCorner-v0": {**entry, "headroom": {
        "ci95_mps": [1.6, 0.4]}}}}))
    with pytest.raises(ValueError, match="ci95_mps"):
        oracle_file.read_oracle(path, ["LSDiffCorner-v0"], seeds)


def test_paired_difference_by_hand() -> None:
    x = [3.0, 5.0, 4.0, 6.0, math.nan]
    ref = [1.0, 2.0, 4.0, 3.0, 1.0]
    # d = 2, 3, 0, 3 (the NaN pair is dropped): mean 2, s = sqrt(6 / 3), t(0.975, 3) = 3.182446
    half = 3.182446305284263 * math.sqrt(2.0) / 2.0
    p = bench_stats.paired_difference(x, ref, direction=1)
    assert p["n"] == 4 and p["mean_diff"] == pytest.approx(2.0)
    assert p["ci95"] == pytest.approx([2.0 - half, 2.0 + half])
    assert (p["better"], p["worse"]) == (0.75, 0.0)
    lower = bench_stats.paired_difference(x, ref, direction=-1)
    assert (lower["better"], lower["worse"]) == (0.0, 0.75)
    assert bench_stats.paired_difference(x, ref, direction=0)["better"] is None
    assert bench_stats.mean_ci([1.0]) == {"mean": 1.0, "ci95": None}
    assert bench_stats.mean_ci([math.nan]) == {"mean": None, "ci95": None}
    with pytest.raises(ValueError, match="same episodes"):
        bench_stats.paired_difference([1.0, 2.0], [1.0], direction=1)


def test_headroom_share_by_hand() -> None:
    gain = {"mean": 2.0, "ci95": [1.0, 3.0]}
    h = bench_stats.headroom_share(gain, room=4.0)  # a headroom taken as fixed
    assert h == {"share": 0.5, "ci95": [0.25, 0.75], "headroom": 4.0, "headroom_ci95": None,
                 "interval_kind": "fixed headroom"}
    assert bench_stats.headroom_share({"mean": 2.0, "ci95": None}, room=0.0)["share"] is None
    # Fieller's interval with the headroom's own half-width 1: the thetas with
    # (2 - 4 theta)^2 <= 1 + theta^2, i.e. (8 -+ sqrt(19)) / 15
    h = bench_stats.headroom_share(gain, room=4.0, room_half=1.0)
    assert h["share"] == 0.5 and h["headroom_ci95"] == [3.0, 5.0]
    assert h["ci95"] == pytest.approx([(8 - math.sqrt(19)) / 15, (8 + math.sqrt(19)) / 15])
    for theta in h["ci95"]:  # the bounds solve the inequality with equality
        assert (2 - 4 * theta) ** 2 == pytest.approx(1 + theta ** 2)
    assert h["ci95"][0] < 0.25 and h["ci95"][1] > 0.75  # wider than with a fixed headroom
    # a headroom whose own interval reaches 0 bounds no share
    h = bench_stats.headroom_share(gain, room=4.0, room_half=5.0)
    assert h["share"] == 0.5 and h["ci95"] is None and h["headroom_ci95"] == [-1.0, 9.0]


@pytest.mark.parametrize(("flags", "message"), [
    (["--controllers", "open,nope"], "'nope'"),
    (["--controllers", "open,open"], "twice"),
    (["--envs", "LSDiffMoon-v0"], "LSDiffMoon-v0"),
    (["--episodes", "0"], "--episodes 0"),
    (["--seed", "-1"], "--seed -1"),
    (["--reference", "locked"], "reference 'locked' is not among"),
    (["--oracle", "missing.json"], "missing.json"),
    (["--controller-arg", "open:oops"], "open:oops"),
    (["--controller-arg", "locked:share=1"], "'locked' is not among the controllers"),
    (["--telemetry", "LSDiffCorner-v0:9"], "episode index"),
    (["--episodes", "many"], "many"),
])
def test_bad_flags_are_usage_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                    flags: list[str], message: str) -> None:
    argv = {"--controllers": f"open,{THROTTLE_LOCK}", "--episodes": "2",
            "--envs": "LSDiffCorner-v0",
            "--out": str(tmp_path / "out")}
    for flag, value in zip(flags[::2], flags[1::2], strict=True):
        argv[flag] = value
    with pytest.raises(SystemExit) as exc:
        benchmark.main([item for pair in argv.items() for item in pair])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_out_must_be_a_folder_and_oracle_strict(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "file").write_text("")
    with pytest.raises(SystemExit):
        benchmark.main(["--controllers", "open", "--episodes", "2", "--out",
                        str(tmp_path / "file")])
    assert "is not a folder" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        benchmark.main(["--controllers", "open", "--episodes", "2", "--out",
                        str(tmp_path / "file" / "below")])
    assert "cannot create the folder" in capsys.readouterr().err
    seeds = eval_seeds(0, 2)
    path = tmp_path / "oracle.json"
    for data, message in [
        ({"seeds": seeds}, "'envs'"),
        ({"envs": {"LSDiffCorner-v0": {"seeds": eval_seeds(1, 2)}}}, "same seeds"),
        ({"envs": {}}, "no entry for 'LSDiffCorner-v0'"),
        ({"envs": {"LSDiffCorner-v0": {"seeds": seeds, "oracle_mean_score": "40",
                                       "best_simple_rule_mean_score": 1.0}}},
         "oracle_mean_score"),
    ]:
        path.write_text(json.dumps(data))
        with pytest.raises(ValueError, match=message):
            oracle_file.read_oracle(path, ["LSDiffCorner-v0"], seeds)


def test_help_documents_every_flag(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        benchmark.main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for action in benchmark.build_parser()._actions:
        for flag in action.option_strings:
            assert flag in out
        assert action.help


def test_each_id_gets_its_calibration() -> None:
    """The threshold rules play each id with the threshold tuned for it, the state machine
    with its parameters tuned for it, the model-based units with that id's car, unless the
    user sets them (--controller-arg)."""
    from agents.bench.suite import calibration

    assert calibration("phase_rule", "LSDiffHairpin-v0") == {"env_id": "LSDiffHairpin-v0"}
    assert calibration("phase_rule", "LSDiffHairpin-v0", {"throttle_on": 0.2}) == {}
    assert calibration("slip_feedback", "LSDiffHairpin-v0") == {"env_id": "LSDiffHairpin-v0"}
    assert calibration("state_machine", "LSDiffF1Corner-v0") == {"env_id": "LSDiffF1Corner-v0",
                                                                 "vehicle": "f1"}
    assert calibration("yaw_feedback", "LSDiffPowerOversteer-v0") == {"vehicle": "gt"}
    # a field or another car: the id's tuned parameters with that change on top
    assert calibration("state_machine", "LSDiffF1Corner-v0", {"vehicle": "sports"}) == {
        "env_id": "LSDiffF1Corner-v0"}
    assert calibration("state_machine", "LSDiffF1Corner-v0", {"throttle_on": 0.4}) == {
        "env_id": "LSDiffF1Corner-v0", "vehicle": "f1"}
    assert calibration("state_machine", "LSDiffF1Corner-v0", {"params": None}) == {
        "vehicle": "f1"}
    assert calibration("open", "LSDiffF1Corner-v0") == {}


def test_read_oracle_restricts_a_run_on_more_seeds(tmp_path: Path) -> None:
    """An oracle run on 3 seeds with per-seed scores serves a benchmark on 2 of them: the
    means and the headroom interval are those of the 2; without the per-seed scores, or
    with a seed it lacks, it is refused."""
    seeds = eval_seeds(0, 3)
    entry = {"seeds": list(seeds), "oracle_mean_score": 30.0,
             "best_simple_rule_mean_score": 29.0, "best_simple_rule": "slip feedback",
             "oracle_scores": [30.0, 31.0, 29.0], "best_simple_rule_scores": [29.0, 30.5, 27.5]}
    path = tmp_path / "oracle.json"
    path.write_text(json.dumps({"envs": {"LSDiffCorner-v0": entry}}))
    row = oracle_file.read_oracle(path, ["LSDiffCorner-v0"], seeds[:2])["LSDiffCorner-v0"]
    assert row["oracle_score"] == 30.5 and row["best_rule_score"] == 29.75
    assert row["oracle_scores"] == [30.0, 31.0] and row["seeds"] == list(seeds[:2])
    assert row["headroom_half"] == pytest.approx(0.25 * 12.706, rel=1e-3)  # t(1) x sd / sqrt 2
    with pytest.raises(ValueError, match="nor do they hold them with per-seed scores"):
        oracle_file.read_oracle(path, ["LSDiffCorner-v0"], eval_seeds(1, 3))
    del entry["best_simple_rule_scores"]
    path.write_text(json.dumps({"envs": {"LSDiffCorner-v0": entry}}))
    with pytest.raises(ValueError, match="nor do they hold them"):
        oracle_file.read_oracle(path, ["LSDiffCorner-v0"], seeds[:2])

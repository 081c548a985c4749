"""The shipped reference run (``results/leaderboard/reference.json.gz``) and the page made
from it (``docs/leaderboard.md``): the run is this suite version's, complete, valid against
the schema, has every built-in controller but the model-based ones on at least 120
episodes per id, and still
describes the code (a sample of its episodes replayed); the page is what
``lsdiff-leaderboard`` makes of it."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from agents.bench import leaderboard
from agents.bench.headroom import SIMPLE_RULES
from agents.bench.ladder import HEAVY_IDS, ladder_table, oracle_of, restrict, stack_runs
from agents.bench.results import SCHEMA_FILE
from agents.bench.rollout import run_episodes
from agents.bench.specs import build_controller, parse_spec
from agents.bench.suite import MODEL_BASED, SUITE_IDS, SUITE_VERSION
from agents.registry import list_controllers

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "results" / "leaderboard" / "reference.json.gz"
PAGE = ROOT / "docs" / "leaderboard.md"


@pytest.fixture(scope="module")
def run() -> dict:
    return leaderboard.load_run(RUN)


def test_the_reference_run_is_complete_and_current(run: dict) -> None:
    jsonschema.validate(run, json.loads(SCHEMA_FILE.read_text()))
    assert run["complete"] and run["suite_version"] == SUITE_VERSION
    assert run["config"]["env_ids"] == list(SUITE_IDS)
    assert run["config"]["episodes"] >= 120
    # every built-in but the model-based ones and their student, in the ladder's runs
    assert set(run["config"]["names"]) == set(list_controllers()) - set(LADDER_ONLY)


def test_the_page_is_the_leaderboard_of_the_run(run: dict) -> None:
    merged = leaderboard.merge_runs({str(RUN.relative_to(ROOT)): run}, "state_machine")
    page = PAGE.read_text()
    assert leaderboard.leaderboard_markdown(merged) in page
    assert "## Adding a row" in page


@pytest.mark.parametrize("env_id", ["LSDiffCorner-v0", "LSDiffPowerSplit-v0"])
def test_a_sample_of_its_episodes_replays(run: dict, env_id: str) -> None:
    """Two seeds of two ids, the state machine and both PPO models: the stored scores are
    what the code plays today (the rules bit for bit; a policy network to 1e-6, since
    torch's matrix products round differently for another batch size)."""
    seeds = run["config"]["seeds"][:2]
    names = ["state_machine", "ppo", "ppo_residual"]
    controllers = [build_controller(parse_spec(n, list_controllers()), env_id,
                                    run["config"]["controller_args"].get(n, {}))
                   for n in names]
    infos = run_episodes(controllers, env_id, seeds, names=names)
    for name, played in zip(names, infos, strict=True):
        stored = [e for e in run["episodes"] if e["controller"] == name
                  and e["env_id"] == env_id and e["seed"] in seeds]
        scores = [fi["score"] for fi in played]
        if name.startswith("ppo"):
            assert [e["score"] for e in stored] == pytest.approx(scores, rel=1e-6), name
        else:
            assert [e["score"] for e in stored] == scores, name


LADDER = ROOT / "results" / "leaderboard" / "ladder.json.gz"
#: the shipped mpc_distilled beside the state machine: seeds 1000000..1000029 and
#: 1000030..1000059 of every id, 1000060..1000119 of the heavy ids
LADDER_DISTILLED = ROOT / "results" / "leaderboard" / "ladder_distilled.json.gz"
LADDER_DISTILLED_30 = ROOT / "results" / "leaderboard" / "ladder_distilled_30.json.gz"
LADDER_DISTILLED_HEAVY = ROOT / "results" / "leaderboard" / "ladder_distilled_heavy_60.json.gz"
#: the ladder's second 30 episodes of every id (seeds 1000030..1000059), every controller
LADDER_30 = ROOT / "results" / "leaderboard" / "ladder_30.json.gz"
#: the heavy ids' third and fourth 30 episodes (seeds 1000060..1000119), every controller
LADDER_HEAVY = ROOT / "results" / "leaderboard" / "ladder_heavy_60.json.gz"
#: the ladder's runs in the order they are stacked; a block's controller comes from its
#: first run that has it, so the distilled runs precede ladder_30 and ladder_heavy_60, which
#: hold the episodes of the first (behaviour-cloned) network
LADDER_RUNS = [LADDER, LADDER_DISTILLED, LADDER_DISTILLED_30, LADDER_30, LADDER_DISTILLED_HEAVY,
               LADDER_HEAVY]
#: the controllers whose rows are in the ladder's runs, not in the reference run
LADDER_ONLY = (*MODEL_BASED, "mpc_distilled")
ORACLE_FILE = ROOT / "benchmarks" / "results" / "headroom_suite.json"
#: the oracle on the heavy ids' 120 seeds
ORACLE_HEAVY = ROOT / "benchmarks" / "results" / "headroom_heavy.json"
ORACLES = [str(ORACLE_FILE), str(ORACLE_HEAVY)]


def test_the_ladder_runs_are_complete_current_and_on_the_page() -> None:
    """The model-based runs: valid, this suite version's, with every controller of the
    ladder on 60 episodes of every id and 120 of each heavy id, and docs/leaderboard.md and
    README show their two ladder tables (the suite's on 60 episodes per id, the heavy ids'
    on 120)."""
    runs = [leaderboard.load_run(path) for path in LADDER_RUNS]
    for path, run in zip(LADDER_RUNS, runs, strict=True):
        jsonschema.validate(run, json.loads(SCHEMA_FILE.read_text()))
        assert run["complete"] and run["suite_version"] == SUITE_VERSION
        heavy = path in (LADDER_DISTILLED_HEAVY, LADDER_HEAVY)
        assert run["config"]["env_ids"] == list(HEAVY_IDS if heavy else SUITE_IDS)
    ladder = stack_runs(runs)
    assert set(LADDER_ONLY) <= set(ladder["config"]["names"])
    for env_id, seeds in ladder["config"]["seeds_by_env"].items():
        assert len(seeds) == (120 if env_id in HEAVY_IDS else 60), env_id
    tables = [ladder_table(part, oracle_of(ORACLES, part, ids), ids)
              for ids in (list(SUITE_IDS), list(HEAVY_IDS))
              for part in [restrict(ladder, ids)]]
    page, readme = PAGE.read_text(), (ROOT / "README.md").read_text()
    assert all(table in page for table in tables)
    assert tables[0] in readme
    # the page's and README's command stacks the runs in this order
    command = " ".join(str(path.relative_to(ROOT)) for path in LADDER_RUNS)
    assert command in page and command in readme


def test_a_ladder_episode_of_mpc_distilled_replays() -> None:
    """The shipped network's stored episodes are what it plays today, bit for bit (one id
    of the heavy run, its first three seeds)."""
    run = leaderboard.load_run(LADDER_DISTILLED_HEAVY)
    env_id, seeds = "LSDiffPowerChicane-v0", run["config"]["seeds"][:3]
    ctrl = build_controller(parse_spec("mpc_distilled", list_controllers()), env_id, {})
    (played,) = run_episodes([ctrl], env_id, seeds)
    stored = [e["score"] for e in run["episodes"] if e["controller"] == "mpc_distilled"
              and e["env_id"] == env_id and e["seed"] in seeds]
    assert stored == [fi["score"] for fi in played]


def test_the_heavy_oracle_repeats_the_suite_oracle_on_its_seeds() -> None:
    """The oracle is a function of the seed: the heavy ids' 120-seed run gives the suite
    run's per-seed oracle scores on the 60 seeds they share, and the best simple rule's
    where both runs name the same rule (the best of the three is picked on each run's own
    seeds: on the power lift-off the best constant and slip feedback are 0.03 m/s apart
    over 120 seeds)."""
    suite = json.loads(ORACLE_FILE.read_text().splitlines()[-1])["envs"]
    heavy = json.loads(ORACLE_HEAVY.read_text().splitlines()[-1])["envs"]
    assert set(heavy) == set(HEAVY_IDS)
    same_rule = 0
    for env_id in HEAVY_IDS:
        a, b = suite[env_id], heavy[env_id]
        assert len(b["seeds"]) == 120 and b["seeds"][:60] == a["seeds"]
        assert b["oracle_scores"][:60] == a["oracle_scores"], env_id
        if b["best_simple_rule"] == a["best_simple_rule"]:
            same_rule += 1
            assert b["best_simple_rule_scores"][:60] == a["best_simple_rule_scores"], env_id
        best = max(SIMPLE_RULES, key=lambda name: b["policies"][name]["mean_score"])
        assert b["best_simple_rule"] == best, env_id
    assert same_rule >= 4


@pytest.mark.parametrize(("path", "env_id"), [(LADDER, "LSDiffHairpin-v0"),
                                             (LADDER_30, "LSDiffPowerLiftOff-v0")])
def test_a_ladder_episode_of_mpc_replays(path: Path, env_id: str) -> None:
    """One stored episode of ``mpc`` in each half of the ladder is what the code plays
    today, bit for bit."""
    ladder = leaderboard.load_run(path)
    seed = ladder["config"]["seeds"][0]
    ctrl = build_controller(parse_spec("mpc", list_controllers()), env_id,
                            ladder["config"]["controller_args"].get("mpc", {}))
    (played,) = run_episodes([ctrl], env_id, [seed])
    stored = [e for e in ladder["episodes"] if e["controller"] == "mpc"
              and e["env_id"] == env_id and e["seed"] == seed]
    assert [e["score"] for e in stored] == [played[0]["score"]]

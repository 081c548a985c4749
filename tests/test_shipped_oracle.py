"""The oracle run shipped in the repository (benchmarks/results/headroom_suite.json).

``lsdiff-bench --oracle benchmarks/results/headroom_suite.json`` reports each controller's
share of the oracle's headroom without a 20-60 minute oracle run first. The file is only
worth shipping while it describes today's code: these tests read it as the benchmark does
and replay, on its own evaluation seeds, the rules it records (the best simple rule, with
the parameters headroom.py tuned for it, and the state machine with its shipped per-id
calibration) to check their mean scores are still the file's.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from agents import make_controller
from agents.bench.oracle_file import read_oracle
from agents.bench.rollout import run_episodes
from agents.bench.suite import SUITE_IDS, calibration, eval_seeds

ORACLE_FILE = Path(__file__).parents[1] / "benchmarks" / "results" / "headroom_suite.json"
#: lsdiff-bench's default --seed and --episodes, which the file's seeds must match
BENCH_SEED, BENCH_EPISODES = 0, 60
#: ids replayed: the flagship and the stability test whose calibration changed last
REPLAYED = ("LSDiffCorner-v0", "LSDiffPowerChicane-v0")


def _entries() -> dict:
    return json.loads(ORACLE_FILE.read_text().splitlines()[-1])["envs"]


def test_the_benchmark_reads_it_for_every_suite_id() -> None:
    oracle = read_oracle(ORACLE_FILE, SUITE_IDS, eval_seeds(BENCH_SEED, BENCH_EPISODES))
    assert set(oracle) == set(SUITE_IDS)
    for env_id, row in oracle.items():
        assert row["best_rule"] in ("phase_rule", "slip_feedback", "best_constant"), env_id
        assert row["oracle_score"] >= row["best_rule_score"], env_id


def test_it_cites_nothing_outside_the_repository() -> None:
    command = json.loads(ORACLE_FILE.read_text().splitlines()[-1])["command"]
    assert command.startswith("python benchmarks/headroom.py --env suite"), command
    assert "/work" not in command and "/tmp" not in command


def _rule(name: str, entry: dict):
    if name == "best constant":
        return make_controller("passive", share=entry["best_constant"])
    return make_controller(name.replace(" ", "_"), throttle_on=entry["throttle_on"][name])


@pytest.mark.parametrize("env_id", REPLAYED)
def test_its_rules_still_score_what_it_says(env_id: str) -> None:
    """Replays the best simple rule and the state machine on the file's seeds: a change of
    physics, scenario or calibration since the file was written fails here (regenerate it
    with the command README gives)."""
    entry = _entries()[env_id]
    rule = entry["best_simple_rule"]
    played = {rule: _rule(rule, entry),
              "state machine": make_controller("state_machine",
                                               **calibration("state_machine", env_id))}
    infos = run_episodes(list(played.values()), env_id, entry["seeds"])
    for name, group in zip(played, infos, strict=True):
        mean = sum(info["score"] for info in group) / len(group)
        assert math.isclose(mean, entry["policies"][name]["mean_score"], rel_tol=1e-9), \
            (env_id, name, mean)

"""``results.json`` against the JSON Schema shipped in the package, its provenance and
units, and ``lsdiff-leaderboard``: a merge of comparable runs and each refused merge."""

from __future__ import annotations

import copy
import gzip
import json
from pathlib import Path
from typing import Any

import jsonschema
import pytest

from agents.bench import leaderboard
from agents.bench.results import SCHEMA_FILE, SCHEMA_VERSION
from agents.bench.stats import METRICS
from agents.bench.suite import SUITE_VERSION
from agents.benchmark import main

ENV = "LSDiffHairpin-v0"
SCHEMA = json.loads(SCHEMA_FILE.read_text())


def _run(out: Path, controllers: str, *extra: str, episodes: int = 2,
         seed: int = 0) -> dict[str, Any]:
    assert main(["--controllers", controllers, "--episodes", str(episodes), "--seed",
                 str(seed), "--envs", ENV, "--out", str(out), "--no-progress", "--no-plots",
                 *extra]) == 0
    return json.loads((out / "results.json").read_text())


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Two comparable runs (state machine and open; passive at 0.3) and one on other seeds."""
    base = tmp_path_factory.mktemp("runs")
    _run(base / "a", "state_machine,open")
    _run(base / "b", "state_machine,passive", "--controller-arg", "passive:share=0.3")
    _run(base / "c", "state_machine,open", seed=5)
    return {k: base / k / "results.json" for k in "abc"}


def test_cli_output_validates_against_the_shipped_schema(runs: dict[str, Path]) -> None:
    res = json.loads(runs["a"].read_text())
    jsonschema.validate(res, SCHEMA)
    assert res["schema_version"] == SCHEMA_VERSION and res["suite_version"] == SUITE_VERSION
    assert res["complete"] is True and res["error"] is None
    prov = res["provenance"]
    assert prov["package"] == "lsdiff-env" and prov["numpy"] and prov["gymnasium"]
    assert prov["command"].startswith("lsdiff-bench --controllers state_machine,open")
    assert set(res["units"]) == {"success_rate", *METRICS}
    assert res["units"]["score"] == "m/s" and res["units"]["clutch_heat"] == "J"
    # one name per quantity: success_rate in the summary and in the paired block
    assert "success_rate" in res["paired"]["suite"]["open"]
    assert "success" not in res["paired"]["suite"]["open"]


def test_schema_catches_a_corrupted_result(runs: dict[str, Path]) -> None:
    good = json.loads(runs["a"].read_text())
    for corrupt in (lambda r: r.pop("provenance"),
                    lambda r: r.__setitem__("schema_version", 1),
                    lambda r: r["episodes"][0].__setitem__("outcome", "crashed"),
                    lambda r: r["summary"]["open"].__setitem__("success_rate", 1.5),
                    lambda r: r["provenance"].__setitem__("git_commit", "abc")):
        bad = copy.deepcopy(good)
        corrupt(bad)
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, SCHEMA)


def test_leaderboard_merges_comparable_runs(runs: dict[str, Path], tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    gz = tmp_path / "b.json.gz"
    gz.write_bytes(gzip.compress(runs["b"].read_bytes()))
    out = tmp_path / "board.md"
    assert leaderboard.main([str(runs["a"]), str(gz), "--out", str(out)]) == 0
    page = out.read_text()
    assert page.startswith("# Leaderboard") and "## Adding a row" in page
    rows = [line for line in page.splitlines() if line.startswith("| ") and "`" in line
            and line.split("|")[1].strip().isdigit()]
    assert len(rows) == 3  # state_machine counted once, open, passive
    # the merge pairs the runs per episode as one run would: the same numbers
    a, b = json.loads(runs["a"].read_text()), json.loads(runs["b"].read_text())
    merged = leaderboard.merge_runs({"a": a, "b": b}, "state_machine")
    assert merged["paired"]["suite"]["open"] == a["paired"]["suite"]["open"]
    assert merged["paired"]["suite"]["passive"] == b["paired"]["suite"]["passive"]
    scores = [merged["summary"][c]["score"]["mean"] for c in ("state_machine", "open")]
    ranks = {line.split("|")[2].strip().strip("`"): int(line.split("|")[1]) for line in rows}
    assert (ranks["state_machine"] < ranks["open"]) == (scores[0] > scores[1])
    assert "| rank | controller |" in capsys.readouterr().out


@pytest.mark.parametrize(("change", "message"), [
    (lambda r: r.__setitem__("suite_version", "0"), "suite_version"),
    (lambda r: r.__setitem__("schema_version", 1), "results schema 1"),
    (lambda r: r.__setitem__("complete", False), "incomplete run"),
    (lambda r: r["episodes"][0].__setitem__("score", -1.0), "different episodes"),
])
def test_leaderboard_refuses_runs_that_are_not_comparable(
        runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str],
        change: Any, message: str) -> None:
    bad = json.loads(runs["a"].read_text())
    change(bad)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(SystemExit) as exc:
        leaderboard.main([str(runs["a"]), str(path), "--out", str(tmp_path / "x.md")])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.md").exists()


def test_leaderboard_refuses_other_seeds_and_a_missing_reference(
        runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for argv, message in (([str(runs["a"]), str(runs["c"])], "differ in seeds"),
                          ([str(runs["a"]), "--reference", "ppo"], "'ppo' is in none"),
                          ([str(tmp_path / "missing.json")], "cannot read it")):
        with pytest.raises(SystemExit):
            leaderboard.main([*argv, "--out", str(tmp_path / "x.md")])
        assert message in capsys.readouterr().err

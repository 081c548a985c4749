"""The figures of ``lsdiff-bench`` (:mod:`agents.bench.plots`) and of a training run
(:func:`agents.run_files.plot_learning_curve`), on made-up data (no environment runs):
units on every axis, the telemetry drawn as differences from a reference controller, the
metric axes on the data's range with the intervals drawn, the learning curve's resumes,
episodes and y range."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from agents.bench import plots  # noqa: E402
from agents.run_files import (  # noqa: E402
    CURVE_FILE,
    EVALUATIONS_FILE,
    SCORE_SPAN,
    TRAINING_JSON,
    plot_learning_curve,
    resume_points,
)

UNIT = re.compile(r"\((m/s|m|rad/s|rad|s|J|-|%)\)$")


def _track() -> SimpleNamespace:
    x = np.arange(0.0, 120.0, 0.5)
    return SimpleNamespace(centre_xy=np.column_stack([x, np.zeros_like(x)]), half_width=4.5,
                           exit_line=((110.0, -4.5), (110.0, 4.5)))


def _trace(ds: float = 0.5, n: int = 200, speed: float = 20.0, offset: float = 0.0,
           outcome: str = "exit") -> dict[str, Any]:
    s = np.arange(n) * ds
    return {"s": s, "speed": speed + 0.01 * s, "p": np.full(n, 0.3),
            "rear_speed_difference": np.sin(s / 10.0), "yaw_rate": 0.01 * np.cos(s / 7.0),
            "yaw_rate_reference": np.zeros(n), "x": s, "y": np.full(n, offset),
            "outcome": outcome, "track": _track(), "env_id": "LSDiffCorner-v0",
            "seed": 1000000}


def _traces() -> dict[str, dict[str, Any]]:
    return {"open": _trace(ds=0.45, speed=19.0, offset=0.5),
            "locked": _trace(ds=0.55, n=100, speed=21.0, outcome="off_road"),
            "state_machine": _trace()}


# ----------------------------------------------------------------------------------------
# telemetry
def test_reference_defaults_to_the_state_machine_else_the_first():
    assert plots.default_reference(["open", "state_machine"]) == "state_machine"
    assert plots.default_reference(["open", "locked"]) == "open"
    assert plots.default_reference(["open", "locked"], "locked") == "locked"
    with pytest.raises(ValueError, match="not among"):
        plots.default_reference(["open"], "ppo")


def test_the_references_differences_are_zero_and_the_others_are_at_the_same_s():
    traces = _traces()
    diffs = plots.telemetry_differences(traces)
    ref = diffs["state_machine"]
    for channel in plots.TELEMETRY_AXES:
        assert np.array_equal(ref[channel], np.zeros_like(ref["s"])), channel
    s = diffs["open"]["s"]
    assert np.array_equal(s, traces["state_machine"]["s"])
    inside = s <= traces["open"]["s"][-1]
    # open: 1 m/s slower at every s (speed = 19 + 0.01 s against 20 + 0.01 s), 0.5 m left
    assert np.allclose(diffs["open"]["speed"][inside], -1.0)
    assert np.allclose(diffs["open"]["lateral_offset"][inside], 0.5)
    assert np.all(np.isnan(diffs["open"]["speed"][~inside]))
    # locked ends at s = 54.45 m (off the road): no difference past it
    short = diffs["locked"]["speed"]
    assert np.all(np.isnan(short[s > traces["locked"]["s"][-1]]))
    assert np.allclose(short[s <= traces["locked"]["s"][-1]], 1.0)
    other = plots.telemetry_differences(traces, reference="open")
    assert np.array_equal(other["open"]["speed"], np.zeros_like(other["open"]["s"]))


def test_telemetry_figure_has_units_a_clear_legend_and_names_the_scenario():
    fig = plots.telemetry_figure(_traces(), title="LSDiffCorner-v0, seed 1000000")
    try:
        data_axes = [ax for ax in fig.axes if ax.axison]
        assert len(data_axes) == 2 * len(plots.TELEMETRY_AXES) + 1  # two columns and the road
        for ax in data_axes:
            assert UNIT.search(ax.get_ylabel()), ax.get_ylabel()
            assert ax.get_legend() is None  # the legend has its own, empty, axes
        labels = {ax.get_ylabel() for ax in data_axes}
        for expected in ("speed (m/s)", "yaw rate (rad/s)", "clutch force p / p_max (-)",
                         "Δ speed (m/s)", "Δ yaw rate (rad/s)", "y (m)"):
            assert expected in labels
        assert "kappa --" not in " ".join(labels)
        xlabels = [ax.get_xlabel() for ax in data_axes if ax.get_xlabel()]
        assert "distance along the road s (m)" in xlabels and "x (m)" in xlabels
        assert all(UNIT.search(x) for x in xlabels)
        legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
        assert len(legends) == 1
        texts = [t.get_text() for t in legends[0].get_texts()]
        assert any(t.startswith("state_machine (exit): reference") for t in texts)
        assert any(t.startswith("locked (off_road)") for t in texts)
        title = fig.get_suptitle()
        assert "LSDiffCorner-v0" in title and "seed 1000000" in title
        middle = [ax for ax in data_axes if ax.get_ylabel().startswith("Δ")]
        assert any("minus state_machine" in ax.get_title() for ax in middle)
    finally:
        plt.close(fig)


def test_plot_telemetry_takes_the_reference_and_a_default_title(tmp_path):
    path = plots.plot_telemetry(_traces(), tmp_path / "telemetry.png", reference="open")
    assert path.stat().st_size > 10_000
    fig = plots.telemetry_figure(_traces(), reference="open")
    try:
        assert "LSDiffCorner-v0, seed 1000000" in fig.get_suptitle()  # from the traces
        assert any("minus open" in ax.get_title() for ax in fig.axes)
    finally:
        plt.close(fig)


def test_lateral_offset_is_signed_left_of_travel():
    centre = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, -10.0]])  # east, then a right turn
    out = plots.lateral_offset(np.array([5.0, 5.0, 12.0, 8.0]), np.array([1.0, -2.0, -5.0, -5.0]),
                               centre)
    assert np.allclose(out, [1.0, -2.0, 2.0, -2.0])


# ----------------------------------------------------------------------------------------
# metrics
def _results() -> dict[str, Any]:
    names = ["open", "locked", "state_machine"]
    summary, paired, episodes = {}, {}, []
    for k, name in enumerate(names):
        entry: dict[str, Any] = {"success_rate": [0.9, 0.95, 1.0][k]}
        for metric in plots.METRIC_AXES:
            if metric == "success_rate":
                continue
            mean = {"score": 25.7 + k * 0.9, "mean_p": [0.0, 1.0, 0.25][k],
                    "clutch_heat": [0.0, 0.0, 900.0][k]}.get(metric, 5.0 + k)
            half = 0.0 if metric in ("mean_p", "clutch_heat") and k < 2 else 0.4
            entry[metric] = {"mean": mean, "ci95": [mean - half, mean + half]}
        summary[name] = entry
        paired[name] = {"score": {"mean_diff": -1.0, "ci95": [-1.5, -0.5]}}
        episodes += [{"controller": name, "outcome": "exit"}] * 20
    return {"summary": summary, "paired": {"reference": "state_machine", "suite": paired},
            "episodes": episodes, "config": {"env_ids": ["a", "b"], "episodes": 10}}


def test_metrics_axes_show_the_differences_with_units_and_intervals():
    results = _results()
    fig = plots.metrics_figure(results)
    try:
        axes = {ax.get_xlabel(): ax for ax in fig.axes if ax.get_visible()}
        assert len(axes) == len(plots.METRIC_AXES)
        for label in axes:
            assert UNIT.search(label), label
        score = axes["score (m/s)"]
        low, high = score.get_xlim()
        assert low > 20.0 and high < 30.0  # not from zero: 25.7 against 27.5 reads apart
        # the 95 % intervals are drawn: a line from ci95[0] to ci95[1] per controller
        spans = {tuple(np.round(line.get_xdata(), 6)) for line in score.get_lines()
                 if len(line.get_xdata()) == 2}
        for name in results["summary"]:
            ci = results["summary"][name]["score"]["ci95"]
            assert tuple(np.round(ci, 6)) in spans, name
        assert axes["mean clutch force p / p_max (-)"].get_xlim()[0] <= 0.0  # data reach 0
        success = axes["success rate (%)"]
        low, high = success.get_xlim()
        assert max(t for t in success.get_xticks() if low <= t <= high) <= 100.0
        assert "state_machine" in fig.get_suptitle()
        assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == list(results["summary"])
    finally:
        plt.close(fig)


def test_plot_metrics_writes_a_png(tmp_path):
    assert plots.plot_metrics(_results(), tmp_path / "metrics.png").stat().st_size > 10_000


def test_wilson_interval():
    low, high = plots.wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(0.2775, abs=1e-4)
    low, high = plots.wilson_interval(78, 78)
    assert 0.9 < low < 1.0 and high == 1.0
    low, high = plots.wilson_interval(5, 10)
    assert low < 0.5 < high and low + high == pytest.approx(1.0)


def test_controller_colours_are_stable_and_the_reference_is_black():
    c = plots.colours(["open", "state_machine", "locked"], "state_machine")
    assert c == {"open": "C0", "state_machine": "k", "locked": "C1"}


# ----------------------------------------------------------------------------------------
# learning curve
def _run_dir(tmp_path: Path, info: dict[str, Any], scores: list[float]) -> Path:
    rows = [{"timesteps": 1000 * (k + 1), "wall_time_s": 1.0 * k, "mean_reward": 1.5 + 0.01 * k,
             "std_reward": 2.0, "mean_score": s, "success_rate": 1.0 if k else 0.95,
             "episodes": 20} for k, s in enumerate(scores)]
    (tmp_path / EVALUATIONS_FILE).write_text("".join(json.dumps(r) + "\n" for r in rows))
    (tmp_path / TRAINING_JSON).write_text(json.dumps(info))
    return tmp_path


_INFO = {"env_id": "LSDiffCorner-v0", "envs": ["LSDiffCorner-v0"], "residual": None,
         "algo": "ppo", "resumed_from": 4000,
         "history": [{"status": "interrupted", "num_timesteps": 2000},
                     {"status": "running", "num_timesteps": None}],
         "config": {"envs": ["LSDiffCorner-v0"], "eval_episodes": 20, "n_eval_envs": 4,
                    "eval_seed_base": 500000}}


def test_resume_points_come_from_training_json():
    assert resume_points(_INFO) == [2000, 4000]  # the killed segment's resume is unknown
    assert resume_points({"resumed_from": None, "history": []}) == []
    assert resume_points({}) == []


def test_learning_curve_marks_resumes_states_its_episodes_and_keeps_noise_flat(tmp_path,
                                                                              monkeypatch):
    figures: list[Any] = []
    close = plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: figures.append(fig))
    scores = [27.20, 27.21, 27.19, 27.20, 27.22, 27.20]  # noise of 0.01 m/s
    path = plot_learning_curve(_run_dir(tmp_path, _INFO, scores))
    assert path == tmp_path / CURVE_FILE and path.stat().st_size > 10_000
    fig = figures[-1]
    try:
        ax_r, ax_s = fig.axes[:2]
        for ax in (ax_r, ax_s):
            vertical = sorted(line.get_xdata()[0] for line in ax.get_lines()
                              if line.get_linestyle() == "--")
            assert vertical == [2000, 4000]
        low, high = ax_s.get_ylim()
        assert high - low >= SCORE_SPAN - 1e-9  # not 27.19-27.22 stretched over the axis
        assert UNIT.search(ax_s.get_ylabel()) and UNIT.search(ax_r.get_ylabel())
        note = " ".join(t.get_text() for t in fig.texts)
        assert "the same 20 evaluation episodes" in note and "500000-500003" in note
        assert "PPO on LSDiffCorner-v0" in ax_r.get_title()
    finally:
        close(fig)


def test_learning_curve_spread_is_drawn(tmp_path, monkeypatch):
    figures: list[Any] = []
    close = plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: figures.append(fig))
    info = {**_INFO, "resumed_from": None, "history": []}
    plot_learning_curve(_run_dir(tmp_path, info, [26.0, 26.5, 27.0]))
    fig = figures[-1]
    try:
        ax_r = fig.axes[0]
        labels = [t.get_text() for t in ax_r.get_legend().get_texts()]
        assert "95 % interval of the mean" in labels and "± 1 std of the 20 episodes" in labels
        assert not [line for line in ax_r.get_lines() if line.get_linestyle() == "--"]
        # the t-interval of 20 episodes with std 2: +- 2.093 * 2 * sqrt(20/19) / sqrt(20)
        band = ax_r.collections[0].get_paths()[0].vertices[:, 1]
        half = 2.093 * 2.0 * math.sqrt(20 / 19) / math.sqrt(20)
        assert band.max() == pytest.approx(1.52 + half, abs=1e-2)
    finally:
        close(fig)

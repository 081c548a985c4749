"""Plots of ``lsdiff-bench``: metric bars with intervals and one scenario's telemetry.

:func:`record_telemetry` drives one episode of the single environment (same seed, so the
same episode as the benchmark's vector lane) and records per control step what the plot
shows; :func:`plot_telemetry` overlays the controllers' runs, :func:`plot_metrics` draws
``results.json``'s summary. matplotlib is imported only when plotting
(``pip install 'lsdiff-env[plots]'``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.base import Controller
from lsdiff_env.analysis.plots import save_figure
from lsdiff_env.envs import scene
from lsdiff_env.scenario.driver import D_KAPPA, D_S
from lsdiff_env.vehicle.layout import P_PMAX, P_R2, S_PACT, S_R, S_U, S_V, S_W21, S_W22, S_X, S_Y

#: telemetry channels recorded per control step
CHANNELS = ("s", "speed", "p", "rear_speed_difference", "yaw_rate", "yaw_rate_reference",
            "x", "y")
_METRIC_LABELS = {"score": "score (m/s)", "exit_speed": "exit speed (m/s)",
                  "corner_time": "corner time (s)", "max_abs_beta": "max |sideslip| (rad)",
                  "yaw_rate_rms_error": "yaw-rate RMS error (rad/s)", "mean_p": "mean p / p_max",
                  "clutch_heat": "clutch heat (J)", "return": "return"}


def record_telemetry(env_id: str, controller: Controller, seed: int) -> dict[str, Any]:
    """One episode of ``gym.make(env_id)`` reset with ``seed``, driven by ``controller``.

    Returns the channels of :data:`CHANNELS` as arrays, one entry per control step:
    distance along the road ``s`` (m), ``speed`` (m/s), applied ``p`` / p_max, the
    ``rear_speed_difference`` (W22 - W21) R2 (m/s), ``yaw_rate`` r and its reference
    ``u kappa`` (rad/s, kappa the road's curvature under the car), position ``x``, ``y``
    (m); plus ``outcome`` and the road (``track``: centreline, half width, exit line).
    """
    env = gym.make(env_id)
    try:
        obs, _ = env.reset(seed=int(seed))
        batch = env.unwrapped.batch
        st, prm, d = batch.vehicle.S[0], batch.vehicle.P[0], batch.D[0]
        track = scene.track_drawing(batch, 0)
        rows: list[tuple[float, ...]] = []
        state, start, info = None, True, {}
        done = False
        while not done:
            action, state = controller.predict(obs, state=state,
                                               episode_start=np.array([start]))
            start = False
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            rows.append((d[D_S], math.hypot(st[S_U], st[S_V]), st[S_PACT] / prm[P_PMAX],
                         (st[S_W22] - st[S_W21]) * prm[P_R2], st[S_R], st[S_U] * d[D_KAPPA],
                         st[S_X], st[S_Y]))
    finally:
        env.close()
    data = np.array(rows)
    out: dict[str, Any] = {name: data[:, j] for j, name in enumerate(CHANNELS)}
    out["outcome"] = str(info.get("outcome", ""))
    out["track"] = track
    return out


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise ImportError("lsdiff-bench plots need matplotlib: pip install "
                          "'lsdiff-env[plots]', or pass --no-plots") from exc
    return plt


def plot_metrics(results: Mapping[str, Any], path: str | Path) -> Path:
    """Bars of every metric's mean with its 95 % interval per controller (and the
    success rate) from ``results["summary"]``; written to ``path`` (PNG)."""
    plt = _pyplot()
    summary = results["summary"]
    names = list(summary)
    panels = ["success_rate", *_METRIC_LABELS]
    ncol = 3
    fig, axes = plt.subplots(math.ceil(len(panels) / ncol), ncol,
                             figsize=(4.0 * ncol, 2.8 * math.ceil(len(panels) / ncol)),
                             squeeze=False)
    x = np.arange(len(names))
    colours = [f"C{i % 10}" for i in range(len(names))]
    for ax, metric in zip(axes.flat, panels, strict=False):
        if metric == "success_rate":
            ax.bar(x, [summary[c]["success_rate"] for c in names], color=colours)
            ax.set_title("success rate", fontsize=10)
        else:
            stats = [summary[c][metric] for c in names]
            means = np.array([np.nan if s["mean"] is None else s["mean"] for s in stats])
            err = np.array([[m - s["ci95"][0], s["ci95"][1] - m] if s["ci95"] else [0.0, 0.0]
                            for m, s in zip(means, stats, strict=True)]).T
            ax.bar(x, means, yerr=err, capsize=3, color=colours)
            ax.set_title(_METRIC_LABELS[metric], fontsize=10)
        ax.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    fig.suptitle("lsdiff-bench: mean and 95 % confidence interval over the suite")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_telemetry(traces: Mapping[str, Mapping[str, Any]], path: str | Path,
                   title: str = "") -> Path:
    """Overlay :func:`record_telemetry` runs of one scenario, one colour per controller:
    speed, p, rear speed difference and yaw rate (dashed: its reference u kappa) against
    the distance along the road, and the paths on the road; written to ``path`` (PNG)."""
    plt = _pyplot()
    fig = plt.figure(figsize=(13, 7.5))
    grid = fig.add_gridspec(4, 2, width_ratios=(1.4, 1.0))
    axes = [fig.add_subplot(grid[k, 0]) for k in range(4)]
    for ax in axes[1:]:
        ax.sharex(axes[0])
    road = fig.add_subplot(grid[:, 1])
    for k, (name, tr) in enumerate(traces.items()):
        colour = f"C{k % 10}"
        label = f"{name} ({tr['outcome']})"
        axes[0].plot(tr["s"], tr["speed"], color=colour, label=label)
        axes[1].plot(tr["s"], tr["p"], color=colour)
        axes[2].plot(tr["s"], tr["rear_speed_difference"], color=colour)
        axes[3].plot(tr["s"], tr["yaw_rate"], color=colour)
        axes[3].plot(tr["s"], tr["yaw_rate_reference"], color=colour, ls="--", lw=0.8)
        road.plot(tr["x"], tr["y"], color=colour, lw=1.2)
    for ax, label in zip(axes, ("speed (m/s)", "p / p_max", "W22 - W21 (m/s)",
                                "r, u kappa -- (rad/s)"), strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("distance along the road (m)")
    axes[0].legend(fontsize=8)
    _draw_road(road, next(iter(traces.values()))["track"])
    road.set_aspect("equal")
    road.set_xlabel("x (m)")
    road.set_ylabel("y (m)")
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def _draw_road(ax: Any, track: Any) -> None:
    centre = np.asarray(track.centre_xy)
    tangent = np.gradient(centre, axis=0)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    for side in (-1.0, 1.0):
        edge = centre + side * track.half_width * normal
        ax.plot(edge[:, 0], edge[:, 1], color="0.4", lw=0.8)
    ax.plot(centre[:, 0], centre[:, 1], color="0.7", lw=0.6, ls=":")
    (x0, y0), (x1, y1) = track.exit_line
    ax.plot([x0, x1], [y0, y1], color="k", lw=1.5)

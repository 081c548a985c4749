"""Plots of ``lsdiff-bench``: metric means with intervals and one scenario's telemetry.

:func:`record_telemetry` drives one episode of the single environment (same seed, so the
same episode as the benchmark's vector lane) and records per control step what the plot
shows; :func:`plot_telemetry` draws a reference controller's run and every other
controller's difference from it at the same distance along the road, :func:`plot_metrics`
draws ``results.json``'s summary as dots with their 95 % intervals. matplotlib is imported
only when plotting (``pip install -e ".[plots]"`` in a checkout).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.base import Controller
from agents.bench.stats import DIRECTION, METRICS, UNITS
from lsdiff_env.analysis.plots import save_figure
from lsdiff_env.envs import scene
from lsdiff_env.scenario.driver import DRIVER
from lsdiff_env.vehicle.layout import PARAM, STATE

#: telemetry channels recorded per control step
CHANNELS = ("s", "speed", "p", "rear_speed_difference", "yaw_rate", "yaw_rate_reference",
            "x", "y")
#: the controller the others are compared with, when it is among them
DEFAULT_REFERENCE = "state_machine"
REFERENCE_COLOUR = "k"
#: metrics panels: axis label with unit, and the factor from results.json's SI value
METRIC_AXES: dict[str, tuple[str, float]] = {
    "success_rate": ("success rate (%)", 100.0),
    "score": ("score (m/s)", 1.0), "exit_speed": ("exit speed (m/s)", 1.0),
    "corner_time": ("corner time (s)", 1.0), "max_abs_beta": ("max |sideslip| (rad)", 1.0),
    "yaw_rate_rms_error": ("yaw-rate RMS error (rad/s)", 1.0),
    "mean_p": ("mean clutch force p / p_max (-)", 1.0),
    "clutch_heat": ("clutch heat (J)", 1.0), "return": ("episode return (-)", 1.0)}
#: telemetry rows: channel -> (axis label, unit); ``lateral_offset`` is computed from x, y
TELEMETRY_AXES: dict[str, tuple[str, str]] = {
    "speed": ("speed", "m/s"),
    "p": ("clutch force p / p_max", "-"),
    "rear_speed_difference": ("rear wheel speeds, right - left", "m/s"),
    "yaw_rate": ("yaw rate", "rad/s"),
    "lateral_offset": ("lateral offset, + left", "m"),
}


def record_telemetry(env_id: str, controller: Controller, seed: int) -> dict[str, Any]:
    """One episode of ``gym.make(env_id)`` reset with ``seed``, driven by ``controller``.

    Returns the channels of :data:`CHANNELS` as arrays, one entry per control step:
    distance along the road ``s`` (m), ``speed`` (m/s), applied ``p`` / p_max, the
    ``rear_speed_difference`` (W22 - W21) R2 (m/s), ``yaw_rate`` r and its reference
    ``u kappa`` (rad/s, kappa the road's curvature under the car), position ``x``, ``y``
    (m); plus ``outcome``, the road (``track``: centreline, half width, exit line),
    ``env_id`` and ``seed``.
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
            rows.append((d[DRIVER.s], math.hypot(st[STATE.u], st[STATE.v]),
                         st[STATE.p_act] / prm[PARAM.pmax],
                         (st[STATE.w22] - st[STATE.w21]) * prm[PARAM.r2], st[STATE.r],
                         st[STATE.u] * d[DRIVER.kappa], st[STATE.x], st[STATE.y]))
    finally:
        env.close()
    data = np.array(rows)
    out: dict[str, Any] = {name: data[:, j] for j, name in enumerate(CHANNELS)}
    out["outcome"] = str(info.get("outcome", ""))
    out["track"] = track
    out["env_id"], out["seed"] = env_id, int(seed)
    return out


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise ImportError('lsdiff-bench plots need matplotlib: pip install -e ".[plots]" '
                          'in the lsdiff-env checkout, or pass --no-plots') from exc
    return plt


def default_reference(names: Sequence[str], reference: str | None = None) -> str:
    """The controller the others are compared with: ``reference`` if given (it must be
    among ``names``), else ``state_machine`` if present, else the first of ``names``."""
    names = list(names)
    if not names:
        raise ValueError("no controllers to plot")
    if reference is not None:
        if reference not in names:
            raise ValueError(f"reference {reference!r} is not among the controllers "
                             f"({', '.join(names)})")
        return reference
    return DEFAULT_REFERENCE if DEFAULT_REFERENCE in names else names[0]


def colours(names: Sequence[str], reference: str) -> dict[str, str]:
    """One colour per controller, the same in every figure: black for the reference, the
    matplotlib cycle in order for the others."""
    out, k = {}, 0
    for name in names:
        if name == reference:
            out[name] = REFERENCE_COLOUR
        else:
            out[name] = f"C{k % 10}"
            k += 1
    return out


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a success share (stays inside [0, 1], unlike the t-interval,
    where the share is near 1)."""
    from scipy.stats import norm

    z = float(norm.ppf(0.5 + confidence / 2.0))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def _episode_counts(results: Mapping[str, Any], names: Sequence[str]) -> dict[str, int]:
    counts = dict.fromkeys(names, 0)
    for e in results.get("episodes", ()):
        if e.get("controller") in counts:
            counts[e["controller"]] += 1
    return counts


def metrics_figure(results: Mapping[str, Any], reference: str | None = None) -> Any:
    """The figure of :func:`plot_metrics` (a matplotlib Figure, not saved)."""
    plt = _pyplot()
    summary = results["summary"]
    names = list(summary)
    ref = default_reference(names, reference if reference is not None
                            else results.get("paired", {}).get("reference"))
    colour = colours(names, ref)
    counts = _episode_counts(results, names)
    first = summary[names[0]]
    panels = ["success_rate", *(m for m in METRICS if m in first)]
    ncol = 3
    nrow = math.ceil(len(panels) / ncol)
    fig, axes = plt.subplots(nrow, ncol, sharey=True, layout="constrained",
                             figsize=(4.6 * ncol, 0.9 + nrow * (0.9 + 0.3 * len(names))),
                             squeeze=False)
    y = np.arange(len(names))
    for ax, metric in zip(axes.flat, panels, strict=False):
        label, scale = METRIC_AXES.get(metric) or (
            f"{metric} ({'-' if UNITS.get(metric, '1') == '1' else UNITS[metric]})", 1.0)
        means, lows, highs = [], [], []
        for name in names:
            if metric == "success_rate":
                rate, n = summary[name]["success_rate"], counts[name]
                low, high = (wilson_interval(round(rate * n), n) if n else (np.nan, np.nan))
                mean = rate
            else:
                stats = summary[name].get(metric) or {"mean": None}
                mean = np.nan if stats["mean"] is None else stats["mean"]
                low, high = stats["ci95"] if stats.get("ci95") else (np.nan, np.nan)
            means.append(mean * scale)
            lows.append(low * scale)
            highs.append(high * scale)
        m, lo, hi = np.array(means), np.array(lows), np.array(highs)
        for j, name in enumerate(names):
            if np.isfinite(lo[j]):
                ax.plot([lo[j], hi[j]], [y[j], y[j]], color=colour[name], lw=2.2,
                        solid_capstyle="butt")
                ax.plot([lo[j], hi[j]], [y[j], y[j]], ls="none", marker="|", ms=9,
                        color=colour[name])
            ax.plot(m[j], y[j], "o", ms=6, color=colour[name], zorder=3)
        if np.isfinite(m[names.index(ref)]):
            ax.axvline(m[names.index(ref)], color=REFERENCE_COLOUR, lw=0.8, ls="--",
                       zorder=1)
        paired = results.get("paired", {}).get("suite", {})
        marked = [_differs(paired.get(name, {}).get(metric)) for name in names]
        for j in np.flatnonzero(np.isfinite(m)):
            ax.annotate(_fmt(m[j]) + (" *" if marked[j] else ""), (m[j], y[j]),
                        xytext=(0, 4), textcoords="offset points", ha="center", va="bottom",
                        fontsize=7.5, color="0.2", zorder=4,
                        bbox={"boxstyle": "square,pad=0.05", "fc": "white", "ec": "none",
                              "alpha": 0.85})
        ax.margins(x=0.06, y=0.12)
        if metric == "success_rate":  # no room past 100 % (the margin would tick 102 %)
            left, right = ax.get_xlim()
            ax.set_xlim(left, min(right, 100.0 + 0.02 * (right - left)))
        direction = DIRECTION.get(metric, 0)
        better = {1: "higher is better", -1: "lower is better"}.get(direction, "")
        ax.set_title(label.split(" (")[0] + (f" ({better})" if better else ""), fontsize=10)
        ax.set_xlabel(label, fontsize=9)
        ax.grid(axis="x", alpha=0.3)
        ax.tick_params(axis="x", labelsize=8)
    axes[0, 0].set_yticks(y, names)
    axes[0, 0].invert_yaxis()  # first controller on top
    for ax in axes[:, 0]:
        ax.tick_params(axis="y", labelsize=9)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    n_ids = len(results.get("config", {}).get("env_ids", ())) or len(results.get("by_env", {}))
    per = results.get("config", {}).get("episodes")
    over = (f"{per} episodes on each of {n_ids} scenario ids" if per and n_ids
            else "the suite's episodes")
    fig.suptitle(f"lsdiff-bench: mean (dot) and 95 % interval (line) over {over}; dashed "
                 f"line: {ref}'s mean\nintervals: Student t over episodes, success rate: "
                 f"Wilson score; *: the paired difference from {ref} (same episodes) has a "
                 f"95 % interval that excludes 0", fontsize=11)
    return fig


def _differs(paired: Mapping[str, Any] | None) -> bool:
    """Whether a paired difference's 95 % interval excludes zero."""
    ci = (paired or {}).get("ci95")
    return bool(ci) and None not in ci and (ci[0] > 0 or ci[1] < 0)


def _fmt(value: float) -> str:
    if not np.isfinite(value):
        return ""
    if value == 0:
        return "0"
    digits = max(0, 2 - int(math.floor(math.log10(abs(value)))))
    return f"{value:.{min(digits, 4)}f}"


def plot_metrics(results: Mapping[str, Any], path: str | Path,
                 reference: str | None = None) -> Path:
    """Every metric's mean with its 95 % interval per controller, one panel per metric
    (dot and whisker, on a range that fits the intervals, not from zero), from
    ``results["summary"]``; the success rate's interval is Wilson's, from the episode
    count of ``results["episodes"]``. The ``reference`` (default: ``results["paired"]``'s,
    else ``state_machine``, else the first) is black with a dashed line at its mean.
    Written to ``path`` (PNG)."""
    return save_figure(metrics_figure(results, reference), path)


# ----------------------------------------------------------------------------------------
# telemetry
def lateral_offset(x: np.ndarray, y: np.ndarray, centre_xy: np.ndarray) -> np.ndarray:
    """Signed distance (m) of the points ``x``, ``y`` from the polyline ``centre_xy``:
    positive to the left of the direction of travel."""
    centre = np.asarray(centre_xy, dtype=float)
    seg = np.diff(centre, axis=0)
    length2 = np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-12)
    pts = np.column_stack([np.asarray(x, float), np.asarray(y, float)])
    out = np.empty(len(pts))
    for start in range(0, len(pts), 256):  # (points x segments) in blocks
        p = pts[start:start + 256, None, :]
        t = np.clip(np.einsum("pij,ij->pi", p - centre[None, :-1], seg) / length2, 0.0, 1.0)
        foot = centre[None, :-1] + t[..., None] * seg[None]
        dist2 = np.einsum("pij,pij->pi", p - foot, p - foot)
        k = np.argmin(dist2, axis=1)
        rel = p[:, 0] - foot[np.arange(len(k)), k]
        cross = seg[k, 0] * rel[:, 1] - seg[k, 1] * rel[:, 0]
        out[start:start + 256] = np.sign(cross) * np.sqrt(dist2[np.arange(len(k)), k])
    return out


def _channel(trace: Mapping[str, Any], name: str) -> np.ndarray:
    if name == "lateral_offset":
        if "lateral_offset" not in trace:
            return lateral_offset(trace["x"], trace["y"], trace["track"].centre_xy)
    return np.asarray(trace[name], dtype=float)


def telemetry_differences(traces: Mapping[str, Mapping[str, Any]],
                          reference: str | None = None,
                          channels: Sequence[str] = tuple(TELEMETRY_AXES)
                          ) -> dict[str, dict[str, np.ndarray]]:
    """Each controller's channels minus the reference's at the same distance along the
    road: ``out[name]["s"]`` is the reference's ``s``, ``out[name][channel]`` the
    controller's channel interpolated there, minus the reference's (NaN past the end of
    the shorter episode). The reference's own differences are zero."""
    ref = default_reference(list(traces), reference)
    s_ref = np.asarray(traces[ref]["s"], dtype=float)
    base = {c: _channel(traces[ref], c) for c in channels}
    out: dict[str, dict[str, np.ndarray]] = {}
    for name, tr in traces.items():
        s = np.asarray(tr["s"], dtype=float)
        keep = np.concatenate([[True], np.diff(s) > 0])  # np.interp: increasing abscissae
        inside = (s_ref >= s[keep][0]) & (s_ref <= s[keep][-1])
        diff: dict[str, np.ndarray] = {"s": s_ref}
        for c in channels:
            if name == ref:
                diff[c] = np.zeros_like(s_ref)
                continue
            value = np.interp(s_ref, s[keep], _channel(tr, c)[keep])
            diff[c] = np.where(inside, value - base[c], np.nan)
        out[name] = diff
    return out


_ROAD_YAW_RATE = {"color": "0.55", "lw": 1.0, "ls": "--"}


def telemetry_figure(traces: Mapping[str, Mapping[str, Any]], title: str = "",
                     reference: str | None = None) -> Any:
    """The figure of :func:`plot_telemetry` (a matplotlib Figure, not saved)."""
    plt = _pyplot()
    names = list(traces)
    ref = default_reference(names, reference)
    colour = colours(names, ref)
    diffs = telemetry_differences(traces, ref)
    rows = list(TELEMETRY_AXES)
    fig = plt.figure(figsize=(15.5, 2.05 * len(rows) + 1.6), layout="constrained")
    grid = fig.add_gridspec(len(rows), 3, width_ratios=(1.0, 1.25, 0.85))
    absolute = [fig.add_subplot(grid[k, 0]) for k in range(len(rows))]
    delta = [fig.add_subplot(grid[k, 1]) for k in range(len(rows))]
    for ax in absolute[1:] + delta:
        ax.sharex(absolute[0])
    road_rows = _road_rows(traces[ref]["track"], len(rows))
    road = fig.add_subplot(grid[:road_rows, 2])
    key = fig.add_subplot(grid[road_rows:, 2])  # the legend, below the road: covers no data
    key.axis("off")
    tr_ref = traces[ref]
    s_ref = np.asarray(tr_ref["s"], dtype=float)
    for k, channel in enumerate(rows):
        label, unit = TELEMETRY_AXES[channel]
        ax = absolute[k]
        ax.plot(s_ref, _channel(tr_ref, channel), color=REFERENCE_COLOUR, lw=1.3,
                label=f"{ref}")
        if channel == "yaw_rate":
            ax.plot(s_ref, np.asarray(tr_ref["yaw_rate_reference"], float),
                    **_ROAD_YAW_RATE)
        ax.set_ylabel(f"{label} ({unit})", fontsize=9)
        ax = delta[k]
        ax.axhline(0.0, color=REFERENCE_COLOUR, lw=1.0)
        for name in names:
            if name != ref:
                ax.plot(diffs[name]["s"], diffs[name][channel], color=colour[name], lw=1.1)
        ax.set_ylabel(f"Δ {label} ({unit})", fontsize=9)
        for a in (absolute[k], delta[k]):
            a.grid(alpha=0.3)
            a.tick_params(labelsize=8)
            if k < len(rows) - 1:
                a.tick_params(labelbottom=False)
    absolute[0].set_title(f"{ref} (the reference)", fontsize=10)
    delta[0].set_title(f"each controller minus {ref}, at the same distance along the road",
                       fontsize=10)
    for ax in (absolute[-1], delta[-1]):
        ax.set_xlabel("distance along the road s (m)", fontsize=9)
    _draw_road(road, tr_ref["track"])
    for name in names:
        if name != ref:
            road.plot(traces[name]["x"], traces[name]["y"], color=colour[name], lw=0.8,
                      alpha=0.8)
    road.plot(tr_ref["x"], tr_ref["y"], color=REFERENCE_COLOUR, lw=1.2)
    _mark_distances(road, tr_ref, float(tr_ref["track"].half_width))
    road.margins(x=0.06, y=0.06 * max(1.0, 4.0 / road_rows))  # room for the s labels
    road.set_aspect("equal", adjustable="box")
    road.set_xlabel("x (m)", fontsize=9)
    road.set_ylabel("y (m)", fontsize=9)
    road.tick_params(labelsize=8)
    road.set_title(f"the road and the paths; dots: s along {ref}'s", fontsize=10)
    handles = [plt.Line2D([], [], color=colour[n], lw=2.0 if n == ref else 1.5) for n in names]
    labels = [f"{n} ({traces[n].get('outcome', '') or '?'})" + (": reference" if n == ref
                                                                 else "") for n in names]
    handles.append(plt.Line2D([], [], **_ROAD_YAW_RATE))
    labels.append(f"u κ ({ref}'s speed times the road's curvature)")
    key.legend(handles, labels, loc="upper left", fontsize=9, frameon=False,
               title="controller (episode outcome)", title_fontsize=9, alignment="left")
    if not title and tr_ref.get("env_id") is not None:
        title = f"{tr_ref['env_id']}, seed {tr_ref.get('seed')}"
    fig.suptitle(f"{title}: telemetry of one episode per controller" if title
                 else "telemetry of one episode per controller", fontsize=12)
    return fig


def plot_telemetry(traces: Mapping[str, Mapping[str, Any]], path: str | Path,
                   title: str = "", reference: str | None = None) -> Path:
    """:func:`record_telemetry` runs of one scenario: the ``reference`` controller's speed,
    clutch force, rear wheel speed difference, yaw rate (with the road's u kappa) and
    lateral offset against the distance along the road (left), every other controller's
    difference from it at the same distance (middle; the reference is the zero line), and
    the road with the paths (right). ``reference``: default ``state_machine`` if present,
    else the first controller. ``title`` names the scenario (id and seed; default: from the
    traces). Written to ``path`` (PNG)."""
    return save_figure(telemetry_figure(traces, title, reference), path)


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
    ax.annotate("exit line", (x1, y1), xytext=(4, 0), textcoords="offset points",
                fontsize=7.5, va="center")


def _road_rows(track: Any, n_rows: int, column_in: float = 4.2,
               row_in: float = 2.05) -> int:
    """Rows of the figure's right column the road takes at equal scales (the legend takes
    the rest): about the road's height at the column's width, 1 to ``n_rows - 2``."""
    centre = np.asarray(track.centre_xy, dtype=float)
    span = centre.max(axis=0) - centre.min(axis=0) + 2.0 * float(track.half_width)
    height = column_in * span[1] / max(span[0], 1e-9)
    return int(np.clip(math.ceil(height / row_in), 1, max(1, n_rows - 2)))


def _mark_distances(ax: Any, trace: Mapping[str, Any], half_width: float) -> None:
    """Dots on the reference's path every round distance s, labelled beside the road (on
    the left of the direction of travel), so that the s axes of the other panels can be
    found on the road."""
    s = np.asarray(trace["s"], dtype=float)
    x, y = np.asarray(trace["x"], float), np.asarray(trace["y"], float)
    if len(s) < 2 or s[-1] <= s[0]:
        return
    step = next(v for v in (10, 20, 25, 50, 100, 200, 250, 500, 1000, 1e9)
                if (s[-1] - s[0]) / v <= 8)
    keep = np.concatenate([[True], np.diff(s) > 0])
    sk, xk, yk = s[keep], x[keep], y[keep]
    # none next to the exit line, where its own label is
    for mark in np.arange(math.ceil(s[0] / step) * step, s[-1] - 0.4 * step, step):
        px, py = np.interp(mark, sk, xk), np.interp(mark, sk, yk)
        dx = np.interp(mark + 1.0, sk, xk) - np.interp(mark - 1.0, sk, xk)
        dy = np.interp(mark + 1.0, sk, yk) - np.interp(mark - 1.0, sk, yk)
        norm = math.hypot(dx, dy) or 1.0
        nx, ny = -dy / norm, dx / norm  # left of the direction of travel
        ax.plot(px, py, "o", ms=3.5, color=REFERENCE_COLOUR, zorder=4)
        ax.annotate(f"{mark:g} m", (px + half_width * nx, py + half_width * ny),
                    xytext=(4 * nx, 4 * ny), textcoords="offset points", fontsize=7.5,
                    color="0.2", ha="left" if nx > 0.3 else "right" if nx < -0.3 else "center",
                    va="bottom" if ny > 0.3 else "top" if ny < -0.3 else "center")

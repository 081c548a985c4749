"""Matplotlib figures of the handling analysis (thesis Figs. 1.6-1.18, 2.1-2.5, 3.1-3.3).

Angles are drawn in degrees and lateral accelerations in g (the thesis' axes: ay/g up,
alpha1 - alpha2 across).  Every function returns the :class:`matplotlib.figure.Figure`;
``save_figure`` writes a PNG.  matplotlib is imported here only (``pip install -e
".[plots]"`` in a checkout), never by the solver.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..vehicle.params import G_ACC
from .handling import HandlingCurve, HandlingSurface, UVSurfaces

if TYPE_CHECKING:
    from matplotlib.figure import Figure

log = logging.getLogger(__name__)

_UNITS = {"speed": ("u", 1.0, "m/s"), "steer": ("delta", 180.0 / np.pi, "deg"),
          "radius": ("R", 1.0, "m")}


def _pyplot():
    try:
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - matplotlib is in the plots extra
        raise ImportError('plots need matplotlib: pip install -e ".[plots]" in the '
                          'lsdiff-env checkout (or pip install matplotlib)') from exc
    return plt


def curve_label(curve: HandlingCurve) -> str:
    """Legend text of a curve, e.g. ``u = 20 m/s``."""
    sym, scale, unit = _UNITS[curve.manoeuvre]
    return f"{sym} = {curve.value * scale:g} {unit}"


def plot_handling_diagram(curves: Sequence[HandlingCurve], title: str | None = None,
                          reference: Sequence[HandlingCurve] | None = None) -> Figure:
    """Handling diagram ay/g against H = alpha1 - alpha2 (deg) [Figs. 1.6, 1.9, 1.11].

    Also draws chi (Fig. 1.7) and Mz2 (Fig. 1.8) against ay/g.  ``reference`` curves (e.g.
    linear tyres, Figs. 1.13-1.15) are drawn dashed in the same colours.
    """
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.5), constrained_layout=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, c in enumerate(curves):
        col = colours[k % len(colours)]
        g = c.ay / G_ACC
        axes[0].plot(np.degrees(c.H), g, color=col, label=curve_label(c))
        axes[1].plot(g, c.chi, color=col)
        axes[2].plot(g, c.Mz2, color=col)
        if reference is not None and k < len(reference):
            ref = reference[k]
            axes[0].plot(np.degrees(ref.H), ref.ay / G_ACC, "--", color=col, lw=1)
            axes[1].plot(ref.ay / G_ACC, ref.chi, "--", color=col, lw=1)
            axes[2].plot(ref.ay / G_ACC, ref.Mz2, "--", color=col, lw=1)
    axes[0].set_xlabel("alpha1 - alpha2 = delta - l/R (deg)")
    axes[0].set_ylabel("ay / g")
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("ay / g")
    axes[1].set_ylabel("chi = W2 R2 / u - 1")
    axes[2].set_xlabel("ay / g")
    axes[2].set_ylabel("Mz2 (N m)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    if curves:
        c0 = curves[0]
        fig.suptitle(title or f"Handling diagram, constant {c0.manoeuvre} "
                              f"({c0.differential} differential, {c0.tyres} tyres, "
                              f"{c0.slips} slips)")
    return fig


def plot_handling_surface(surface: HandlingSurface, arrows: int = 12,
                          title: str | None = None) -> Figure:
    """The handling surface H(ay, s) in 3-D and as a contour map with w arrows
    [Figs. 2.1, 2.2].

    The arrows show w = (dH/day, dH/ds) scaled to the plot's axes (ay in g), on about
    ``arrows`` x ``arrows`` grid points; grey crosses mark points without a steady state.
    """
    plt = _pyplot()
    fig = plt.figure(figsize=(13, 5.5), constrained_layout=True)
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    a, s = np.meshgrid(surface.ay / G_ACC, surface.s, indexing="ij")
    h = np.degrees(surface.H)
    ax3.plot_surface(a, s, np.ma.masked_invalid(h), cmap="viridis", linewidth=0,
                     antialiased=True, alpha=0.9)
    ax3.set_xlabel("ay / g")
    ax3.set_ylabel("s = l/R")
    ax3.set_zlabel("H (deg)")
    finite = np.isfinite(h)
    if finite.any():
        levels = np.linspace(np.nanmin(h), np.nanmax(h), 15)
        cf = ax2.contourf(a, s, np.ma.masked_invalid(h), levels=levels, cmap="viridis")
        cs = ax2.contour(a, s, np.ma.masked_invalid(h), levels=levels, colors="k",
                         linewidths=0.5)
        ax2.clabel(cs, cs.levels[::3], fontsize=7, fmt="%.1f")
        fig.colorbar(cf, ax=ax2, label="H = delta - l/R (deg)")
    step_a = max(1, surface.ay.size // arrows)
    step_s = max(1, surface.s.size // arrows)
    sub = (slice(None, None, step_a), slice(None, None, step_s))
    # w drawn in axes-normalised coordinates, where it is perpendicular to the contours
    span_a = float(np.ptp(surface.ay / G_ACC)) or 1.0
    span_s = float(np.ptp(surface.s)) or 1.0
    ga = surface.w[..., 0] * G_ACC * span_a  # dH / d(ay/g / span)
    gs = surface.w[..., 1] * span_s
    norm = np.hypot(ga, gs)
    norm[norm == 0] = np.nan
    ax2.quiver(a[sub], s[sub], (ga / norm * span_a)[sub], (gs / norm * span_s)[sub],
               angles="xy", scale_units="xy", scale=arrows * 1.6, color="w", width=0.003)
    bad = ~surface.valid
    if bad.any():
        ax2.plot(a[bad], s[bad], "x", color="0.5", ms=3, label="no steady state")
        ax2.legend(loc="upper left", fontsize=8)
    ax2.set_xlabel("ay / g")
    ax2.set_ylabel("s = l/R")
    ax2.set_title("contours of H and directions of w = grad H")
    fig.suptitle(title or f"Handling surface H(ay, s) ({surface.differential} differential, "
                          f"{surface.tyres} tyres, {surface.slips} slips)")
    return fig


def plot_uv_surfaces(uv: UVSurfaces, title: str | None = None) -> Figure:
    """Contour maps of A(u, delta) and Y(u, delta) and their overlay [Figs. 3.2, 3.6].

    Where the contour lines of A and Y coincide, e and f are parallel and Km does not
    depend on the manoeuvre [3.21] (the open differential everywhere).
    """
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), constrained_layout=True)
    uu, dd = np.meshgrid(uv.u, np.degrees(uv.delta), indexing="ij")
    a_deg = np.ma.masked_invalid(np.degrees(uv.A))
    y_g = np.ma.masked_invalid(uv.Y / G_ACC)
    for ax, z, lab, cmap in ((axes[0], a_deg, "A = delta - l/R (deg)", "viridis"),
                             (axes[1], y_g, "Y = ay / g", "magma")):
        if np.ma.count(z):
            cf = ax.contourf(uu, dd, z, levels=15, cmap=cmap)
            ax.contour(uu, dd, z, levels=15, colors="k", linewidths=0.4)
            fig.colorbar(cf, ax=ax, label=lab)
        ax.set_title(lab)
    if np.ma.count(a_deg) and np.ma.count(y_g):
        axes[2].contour(uu, dd, a_deg, levels=12, colors="C0", linewidths=0.8)
        axes[2].contour(uu, dd, y_g, levels=12, colors="C3", linewidths=0.8)
        axes[2].set_title("contours of A (blue) and Y (red)")
    for ax in axes:
        ax.set_xlabel("u (m/s)")
        ax.set_ylabel("delta (deg)")
    fig.suptitle(title or f"Handling surfaces A(u, delta), Y(u, delta) ({uv.differential} "
                          f"differential, {uv.tyres} tyres)")
    return fig


def save_figure(fig: Figure, path: str | Path, dpi: int = 120) -> Path:
    """Write ``fig`` to ``path`` (PNG; parent folders are created) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    _pyplot().close(fig)
    log.info("wrote %s", path)
    return path

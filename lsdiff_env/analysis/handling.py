"""Handling diagrams, handling surfaces and understeer gradients [thesis chapters 1-3].

* :func:`handling_curve`: H = alpha1 - alpha2 = delta - l/R along ay for the classical
  manoeuvres at constant speed, steer or radius [1.52, 1.55-1.64, Figs. 1.6-1.18].
* :func:`handling_surface`: H(ay, s) over the (ay, s = l/R) plane and its gradient
  w = (dH/day, dH/ds) [2.8-2.15]; :func:`understeer_gradient` gives Km = w . t [2.14].
* :func:`w_from_manoeuvres`: w measured from a constant-radius and a constant-speed test at
  the same point [2.20, 2.21]; :func:`local_slope` estimates their slopes from data.
* :func:`handling_surfaces_uv`: A(u, delta) = delta - l r/u and Y(u, delta) = u r, their
  gradients e, f and Km = (e . t) / (f . t) [3.1-3.12].

Every function solves the steady state with :class:`SteadyStateSolver` (continuation: each
point starts from its neighbour's solution) and marks points without a steady state with
NaN, ``valid = False`` and a reason code (:data:`REASONS`).  Angles in rad, SI units.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np

from ..validation import check_number
from ..vehicle.params import VehicleParams
from .steady_state import (
    MODE_AY_DELTA,
    MODE_AY_S,
    MODE_U_DELTA,
    REASON_OK,
    REASONS,
    DifferentialKind,
    PointSolution,
    SlipModel,
    SteadyStateSolver,
    TyreKind,
    outputs,
)

log = logging.getLogger(__name__)

Manoeuvre = Literal["speed", "steer", "radius"]
MANOEUVRES: tuple[str, ...] = ("speed", "steer", "radius")
_CURVE_FIELDS = ("H", "delta", "u", "chi", "Mz2", "s", "beta", "alpha1", "alpha2", "Fx2",
                 "dFz1", "dFz2")


def progress_bar(iterable: Iterable[Any], total: int, enabled: bool, desc: str,
                 unit: str = "col") -> Iterable[Any]:
    """Wrap ``iterable`` in a tqdm bar when ``enabled`` and tqdm is installed."""
    if not enabled:
        return iterable
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm ships with the test and rl extras
        log.info("tqdm is not installed: no progress bar (pip install tqdm)")
        return iterable
    return tqdm(iterable, total=total, desc=desc, unit=unit, leave=False)


def _as_1d(name: str, values: float | Sequence[float] | np.ndarray) -> np.ndarray:
    try:
        arr = np.atleast_1d(np.asarray(values, dtype=float))
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {values!r} is invalid: expected a number or a 1-D "
                         "sequence of numbers") from None
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} = {arr!r} holds non-finite values")
    return arr


def _reason_text(codes: np.ndarray) -> list[str]:
    return [REASONS[int(c)] for c in np.ravel(codes)]


# --- handling curves ---------------------------------------------------------------------
@dataclass
class HandlingCurve:
    """A handling diagram along ay for one manoeuvre [Figs. 1.6-1.18].

    Arrays (one entry per requested ay, in the order given; NaN where ``valid`` is False):
    ``ay`` (m/s^2), ``H = delta - l/R`` (= alpha1 - alpha2, rad), ``delta`` (rad), ``u``
    (m/s), ``chi`` (rear slip ratio W2 R2/u - 1), ``Mz2`` (N m, [1.19]), ``s = l/R``,
    ``beta = v/u``, ``alpha1, alpha2`` (rad, [1.24]), ``Fx2`` (N), ``dFz1, dFz2`` (N).
    ``reason`` holds the codes of :data:`REASONS` (0 = solved).
    """

    manoeuvre: str
    value: float
    differential: str
    tyres: str
    slips: str
    ay: np.ndarray
    H: np.ndarray
    delta: np.ndarray
    u: np.ndarray
    chi: np.ndarray
    Mz2: np.ndarray
    s: np.ndarray
    beta: np.ndarray
    alpha1: np.ndarray
    alpha2: np.ndarray
    Fx2: np.ndarray
    dFz1: np.ndarray
    dFz2: np.ndarray
    valid: np.ndarray
    reason: np.ndarray

    @property
    def reasons(self) -> list[str]:
        """The reason of each point as text."""
        return _reason_text(self.reason)

    def solved(self) -> HandlingCurve:
        """The same curve restricted to its solved points."""
        keep = self.valid
        arrays = {k: v[keep] for k, v in asdict(self).items() if isinstance(v, np.ndarray)}
        meta = {k: v for k, v in asdict(self).items() if not isinstance(v, np.ndarray)}
        return HandlingCurve(**meta, **arrays)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN becomes None)."""
        out: dict[str, Any] = {}
        for k, v in asdict(self).items():
            if isinstance(v, np.ndarray):
                out[k] = [None if isinstance(x, float) and math.isnan(x) else x
                          for x in v.tolist()]
            else:
                out[k] = v
        out["reasons"] = self.reasons
        return out


def _manoeuvre_pairs(params: VehicleParams, manoeuvre: str, value: float,
                     ay: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    l = params.chassis.l  # noqa: E741 - thesis symbol
    if manoeuvre == "speed":
        if not value > 0:
            raise ValueError(f"speed value = {value!r}: expected a forward speed > 0 m/s")
        return MODE_AY_S, ay, l * ay / value**2
    if manoeuvre == "radius":
        if not value > 0:
            raise ValueError(f"radius value = {value!r}: expected a turning radius > 0 m")
        return MODE_AY_S, ay, np.full_like(ay, l / value)
    if manoeuvre == "steer":
        if not 0 < value < 0.7:
            raise ValueError(f"steer value = {value!r}: expected a road-wheel angle in "
                             "(0, 0.7) rad (left turn)")
        return MODE_AY_DELTA, ay, np.full_like(ay, value)
    raise ValueError(f"manoeuvre = {manoeuvre!r}: expected one of {', '.join(MANOEUVRES)}")


def _solve_path(solver: SteadyStateSolver, mode: int, p1: np.ndarray, p2: np.ndarray,
                x_start: np.ndarray | None = None) -> tuple[list[Any], np.ndarray | None]:
    """Solve the points (p1[k], p2[k]) in order, each warm-started from the last solution.

    Returns the point solutions and the first valid solution (to seed a neighbour path).
    """
    sols = []
    x_prev = x_start
    first_ok = None
    for a, b in zip(p1, p2, strict=True):
        sol = solver.solve(mode, float(a), float(b), x_prev)
        if sol.ok:
            x_prev = sol.x
            if first_ok is None:
                first_ok = sol.x
        sols.append(sol)
    return sols, first_ok


def _solve_grid(solver: SteadyStateSolver, mode: int, a: np.ndarray, b: np.ndarray,
                along_a: bool, progress: bool, label: str
                ) -> Iterator[tuple[int, int, PointSolution]]:
    """Solve every point (a[i], b[j]) of a grid, path by path: each path runs along ``a``
    (for each b[j], ``along_a``) or along ``b`` (for each a[i]) in ascending order, warm
    started point to point (:func:`_solve_path`) and its first point from the first solved
    point of the path before.  Yields ``(i, j, solution)`` for every point, a progress bar
    (``label``) over the paths where ``progress``."""
    ia, jb = np.argsort(a, kind="stable"), np.argsort(b, kind="stable")
    paths, along = (jb, ia) if along_a else (ia, jb)
    seed = None
    for k in progress_bar(paths, paths.size, progress, label):
        if along_a:
            sols, first = _solve_path(solver, mode, a[ia], np.full(a.size, b[k]), seed)
        else:
            sols, first = _solve_path(solver, mode, np.full(b.size, a[k]), b[jb], seed)
        if first is not None:
            seed = first
        for m, sol in zip(along, sols, strict=True):
            yield (m, k, sol) if along_a else (k, m, sol)


def handling_curve(params: VehicleParams, manoeuvre: Manoeuvre, value: float,
                   ay: float | Sequence[float] | np.ndarray,
                   differential: DifferentialKind = "locked", tyres: TyreKind = "nonlinear",
                   slips: SlipModel | None = None, mu: float = 1.0,
                   mz2_loads: bool = True) -> HandlingCurve:
    """Handling diagram H(ay) of one manoeuvre [1.52, 1.55-1.64, Figs. 1.6-1.18].

    Parameters
    ----------
    params : the vehicle.
    manoeuvre : ``"speed"`` (constant forward speed u = ``value`` m/s), ``"steer"``
        (constant road-wheel angle delta = ``value`` rad) or ``"radius"`` (constant
        turning radius R = ``value`` m).
    value : the manoeuvre's constant, m/s, rad or m.
    ay : lateral accelerations, m/s^2, > 0 (left turn); solved in increasing order with
        continuation, returned in the order given.
    differential : ``"locked"`` or ``"open"``.
    tyres : ``"nonlinear"`` (each tyre's own force law, its ``model``: the Magic Formula
        [1.27] by default) or ``"linear"`` [1.30].
    slips : ``"exact"`` [1.20, 1.21] or ``"linearised"`` [1.24]; None = linearised for
        linear tyres, exact for the Magic Formula.
    mu : road friction scale.
    mz2_loads : include the Mz2 terms of the load transfers [1.36].

    Returns
    -------
    HandlingCurve with H, delta, u, chi, Mz2 (and more) at each ay; NaN, ``valid = False``
    and a reason where no steady state exists (beyond the grip limit).
    """
    ay_arr = _as_1d("ay", ay)
    solver = SteadyStateSolver(params, differential, tyres, slips, mu, mz2_loads)
    value = check_number("handling_curve", f"{manoeuvre} value", value)
    mode, p1, p2 = _manoeuvre_pairs(params, manoeuvre, value, ay_arr)
    order = np.argsort(p1, kind="stable")
    sols, _ = _solve_path(solver, mode, p1[order], p2[order])
    n = ay_arr.size
    data = {k: np.full(n, np.nan) for k in _CURVE_FIELDS}
    valid = np.zeros(n, dtype=bool)
    reason = np.zeros(n, dtype=np.int64)
    for k, sol in zip(order, sols, strict=True):
        reason[k] = sol.reason
        if sol.ok:
            valid[k] = True
            out = outputs(sol.q, params)
            for name in _CURVE_FIELDS:
                data[name][k] = out[name]
    if not valid.all():
        log.debug("handling_curve %s=%g: %d of %d points without a steady state",
                  manoeuvre, value, int((~valid).sum()), n)
    return HandlingCurve(manoeuvre=manoeuvre, value=float(value), differential=differential,
                         tyres=tyres, slips=solver.slips, ay=ay_arr, valid=valid,
                         reason=reason, **data)


# --- solved grids ---------------------------------------------------------------------------
@dataclass(kw_only=True)
class SolvedGrid:
    """What a solved 2-D grid holds beside its own arrays (the base of
    :class:`HandlingSurface` and :class:`UVSurfaces`; these fields are keyword-only): the
    rear slip ratio ``chi`` and the rear axle's moment ``Mz2`` (N m, [1.19]) at each point,
    ``valid`` and ``reason`` (codes of :data:`REASONS`), and the model options it was
    solved with."""

    chi: np.ndarray
    Mz2: np.ndarray
    valid: np.ndarray
    reason: np.ndarray
    differential: str = "locked"
    tyres: str = "nonlinear"
    slips: str = "exact"

    @property
    def reasons(self) -> np.ndarray:
        """Reason text of each grid point, in the grid's shape."""
        return np.array(_reason_text(self.reason), dtype=object).reshape(self.reason.shape)

    def _json(self, **arrays: np.ndarray) -> dict[str, Any]:
        """JSON-ready dict of ``arrays`` and of this class's fields (NaN becomes None)."""
        grids = {**arrays, "chi": self.chi, "Mz2": self.Mz2}
        return {**{k: np.where(np.isnan(v), None, v).tolist() for k, v in grids.items()},
                "valid": self.valid.tolist(), "reason": self.reason.tolist(),
                "reasons": REASONS, "differential": self.differential, "tyres": self.tyres,
                "slips": self.slips}


# --- handling surface H(ay, s) -----------------------------------------------------------
@dataclass
class HandlingSurface(SolvedGrid):
    """The handling surface H(ay, s) = delta - s on a grid [2.8-2.15, Figs. 2.1, 2.2].

    ``ay`` (n_a,), m/s^2 and ``s`` (n_s,) = l/R define the grid; 2-D arrays are indexed
    ``[i, j]`` at (ay[i], s[j]): ``H`` (rad), ``delta`` (rad), ``u`` (m/s), ``chi``,
    ``Mz2`` (N m), ``beta = v/u``; ``w`` (n_a, n_s, 2) the gradient (dH/day in s^2/m,
    dH/ds) [2.15]; ``valid`` and ``reason`` (codes of :data:`REASONS`).
    """

    ay: np.ndarray
    s: np.ndarray
    H: np.ndarray
    w: np.ndarray
    delta: np.ndarray
    u: np.ndarray
    beta: np.ndarray
    wheelbase: float = field(default=float("nan"))

    def km(self, manoeuvre: Manoeuvre | float) -> np.ndarray:
        """Km = w . t on the grid for ``manoeuvre`` (see :func:`understeer_gradient`)."""
        a, s = np.meshgrid(self.ay, self.s, indexing="ij")
        return understeer_gradient(self.w, manoeuvre, ay=a, s=s)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN becomes None)."""
        return {**self._json(ay=self.ay, s=self.s, H=self.H, w_ay=self.w[..., 0],
                             w_s=self.w[..., 1], delta=self.delta, u=self.u),
                "wheelbase": self.wheelbase}


def handling_surface(params: VehicleParams, ay: float | Sequence[float] | np.ndarray,
                     s: float | Sequence[float] | np.ndarray,
                     differential: DifferentialKind = "locked", tyres: TyreKind = "nonlinear",
                     slips: SlipModel | None = None, mu: float = 1.0, mz2_loads: bool = True,
                     gradient: bool = True, progress: bool = False) -> HandlingSurface:
    """The handling surface H(ay, s) = delta - s and its gradient w [2.8-2.15].

    Parameters
    ----------
    params : the vehicle.
    ay : lateral accelerations of the grid, m/s^2 (> 0).
    s : s = l/R values of the grid (> 0, dimensionless).
    differential, tyres, slips, mu, mz2_loads : model options, as in :func:`handling_curve`.
    gradient : compute w = (dH/day, dH/ds) at every point by the implicit-function
        theorem (exact derivatives of the solved equations, no grid differencing).
    progress : show a progress bar (tqdm) over the grid's columns.

    Returns
    -------
    HandlingSurface on the grid ``ay x s``.  The grid is solved column by column (constant
    s, i.e. constant radius) in increasing ay, each point warm-started from the previous
    one and each column from the first solved point of the previous column.
    """
    ay_arr, s_arr = _as_1d("ay", ay), _as_1d("s", s)
    solver = SteadyStateSolver(params, differential, tyres, slips, mu, mz2_loads)
    na, ns = ay_arr.size, s_arr.size
    shape = (na, ns)
    fields_ = {k: np.full(shape, np.nan) for k in ("H", "delta", "u", "chi", "Mz2", "beta")}
    w = np.full((na, ns, 2), np.nan)
    valid = np.zeros(shape, dtype=bool)
    reason = np.zeros(shape, dtype=np.int64)
    for i, j, sol in _solve_grid(solver, MODE_AY_S, ay_arr, s_arr, True, progress,
                                 "handling surface"):
        reason[i, j] = sol.reason
        if not sol.ok:
            continue
        valid[i, j] = True
        out = outputs(sol.q, params)
        for name in fields_:
            fields_[name][i, j] = out[name]
        if gradient:
            dx = solver.sensitivity(MODE_AY_S, float(ay_arr[i]), float(s_arr[j]), sol.x)
            w[i, j] = (dx[1, 0], dx[1, 1] - 1.0)  # H = delta - s, x[1] = delta
    log.debug("handling_surface: %d of %d points solved", int(valid.sum()), valid.size)
    return HandlingSurface(ay=ay_arr, s=s_arr, w=w, valid=valid, reason=reason,
                           differential=differential, tyres=tyres, slips=solver.slips,
                           wheelbase=params.chassis.l, **fields_)


def understeer_gradient(w: np.ndarray | HandlingSurface | Sequence[float],
                        manoeuvre: Manoeuvre | float, ay: np.ndarray | float | None = None,
                        s: np.ndarray | float | None = None) -> np.ndarray:
    """Manoeuvre-dependent understeer gradient Km = w . t, t = (1, q) [2.14, 2.16, 2.24].

    Parameters
    ----------
    w : gradients (..., 2) = (dH/day, dH/ds) (s^2/m, -), or a :class:`HandlingSurface`.
    manoeuvre : ``"radius"`` (q = 0), ``"speed"`` (q = l/u^2 = s/ay, needs ``ay`` and
        ``s``), ``"steer"`` (q = -K_delta, so Km = K_delta = w_a / (1 + w_s) [2.24]), or a
        number: the tangent's q = ds/day itself (s^2/m).
    ay, s : the grid point(s) of ``w`` (m/s^2 and l/R), for the constant-speed q.

    Returns
    -------
    Km in s^2/m (rad per m/s^2), the slope dH/day of the manoeuvre's handling curve.
    """
    if isinstance(w, HandlingSurface):
        return w.km(manoeuvre)
    w_arr = np.asarray(w, dtype=float)
    if w_arr.shape[-1:] != (2,):
        raise ValueError(f"w must have a last axis of length 2 (w_ay, w_s), got {w_arr.shape}")
    wa, ws = w_arr[..., 0], w_arr[..., 1]
    if isinstance(manoeuvre, int | float) and not isinstance(manoeuvre, bool):
        return wa + float(manoeuvre) * ws
    if manoeuvre == "radius":
        return wa.copy()
    if manoeuvre == "steer":
        return wa / (1.0 + ws)
    if manoeuvre == "speed":
        if ay is None or s is None:
            raise ValueError("manoeuvre 'speed' needs the point's ay and s (q = l/u^2 = s/ay)")
        return wa + np.asarray(s, float) / np.asarray(ay, float) * ws
    raise ValueError(f"manoeuvre = {manoeuvre!r}: expected one of {', '.join(MANOEUVRES)} "
                     "or a number q = ds/day")


def w_from_manoeuvres(k_radius: float, k_speed: float, u: float,
                      wheelbase: float) -> tuple[float, float]:
    """w = (w_a, w_s) from two measured slopes at one point [2.20, 2.21].

    ``k_radius`` = Ks, the slope dH/day of a constant-radius test and ``k_speed`` = Ku,
    that of a constant-speed test at speed ``u`` (m/s), both through the same (ay, s):
    w_a = Ks, w_s = u^2 (Ku - Ks) / l.
    """
    for name, value in (("k_radius", k_radius), ("k_speed", k_speed), ("u", u),
                        ("wheelbase", wheelbase)):
        check_number("w_from_manoeuvres", name, value)
    if not (u > 0 and wheelbase > 0):
        raise ValueError(f"u = {u!r} and wheelbase = {wheelbase!r} must be positive")
    return float(k_radius), float(u * u * (k_speed - k_radius) / wheelbase)


def local_slope(x: np.ndarray, y: np.ndarray, at: float, half_width: float) -> float:
    """Slope dy/dx at ``x = at`` from a straight-line least-squares fit of the samples
    with |x - at| <= ``half_width`` (measured handling curves are noisy)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    sel = np.isfinite(x) & np.isfinite(y) & (np.abs(x - at) <= half_width)
    if sel.sum() < 3:
        raise ValueError(f"only {int(sel.sum())} samples within {half_width} of x = {at}: "
                         "widen half_width or measure further")
    return float(np.polyfit(x[sel], y[sel], 1)[0])


# --- surfaces A(u, delta), Y(u, delta) ---------------------------------------------------
@dataclass
class UVSurfaces(SolvedGrid):
    """Handling surfaces over the (u, delta) plane [3.1-3.12, Figs. 3.1-3.3].

    ``u`` (n_u,) m/s and ``delta`` (n_d,) rad define the grid; 2-D arrays ``[i, j]`` at
    (u[i], delta[j]): ``A = delta - l r/u`` (rad), ``Y = u r`` (m/s^2), ``s = l/R``,
    ``chi``, ``Mz2`` (N m); ``e = grad A`` and ``f = grad Y`` (n_u, n_d, 2) with components
    (d/du, d/ddelta) [3.7, 3.8]; ``valid``, ``reason``.
    """

    u: np.ndarray
    delta: np.ndarray
    A: np.ndarray
    Y: np.ndarray
    e: np.ndarray
    f: np.ndarray
    s: np.ndarray

    def tangent(self, manoeuvre: Manoeuvre | Sequence[float] | np.ndarray) -> np.ndarray:
        """Tangent t = (du, ddelta) of a manoeuvre through each grid point (n_u, n_d, 2).

        ``"speed"``: (0, 1) [3.9]; ``"steer"``: (1, 0) [3.11]; ``"radius"``: along the
        contour of s = delta - A, t = (-ds/ddelta, ds/du); or a given vector (..., 2).
        """
        shape = self.A.shape + (2,)
        if isinstance(manoeuvre, str):
            if manoeuvre == "speed":
                return np.broadcast_to(np.array([0.0, 1.0]), shape).copy()
            if manoeuvre == "steer":
                return np.broadcast_to(np.array([1.0, 0.0]), shape).copy()
            if manoeuvre == "radius":
                ds_du, ds_dd = -self.e[..., 0], 1.0 - self.e[..., 1]
                return np.stack([-ds_dd, ds_du], axis=-1)
            raise ValueError(f"manoeuvre = {manoeuvre!r}: expected one of "
                             f"{', '.join(MANOEUVRES)} or a tangent vector")
        return np.broadcast_to(np.asarray(manoeuvre, float), shape).copy()

    def km(self, manoeuvre: Manoeuvre | Sequence[float] | np.ndarray) -> np.ndarray:
        """Km = (e . t) / (f . t) [3.12] on the grid, s^2/m."""
        t = self.tangent(manoeuvre)
        return np.sum(self.e * t, axis=-1) / np.sum(self.f * t, axis=-1)

    def parallelism(self) -> np.ndarray:
        """|e x f| / (|e| |f|): the sine of the angle between e and f (0 where parallel,
        i.e. where Km does not depend on the manoeuvre [3.21])."""
        cross = self.e[..., 0] * self.f[..., 1] - self.e[..., 1] * self.f[..., 0]
        return np.abs(cross) / (np.linalg.norm(self.e, axis=-1)
                                * np.linalg.norm(self.f, axis=-1))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN becomes None)."""
        return self._json(u=self.u, delta=self.delta, A=self.A, Y=self.Y, e=self.e, f=self.f,
                          s=self.s)


def handling_surfaces_uv(params: VehicleParams, u: float | Sequence[float] | np.ndarray,
                         delta: float | Sequence[float] | np.ndarray,
                         differential: DifferentialKind = "locked", tyres: TyreKind = "nonlinear",
                         slips: SlipModel | None = None, mu: float = 1.0,
                         mz2_loads: bool = True, progress: bool = False) -> UVSurfaces:
    """The surfaces A(u, delta) and Y(u, delta), their gradients e, f [3.1-3.12].

    Parameters
    ----------
    params : the vehicle.
    u : forward speeds of the grid, m/s (> 0).
    delta : road-wheel steer angles of the grid, rad (> 0, left turn).
    differential, tyres, slips, mu, mz2_loads : model options, as in :func:`handling_curve`.
    progress : show a progress bar (tqdm) over the speeds.

    Returns
    -------
    UVSurfaces; ``km(manoeuvre)`` gives Km = (e . t)/(f . t) [3.12] and ``parallelism()``
    the sine of the angle between e and f (zero for the open differential [3.21]).
    """
    u_arr, d_arr = _as_1d("u", u), _as_1d("delta", delta)
    solver = SteadyStateSolver(params, differential, tyres, slips, mu, mz2_loads)
    l = params.chassis.l  # noqa: E741
    nu, nd = u_arr.size, d_arr.size
    shape = (nu, nd)
    A, Y, s_grid, chi, mz2 = (np.full(shape, np.nan) for _ in range(5))
    e, f = np.full(shape + (2,), np.nan), np.full(shape + (2,), np.nan)
    valid = np.zeros(shape, dtype=bool)
    reason = np.zeros(shape, dtype=np.int64)
    for i, j, sol in _solve_grid(solver, MODE_U_DELTA, u_arr, d_arr, False, progress,
                                 "A, Y surfaces"):
        reason[i, j] = sol.reason
        if sol.reason != REASON_OK:
            continue
        valid[i, j] = True
        out = outputs(sol.q, params)
        ui, sv = float(u_arr[i]), out["s"]
        A[i, j], Y[i, j], s_grid[i, j] = out["delta"] - sv, out["ay"], sv
        chi[i, j], mz2[i, j] = out["chi"], out["Mz2"]
        dx = solver.sensitivity(MODE_U_DELTA, ui, float(d_arr[j]), sol.x)
        ds_du, ds_dd = dx[1, 0], dx[1, 1]  # x[1] = s
        e[i, j] = (-ds_du, 1.0 - ds_dd)
        f[i, j] = (2.0 * ui * sv / l + ui * ui / l * ds_du, ui * ui / l * ds_dd)
    return UVSurfaces(u=u_arr, delta=d_arr, A=A, Y=Y, e=e, f=f, s=s_grid, chi=chi, Mz2=mz2,
                      valid=valid, reason=reason, differential=differential, tyres=tyres,
                      slips=solver.slips)

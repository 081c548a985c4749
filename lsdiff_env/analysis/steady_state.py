"""Steady-state cornering of the four-wheel model [thesis 1.16-1.54, 2.1-2.8].

The car turns left at constant speed: u, v, r constant, front wheels rolling freely
(Fx11 = Fx12 = 0), no brakes.  The rear axle is either

* **locked** (W21 = W22, the thesis' subject): one rear slip ratio chi = W2 R2 / u - 1 and
  the yaw moment Mz2 = (Fx22 - Fx21) t2 / 2 [1.19]; or
* **open**: equal drive forces Fx21 = Fx22 (an ideal open differential with no brakes
  sends equal torques), so Mz2 = 0, the single-track limit of [1.7-1.15]; each rear
  wheel has its own chi_2j.

Equations, seven unknowns (u, v, r, chi, delta, dFz1, dFz2) [2.2, 2.3]::

    f1 = m v r + Fx2 - Fy1 delta - Fa                        = 0
    f2 = -m u r + Fy1 + Fy2                                 = 0
    f3 = Fy1 a1 - Fy2 a2 + (Fx22 - Fx21) t2 / 2             = 0
    f4 = -dFz1 + m B1 ay - (Fx22 - Fx21) t2 d1 / (2 l t1)   = 0   [1.36]
    f5 = -dFz2 + m B2 ay + (Fx22 - Fx21) d2 / (2 l)         = 0   [1.36]
    (open differential: chi21, chi22 instead of chi and f6 = Fx22 - Fx21 = 0)

Two unknowns are fixed by the caller and the others are solved with
:func:`scipy.optimize.root` (``hybr``, MINPACK's Powell hybrid method) on scaled variables
(v/u, delta or s = l/R, chi, dFz/(m g)); residuals are scaled by m g (f3 by m g l).  The
fixed pair is one of four internal *modes*:

* ``MODE_AY_S``: (ay, s) with s = l/R, so u = sqrt(ay l / s), r = ay / u [2.6]; used for
  the handling surface and for the constant-speed and constant-radius manoeuvres;
* ``MODE_U_DELTA``: (u, delta), unknown s (r = s u / l); used for the surfaces A, Y;
* ``MODE_AY_DELTA``: (ay, delta), unknown s; used for the constant-steer manoeuvre;
* ``MODE_S_DELTA``: (s, delta), unknown ay (in g).

:func:`steady_state` maps any pair among ay, s, u, delta and R onto one of them.

Choices the thesis leaves open (``docs/model.md``, sections 11 and 12.2):

* **Slips**: ``"exact"`` theoretical slips [1.20, 1.21] (section 2.2) or ``"linearised"``
  [1.24] (sections 1.4, 1.5).  Default: linearised with linear tyres (the thesis' closed
  forms assume them) and exact with the Magic Formula.
* **Tyres**: ``"linear"`` Ft = (C0 + k dFz) s [1.30] with C0, k at the static load, or
  ``"nonlinear"``, the car's own force law (its tyres' ``model``: the isotropic Magic
  Formula [1.25-1.29] by default, :func:`lsdiff_env.vehicle.tyre.secant_stiffness`; a
  linear stiffness below zero load is clipped to zero: the tyre has lifted).
* **Loads**: static loads [1.39] plus aero downforce 0.5 rho S cz u^2 split by the aero
  balance (zero on ``compact``), plus the lateral transfers dFz_i that include the Mz2
  terms of [1.36] (``mz2_loads=False`` uses the classical dFz_i = m B_i ay).
* Like the thesis' f3 [2.2], the small (Fy11 - Fy12) t1 delta / 2 yaw term is left out
  (the dynamic model keeps it).

Points with no steady state are never passed off as solutions: each solved point carries
a reason code (:data:`REASONS`) and only ``REASON_OK`` points are valid.  Besides
non-convergence, a converged root is rejected when a tyre works beyond the peak of its
force curve (dFt/ds < 0: the unstable branch, a wheel spinning or the car sliding), when a
wheel has lifted, or when |v/u| or |chi| exceed 0.5 (a spin, outside the model).

Sensitivities: :meth:`SteadyStateSolver.sensitivity` differentiates the solution with
respect to the fixed pair by the implicit-function theorem, dx/dp = -J_x^-1 J_p, with
central-difference Jacobians of the residual; the handling-surface gradients w, e, f
[2.14, 3.12] come from it, exact to about 1e-7 at every grid point.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.optimize import root

from ..records import load_records
from ..validation import check_number
from ..vehicle._jit import jit
from ..vehicle.params import G_ACC, VehicleParams
from ..vehicle.tyre import secant_stiffness

log = logging.getLogger(__name__)

DifferentialKind = Literal["locked", "open"]
TyreKind = Literal["linear", "nonlinear"]
SlipModel = Literal["exact", "linearised"]

MODE_AY_S, MODE_U_DELTA, MODE_AY_DELTA, MODE_S_DELTA = 0, 1, 2, 3

REASON_OK = 0
REASON_NO_CONVERGENCE = 1
REASON_BEYOND_PEAK = 2
REASON_WHEEL_LIFT = 3
REASON_SPIN = 4
REASON_OUTSIDE_DOMAIN = 5
REASONS: dict[int, str] = {
    REASON_OK: "ok",
    REASON_NO_CONVERGENCE: "no steady state found (root finder did not converge: beyond "
                           "the grip limit?)",
    REASON_BEYOND_PEAK: "a tyre works beyond its force peak (unstable branch: wheel spin "
                        "or sliding axle)",
    REASON_WHEEL_LIFT: "a wheel has lifted (vertical load <= 0)",
    REASON_SPIN: "|v/u| or |chi| > 0.5: the car spins, outside the model",
    REASON_OUTSIDE_DOMAIN: "outside the domain: needs ay > 0, s > 0, u > 0 (left turns)",
}

# --- packed parameters: one float row for the compiled kernel ------------------------------
#: the rows of this module, declared in ``rows.toml`` beside it
_ROWS = load_records(Path(__file__).with_name("rows.toml"))
#: the solver's parameter row: the car (as in :class:`~lsdiff_env.vehicle.params.Chassis`),
#: its tyres and aero, the road friction and the model switches (1.0 = on)
SOLVER_IN_ROW = _ROWS["SOLVER_IN"]
SOLVER_IN = SOLVER_IN_ROW.index

# --- quantities computed by the kernel --------------------------------------------------------
SOLVER_OUT_ROW = _ROWS["SOLVER_OUT"]
SOLVER_OUT = SOLVER_OUT_ROW.index
N_OUT = SOLVER_OUT_ROW.size


def check_vehicle(params: object) -> VehicleParams:
    """Return ``params`` if it is a :class:`VehicleParams`, else raise a ``ValueError``."""
    if not isinstance(params, VehicleParams):
        raise ValueError(f"params = {params!r} is invalid: expected a VehicleParams (e.g. "
                         "lsdiff_env.get_preset('compact') or vehicle.io.load_params(path))")
    return params


def linear_tyre_constants(q3: float, q4: float, f0: float) -> tuple[float, float]:
    """C0 = dFt/ds and k = d2Ft/(ds dFz) of the Magic Formula at (s, dFz) = (0, 0) [1.30].

    C0 = 2 q3 q4 F0 / (q4^2 + F0^2) (N per unit slip),
    k = 2 q3 q4 (q4^2 - F0^2) / (q4^2 + F0^2)^2 (per unit slip), at static load F0 (N).
    """
    den = q4 * q4 + f0 * f0
    return 2.0 * q3 * q4 * f0 / den, 2.0 * q3 * q4 * (q4 * q4 - f0 * f0) / (den * den)


def pack(params: VehicleParams, tyres: TyreKind = "nonlinear", slips: SlipModel = "exact",
         differential: DifferentialKind = "locked", mu: float = 1.0,
         mz2_loads: bool = True) -> np.ndarray:
    """Flatten ``params`` and the model options into the kernel's parameter row."""
    c, tf, tr, a = params.chassis, params.tyres.front, params.tyres.rear, params.aero
    f01, f02 = params.static_loads()
    b1, b2 = c.load_transfer
    c01, k1 = linear_tyre_constants(tf.q3, tf.q4, f01)
    c02, k2 = linear_tyre_constants(tr.q3, tr.q4, f02)
    row = np.zeros(SOLVER_IN_ROW.size)
    row[:SOLVER_IN.mz2_loads + 1] = (
        c.m, c.a1, c.a2, c.t1, c.t2, c.l, b1, b2, c.d1, c.d2, f01, f02,
        tf.q1, tf.q2, tf.q3, tf.q4, tf.C, tf.E, tr.q1, tr.q2, tr.q3, tr.q4, tr.C, tr.E,
        tf.model, tr.model,
        a.half_rho_s * a.cx, a.half_rho_s * a.cz, a.balance, mu, c01, k1, c02, k2,
        float(tyres == "nonlinear"), float(slips == "exact"), float(differential == "open"),
        float(mz2_loads))
    return row


@jit
def _secant(P: np.ndarray, s: float, fz: float, front: bool) -> float:
    """Ft/s of one tyre (N per unit slip): the car's force law or linear [1.27, 1.30]."""
    if P[SOLVER_IN.nonlinear_tyres] > 0.5:
        if front:
            return secant_stiffness(int(P[SOLVER_IN.model_f]), s, fz, P[SOLVER_IN.mu],
                                    P[SOLVER_IN.q1f], P[SOLVER_IN.q2f], P[SOLVER_IN.q3f],
                                    P[SOLVER_IN.q4f], P[SOLVER_IN.cf], P[SOLVER_IN.ef])
        return secant_stiffness(int(P[SOLVER_IN.model_r]), s, fz, P[SOLVER_IN.mu],
                                P[SOLVER_IN.q1r], P[SOLVER_IN.q2r], P[SOLVER_IN.q3r],
                                P[SOLVER_IN.q4r], P[SOLVER_IN.cr], P[SOLVER_IN.er])
    if front:
        k = P[SOLVER_IN.c01] + P[SOLVER_IN.k1] * (fz - P[SOLVER_IN.f01])
    else:
        k = P[SOLVER_IN.c02] + P[SOLVER_IN.k2] * (fz - P[SOLVER_IN.f02])
    return max(k, 0.0) if fz > 0.0 else 0.0


@jit
def _past_peak(P: np.ndarray, s: float, fz: float, front: bool) -> bool:
    """True when dFt/ds < 0 at slip ``s``: the falling branch of the force curve."""
    if P[SOLVER_IN.nonlinear_tyres] < 0.5 or s < 1e-6:
        return False
    s2 = s * (1.0 + 1e-5)
    return s2 * _secant(P, s2, fz, front) < s * _secant(P, s, fz, front)


@jit
def quantities(x: np.ndarray, P: np.ndarray, mode: int, p1: float, p2: float) -> np.ndarray:
    """Every steady-state quantity at the scaled unknowns ``x`` (see module docstring).

    Returns an (N_OUT,) array indexed by :data:`SOLVER_OUT` (columns of
    :data:`SOLVER_OUT_ROW`); ``SOLVER_OUT.invalid`` is 1 where the unknowns leave the
    domain: no forward speed (u <= 0; outside ``MODE_U_DELTA`` also ay <= 0 or s <= 0,
    which give none) or a rolling speed <= 0.
    """
    q = np.zeros(N_OUT)
    m, l = P[SOLVER_IN.m], P[SOLVER_IN.l]
    a1, a2, t1, t2 = P[SOLVER_IN.a1], P[SOLVER_IN.a2], P[SOLVER_IN.t1], P[SOLVER_IN.t2]
    mg = m * G_ACC
    open_diff = P[SOLVER_IN.open_differential] > 0.5
    beta = x[0]
    if mode == MODE_AY_S:
        ay, s, delta = p1, p2, x[1]
    elif mode == MODE_U_DELTA:
        s, delta = x[1], p2
        ay = p1 * p1 * s / l
    elif mode == MODE_AY_DELTA:
        ay, s, delta = p1, x[1], p2
    else:
        ay, s, delta = x[1] * G_ACC, p1, p2
    if mode == MODE_U_DELTA:
        u = p1
    elif ay > 0.0 and s > 0.0:
        u = math.sqrt(ay * l / s)
    else:
        u = 0.0
    if u <= 0.0:
        q[SOLVER_OUT.invalid] = 1.0
        return q
    r = s * u / l
    v = beta * u
    if open_diff:
        chi21, chi22, z1, z2 = x[2], x[3], x[4], x[5]
    else:
        chi21, chi22, z1, z2 = x[2], x[2], x[3], x[4]
    dz1, dz2 = z1 * mg, z2 * mg
    down = P[SOLVER_IN.k_down] * u * u
    f1 = P[SOLVER_IN.f01] + 0.5 * P[SOLVER_IN.balance] * down
    f2 = P[SOLVER_IN.f02] + 0.5 * (1.0 - P[SOLVER_IN.balance]) * down
    fz11, fz12, fz21, fz22 = f1 - dz1, f1 + dz1, f2 - dz2, f2 + dz2
    vf = v + r * a1
    w21, w22 = u * (1.0 + chi21), u * (1.0 + chi22)  # rear rolling speeds W2j R2
    if P[SOLVER_IN.exact_slips] > 0.5:  # [1.20, 1.21], front wheels rolling freely (sx1j = 0)
        v11 = (u - r * t1 / 2.0) + vf * delta
        v12 = (u + r * t1 / 2.0) + vf * delta
        if v11 <= 0.0 or v12 <= 0.0 or w21 <= 0.0 or w22 <= 0.0:
            q[SOLVER_OUT.invalid] = 1.0
            return q
        sy11 = (-(u - r * t1 / 2.0) * delta + vf) / v11
        sy12 = (-(u + r * t1 / 2.0) * delta + vf) / v12
        sx21 = ((u - r * t2 / 2.0) - w21) / w21
        sx22 = ((u + r * t2 / 2.0) - w22) / w22
        sy21 = (v - r * a2) / w21
        sy22 = (v - r * a2) / w22
    else:  # [1.24]
        sy11 = sy12 = -delta + vf / u
        sx21 = -(chi21 + r * t2 / (2.0 * u))
        sx22 = -(chi22 - r * t2 / (2.0 * u))
        sy21 = sy22 = (v - r * a2) / u
    s21 = math.sqrt(sx21 * sx21 + sy21 * sy21)
    s22 = math.sqrt(sx22 * sx22 + sy22 * sy22)
    k11 = _secant(P, abs(sy11), fz11, True)
    k12 = _secant(P, abs(sy12), fz12, True)
    k21 = _secant(P, s21, fz21, False)
    k22 = _secant(P, s22, fz22, False)
    (q[SOLVER_OUT.u], q[SOLVER_OUT.r], q[SOLVER_OUT.ay], q[SOLVER_OUT.s], q[SOLVER_OUT.v],
     q[SOLVER_OUT.delta]) = u, r, ay, s, v, delta
    (q[SOLVER_OUT.chi21], q[SOLVER_OUT.chi22], q[SOLVER_OUT.dfz1],
     q[SOLVER_OUT.dfz2]) = chi21, chi22, dz1, dz2
    q[SOLVER_OUT.fx21], q[SOLVER_OUT.fx22] = -k21 * sx21, -k22 * sx22
    (q[SOLVER_OUT.fy11], q[SOLVER_OUT.fy12], q[SOLVER_OUT.fy21],
     q[SOLVER_OUT.fy22]) = -k11 * sy11, -k12 * sy12, -k21 * sy21, -k22 * sy22
    (q[SOLVER_OUT.fz11], q[SOLVER_OUT.fz12], q[SOLVER_OUT.fz21],
     q[SOLVER_OUT.fz22]) = fz11, fz12, fz21, fz22
    q[SOLVER_OUT.aero_drag] = P[SOLVER_IN.k_drag] * u * u
    peak = (_past_peak(P, abs(sy11), fz11, True) or _past_peak(P, abs(sy12), fz12, True)
            or _past_peak(P, s21, fz21, False) or _past_peak(P, s22, fz22, False))
    q[SOLVER_OUT.beyond_peak] = 1.0 if peak else 0.0
    return q


@jit
def residual(x: np.ndarray, P: np.ndarray, mode: int, p1: float, p2: float) -> np.ndarray:
    """Scaled residuals f1..f5 (and f6 for the open differential) [2.2, 2.3]."""
    n = x.shape[0]
    out = np.empty(n)
    q = quantities(x, P, mode, p1, p2)
    if q[SOLVER_OUT.invalid] > 0.5:
        out[:] = 1e3
        return out
    m, l, t1, t2 = P[SOLVER_IN.m], P[SOLVER_IN.l], P[SOLVER_IN.t1], P[SOLVER_IN.t2]
    mg = m * G_ACC
    fx2 = q[SOLVER_OUT.fx21] + q[SOLVER_OUT.fx22]
    fy1 = q[SOLVER_OUT.fy11] + q[SOLVER_OUT.fy12]
    fy2 = q[SOLVER_OUT.fy21] + q[SOLVER_OUT.fy22]
    dfx = q[SOLVER_OUT.fx22] - q[SOLVER_OUT.fx21]
    mz = dfx if P[SOLVER_IN.mz2_loads] > 0.5 else 0.0
    out[0] = (m * q[SOLVER_OUT.v] * q[SOLVER_OUT.r] + fx2 - fy1 * q[SOLVER_OUT.delta]
              - q[SOLVER_OUT.aero_drag]) / mg
    out[1] = (-m * q[SOLVER_OUT.ay] + fy1 + fy2) / mg
    out[2] = (fy1 * P[SOLVER_IN.a1] - fy2 * P[SOLVER_IN.a2] + dfx * t2 / 2.0) / (mg * l)
    out[3] = (-q[SOLVER_OUT.dfz1] + m * P[SOLVER_IN.b1] * q[SOLVER_OUT.ay]
              - mz * t2 * P[SOLVER_IN.d1] / (2.0 * l * t1)) / mg
    out[4] = (-q[SOLVER_OUT.dfz2] + m * P[SOLVER_IN.b2] * q[SOLVER_OUT.ay]
              + mz * P[SOLVER_IN.d2] / (2.0 * l)) / mg
    if n == 6:
        out[5] = dfx / mg
    return out


@jit
def jacobians(x: np.ndarray, P: np.ndarray, mode: int, p1: float,
              p2: float) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference Jacobians of :func:`residual`: (dF/dx (n, n), dF/dp (n, 2))."""
    n = x.shape[0]
    jx = np.empty((n, n))
    jp = np.empty((n, 2))
    for k in range(n):
        h = 1e-6 * max(abs(x[k]), 1e-2)
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        jx[:, k] = (residual(xp, P, mode, p1, p2) - residual(xm, P, mode, p1, p2)) / (2 * h)
    h1 = 1e-6 * max(abs(p1), 1e-2)
    h2 = 1e-6 * max(abs(p2), 1e-3)
    jp[:, 0] = (residual(x, P, mode, p1 + h1, p2) - residual(x, P, mode, p1 - h1, p2)) / (2 * h1)
    jp[:, 1] = (residual(x, P, mode, p1, p2 + h2) - residual(x, P, mode, p1, p2 - h2)) / (2 * h2)
    return jx, jp


# --- closed forms ------------------------------------------------------------------------
def linear_coefficients(params: VehicleParams) -> dict[str, float]:
    """Linear-tyre handling coefficients K0, G, F of the locked differential [1.53, 1.54].

    With per-tyre stiffnesses C1, C2 at the static loads and the rear load sensitivity k2
    (:func:`linear_tyre_constants`, [1.30])::

        K0 = m (C2 a2 - C1 a1) / (2 l C1 C2)                       s^2/m
        G  = -(C1 + C2) / (2 l C1 C2) * Cm,   Cm = k2 B2 m t2      s^2/m
        F  = (C1 + C2) / (4 l C1) * t2^2                            m

    so that alpha1 - alpha2 = (K0 + G chi + F/u^2) ay [1.52].

    Parameters
    ----------
    params : the vehicle.

    Returns
    -------
    dict with ``K0, G, F`` and ``K0_deg_per_g`` (K0 in deg/g), the per-tyre ``C1, C2``
    (N per unit slip, = N/rad for lateral slip) and ``k1, k2`` (dimensionless: N of force
    per N of load per unit slip), ``A = -C2 t2^2 / 2`` (N m^2) and ``Cm = k2 B2 m t2``
    (kg m) of Mz2 ~ A/R + Cm chi ay [1.46], ``B1, B2`` [1.37] and the static loads
    ``F01, F02`` (N) [1.39].
    """
    c = check_vehicle(params).chassis
    f01, f02 = params.static_loads()
    c1, k1 = linear_tyre_constants(params.tyres.front.q3, params.tyres.front.q4, f01)
    c2, k2 = linear_tyre_constants(params.tyres.rear.q3, params.tyres.rear.q4, f02)
    b1, b2 = c.load_transfer
    l = c.l  # noqa: E741 - thesis symbol
    cm = k2 * b2 * c.m * c.t2
    k0 = c.m * (c2 * c.a2 - c1 * c.a1) / (2.0 * l * c1 * c2)
    return {
        "K0": k0,
        "G": -(c1 + c2) / (2.0 * l * c1 * c2) * cm,
        "F": (c1 + c2) / (4.0 * l * c1) * c.t2**2,
        "K0_deg_per_g": math.degrees(k0 * G_ACC),
        "C1": c1, "C2": c2, "k1": k1, "k2": k2,
        "A": -c2 * c.t2**2 / 2.0, "Cm": cm, "B1": b1, "B2": b2, "F01": f01, "F02": f02,
    }


# --- the solver --------------------------------------------------------------------------
@dataclass
class PointSolution:
    """One solved (or rejected) steady state; ``q`` indexed by :data:`SOLVER_OUT`."""

    x: np.ndarray
    q: np.ndarray
    reason: int

    @property
    def ok(self) -> bool:
        """Whether the point is a valid steady state (its reason is ``REASON_OK``)."""
        return self.reason == REASON_OK


class SteadyStateSolver:
    """Solves the steady-state equations (2.4) for one car and one set of model options.

    Parameters
    ----------
    params : the vehicle.
    differential : ``"locked"`` or ``"open"``.
    tyres : ``"nonlinear"`` (each tyre's own force law, its ``model``: the Magic Formula
        [1.27] by default) or ``"linear"`` [1.30].
    slips : ``"exact"`` [1.20, 1.21] or ``"linearised"`` [1.24]; None picks linearised for
        linear tyres and exact for the Magic Formula.
    mu : road friction scale (scales the Magic Formula's D).
    mz2_loads : include the Mz2 terms of the load transfers [1.36].
    tol : largest accepted scaled residual (forces over m g).
    """

    def __init__(self, params: VehicleParams, differential: DifferentialKind = "locked",
                 tyres: TyreKind = "nonlinear", slips: SlipModel | None = None,
                 mu: float = 1.0, mz2_loads: bool = True, tol: float = 1e-9) -> None:
        if differential not in ("locked", "open"):
            raise ValueError(f"differential = {differential!r}: expected 'locked' or 'open'")
        if tyres not in ("linear", "nonlinear"):
            raise ValueError(f"tyres = {tyres!r}: expected 'linear' or 'nonlinear'")
        if slips is None:
            slips = "linearised" if tyres == "linear" else "exact"
        if slips not in ("exact", "linearised"):
            raise ValueError(f"slips = {slips!r}: expected 'exact' or 'linearised'")
        check_vehicle(params)
        if not check_number("analysis", "mu", mu) > 0:
            raise ValueError(f"mu = {mu!r}: expected a positive road friction scale")
        if not isinstance(mz2_loads, bool | np.bool_):
            raise ValueError(f"mz2_loads = {mz2_loads!r}: expected True or False")
        if not check_number("analysis", "tol", tol) > 0:
            raise ValueError(f"tol = {tol!r}: expected a residual tolerance > 0 (forces over "
                             f"m g; default 1e-9)")
        self.params = params
        self.differential, self.tyres, self.slips = differential, tyres, slips
        self.P = pack(params, tyres, slips, differential, mu, mz2_loads)
        self.n = 6 if differential == "open" else 5
        self.tol = tol
        self.coef = linear_coefficients(params)

    # -- initial guesses from the linear closed forms [1.45-1.52] ----------------------
    def guess(self, mode: int, p1: float, p2: float) -> np.ndarray:
        """Linear-tyre estimate of the scaled unknowns (a cold start)."""
        c, k = self.params.chassis, self.coef
        l = c.l  # noqa: E741
        f_term = 0.0 if self.differential == "open" else k["F"]
        if mode == MODE_AY_S:
            ay, s = p1, p2
            u = math.sqrt(ay * l / s) if ay > 0 and s > 0 else 1.0
            delta = s + (k["K0"] + f_term / u**2) * ay
            x1 = delta
        elif mode == MODE_U_DELTA:
            u, delta = p1, p2
            s = delta / (1.0 + (k["K0"] * u * u + f_term) / l)
            ay = u * u * s / l
            x1 = s
        elif mode == MODE_AY_DELTA:
            ay, delta = p1, p2
            s = max((delta - k["K0"] * ay) / (1.0 + f_term / l), 1e-4)
            u = math.sqrt(ay * l / s) if ay > 0 else 1.0
            x1 = s
        else:
            s, delta = p1, p2
            ay = max((delta - s * (1.0 + f_term / l)) / k["K0"], 0.05) if k["K0"] > 0 else 1.0
            u = math.sqrt(ay * l / s) if s > 0 else 1.0
            x1 = ay / G_ACC
        r = ay / u if u > 0 else 0.0
        alpha2 = c.m * ay * c.a1 / (l * 2.0 * k["C2"])
        beta = r * c.a2 / u - alpha2 if u > 0 else 0.0
        chi = self.params.aero.half_rho_s * self.params.aero.cx * u * u  # aero drag, N
        chi /= 2.0 * k["C2"]
        z1, z2 = k["B1"] * ay / G_ACC, k["B2"] * ay / G_ACC
        if self.n == 6:
            half = r * c.t2 / (2.0 * u) if u > 0 else 0.0
            return np.array([beta, x1, chi - half, chi + half, z1, z2])
        return np.array([beta, x1, chi, z1, z2])

    def _domain_ok(self, p1: float, p2: float) -> bool:
        # every mode's fixed pair is positive in a left turn: (ay, s), (u, delta),
        # (ay, delta), (s, delta)
        return math.isfinite(p1) and math.isfinite(p2) and p1 > 0 and p2 > 0

    def solve(self, mode: int, p1: float, p2: float,
              x0: np.ndarray | None = None) -> PointSolution:
        """Solve one point with the fixed pair (p1, p2) of ``mode``.

        ``x0`` is a warm start (the scaled unknowns of a nearby solution); without it, or
        when the warm start fails, the linear-tyre guess is tried.
        """
        nan = np.full(self.n, np.nan)
        if not self._domain_ok(p1, p2):
            return PointSolution(nan, np.full(N_OUT, np.nan), REASON_OUTSIDE_DOMAIN)
        starts = [] if x0 is None or not np.all(np.isfinite(x0)) else [np.asarray(x0, float)]
        starts.append(self.guess(mode, p1, p2))
        reason = REASON_NO_CONVERGENCE
        for start in starts:
            sol = root(residual, start, args=(self.P, mode, p1, p2), method="hybr",
                       options={"xtol": 1e-11, "maxfev": 60 * (self.n + 1)})
            x = sol.x
            if not np.all(np.isfinite(x)):
                continue
            res = residual(x, self.P, mode, p1, p2)
            if np.max(np.abs(res)) > self.tol:
                continue
            q = quantities(x, self.P, mode, p1, p2)
            reason = self._classify(x, q)
            if reason == REASON_OK:
                return PointSolution(x, q, reason)
        return PointSolution(nan, np.full(N_OUT, np.nan), reason)

    def _classify(self, x: np.ndarray, q: np.ndarray) -> int:
        if q[SOLVER_OUT.invalid] > 0.5:
            return REASON_OUTSIDE_DOMAIN
        if abs(x[0]) > 0.5 or abs(q[SOLVER_OUT.chi21]) > 0.5 or abs(q[SOLVER_OUT.chi22]) > 0.5:
            return REASON_SPIN
        if min(q[SOLVER_OUT.fz11], q[SOLVER_OUT.fz12], q[SOLVER_OUT.fz21],
               q[SOLVER_OUT.fz22]) <= 0.0:
            return REASON_WHEEL_LIFT
        if q[SOLVER_OUT.beyond_peak] > 0.5:
            return REASON_BEYOND_PEAK
        return REASON_OK

    def sensitivity(self, mode: int, p1: float, p2: float, x: np.ndarray) -> np.ndarray:
        """dx/d(p1, p2) at a solution, (n, 2), by the implicit-function theorem."""
        jx, jp = jacobians(np.asarray(x, float), self.P, mode, p1, p2)
        return -np.linalg.solve(jx, jp)


def outputs(q: np.ndarray, params: VehicleParams) -> dict[str, float]:
    """Named outputs of one solved point (SI units, angles in rad).

    ``H = delta - s`` (= alpha1 - alpha2 with the linearised slips [1.52]),
    ``alpha1 = delta - (v + a1 r)/u`` and ``alpha2 = -(v - a2 r)/u`` [1.24],
    ``chi`` the rear mean (W21 + W22) R2 / (2 u) - 1, ``Mz2 = (Fx22 - Fx21) t2/2`` [1.19].
    """
    c = params.chassis
    u, r, v, delta = q[SOLVER_OUT.u], q[SOLVER_OUT.r], q[SOLVER_OUT.v], q[SOLVER_OUT.delta]
    return {
        "ay": q[SOLVER_OUT.ay], "s": q[SOLVER_OUT.s], "u": u, "r": r, "v": v,
        "beta": v / u if u else np.nan, "delta": delta, "H": delta - q[SOLVER_OUT.s],
        "alpha1": delta - (v + c.a1 * r) / u if u else np.nan,
        "alpha2": -(v - c.a2 * r) / u if u else np.nan,
        "chi": 0.5 * (q[SOLVER_OUT.chi21] + q[SOLVER_OUT.chi22]),
        "chi21": q[SOLVER_OUT.chi21], "chi22": q[SOLVER_OUT.chi22],
        "dFz1": q[SOLVER_OUT.dfz1], "dFz2": q[SOLVER_OUT.dfz2],
        "Fx2": q[SOLVER_OUT.fx21] + q[SOLVER_OUT.fx22],
        "Fy1": q[SOLVER_OUT.fy11] + q[SOLVER_OUT.fy12],
        "Fy2": q[SOLVER_OUT.fy21] + q[SOLVER_OUT.fy22],
        "Mz2": (q[SOLVER_OUT.fx22] - q[SOLVER_OUT.fx21]) * c.t2 / 2.0,
    }


def steady_state(params: VehicleParams, *, ay: float | None = None, s: float | None = None,
                 u: float | None = None, delta: float | None = None, R: float | None = None,
                 differential: DifferentialKind = "locked", tyres: TyreKind = "nonlinear",
                 slips: SlipModel | None = None, mu: float = 1.0,
                 mz2_loads: bool = True) -> dict[str, float | bool | str]:
    """Solve one steady state (2.4) from any two of ay, s = l/R, u, delta, R [2.5, 2.6].

    Parameters
    ----------
    params : the vehicle.
    ay : lateral acceleration u r, m/s^2.   s : l/R (dimensionless).   u : forward speed,
        m/s.   delta : road-wheel steer angle, rad.   R : turning radius u/r, m.
        Exactly two must be given (s and R together are one quantity); all > 0 (left turn).
    differential, tyres, slips, mu, mz2_loads : model options (:class:`SteadyStateSolver`).

    Returns
    -------
    dict of :func:`outputs` (NaN where no steady state) plus ``valid`` and ``reason`` (text).
    """
    given = {k: v for k, v in {"ay": ay, "s": s, "u": u, "delta": delta, "R": R}.items()
             if v is not None}
    if len(given) != 2 or set(given) == {"s", "R"}:
        raise ValueError(f"steady_state needs exactly two of ay, s, u, delta, R (not s and R "
                         f"together), got {given}")
    for name, value in given.items():
        check_number("steady_state", name, value)
    l = check_vehicle(params).chassis.l  # noqa: E741
    if "u" in given and not given["u"] > 0:
        raise ValueError(f"steady_state.u = {given['u']!r} is invalid: expected a forward speed "
                         f"> 0 m/s (a left turn; mirror a right turn)")
    if "R" in given:
        if not given["R"] > 0:
            raise ValueError(f"R = {given['R']!r}: expected a turning radius > 0 m")
        given["s"] = l / given.pop("R")
    keys = frozenset(given)
    g = given
    if keys == {"ay", "s"}:
        mode, p1, p2 = MODE_AY_S, g["ay"], g["s"]
    elif keys == {"ay", "u"}:
        mode, p1, p2 = MODE_AY_S, g["ay"], l * g["ay"] / g["u"] ** 2
    elif keys == {"u", "s"}:
        mode, p1, p2 = MODE_AY_S, g["u"] ** 2 * g["s"] / l, g["s"]
    elif keys == {"u", "delta"}:
        mode, p1, p2 = MODE_U_DELTA, g["u"], g["delta"]
    elif keys == {"ay", "delta"}:
        mode, p1, p2 = MODE_AY_DELTA, g["ay"], g["delta"]
    else:  # {"s", "delta"}
        mode, p1, p2 = MODE_S_DELTA, g["s"], g["delta"]
    solver = SteadyStateSolver(params, differential, tyres, slips, mu, mz2_loads)
    sol = solver.solve(mode, float(p1), float(p2))
    out: dict[str, float | bool | str] = dict(outputs(sol.q, params))
    out["valid"] = sol.ok
    out["reason"] = REASONS[sol.reason]
    return out

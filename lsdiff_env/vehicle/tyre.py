"""Tyre force laws with combined slip: the isotropic Magic Formula [thesis 1.25-1.29,
4.6-4.10] and a saturating linear tyre, selected per axle by :class:`TyreModel`.

Slips are built from the contact-patch slip velocity so that a locked wheel (W -> 0) or a
car at standstill never divides by zero: with the wheel's rolling speed ``W R`` and the
slip velocity ``(vx - W R, vy)`` the theoretical slips [4.4, 4.5] are
``sx = (vx - W R) / den``, ``sy = vy / den`` with ``den = max(|W R|, V_REG)``: exactly the
thesis' slips while the wheel rolls faster than ``V_REG`` (1 m/s, :mod:`layout`); below it
the tyre becomes a stiff linear damper instead of a singularity (our low-speed treatment;
the environment ends episodes below about 2 m/s, where the slip formulas stop being
meaningful).
The force is ``-(s_vec / s) Ft(s)``: its direction tends to the slip velocity's, so a
locked, sliding wheel gets the finite force mu Fz opposing its sliding.

Every law is written as its secant stiffness Ft(s)/s; :func:`secant_stiffness` dispatches
on the model number that :class:`~lsdiff_env.vehicle.params.TyreParams` carries and
:func:`~lsdiff_env.vehicle.layout.pack_params` puts in the parameter row.  A new law is a
:class:`TyreModel` member, its secant-stiffness function and a branch in
:func:`secant_stiffness`.
"""

from __future__ import annotations

import math
from enum import IntEnum

from ._jit import jit


class TyreModel(IntEnum):
    """Force law of a tyre (the ``model`` field of ``TyreParams``)."""

    MAGIC_FORMULA = 0  #: isotropic Magic Formula [1.25-1.29] (default)
    SATURATING_LINEAR = 1  #: Ft = min(BCD s, mu Fz): the slip stiffness up to the friction limit


# plain ints for the compiled code
MAGIC_FORMULA, SATURATING_LINEAR = int(TyreModel.MAGIC_FORMULA), int(TyreModel.SATURATING_LINEAR)

MIN_FRICTION_SHARE = 0.1  # q1 Fz + q2 is clipped at this share of q2 beyond the tyre's load range


@jit
def peak_friction(fz: float, q1: float, q2: float) -> float:
    """Peak friction coefficient mu = q1 Fz + q2 at load ``fz`` (N) [1.26], clipped at
    :data:`MIN_FRICTION_SHARE` q2 beyond the tyre's load range (q1 Fz + q2 would reach 0)."""
    return max(q1 * fz + q2, MIN_FRICTION_SHARE * q2)


@jit
def slip_stiffness(fz: float, q3: float, q4: float) -> float:
    """Slip stiffness BCD = q3 sin(2 atan(Fz / q4)), N per unit slip [1.27]."""
    return q3 * math.sin(2.0 * math.atan(fz / q4))


@jit
def magic_formula(s: float, fz: float, mu_road: float, q1: float, q2: float, q3: float,
                  q4: float, c: float, e: float) -> float:
    """Secant stiffness Ft(s)/s in N per unit slip, for slip magnitude ``s`` >= 0.

    Ft = D sin(C atan(B s - E (B s - atan(B s)))) with D = mu_road (q1 Fz + q2) Fz and
    BCD = q3 sin(2 atan(Fz / q4)) [1.26, 1.27]; the road friction scale ``mu_road`` scales
    D only (the slip stiffness belongs to the tyre).  Returns BCD as s -> 0 (no 0/0) and 0
    for a lifted tyre (Fz <= 0) or a frictionless road (``mu_road`` <= 0).
    """
    if fz <= 0.0 or mu_road <= 0.0:
        return 0.0
    d = mu_road * peak_friction(fz, q1, q2) * fz
    bcd = slip_stiffness(fz, q3, q4)
    if s < 1e-9:
        return bcd
    b = bcd / (c * d)
    bs = b * s
    return d * math.sin(c * math.atan(bs - e * (bs - math.atan(bs)))) / s


@jit
def saturating_linear(s: float, fz: float, mu_road: float, q1: float, q2: float, q3: float,
                      q4: float) -> float:
    """Secant stiffness Ft(s)/s in N per unit slip of the saturating linear tyre.

    Ft = min(BCD s, D) with the Magic Formula's slip stiffness BCD [1.27] and peak force
    D = mu_road (q1 Fz + q2) Fz [1.26]: linear up to the friction limit, then sliding at it
    (no falling branch).  Returns BCD as s -> 0 and 0 for a lifted tyre or a frictionless
    road, like :func:`magic_formula`.
    """
    if fz <= 0.0 or mu_road <= 0.0:
        return 0.0
    bcd = slip_stiffness(fz, q3, q4)
    d = mu_road * peak_friction(fz, q1, q2) * fz
    if bcd * s <= d:
        return bcd
    return d / s


@jit
def secant_stiffness(model: int, s: float, fz: float, mu_road: float, q1: float, q2: float,
                     q3: float, q4: float, c: float, e: float) -> float:
    """Ft(s)/s (N per unit slip) of the force law ``model`` (a :class:`TyreModel` value)."""
    if model == SATURATING_LINEAR:
        return saturating_linear(s, fz, mu_road, q1, q2, q3, q4)
    return magic_formula(s, fz, mu_road, q1, q2, q3, q4, c, e)


@jit
def theoretical_slips(vx: float, vy: float, w: float, radius: float,
                      v_reg: float) -> tuple[float, float]:
    """Theoretical slips ``(sx, sy)`` [4.4, 4.5] of a wheel spinning at ``w`` (rad/s) whose
    contact point moves at ``(vx, vy)`` (m/s, wheel frame), with the module's
    regularised denominator max(|W R|, v_reg)."""
    wr = w * radius
    den = max(abs(wr), v_reg)
    return (vx - wr) / den, vy / den


@jit
def tyre_forces(vx: float, vy: float, w: float, radius: float, fz: float, mu_road: float,
                q1: float, q2: float, q3: float, q4: float, c: float, e: float,
                v_reg: float, model: int = MAGIC_FORMULA
                ) -> tuple[float, float, float, float, float]:
    """Forces of one tyre in its wheel frame.

    Parameters: contact-point velocity ``vx, vy`` (m/s, wheel frame), spin ``w`` (rad/s),
    rolling radius (m), load ``fz`` (N), road friction scale, the tyre's coefficients, the
    slip regularisation speed ``v_reg`` (m/s) and the force law ``model``
    (:class:`TyreModel`).

    Returns ``(fx, fy, sx, sy, k)``: forces (N), slips [4.4, 4.5] and
    ``k = (Ft/s) R / den`` (N s/rad), the secant estimate of d(fx)/d(w) that the integrator
    uses to treat the stiff wheel-spin mode implicitly.
    """
    sx, sy = theoretical_slips(vx, vy, w, radius, v_reg)
    s = math.sqrt(sx * sx + sy * sy)
    kt = secant_stiffness(model, s, fz, mu_road, q1, q2, q3, q4, c, e)
    return -kt * sx, -kt * sy, sx, sy, kt * radius / max(abs(w * radius), v_reg)

"""The observation in physical units: what a control unit's signal conditioning delivers.

The observation of ``LSDiffCorner-v0`` is normalised (see the table in
:class:`lsdiff_env.envs.LSDiffCornerEnv`). Rule-based controllers reason in SI units, so
:func:`signals` undoes the scaling, column by name (:data:`agents.base.OBS_INDEX`), for a
whole batch at once. Every entry is an array of shape ``(n,)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lsdiff_env.envs.kernel import BETA_SCALE, DW_SCALE, KAP_SCALE, R_SCALE, STEER_SCALE, V_SCALE
from lsdiff_env.vehicle import VehicleParams

from .base import OBS_INDEX

#: curvatures below this (1/m) count as a straight road when picking the turn direction
STRAIGHT_CURVATURE = 1.0e-3


@dataclass(frozen=True)
class Signals:
    """Measured signals of a batch of lanes (SI units, arrays of shape ``(n,)``).

    Attributes
    ----------
    u : vehicle speed estimate (m/s): the mean rim speed of the undriven front wheels.
    rim_21, rim_22 : rear-left and rear-right rim speeds W R2 (m/s).
    dw : rear speed difference (W22 - W21) R2 (m/s; > 0 when the right wheel is faster).
    yaw_rate : r (rad/s, + = left).
    ax, ay : accelerations of G (in g).
    sideslip : sideslip angle estimate beta = atan(v / u) (rad).
    steer : road-wheel steer angle delta (rad, + = left).
    throttle, brake : pedals, 0..1.
    p_share : applied clutch force / p_max.
    curvature : road curvature under the car, kappa (1/m, + = left).
    curvature_ahead : curvature 20 m ahead (1/m).
    turn : turn direction, +1 left, -1 right: the sign of the road's curvature here, or
        of 20 m ahead on a straight, or of the yaw rate where both are straight.
    """

    u: np.ndarray
    rim_21: np.ndarray
    rim_22: np.ndarray
    dw: np.ndarray
    yaw_rate: np.ndarray
    ax: np.ndarray
    ay: np.ndarray
    sideslip: np.ndarray
    steer: np.ndarray
    throttle: np.ndarray
    brake: np.ndarray
    p_share: np.ndarray
    curvature: np.ndarray
    curvature_ahead: np.ndarray
    turn: np.ndarray

    @property
    def path_yaw_rate(self) -> np.ndarray:
        """The yaw rate the road asks for, u kappa (rad/s)."""
        return self.u * self.curvature

    def yaw_excess(self, reference: np.ndarray) -> np.ndarray:
        """Yaw rate beyond ``reference`` in the turn's direction (rad/s; > 0: oversteer).

        ``turn x (r - r_ref)``: positive when the car rotates into the turn faster than the
        reference asks, negative when it rotates less (understeer).
        """
        return self.turn * (self.yaw_rate - reference)


def understeer_gradient(params: VehicleParams) -> float:
    """Linear understeer gradient K = m (a2 / C1 - a1 / C2) / l (s^2/m).

    C1, C2 are the axle cornering stiffnesses (N/rad): twice the tyre's slip stiffness
    [1.27] at the static wheel load (aero downforce left out).
    """
    ch, ty = params.chassis, params.tyres
    fz1, fz2 = params.static_loads()
    c1 = 2.0 * ty.front.slip_stiffness(fz1)
    c2 = 2.0 * ty.rear.slip_stiffness(fz2)
    return ch.m * (ch.a2 / c1 - ch.a1 / c2) / ch.l


def bicycle_yaw_rate(sig: Signals, params: VehicleParams) -> np.ndarray:
    """The steady-state linear bicycle model's yaw rate for the measured steer (rad/s):
    ``u delta / (l + K u^2)`` (K from :func:`understeer_gradient`)."""
    k = understeer_gradient(params)
    return sig.u * sig.steer / (params.chassis.l + k * sig.u**2)


def signals(obs: np.ndarray) -> Signals:
    """Physical signals of a float64 observation batch ``(n, n_obs)`` (see :class:`Signals`)."""
    col = {name: obs[:, i] for name, i in OBS_INDEX.items()}
    kappa = col["curvature_0m"] / KAP_SCALE
    kappa_ahead = col["curvature_20m"] / KAP_SCALE
    r = col["yaw_rate"] * R_SCALE
    turn = np.where(np.abs(kappa) > STRAIGHT_CURVATURE, np.sign(kappa),
                    np.where(np.abs(kappa_ahead) > STRAIGHT_CURVATURE, np.sign(kappa_ahead),
                             np.where(r >= 0.0, 1.0, -1.0)))
    return Signals(
        u=0.5 * (col["wheel_speed_11"] + col["wheel_speed_12"]) * V_SCALE,
        rim_21=col["wheel_speed_21"] * V_SCALE, rim_22=col["wheel_speed_22"] * V_SCALE,
        dw=col["rear_speed_difference"] * DW_SCALE, yaw_rate=r,
        ax=col["accel_x"], ay=col["accel_y"],
        sideslip=col["sideslip_estimate"] * BETA_SCALE, steer=col["steer"] * STEER_SCALE,
        throttle=col["throttle"], brake=col["brake"], p_share=col["p"],
        curvature=kappa, curvature_ahead=kappa_ahead, turn=turn)

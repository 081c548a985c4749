"""The rule-based eLSD control unit: a phase state machine with per-phase clutch laws.

Design (as a chassis engineer organises a production differential controller: a lock
calculation from the driver's pedals and steering, slip control on the wheel-speed
difference, and overrides; the thesis' chapters 2 and 4 give the physics):

**Why the phases.** The clutch always sends torque to the slower rear wheel (section 4.4).
In a corner the outer wheel is the faster one while the tyres grip, so a locked axle
sends drive to the inner wheel and its yaw moment ``(Fx22 - Fx21) t2 / 2`` opposes the
turn: the car understeers (section 2.2). Once the inner wheel spins (it is unloaded by the
lateral load transfer), the outer one is the slower and locking turns the wasted spin into
drive (section 4.6, Figs. 4.9-4.12) but now pushes the car into the turn. What p should be
therefore depends on where the car is in the corner, which the unit infers from its
sensors:

* ``STRAIGHT``: no curvature under the car, no lateral acceleration, no pedal that
  matters: a light preload (``straight_share``) keeps the clutch ready without cost.
* ``BRAKING``: brake pedal above ``brake_on`` (released below ``brake_off``). A locked
  axle resists yaw and keeps the rear wheels' braking forces together: enough locking for
  stability, ``braking_share`` at least, or the torque that holds the axle locked.
* ``TURN_IN``: a corner begins (curvature or lateral acceleration above their ``_on``
  thresholds) and the yaw rate has not yet reached ``turn_in_settle`` of the road's u kappa
  (at most ``turn_in_max`` s): release to ``turn_in_share`` so that the locked axle's
  understeer moment does not fight the turn-in.
* ``MID_CORNER``: in the corner, yaw rate built up, off the throttle: a light preload
  ``mid_corner_share``.
* ``TRACTION``: throttle above ``throttle_on`` (released below ``throttle_off``), brake
  released: slip control. The rear speed difference that the corner's geometry does not
  explain, ``spin = |(W22 - W21) R2 - r t2|`` (m/s), is held near the target
  ``spin_target + spin_target_throttle x throttle`` by a PI law on the locking demand
  (proportional band ``spin_band``, integral gain ``traction_ki``, starting at
  ``traction_start`` on entry), and the demand scales the lock share below; the demand
  may grow past 1, up to what clamps at p_max, where the wheel keeps spinning (the lock
  estimate knows only ``mu_road``: a wheel on a slipperier half needs more).
* ``OVERRIDE`` (stability): while the car yaws into the turn faster than the road asks,
  ``turn x (r - u kappa) > yaw_excess_on`` (on a straight the road asks for no yaw rate,
  so any rotation counts: a tail that steps out on the exit straight is caught too; the
  steer's bicycle-model reference is no use here, as the driver counter-steers at small
  sideslip), or its sideslip exceeds ``sideslip_on``, the law depends on what the
  clutch's yaw moment would do. Slipping, it acts toward the slower wheel: with the outer
  wheel faster, locking gives a moment against the turn and the unit locks in proportion
  to the excess; with the inner wheel faster (power oversteer on a spinning inner wheel)
  locking would push the car further into the slide and the unit releases. With the axle
  already locked (|W22 - W21| R2 below ``LOCKED_DW``) the moment has the sign of the lock
  torque estimate (eq. 4.33): on split friction the locked axle drives the grippy wheel
  and yaws the car toward the slippery side, and the unit releases. Under power (throttle
  above ``throttle_off``) it releases whatever the moment: the drive a clutch adds at the
  rear costs the rear tyres side force (combined slip), which a sliding tail cannot spare.

Entering a phase needs its ``_on`` condition, staying in it only the weaker ``_off`` one
(hysteresis). Priorities: override, braking, traction, turn-in, mid-corner, straight. A
phase of higher priority takes over as soon as its condition holds; the unit falls back to
a lower one only after the current phase's own condition has been false for ``dwell`` s
(an off-delay that rides over the driver's throttle blips while braking), and the
override lasts ``override_dwell`` s at least.

**The lock torque (thesis eq. 4.33/4.35).** With the axle locked (W21 = W22) the clutch
must carry ``Tf = (Fx22 - Fx21 + (Mb22 - Mb21) / R2) R2 hd / ld``; it stays locked while
``|Tf| <= ks p``. The unit estimates the rear tyre forces the axle would have locked
(:func:`lock_torque_estimate`) and sets ``p = lock_margin x |Tf| / ks + lock_floor x
p_max`` when it wants the axle locked: just above what the clutch must carry, so the
hydraulics never clamp harder (and the lock never engages harder) than needed.

All thresholds and gains are in :class:`StateMachineParams` (units in its docstring);
the defaults come from ``agents/tuned/state_machine.json``, written by
``benchmarks/tune_controllers.py`` (CMA-ES on the tuning seeds only). The vehicle's
parameters (a preset name or a :class:`~lsdiff_env.vehicle.VehicleParams`) are the unit's
calibration.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from lsdiff_env.vehicle import TyreParams, VehicleParams
from lsdiff_env.vehicle.params import G_ACC
from lsdiff_env.vehicle.tyre import MIN_FRICTION_SHARE

from .base import Controller, share_to_action
from .baselines import _vehicle
from .bench.suite import SUITE_IDS
from .signals import Signals, signals

logger = logging.getLogger(__name__)

#: the phases, in the order of the state's phase column
PHASES: tuple[str, ...] = ("straight", "braking", "turn_in", "mid_corner", "traction",
                           "override")
STRAIGHT, BRAKING, TURN_IN, MID_CORNER, TRACTION, OVERRIDE = range(len(PHASES))
#: columns of the per-lane state array (n, N_STATE)
PHASE, TIME_IN_PHASE, OFF_TIME, DEMAND = range(4)
N_STATE = 4
#: priority of each phase (a higher one takes over at once; a lower one after the off-delay)
_RANK = np.array([0, 4, 2, 1, 3, 5])

#: least lock share the traction law's demand is scaled against (bounds its integral)
MIN_LOCK_SHARE = 0.05
#: rear speed difference (m/s) below which the unit takes the axle as locked
LOCKED_DW = 0.05

TUNED_FILE = Path(__file__).with_name("tuned") / "state_machine.json"
#: per-scenario refinements of the tuned parameters (``tune_controllers.py --per-id``)
PER_ID_FILE = Path(__file__).with_name("tuned") / "state_machine_per_id.json"


@dataclass(frozen=True)
class StateMachineParams:
    """Every threshold and gain of :class:`StateMachine` (units in brackets).

    Phase detection:
        brake_on, brake_off [pedal 0..1]: enter / leave ``BRAKING``.
        throttle_on, throttle_off [0..1]: enter / leave ``TRACTION``.
        curvature_on, curvature_off [1/m]: road curvature under the car that starts /
            ends a corner (either this or the lateral acceleration).
        lateral_accel_on, lateral_accel_off [g]: lateral acceleration that starts / ends
            a corner.
        turn_in_settle [-]: ``|r| / |u kappa|`` at which turn-in is over.
        turn_in_max [s]: longest turn-in.
        yaw_excess_on, yaw_excess_off [rad/s]: yaw rate beyond u kappa (into the turn)
            that starts / ends the override.
        sideslip_on, sideslip_off [rad]: sideslip that starts / ends the override.
        dwell [s]: off-delay: how long a phase's condition must have been false before
            an ordinary change.
        override_dwell [s]: minimum time in the override.
    Laws (shares are p / p_max in [0, 1]):
        straight_share, turn_in_share, mid_corner_share [-]: preloads of those phases.
        braking_share [-]: least share while braking.
        spin_target [m/s]: unexplained rear speed difference the traction law holds at
            zero throttle; spin_target_throttle [m/s per unit throttle] its growth.
        spin_band [m/s]: proportional band of the traction law (demand 1 at
            target + band).
        traction_ki [1/s]: integral gain of the locking demand (per band-width of error).
        traction_start [-]: locking demand on entering ``TRACTION``.
        override_gain [-]: locking demand per unit of override severity (the larger of
            excess / yaw_excess_on and |beta| / sideslip_on, >= 1 on entry).
        lock_margin [-]: p over the estimated lock torque's clamp force, when locking.
        lock_floor [-]: share added to the lock estimate: its error allowance, and what
            the estimate cannot know (a wheel on a lower-friction patch than mu_road).
    Calibration:
        dt [s]: the unit's loop period (the environment's control step).
        mu_road [-]: road friction scale the tyre-force estimate assumes.
    """

    brake_on: float = 0.05
    brake_off: float = 0.02
    throttle_on: float = 0.3
    throttle_off: float = 0.2
    curvature_on: float = 1.0 / 150.0
    curvature_off: float = 1.0 / 250.0
    lateral_accel_on: float = 0.3
    lateral_accel_off: float = 0.15
    turn_in_settle: float = 0.85
    turn_in_max: float = 1.0
    yaw_excess_on: float = 0.20
    yaw_excess_off: float = 0.10
    sideslip_on: float = 0.20
    sideslip_off: float = 0.12
    dwell: float = 0.10
    override_dwell: float = 0.20
    straight_share: float = 0.1
    turn_in_share: float = 0.0
    mid_corner_share: float = 0.0
    braking_share: float = 0.2
    spin_target: float = 0.0
    spin_target_throttle: float = 0.0
    spin_band: float = 0.5
    traction_ki: float = 5.0
    traction_start: float = 1.0
    override_gain: float = 1.0
    lock_margin: float = 1.2
    lock_floor: float = 0.2
    dt: float = 0.02
    mu_road: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not np.all(np.isfinite(v)) or np.any(np.asarray(v) < 0.0):
                raise ValueError(f"StateMachineParams.{f.name} = {v!r} is invalid: expected a "
                                 f"finite number >= 0 (see the docstring for its unit)")
        for on, off in (("brake_on", "brake_off"), ("throttle_on", "throttle_off"),
                        ("curvature_on", "curvature_off"),
                        ("lateral_accel_on", "lateral_accel_off"),
                        ("yaw_excess_on", "yaw_excess_off"), ("sideslip_on", "sideslip_off")):
            if np.any(np.asarray(getattr(self, off)) > np.asarray(getattr(self, on))):
                raise ValueError(f"StateMachineParams: {off} = {getattr(self, off)!r} exceeds "
                                 f"{on} = {getattr(self, on)!r}; the hysteresis needs "
                                 f"{off} <= {on}")
        for name in ("straight_share", "turn_in_share", "mid_corner_share", "braking_share",
                     "traction_start", "lock_floor"):
            if np.any(np.asarray(getattr(self, name)) > 1.0):
                raise ValueError(f"StateMachineParams.{name} = {getattr(self, name)!r} is a "
                                 f"clutch force share: expected a value in [0, 1]")
        for name in ("dt", "spin_band", "yaw_excess_on", "sideslip_on"):
            if np.any(np.asarray(getattr(self, name)) <= 0.0):
                raise ValueError(f"StateMachineParams.{name} = {getattr(self, name)!r} must be "
                                 f"> 0")

    @classmethod
    def tuned(cls, path: Path | str = TUNED_FILE) -> StateMachineParams:
        """The parameters of ``path`` (the tuning script's output) over the defaults.

        A missing file gives the class defaults (with a log warning)."""
        path = Path(path)
        if not path.exists():
            logger.warning("no tuned state-machine parameters at %s: using the defaults",
                           path)
            return cls()
        data = json.loads(path.read_text())
        return replace(cls(), **data["params"])

    @classmethod
    def tuned_for(cls, env_id: str, path: Path | str = PER_ID_FILE,
                  base: Path | str = TUNED_FILE) -> StateMachineParams:
        """The parameters tuned for scenario ``env_id`` (``path``, written by
        ``tune_controllers.py --per-id``) over :meth:`tuned` (``base``); :meth:`tuned`
        alone where ``path`` is missing or has no entry for ``env_id``."""
        if env_id not in SUITE_IDS:
            raise ValueError(f"state_machine: env_id = {env_id!r} is not a registered id: "
                             f"choose one of {', '.join(SUITE_IDS)}")
        params = cls.tuned(base)
        path = Path(path)
        table = json.loads(path.read_text()).get("per_id", {}) if path.exists() else {}
        if env_id not in table:
            logger.info("no state-machine parameters tuned for %s in %s: the suite-wide "
                        "ones", env_id, path)
            return params
        return replace(params, **table[env_id]["params"])

    def to_dict(self) -> dict[str, float]:
        """The parameters as a plain dict (JSON-ready)."""
        return {k: float(v) for k, v in asdict(self).items()}


def tyre_estimate(tyre: TyreParams, fz: np.ndarray,
                  mu_road: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Slip stiffness BCD (N per unit slip, [1.27]) and peak friction force mu_road mu Fz
    (N, [1.26]) of a tyre at loads ``fz`` (N), vectorised: the values of
    :meth:`TyreParams.slip_stiffness` and :meth:`TyreParams.friction` (its clip beyond the
    load range included); a lifted wheel gets zero of both."""
    fz = np.maximum(fz, 0.0)
    stiffness = tyre.q3 * np.sin(2.0 * np.arctan(fz / tyre.q4))
    mu = np.maximum(tyre.q1 * fz + tyre.q2, MIN_FRICTION_SHARE * tyre.q2)
    return stiffness, mu_road * mu * fz


def lock_torque_estimate(sig: Signals, vehicle: VehicleParams,
                         mu_road: float = 1.0) -> np.ndarray:
    """Clutch torque Tf (N m at the pinion) that would hold the rear axle locked [4.33, 4.35].

    ``Tf = (Fx22 - Fx21 + (Mb22 - Mb21) / R2) R2 hd / ld``. The rear brakes act equally on
    both wheels, so the brake term is zero; the tyre forces are estimated for the axle
    locked at the mean rim speed ``V = (V21 + V22) / 2`` (what locking conserves):

    * loads: static + longitudinal transfer ``m h ax / (2 l)`` + rear downforce, -/+ the
      lateral transfer ``m B2 ay`` [4.11-4.15] (inner wheel unloaded);
    * lateral forces: the rear axle's share ``m ay a1 / l`` of the lateral force, split
      in proportion to the loads;
    * longitudinal forces: linear in the theoretical slip [4.4],
      ``Fx2j = BCD(Fz2j) (V - vx2j) / max(V, 1 m/s)`` with the contact speeds
      ``vx21,22 = u -/+ r t2 / 2``, clipped to the friction circle
      ``sqrt((mu Fz2j)^2 - Fy2j^2)``.

    Returns Tf of each lane (N m); ``|Tf| / ks`` is the clamp force the lock needs.
    """
    ch, ae, ty, df = vehicle.chassis, vehicle.aero, vehicle.tyres.rear, vehicle.differential
    ax, ay = sig.ax * G_ACC, sig.ay * G_ACC
    down = ae.half_rho_s * ae.cz * sig.u**2
    fz_rear = ch.m * G_ACC * ch.a1 / (2.0 * ch.l) + ch.m * ch.h * ax / (2.0 * ch.l) \
        + 0.5 * (1.0 - ae.balance) * down
    dfz2 = ch.m * ch.load_transfer[1] * ay
    fz21, fz22 = np.maximum(fz_rear - dfz2, 0.0), np.maximum(fz_rear + dfz2, 0.0)
    fz_sum = np.maximum(fz21 + fz22, 1.0)
    fy2 = ch.m * ay * ch.a1 / ch.l
    v_lock = 0.5 * (sig.rim_21 + sig.rim_22)
    den = np.maximum(np.abs(v_lock), 1.0)
    forces = []
    for fz, vx in ((fz21, sig.u - sig.yaw_rate * ch.t2 / 2.0),
                   (fz22, sig.u + sig.yaw_rate * ch.t2 / 2.0)):
        stiffness, friction = tyre_estimate(ty, fz, mu_road)
        fy = fy2 * fz / fz_sum
        cap = np.sqrt(np.maximum(friction**2 - fy**2, 0.0))
        forces.append(np.clip(stiffness * (v_lock - vx) / den, -cap, cap))
    fx21, fx22 = forces
    return (fx22 - fx21) * ty.radius * df.hd / df.ld


class StateMachine(Controller):
    """The rule-based eLSD control unit (design in the module docstring).

    Parameters
    ----------
    params : a :class:`StateMachineParams`; None loads the tuned defaults
        (``agents/tuned/state_machine.json``, refined for ``env_id`` if given).
    vehicle : preset name or VehicleParams: the unit's calibration (lock torque estimate).
    env_id : the scenario whose calibration to load (:meth:`StateMachineParams.tuned_for`),
        as the phase rule loads its threshold tuned for it; only with ``params=None``.
    **overrides : individual :class:`StateMachineParams` fields on top of ``params``.

    Notes
    -----
    The state is a float array ``(n, 4)``: phase index (:data:`PHASES`), time in the phase
    (s), time since the phase's own condition last held (s) and the traction law's
    locking demand.
    """

    name = "state_machine"

    def __init__(self, params: StateMachineParams | None = None,
                 vehicle: str | VehicleParams = "sports", env_id: str | None = None,
                 **overrides: float) -> None:
        if params is not None and env_id is not None:
            raise ValueError(f"state_machine: pass params or env_id = {env_id!r} (its tuned "
                             f"calibration), not both")
        if params is not None:
            base = params
        elif env_id is not None:
            base = StateMachineParams.tuned_for(env_id)
        else:
            base = StateMachineParams.tuned()
        valid = {f.name for f in fields(StateMachineParams)}
        bad = sorted(set(overrides) - valid)
        if bad:
            raise ValueError(f"state_machine takes no parameter {', '.join(map(repr, bad))}: "
                             f"valid are params, vehicle, env_id and the StateMachineParams "
                             f"fields "
                             f"{', '.join(sorted(valid))}")
        self.params = replace(base, **overrides) if overrides else base
        self.vehicle = _vehicle(vehicle)

    def initial_state(self, n: int) -> np.ndarray:
        state = np.zeros((n, N_STATE))
        state[:, PHASE] = STRAIGHT
        return state

    def reset_lanes(self, state: np.ndarray, lanes: np.ndarray) -> np.ndarray:
        state = self._check_state(state, lanes.shape[0]).copy()
        state[lanes] = self.initial_state(int(lanes.sum()))
        return state

    @staticmethod
    def _check_state(state: Any, n: int) -> np.ndarray:
        s = np.asarray(state, dtype=np.float64)
        if s.shape != (n, N_STATE):
            raise ValueError(f"state_machine state has shape {s.shape}: expected ({n}, "
                             f"{N_STATE}), the "
                             f"state its predict returned for this batch (or None)")
        return s

    def phases(self, state: np.ndarray) -> list[str]:
        """Phase names of the lanes of ``state``."""
        return [PHASES[int(k)] for k in np.asarray(state)[:, PHASE]]

    def act(self, obs: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        q = self.params
        sig = signals(obs)
        state = self._check_state(state, obs.shape[0]).copy()
        phase = state[:, PHASE].astype(int)
        t_in = state[:, TIME_IN_PHASE] + q.dt

        # yaw rate beyond the road's, into the turn (on a straight the road asks for none)
        excess = sig.yaw_excess(sig.path_yaw_rate)
        beta = np.abs(sig.sideslip)
        kappa, ay = np.abs(sig.curvature), np.abs(sig.ay)
        in_phase = [phase == k for k in range(len(PHASES))]
        in_corner = in_phase[TURN_IN] | in_phase[MID_CORNER]

        # entry (``_on``) or, in the phase, keep (``_off``) conditions: the hysteresis
        override = np.where(in_phase[OVERRIDE],
                            (excess > q.yaw_excess_off) | (beta > q.sideslip_off),
                            (excess > q.yaw_excess_on) | (beta > q.sideslip_on))
        braking = np.where(in_phase[BRAKING], sig.brake > q.brake_off, sig.brake > q.brake_on)
        traction = np.where(in_phase[TRACTION], sig.throttle > q.throttle_off,
                            sig.throttle > q.throttle_on) & (sig.brake <= q.brake_off)
        cornering = np.where(in_corner,
                             (kappa > q.curvature_off) | (ay > q.lateral_accel_off),
                             (kappa > q.curvature_on) | (ay > q.lateral_accel_on))
        settled = np.abs(sig.yaw_rate) >= q.turn_in_settle * np.abs(sig.path_yaw_rate)
        turning_in = cornering & ~in_phase[MID_CORNER] & ~settled \
            & ~(in_phase[TURN_IN] & (t_in >= q.turn_in_max))
        mid = cornering & ~turning_in
        wanted = np.select([override, braking, traction, turning_in, mid],
                           [OVERRIDE, BRAKING, TRACTION, TURN_IN, MID_CORNER], STRAIGHT)
        # off-delay: time since the current phase's own condition last held
        holds = np.choose(phase, [wanted == STRAIGHT, braking, turning_in, mid, traction,
                                  override])
        t_off = np.where(holds, 0.0, state[:, OFF_TIME] + q.dt)
        higher = _RANK[wanted] > _RANK[phase]
        min_time = np.where(in_phase[OVERRIDE], q.override_dwell, 0.0)
        change = (wanted != phase) & (t_in >= min_time) & (higher | (t_off >= q.dwell))
        phase = np.where(change, wanted, phase)
        t_in = np.where(change, 0.0, t_in)
        t_off = np.where(change, 0.0, t_off)
        demand = np.where(change & (phase == TRACTION), q.traction_start, state[:, DEMAND])

        dif = self.vehicle.differential
        tf = lock_torque_estimate(sig, self.vehicle, q.mu_road)
        lock = np.clip(q.lock_margin * np.abs(tf) / (dif.ks * dif.p_max) + q.lock_floor,
                       0.0, 1.0)

        # traction: PI on the rear speed difference the corner's geometry does not explain;
        # the demand scales the lock estimate and may exceed 1 (up to what clamps at
        # p_max) where the wheel keeps spinning: the estimate knows only mu_road, and a
        # wheel on a slipperier patch (split friction) needs more than it says
        spin = np.abs(sig.dw - sig.yaw_rate * self.vehicle.chassis.t2)
        error = (spin - (q.spin_target + q.spin_target_throttle * sig.throttle)) / q.spin_band
        full = 1.0 / np.maximum(lock, MIN_LOCK_SHARE)  # the demand that clamps at p_max
        demand = np.where(phase == TRACTION,
                          np.clip(demand + q.traction_ki * q.dt * error, 0.0, full), demand)
        traction_share = np.maximum(q.mid_corner_share,
                                    np.clip((demand + error) * lock, 0.0, 1.0))

        # override: lock where the clutch's yaw moment opposes the excess. Slipping, the
        # clutch drives the slower wheel (moment sign -sign(dw)); locked, the axle's moment
        # has the sign of the lock torque Tf ~ Fx22 - Fx21 (eq. 4.33)
        severity = np.maximum(excess / q.yaw_excess_on, beta / q.sideslip_on)
        moment = np.where(np.abs(sig.dw) > LOCKED_DW, -np.sign(sig.dw), np.sign(tf))
        # under power the drive the clutch adds at the rear costs the rear tyres side force
        # (combined slip, section 3): there it releases whatever the moment
        helps = ((excess > 0.0) == (sig.turn * moment < 0.0)) & (sig.throttle <= q.throttle_off)
        override_share = np.where(helps, np.clip(q.override_gain * severity, 0.0, 1.0) * lock,
                                  0.0)

        share = np.choose(phase, [np.full_like(lock, q.straight_share),
                                  np.maximum(q.braking_share, lock),
                                  np.full_like(lock, q.turn_in_share),
                                  np.full_like(lock, q.mid_corner_share),
                                  traction_share, override_share])
        state[:, PHASE], state[:, TIME_IN_PHASE] = phase, t_in
        state[:, OFF_TIME], state[:, DEMAND] = t_off, demand
        return share_to_action(share), state

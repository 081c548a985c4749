"""Simple controllers: constants, the phase rule and two few-line feedback laws.

Every controller here is stateless and vectorised over the batch; it reads the observation
by entry name (:func:`agents.signals.signals`) and nothing else. The clutch command is the
force share ``p / p_max`` in [0, 1], mapped to the action by
:func:`agents.base.share_to_action`.

* :class:`ConstantController` (``open`` p = 0, ``locked`` p = p_max, ``passive`` a constant
  preload): the passive differentials every eLSD is compared against.
* :class:`PhaseRule` (``phase_rule``): "light in the corner, locking on the throttle".
* :class:`SlipFeedback` (``slip_feedback``): on the throttle, lock in proportion to the rear
  wheels' speed difference; release while the car yaws faster than the road asks.
* :class:`YawFeedback` (``yaw_feedback``): a classic yaw-rate-error law with a gain
  schedule on speed and throttle.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from lsdiff_env.validation import check_non_negative, check_unit_interval
from lsdiff_env.vehicle import VehicleParams, get_preset

from .base import Controller, share_to_action
from .signals import bicycle_yaw_rate, signals

#: the tuning script's outputs (``benchmarks/tune_controllers.py``)
TUNED_DIR = Path(__file__).with_name("tuned")
PHASE_RULE_FILE = TUNED_DIR / "phase_rule.json"
SLIP_FEEDBACK_FILE = TUNED_DIR / "slip_feedback.json"
#: the file of per-id tuned throttle thresholds of each threshold rule
THRESHOLD_FILES = {"phase_rule": PHASE_RULE_FILE, "slip_feedback": SLIP_FEEDBACK_FILE}
DEFAULT_THROTTLE_ON = 0.3


def _check_share(name: str, value: float) -> float:
    """``value`` as a clutch force share p / p_max in [0, 1] (ValueError naming ``name``)."""
    return check_unit_interval(name, value, "a clutch force share p / p_max")


def _vehicle(vehicle: str | VehicleParams) -> VehicleParams:
    """A preset name or VehicleParams -> VehicleParams (ValueError for anything else)."""
    if isinstance(vehicle, VehicleParams):
        return vehicle
    if isinstance(vehicle, str):
        return get_preset(vehicle)
    raise ValueError(f"vehicle = {vehicle!r} is invalid: expected a preset name or a "
                     f"VehicleParams")


class ConstantController(Controller):
    """A passive differential: a constant clutch force ``p = share x p_max``.

    Parameters
    ----------
    share : p / p_max in [0, 1]; 0 is an open differential, 1 (nearly) a locked one.
    """

    name = "passive"

    def __init__(self, share: float = 0.0) -> None:
        self.share = _check_share("share", share)

    def act(self, obs: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        return share_to_action(np.full(obs.shape[0], self.share)), state

    def __repr__(self) -> str:
        return f"ConstantController(share={self.share:g})"


def open_differential() -> ConstantController:
    """``open``: p = 0, equal torques to both rear wheels."""
    ctrl = ConstantController(0.0)
    ctrl.name = "open"
    return ctrl


def locked_differential() -> ConstantController:
    """``locked``: p = p_max, the clutch carries all it can."""
    ctrl = ConstantController(1.0)
    ctrl.name = "locked"
    return ctrl


#: throttle thresholds a phase rule is tuned over (benchmarks/tune_controllers.py, headroom.py)
THROTTLE_GRID: tuple[float, ...] = (0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4,
                                    0.45, 0.5, 0.6)


class PhaseRule(Controller):
    """"Light in the corner, locking on the throttle".

    ``p = lock x p_max`` once the driver is on the throttle (above ``throttle_on``) with the
    brake released, ``p = light x p_max`` otherwise. It encodes the thesis' trade-off
    (section 2.2, 4.6) with the driver's pedals alone: a locked axle makes the car
    understeer in the corner, an open one lets the unloaded inner wheel spin on the exit.

    Parameters
    ----------
    light : p / p_max off the throttle, in [0, 1].
    lock : p / p_max on the throttle, in [0, 1].
    throttle_on : throttle (0..1) above which the rule locks; None: the value tuned for
        ``env_id`` (``agents/tuned/phase_rule.json``), or 0.3 without ``env_id``.
    env_id : the scenario id whose tuned threshold to use (with ``throttle_on=None``).
    """

    name = "phase_rule"

    def __init__(self, light: float = 0.0, lock: float = 1.0, throttle_on: float | None = None,
                 env_id: str | None = None) -> None:
        self.light = _check_share("light", light)
        self.lock = _check_share("lock", lock)
        self.throttle_on = throttle_for(self.name, throttle_on, env_id)

    def act(self, obs: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        sig = signals(obs)
        on_throttle = (sig.throttle > self.throttle_on) & (sig.brake <= 0.0)
        return share_to_action(np.where(on_throttle, self.lock, self.light)), state


def tuned_throttle_on(env_id: str, rule: str = "phase_rule") -> float:
    """The throttle threshold of ``rule`` tuned for ``env_id`` (from its
    :data:`THRESHOLD_FILES` entry)."""
    path = THRESHOLD_FILES[rule]
    if not path.exists():
        raise ValueError(f"no tuned {rule} thresholds at {path}: run "
                         f"benchmarks/tune_controllers.py --controller {rule}")
    table = json.loads(path.read_text())["throttle_on"]
    if env_id not in table:
        raise ValueError(f"{rule}: no tuned throttle_on for env_id {env_id!r} in {path}; "
                         f"tuned ids: {', '.join(table)}")
    return float(table[env_id])


def throttle_for(rule: str, throttle_on: float | None, env_id: str | None) -> float:
    """A threshold rule's ``throttle_on``: as given, else tuned for ``env_id``
    (:data:`THRESHOLD_FILES`), else :data:`DEFAULT_THROTTLE_ON`."""
    if throttle_on is None:
        throttle_on = (DEFAULT_THROTTLE_ON if env_id is None
                       else tuned_throttle_on(env_id, rule))
    elif env_id is not None:
        raise ValueError(f"{rule}: pass throttle_on = {throttle_on!r} or env_id = "
                         f"{env_id!r} (its tuned threshold), not both")
    return check_unit_interval("throttle_on", throttle_on, "a throttle pedal position")


class SlipFeedback(Controller):
    """State feedback on the rear speed difference, released by a yaw-rate excess.

    On the throttle (above ``throttle_on``, brake released) the clutch force share is::

        p / p_max = light + gain x |W22 - W21| R2

    the spinning inner wheel is what a locked axle would turn into drive, so the lock grows
    with its slip. While the car yaws faster than the road asks,
    ``turn x (r - u kappa) > yaw_margin`` (u the mean front rim speed, kappa the road's
    curvature under the car, turn the corner's direction), the clutch releases to ``light``:
    a locked axle under power then pushes the car further into a slide. Off the throttle
    ``p = light x p_max``.

    Parameters
    ----------
    gain : share per m/s of rear speed difference (1 / (m/s)).
    light : share off the throttle and while yawing too fast, in [0, 1].
    throttle_on : throttle (0..1) above which the feedback acts; None: the value tuned for
        ``env_id`` (``agents/tuned/slip_feedback.json``), or 0.3 without ``env_id``.
    yaw_margin : yaw-rate excess (rad/s) above which the clutch releases.
    env_id : the scenario id whose tuned threshold to use (with ``throttle_on=None``).
    """

    name = "slip_feedback"

    def __init__(self, gain: float = 2.0, light: float = 0.0, throttle_on: float | None = None,
                 yaw_margin: float = 0.2, env_id: str | None = None) -> None:
        self.gain = check_non_negative("gain", gain, "1/(m/s)")
        self.light = _check_share("light", light)
        self.throttle_on = throttle_for(self.name, throttle_on, env_id)
        self.yaw_margin = check_non_negative("yaw_margin", yaw_margin, "rad/s")

    def act(self, obs: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        sig = signals(obs)
        on_throttle = (sig.throttle > self.throttle_on) & (sig.brake <= 0.0)
        yawing_too_fast = sig.yaw_excess(sig.path_yaw_rate) > self.yaw_margin
        lock = self.light + self.gain * np.abs(sig.dw)
        share = np.where(on_throttle & ~yawing_too_fast, lock, self.light)
        return share_to_action(share), state


class YawFeedback(Controller):
    """A classic yaw-rate-error law with a gain schedule on speed and throttle.

    Reference yaw rate (``reference``):

    * ``"path"``: the road's, ``r_ref = u kappa``;
    * ``"bicycle"``: the steady-state linear bicycle model's response to the road-wheel
      steer, ``r_ref = u delta / (l + K u^2)`` (l the wheelbase, K the linear understeer
      gradient, :func:`agents.signals.bicycle_yaw_rate`).

    The error ``e = turn x (r - r_ref)`` (rad/s) is positive when the car oversteers (yaws
    into the turn faster than the reference) and negative when it understeers. The law::

        p / p_max = base + k_u(u) x (k_over x max(e, 0) - k_under x max(-e, 0))
        base      = lock_throttle x throttle     (brake released; 0 while braking)
        k_u(u)    = min(u / u_full, 1)           (no authority at walking pace)

    The eLSD's yaw moment (section 2.2) opposes the yaw rate while the outer wheel turns
    faster than the inner one, so locking damps oversteer and releasing frees an
    understeering car; the throttle term is the traction lock every production controller
    starts from. Clipped to [0, 1].

    Parameters
    ----------
    k_over : share per rad/s of oversteer error.
    k_under : share per rad/s of understeer error.
    lock_throttle : share per unit throttle (traction lock), >= 0.
    u_full : speed (m/s) from which the yaw gains act fully.
    reference : ``"path"`` or ``"bicycle"``.
    vehicle : preset name or VehicleParams (the bicycle reference's calibration).
    """

    name = "yaw_feedback"
    REFERENCES = ("path", "bicycle")

    def __init__(self, k_over: float = 0.5, k_under: float = 2.0, lock_throttle: float = 1.0,
                 u_full: float = 15.0, reference: str = "path",
                 vehicle: str | VehicleParams = "sports") -> None:
        self.k_over = check_non_negative("k_over", k_over, "1/(rad/s)")
        self.k_under = check_non_negative("k_under", k_under, "1/(rad/s)")
        self.lock_throttle = check_non_negative("lock_throttle", lock_throttle,
                                                "share per unit throttle")
        self.u_full = check_non_negative("u_full", u_full, "m/s", allow_zero=False)
        if reference not in self.REFERENCES:
            raise ValueError(f"reference = {reference!r} is unknown: choose one of "
                             f"{', '.join(self.REFERENCES)}")
        self.reference = reference
        self.vehicle = _vehicle(vehicle)

    def reference_yaw_rate(self, sig: Any) -> np.ndarray:
        """The reference yaw rate (rad/s) of the batch (see the class docstring)."""
        if self.reference == "path":
            return sig.path_yaw_rate
        return bicycle_yaw_rate(sig, self.vehicle)

    def act(self, obs: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        sig = signals(obs)
        e = sig.yaw_excess(self.reference_yaw_rate(sig))
        k_u = np.minimum(sig.u / self.u_full, 1.0)
        base = np.where(sig.brake > 0.0, 0.0, self.lock_throttle * sig.throttle)
        share = base + k_u * (self.k_over * np.maximum(e, 0.0)
                              - self.k_under * np.maximum(-e, 0.0))
        return share_to_action(share), state


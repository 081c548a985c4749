"""The per-episode draw of a scenario, and the physics that sizes its road.

:func:`draw_scenario` draws one episode's :class:`Scenario` (corner, road, driver, actuator
and sensor settings) from a random generator and a set of options.  The options are read
through the :class:`ScenarioOptions` protocol (the attributes the draw uses), so this layer
knows nothing of the environment that validates them
(:class:`lsdiff_env.envs.config.CornerConfig` is the one implementation).  A randomized
option is a number (fixed) or a ``(low, high)`` pair (drawn uniformly).

The entry straight is sized by :func:`entry_length` (braking distance at a conservative
deceleration plus a lead), the entry speed capped by :func:`top_speed_estimate`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from ..validation import ValueOrRange
from ..vehicle.params import G_ACC, VehicleParams
from .driver import DriverParams, grip_limit
from .track import CornerGeometry


class ScenarioOptions(Protocol):
    """What :func:`draw_scenario` reads from the options (validated by their owner)."""

    radius: ValueOrRange
    turn_angle: ValueOrRange
    direction: str
    mu: ValueOrRange
    entry_speed: ValueOrRange | None
    entry_speed_factor: ValueOrRange
    aggressiveness: ValueOrRange
    track_width: ValueOrRange
    clothoid_share: float
    exit_distance: float
    split_mu: float
    patch_mu: ValueOrRange
    patch_at: ValueOrRange
    patch_length: ValueOrRange
    second_radius: ValueOrRange | None
    second_turn_angle: ValueOrRange
    link_length: ValueOrRange
    actuator_tau: ValueOrRange | None
    actuator_rate: ValueOrRange | None
    sensor_noise: ValueOrRange
    stall_speed: float

    @property
    def driver_params(self) -> DriverParams: ...

    @property
    def driver_ranges(self) -> tuple[tuple[str, tuple[float, float]], ...]: ...

    @property
    def kernel_options(self) -> tuple[tuple[str, ValueOrRange], ...]: ...

    @property
    def mix_configs(self) -> tuple[ScenarioOptions, ...]: ...

    def vehicle_params(self) -> VehicleParams: ...


@dataclass(frozen=True)
class Scenario:
    """One drawn episode: the corner, the road and the driver's targets."""

    geometry: CornerGeometry
    mu: float
    aggressiveness: float
    entry_speed: float
    v_grip: float
    mu_eff: float
    v_apex: float
    gear: int
    driver: DriverParams
    actuator_tau: float
    actuator_rate: float
    sensor_noise: float
    patch: tuple[float, float, float]
    split_mu: float
    config: ScenarioOptions
    #: the episode's value of each option the compiled step reads, ``(name, value)``, in
    #: the order of ``config.kernel_options``
    kernel_values: tuple[tuple[str, float], ...]
    mix_index: int = -1

    def summary(self) -> dict[str, float | str]:
        """The drawn scenario in a few numbers (SI units: m, rad, m/s), for ``info`` and logs."""
        g = self.geometry
        return {"radius": g.radius, "turn_angle": g.turn_angle,
                "direction": "left" if g.direction > 0 else "right", "mu": self.mu,
                "aggressiveness": self.aggressiveness, "entry_speed": self.entry_speed,
                "grip_speed": self.v_grip, "apex_speed_target": self.v_apex,
                **({"second_radius": g.second_radius, "second_turn_angle": g.second_turn_angle,
                    "link_length": g.link_length} if g.is_chicane else {}),
                **({"patch_mu": self.patch[0], "patch_at": self.patch[1],
                    "patch_length": self.patch[2]} if self.patch[0] < 1.0 else {}),
                **({"mix_index": self.mix_index} if self.mix_index >= 0 else {}),
                **{name: value for (name, value), (_, option) in zip(
                    self.kernel_values, self.config.kernel_options, strict=True)
                   if isinstance(option, tuple)}}


def top_speed_estimate(params: VehicleParams) -> float:
    """Road speed (m/s) at 90 % of the rev limit in top gear, wheels rolling."""
    d = params.driveline
    return 0.9 * d.rev_limit * d.tau(d.n_gears) * params.tyres.rear.radius


def entry_length(v_entry: float, v_apex: float, mu_eff: float, brake_share: float) -> float:
    """Length (m) of the entry straight: the braking distance from ``v_entry`` to ``v_apex``
    (m/s) at a conservative deceleration, 0.7 of the driver's ``brake_share`` of the
    effective friction ``mu_eff`` times g, plus 1.5 s of lead at the entry speed and 20 m."""
    a_brake = 0.7 * brake_share * mu_eff * G_ACC
    brake_dist = max(v_entry**2 - v_apex**2, 0.0) / (2.0 * a_brake)
    return brake_dist + 1.5 * v_entry + 20.0


def corner_speeds(params: VehicleParams, mu: float, aggressiveness: float, radius: float,
                  second_radius: float = 0.0) -> tuple[float, float, float]:
    """The driver's speeds for a corner of ``radius`` m on road friction ``mu``.

    Returns ``(v_grip, mu_eff, v_apex)``: the grip-limit speed (m/s, :func:`grip_limit`) of
    the final corner (the second of a chicane, radius ``second_radius`` > 0), the driver's
    effective friction and the target apex speed ``aggressiveness`` times the first
    corner's grip-limit speed.
    """
    v_grip, mu_eff = grip_limit(params, mu, radius)
    v_apex = aggressiveness * v_grip
    if second_radius > 0.0:  # the exit reward's speed scale is the final corner's grip limit
        v_grip = grip_limit(params, mu, second_radius)[0]
    return v_grip, mu_eff, v_apex


def _draw(rng: np.random.Generator, value: ValueOrRange) -> float:
    if isinstance(value, tuple):
        return float(rng.uniform(value[0], value[1]))
    return float(value)


def draw_scenario(rng: np.random.Generator, cfg: ScenarioOptions) -> Scenario:
    """Draw one episode's scenario from ``rng``; with a ``mix``, first the entry
    (uniformly), then that entry's scenario (:func:`_draw_one`)."""
    mix = cfg.mix_configs
    if mix:
        k = int(rng.integers(len(mix)))
        return replace(_draw_one(rng, mix[k]), mix_index=k)
    return _draw_one(rng, cfg)


def _draw_one(rng: np.random.Generator, cfg: ScenarioOptions) -> Scenario:
    """Draw one episode's scenario from ``rng`` (always in the same order: radius,
    turn angle, direction, mu, aggressiveness, entry speed, track width, the driver's
    ranged parameters in name order, actuator lag, actuator rate, sensor noise, the patch
    (friction, start, length), the second corner (radius, angle, link) and the options the
    compiled step reads, in their order; a fixed option draws nothing, and the patch and
    the second corner draw nothing when absent)."""
    from ..vehicle.driveline import gear_for_speed

    params = cfg.vehicle_params()
    radius = _draw(rng, cfg.radius)
    theta = _draw(rng, cfg.turn_angle)
    if cfg.direction == "random":
        direction = 1 if rng.random() < 0.5 else -1
    else:
        direction = 1 if cfg.direction == "left" else -1
    mu = _draw(rng, cfg.mu)
    aggr = _draw(rng, cfg.aggressiveness)
    _, mu_eff, v_apex = corner_speeds(params, mu, aggr, radius)
    if cfg.entry_speed is None:
        v_entry = _draw(rng, cfg.entry_speed_factor) * v_apex
    else:
        v_entry = _draw(rng, cfg.entry_speed)
    v_entry = min(v_entry, top_speed_estimate(params))
    if min(v_entry, v_apex) <= cfg.stall_speed:
        raise ValueError(f"option stall_speed = {cfg.stall_speed} m/s is not below this "
                         f"scenario's entry speed {v_entry:.3g} m/s and apex speed "
                         f"{v_apex:.3g} m/s: every episode would end 'stalled'; lower "
                         f"stall_speed or raise entry_speed / radius / mu")
    width = _draw(rng, cfg.track_width)
    # drawn after the corner so that fixed values here leave every earlier draw unchanged
    drv = cfg.driver_params
    if cfg.driver_ranges:
        drv = replace(drv, **{k: _draw(rng, r) for k, r in cfg.driver_ranges})
    dfl = params.differential
    act_tau = dfl.actuator_tau if cfg.actuator_tau is None else _draw(rng, cfg.actuator_tau)
    act_rate = (dfl.actuator_rate if cfg.actuator_rate is None
                else _draw(rng, cfg.actuator_rate))
    noise = _draw(rng, cfg.sensor_noise)
    patch = (1.0, 0.0, 0.0)
    if cfg.patch_mu != 1.0:
        patch = (_draw(rng, cfg.patch_mu), _draw(rng, cfg.patch_at), _draw(rng, cfg.patch_length))
    second = (0.0, 0.0, 0.0)
    if cfg.second_radius is not None:
        second = (_draw(rng, cfg.second_radius), _draw(rng, cfg.second_turn_angle),
                  _draw(rng, cfg.link_length))
    geom = CornerGeometry(radius=radius, turn_angle=theta, direction=direction,
                          clothoid_share=cfg.clothoid_share,
                          entry_length=entry_length(v_entry, v_apex, mu_eff, drv.brake_share),
                          exit_distance=cfg.exit_distance, half_width=0.5 * width,
                          second_radius=second[0], second_turn_angle=second[1],
                          link_length=second[2])
    kernel_values = tuple((name, _draw(rng, value)) for name, value in cfg.kernel_options)
    v_grip = corner_speeds(params, mu, aggr, radius, geom.second_radius)[0]
    gear = gear_for_speed(params, v_entry, 0.7)
    return Scenario(geometry=geom, mu=mu, aggressiveness=aggr, entry_speed=v_entry,
                    v_grip=v_grip, mu_eff=mu_eff, v_apex=v_apex, gear=gear, driver=drv,
                    actuator_tau=act_tau, actuator_rate=act_rate, sensor_noise=noise,
                    patch=patch, split_mu=cfg.split_mu, config=cfg,
                    kernel_values=kernel_values)

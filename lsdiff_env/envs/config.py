"""Options of the cornering environment: validation, defaults and the per-episode draw.

:class:`CornerConfig` holds every option of :class:`~lsdiff_env.envs.corner.LSDiffCornerEnv`
(the same names are the ``gym.make`` keyword arguments and the ``reset(options=...)`` keys).
Randomized options accept a number (fixed) or a ``(low, high)`` pair (drawn uniformly at
every reset from the environment's ``np_random``).  :func:`draw_scenario` does the drawing;
single and vector environments share it, so a vector lane seeded like a single env draws
the same episode.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from ..scenario.driver import DriverParams, grip_limit
from ..scenario.track import CornerGeometry
from ..vehicle import VehicleParams, get_preset
from ..vehicle.presets import PRESETS
from .reward import DEFAULT_WEIGHTS

Range = float | tuple[float, float]

#: options that fix array shapes or the time step: constructor only, not reset(options)
CONSTRUCTOR_ONLY = ("control_hz", "physics_dt")

_RANGED = ("radius", "turn_angle", "mu", "entry_speed", "aggressiveness", "track_width")


def _is_number(x: object) -> bool:
    return isinstance(x, int | float | np.floating | np.integer) and not isinstance(x, bool)


def _check_range(name: str, value: object, lo: float, hi: float, unit: str,
                 allow_none: bool = False) -> Range | None:
    """Validate a number or (low, high) pair inside [lo, hi]; return it normalised."""
    if value is None and allow_none:
        return None
    how = (f"expected a number or a (low, high) pair with {lo} <= low <= high <= {hi}"
           f"{' ' + unit if unit else ''}")
    if _is_number(value):
        v = float(value)  # type: ignore[arg-type]
        if not (math.isfinite(v) and lo <= v <= hi):
            raise ValueError(f"option {name} = {value!r} is out of range: {how}")
        return v
    if isinstance(value, tuple | list) and len(value) == 2 and all(map(_is_number, value)):
        a, b = float(value[0]), float(value[1])
        if not (math.isfinite(a) and math.isfinite(b) and lo <= a <= b <= hi):
            raise ValueError(f"option {name} = {value!r} is out of range: {how}")
        return (a, b)
    raise ValueError(f"option {name} = {value!r} is invalid: {how}")


def _check_number(name: str, value: object, lo: float, hi: float, unit: str,
                  lo_open: bool = False) -> float:
    ok = _is_number(value) and math.isfinite(float(value))  # type: ignore[arg-type]
    if ok:
        v = float(value)  # type: ignore[arg-type]
        ok = (lo < v if lo_open else lo <= v) and v <= hi
    if not ok:
        bound = f"{lo} {'<' if lo_open else '<='} value <= {hi}"
        raise ValueError(f"option {name} = {value!r} is invalid: expected a number with "
                         f"{bound}{' ' + unit if unit else ''}")
    return float(value)  # type: ignore[arg-type]


def _draw(rng: np.random.Generator, value: Range) -> float:
    if isinstance(value, tuple):
        return float(rng.uniform(value[0], value[1]))
    return float(value)


@dataclass(frozen=True)
class CornerConfig:
    """Every option of the cornering environment (see the env's docstring for the table)."""

    vehicle: str | VehicleParams = "sports"
    radius: Range = (30.0, 70.0)
    turn_angle: Range = math.pi / 2
    direction: str = "random"
    mu: Range = (0.7, 1.0)
    entry_speed: Range | None = None
    entry_speed_factor: Range = (1.25, 1.5)
    aggressiveness: Range = (0.92, 0.98)
    track_width: Range = 9.0
    clothoid_share: float = 0.3
    exit_distance: float = 40.0
    split_mu: float = 1.0
    patch_mu: Range = 1.0
    patch_at: Range = 0.0
    patch_length: Range = 15.0
    second_radius: Range | None = None
    second_turn_angle: Range = math.pi / 2
    link_length: Range = 10.0
    driver: Mapping[str, Range] | DriverParams | None = None
    control_hz: float = 50.0
    physics_dt: float = 1e-3
    actuator_tau: Range | None = None
    actuator_rate: Range | None = None
    sensor_noise: Range = 0.0
    reward_weights: Mapping[str, float] | None = None
    sideslip_threshold: float = math.radians(5.0)
    spin_sideslip: float = math.radians(30.0)
    spin_heading: float = math.radians(60.0)
    stall_speed: float = 2.0
    _driver: DriverParams = field(default_factory=DriverParams, repr=False)
    _driver_ranges: tuple[tuple[str, tuple[float, float]], ...] = field(default=(), repr=False)
    _weights: tuple[tuple[str, float], ...] = field(default=(), repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.vehicle, str):
            if self.vehicle not in PRESETS:
                raise ValueError(f"option vehicle = {self.vehicle!r} is unknown: choose a "
                                 f"preset in {', '.join(PRESETS)} or pass a VehicleParams")
        elif not isinstance(self.vehicle, VehicleParams):
            raise ValueError(f"option vehicle = {self.vehicle!r} is invalid: expected a preset "
                             f"name ({', '.join(PRESETS)}) or a VehicleParams")
        put = object.__setattr__
        put(self, "radius", _check_range("radius", self.radius, 5.0, 1000.0, "m"))
        put(self, "turn_angle", _check_range("turn_angle", self.turn_angle, 0.05, math.pi,
                                             "rad"))
        if self.direction not in ("left", "right", "random"):
            raise ValueError(f"option direction = {self.direction!r} is invalid: expected "
                             f"'left', 'right' or 'random'")
        put(self, "mu", _check_range("mu", self.mu, 0.1, 1.5, ""))
        put(self, "entry_speed", _check_range("entry_speed", self.entry_speed, 3.0, 120.0,
                                              "m/s", allow_none=True))
        put(self, "entry_speed_factor", _check_range("entry_speed_factor",
                                                     self.entry_speed_factor, 1.0, 3.0, ""))
        put(self, "aggressiveness", _check_range("aggressiveness", self.aggressiveness,
                                                 0.3, 1.2, ""))
        put(self, "track_width", _check_range("track_width", self.track_width, 4.0, 40.0,
                                              "m"))
        put(self, "clothoid_share", _check_number("clothoid_share", self.clothoid_share,
                                                  0.0, 1.0, ""))
        put(self, "exit_distance", _check_number("exit_distance", self.exit_distance,
                                                 5.0, 500.0, "m"))
        put(self, "split_mu", _check_number("split_mu", self.split_mu, 0.0, 1.0, "",
                                            lo_open=True))
        put(self, "patch_mu", _check_range("patch_mu", self.patch_mu, 0.1, 1.0, ""))
        put(self, "patch_at", _check_range("patch_at", self.patch_at, -100.0, 200.0, "m"))
        put(self, "patch_length", _check_range("patch_length", self.patch_length, 1.0, 200.0,
                                               "m"))
        put(self, "second_radius", _check_range("second_radius", self.second_radius, 5.0,
                                                1000.0, "m", allow_none=True))
        put(self, "second_turn_angle", _check_range("second_turn_angle",
                                                    self.second_turn_angle, 0.05, math.pi,
                                                    "rad"))
        put(self, "link_length", _check_range("link_length", self.link_length, 0.0, 500.0,
                                              "m"))
        put(self, "control_hz", _check_number("control_hz", self.control_hz, 1.0, 1000.0,
                                              "Hz"))
        put(self, "physics_dt", _check_number("physics_dt", self.physics_dt, 1e-4, 1e-2,
                                              "s"))
        n_sub = 1.0 / (self.control_hz * self.physics_dt)
        if abs(n_sub - round(n_sub)) > 1e-6 or round(n_sub) < 1:
            raise ValueError(f"options control_hz = {self.control_hz} and physics_dt = "
                             f"{self.physics_dt} are incompatible: the control period must "
                             f"be a whole number of physics steps (e.g. 50 Hz with 1e-3 s)")
        put(self, "actuator_tau", _check_range("actuator_tau", self.actuator_tau, 1e-3, 2.0,
                                               "s", allow_none=True))
        put(self, "actuator_rate", _check_range("actuator_rate", self.actuator_rate, 1.0, 1e9,
                                                "N/s", allow_none=True))
        put(self, "sensor_noise", _check_range("sensor_noise", self.sensor_noise, 0.0, 1.0,
                                               "(std of the normalised observation)"))
        put(self, "sideslip_threshold", _check_number(
            "sideslip_threshold", self.sideslip_threshold, 0.0, 0.5, "rad"))
        put(self, "spin_sideslip", _check_number("spin_sideslip", self.spin_sideslip,
                                                 math.radians(25.0), math.pi / 2, "rad"))
        put(self, "spin_heading", _check_number("spin_heading", self.spin_heading,
                                                math.radians(25.0), math.radians(170.0),
                                                "rad"))
        put(self, "stall_speed", _check_number("stall_speed", self.stall_speed, 0.5, 20.0,
                                               "m/s"))
        # driver
        put(self, "_driver_ranges", ())
        if isinstance(self.driver, DriverParams):
            drv = self.driver
        elif self.driver is None:
            drv = DriverParams()
        elif isinstance(self.driver, Mapping):
            known = {f.name for f in fields(DriverParams)}
            bad = sorted(set(self.driver) - known)
            if bad:
                raise ValueError(f"option driver has unknown keys {bad}: the driver's "
                                 f"parameters are {sorted(known)}")
            fixed, ranges = {}, {}
            for k, v in self.driver.items():
                if isinstance(v, tuple | list):
                    ranges[k] = _check_range(f"driver[{k!r}]", tuple(v), 0.0, 1e6, "")
                else:
                    fixed[k] = v
            # both ends of every range must make a valid driver, and so must the worst pair
            # of the one cross-constrained pair of fields (downshift < upshift)
            DriverParams(**fixed, **{k: r[1] for k, r in ranges.items()})
            worst = {k: r[0] for k, r in ranges.items()}
            if "downshift" in ranges:
                worst["downshift"] = ranges["downshift"][1]
            DriverParams(**fixed, **worst)
            drv = DriverParams(**fixed, **{k: r[0] for k, r in ranges.items()})
            put(self, "_driver_ranges", tuple(sorted(ranges.items())))
        else:
            raise ValueError(f"option driver = {self.driver!r} is invalid: expected a dict of "
                             f"DriverParams fields or a DriverParams")
        put(self, "_driver", drv)
        ratio = drv.update_dt / self.physics_dt
        if "update_dt" in dict(self._driver_ranges) or abs(ratio - round(ratio)) > 1e-6 or (
                round(ratio) < 1):
            raise ValueError(f"option driver['update_dt'] = {drv.update_dt!r} is invalid: the "
                             f"driver's period must be a fixed whole number of physics steps "
                             f"(physics_dt = {self.physics_dt} s)")
        # cross-checks between options
        min_radius = self.radius if isinstance(self.radius, float) else self.radius[0]
        max_width = self.track_width if isinstance(self.track_width, float) else (
            self.track_width[1])
        if max_width / 2 >= 0.8 * min_radius:
            raise ValueError(f"options radius = {self.radius} and track_width = "
                             f"{self.track_width} are incompatible: half the road must stay "
                             f"below 0.8 R (the road's inner edge would fold over)")
        if self.sideslip_threshold >= self.spin_sideslip:
            raise ValueError(f"option sideslip_threshold = {self.sideslip_threshold} must be "
                             f"below spin_sideslip = {self.spin_sideslip} (rad)")
        # reward weights
        weights = dict(DEFAULT_WEIGHTS)
        if self.reward_weights is not None:
            if not isinstance(self.reward_weights, Mapping):
                raise ValueError(f"option reward_weights = {self.reward_weights!r} is invalid:"
                                 f" expected a dict with keys in {list(DEFAULT_WEIGHTS)}")
            bad = sorted(set(self.reward_weights) - set(DEFAULT_WEIGHTS))
            if bad:
                raise ValueError(f"option reward_weights has unknown keys {bad}: the reward "
                                 f"terms are {list(DEFAULT_WEIGHTS)}")
            for k, w in self.reward_weights.items():
                weights[k] = _check_number(f"reward_weights[{k!r}]", w, 0.0, 1e6, "")
        put(self, "_weights", tuple(weights.items()))

    # ------------------------------------------------------------------------------------
    @property
    def n_sub(self) -> int:
        """Physics steps per control step."""
        return int(round(1.0 / (self.control_hz * self.physics_dt)))

    @property
    def driver_params(self) -> DriverParams:
        return self._driver

    @property
    def weights(self) -> dict[str, float]:
        return dict(self._weights)

    def vehicle_params(self) -> VehicleParams:
        """The vehicle as a :class:`VehicleParams` (presets are built once and cached)."""
        if isinstance(self.vehicle, VehicleParams):
            return self.vehicle
        if self.vehicle not in _PRESET_CACHE:
            _PRESET_CACHE[self.vehicle] = get_preset(self.vehicle)
        return _PRESET_CACHE[self.vehicle]

    def with_options(self, options: Mapping[str, Any] | None) -> CornerConfig:
        """A copy with ``options`` (from ``reset(options=...)``) applied, validated."""
        if not options:
            return self
        if not isinstance(options, Mapping):
            raise ValueError(f"options = {options!r} is invalid: expected a dict")
        known = {f.name for f in fields(self) if not f.name.startswith("_")}
        bad = sorted(set(options) - known)
        if bad:
            raise ValueError(f"unknown option(s) {bad}: the options are {sorted(known)}")
        fixed = sorted(set(options) & set(CONSTRUCTOR_ONLY))
        if fixed:
            raise ValueError(f"option(s) {fixed} can only be set when the environment is made "
                             f"(gym.make keyword arguments), not in reset(options=...)")
        return replace(self, **dict(options))


_PRESET_CACHE: dict[str, VehicleParams] = {}


def config_from_kwargs(kwargs: Mapping[str, Any]) -> CornerConfig:
    """Build a :class:`CornerConfig`, naming unknown keyword arguments."""
    known = {f.name for f in fields(CornerConfig) if not f.name.startswith("_")}
    bad = sorted(set(kwargs) - known)
    if bad:
        raise ValueError(f"unknown option(s) {bad}: the options are {sorted(known)}")
    return CornerConfig(**dict(kwargs))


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

    def summary(self) -> dict[str, float | str]:
        g = self.geometry
        return {"radius": g.radius, "turn_angle": g.turn_angle,
                "direction": "left" if g.direction > 0 else "right", "mu": self.mu,
                "aggressiveness": self.aggressiveness, "entry_speed": self.entry_speed,
                "grip_speed": self.v_grip, "apex_speed_target": self.v_apex}


def top_speed_estimate(params: VehicleParams) -> float:
    """Road speed (m/s) at 90 % of the rev limit in top gear, wheels rolling."""
    d = params.driveline
    return 0.9 * d.rev_limit * d.tau(d.n_gears) * params.tyres.rear.radius


def draw_scenario(rng: np.random.Generator, cfg: CornerConfig) -> Scenario:
    """Draw one episode's scenario from ``rng`` (always in the same order: radius,
    turn angle, direction, mu, aggressiveness, entry speed, track width, the driver's
    ranged parameters in name order, actuator lag, actuator rate, sensor noise; a fixed
    option draws nothing)."""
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
    v_grip, mu_eff = grip_limit(params, mu, radius)
    v_apex = aggr * v_grip
    if cfg.entry_speed is None:
        v_entry = _draw(rng, cfg.entry_speed_factor) * v_apex
    else:
        v_entry = _draw(rng, cfg.entry_speed)
    v_entry = min(v_entry, top_speed_estimate(params))
    width = _draw(rng, cfg.track_width)
    # drawn after the corner so that fixed values here leave every earlier draw unchanged
    drv = cfg.driver_params
    if cfg._driver_ranges:
        drv = replace(drv, **{k: _draw(rng, r) for k, r in cfg._driver_ranges})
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
    # entry straight: braking distance at a conservative deceleration plus 1.5 s of lead
    a_brake = 0.7 * drv.brake_share * mu_eff * 9.81
    brake_dist = max(v_entry**2 - v_apex**2, 0.0) / (2.0 * a_brake)
    entry_length = brake_dist + 1.5 * v_entry + 20.0
    geom = CornerGeometry(radius=radius, turn_angle=theta, direction=direction,
                          clothoid_share=cfg.clothoid_share, entry_length=entry_length,
                          exit_distance=cfg.exit_distance, half_width=0.5 * width,
                          second_radius=second[0], second_turn_angle=second[1],
                          link_length=second[2])
    if geom.is_chicane:  # the exit reward's speed scale is the final corner's grip limit
        v_grip = grip_limit(params, mu, geom.second_radius)[0]
    gear = gear_for_speed(params, v_entry, 0.7)
    return Scenario(geometry=geom, mu=mu, aggressiveness=aggr, entry_speed=v_entry,
                    v_grip=v_grip, mu_eff=mu_eff, v_apex=v_apex, gear=gear, driver=drv,
                    actuator_tau=act_tau, actuator_rate=act_rate, sensor_noise=noise,
                    patch=patch)

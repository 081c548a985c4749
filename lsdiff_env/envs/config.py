"""Options of the cornering environment: validation, defaults and the per-episode draw.

:class:`CornerConfig` is the one options table: each field carries an :class:`Option`
(type, bounds, unit, doc) from which validation, the environments' signatures
(:func:`options_signature`) and the docs table (:func:`options_doc`) are derived.  It holds
every option of :class:`~lsdiff_env.envs.corner.LSDiffCornerEnv`
(the same names are the ``gym.make`` keyword arguments and the ``reset(options=...)`` keys).
Randomized options accept a number (fixed) or a ``(low, high)`` pair (drawn uniformly at
every reset from the environment's ``np_random``).  :func:`draw_scenario` does the drawing;
single and vector environments share it, so a vector lane seeded like a single env draws
the same episode.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping, Sequence
from dataclasses import Field, dataclass, field, fields, replace
from typing import Any

import numpy as np

from ..scenario.driver import DriverParams, grip_limit
from ..scenario.track import CornerGeometry
from ..vehicle import VehicleParams, get_preset
from ..vehicle.params import G_ACC
from ..vehicle.presets import PRESETS
from .doc_tables import markdown_table
from .reward import DEFAULT_WEIGHTS

Range = float | tuple[float, float]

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
class Option:
    """What the options table says about one option of :class:`CornerConfig`.

    ``kind`` is ``"range"`` (a number or a ``(low, high)`` pair, drawn per episode; None
    allowed when it is the default), ``"number"`` (one number) or ``"other"`` (validated by
    :class:`CornerConfig` itself); ``low``, ``high`` the accepted bounds (``low`` excluded
    when ``low_open``) in ``unit``; ``type_name`` and ``default_text`` the Type and Default
    columns of the docs table (``default_text`` None: the default's value) and
    ``bounds_text`` the bounds as the table shows them (None: ``low..high unit``);
    ``constructor_only`` options fix array shapes or the time step and cannot be given to
    ``reset(options=...)``.
    """

    kind: str
    type_name: str
    doc: str
    low: float = -math.inf
    high: float = math.inf
    unit: str = ""
    low_open: bool = False
    default_text: str | None = None
    bounds_text: str | None = None
    constructor_only: bool = False


def _option(default: Any, kind: str, type_name: str, doc: str, **meta: Any) -> Any:
    return field(default=default, metadata={"option": Option(kind, type_name, doc, **meta)})


@dataclass(frozen=True)
class CornerConfig:
    """Every option of the cornering environment, each field carrying its :class:`Option`
    (type, bounds, unit, doc): the env's signature and its Arguments table come from here.
    """

    vehicle: str | VehicleParams = _option(
        "sports", "other", "str/params", f"preset ({', '.join(PRESETS)}) or a VehicleParams")
    radius: Range = _option((30.0, 70.0), "range", "range", "arc radius R",
                            low=5.0, high=1000.0, unit="m")
    turn_angle: Range = _option(math.pi / 2, "range", "range", "corner angle theta",
                                low=0.05, high=math.pi, unit="rad", default_text="pi/2",
                                bounds_text="0.05..pi rad")
    direction: str = _option("random", "other", "str", '"left", "right" or "random"')
    mu: Range = _option((0.7, 1.0), "range", "range", "road friction scale (all wheels)",
                        low=0.1, high=1.5)
    entry_speed: Range | None = _option(
        None, "range", "range/None", "entry speed (None: from entry_speed_factor; at most 0.9 "
        "x top speed)", low=3.0, high=120.0, unit="m/s")
    entry_speed_factor: Range = _option((1.25, 1.5), "range", "range",
                                        "entry speed / the driver's apex speed",
                                        low=1.0, high=3.0)
    aggressiveness: Range = _option((0.92, 0.98), "range", "range",
                                    "the driver's apex speed / grip-limit speed",
                                    low=0.3, high=1.2)
    track_width: Range = _option(9.0, "range", "range", "road width", low=4.0, high=40.0,
                                 unit="m")
    clothoid_share: float = _option(0.3, "number", "float", "share of theta turned in the "
                                    "clothoids", low=0.0, high=1.0)
    exit_distance: float = _option(40.0, "number", "float", "exit line after the corner's end",
                                   low=5.0, high=500.0, unit="m")
    split_mu: float = _option(1.0, "number", "float", "friction scale of the road's inner "
                              "half after the apex", low=0.0, high=1.0, low_open=True)
    patch_mu: Range = _option(1.0, "range", "range", "friction scale of a low-friction patch "
                              "across the road (1: no patch)", low=0.1, high=1.0)
    patch_at: Range = _option(0.0, "range", "range", "start of the patch after the (final) "
                              "apex", low=-100.0, high=200.0, unit="m")
    patch_length: Range = _option(15.0, "range", "range", "length of the patch", low=1.0,
                                  high=200.0, unit="m")
    second_radius: Range | None = _option(
        None, "range", "range/None", "arc radius of a second corner turning the other way "
        "(an S-bend; None: one corner)", low=5.0, high=1000.0, unit="m")
    second_turn_angle: Range = _option(math.pi / 2, "range", "range", "angle of the second "
                                       "corner", low=0.05, high=math.pi, unit="rad",
                                       default_text="pi/2", bounds_text="0.05..pi rad")
    link_length: Range = _option(10.0, "range", "range", "straight between the two corners",
                                 low=0.0, high=500.0, unit="m")
    driver: Mapping[str, Range] | DriverParams | None = _option(
        None, "other", "dict/params", "DriverParams fields, each a number or a range (None: "
        "the defaults)")
    control_hz: float = _option(50.0, "number", "float", "control rate", low=1.0, high=1000.0,
                                unit="Hz", constructor_only=True)
    physics_dt: float = _option(1e-3, "number", "float", "physics step", low=1e-4, high=1e-2,
                                unit="s", constructor_only=True)
    actuator_tau: Range | None = _option(None, "range", "range/None",
                                         "actuator lag (None: the vehicle's)",
                                         low=1e-3, high=2.0, unit="s")
    actuator_rate: Range | None = _option(None, "range", "range/None",
                                          "actuator rate limit (None: the vehicle's)",
                                          low=1.0, high=1e9, unit="N/s")
    sensor_noise: Range = _option(0.0, "range", "range", "observation noise std "
                                  "(normalised units)", low=0.0, high=1.0)
    mix: Sequence[Mapping[str, Any]] | None = _option(
        None, "other", "list/None", "scenarios of a mix: option dicts, one drawn per episode "
        "(uniformly) and applied on top of the other options (None: no mix)")
    reward_weights: Mapping[str, float] | None = _option(
        None, "other", "dict/None", "weights of the reward terms by name (None: the defaults "
        "under Rewards)")
    sideslip_threshold: float = _option(math.radians(5.0), "number", "float",
                                        "sideslip where the sideslip term starts",
                                        low=0.0, high=0.5, unit="rad", default_text="5 deg",
                                        bounds_text="0..0.5 rad")
    spin_sideslip: float = _option(math.radians(30.0), "number", "float",
                                   "sideslip that ends the episode (spin)",
                                   low=math.radians(25.0), high=math.pi / 2, unit="rad",
                                   default_text="30 deg", bounds_text="25..90 deg")
    spin_heading: float = _option(math.radians(60.0), "number", "float",
                                  "heading error that ends the episode (spin)",
                                  low=math.radians(25.0), high=math.radians(170.0),
                                  unit="rad", default_text="60 deg",
                                  bounds_text="25..170 deg")
    stall_speed: float = _option(2.0, "number", "float", "speed below which the car has "
                                 "stalled", low=0.5, high=20.0, unit="m/s")
    _driver: DriverParams = field(default_factory=DriverParams, repr=False)
    _driver_ranges: tuple[tuple[str, tuple[float, float]], ...] = field(default=(), repr=False)
    _weights: tuple[tuple[str, float], ...] = field(default=(), repr=False)
    _mix: tuple[CornerConfig, ...] = field(default=(), repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.vehicle, str):
            if self.vehicle not in PRESETS:
                raise ValueError(f"option vehicle = {self.vehicle!r} is unknown: choose a "
                                 f"preset in {', '.join(PRESETS)} or pass a VehicleParams")
        elif not isinstance(self.vehicle, VehicleParams):
            raise ValueError(f"option vehicle = {self.vehicle!r} is invalid: expected a preset "
                             f"name ({', '.join(PRESETS)}) or a VehicleParams")
        if self.direction not in ("left", "right", "random"):
            raise ValueError(f"option direction = {self.direction!r} is invalid: expected "
                             f"'left', 'right' or 'random'")
        put = object.__setattr__
        for f in option_fields():
            opt = f.metadata["option"]
            value = getattr(self, f.name)
            if opt.kind == "range":
                put(self, f.name, _check_range(f.name, value, opt.low, opt.high, opt.unit,
                                               allow_none=f.default is None))
            elif opt.kind == "number":
                put(self, f.name, _check_number(f.name, value, opt.low, opt.high, opt.unit,
                                                lo_open=opt.low_open))
        n_sub = 1.0 / (self.control_hz * self.physics_dt)
        if abs(n_sub - round(n_sub)) > 1e-6 or round(n_sub) < 1:
            raise ValueError(f"options control_hz = {self.control_hz} and physics_dt = "
                             f"{self.physics_dt} are incompatible: the control period must "
                             f"be a whole number of physics steps (e.g. 50 Hz with 1e-3 s)")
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
        max_width = self.track_width if isinstance(self.track_width, float) else (
            self.track_width[1])
        for name in ("radius", "second_radius"):
            value = getattr(self, name)
            if value is None:
                continue
            min_radius = value if isinstance(value, float) else value[0]
            if max_width / 2 >= 0.8 * min_radius:
                raise ValueError(f"options {name} = {value} and track_width = "
                                 f"{self.track_width} are incompatible: half the road must "
                                 f"stay below 0.8 of each corner's radius (the road's inner "
                                 f"edge would fold over)")
        if self.sideslip_threshold >= self.spin_sideslip:
            raise ValueError(f"option sideslip_threshold = {self.sideslip_threshold} must be "
                             f"below spin_sideslip = {self.spin_sideslip} (rad)")
        put(self, "_mix", self._mix_configs())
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
        lowest_entry = self.entry_speed if not isinstance(self.entry_speed, tuple) else (
            self.entry_speed[0])
        if lowest_entry is not None and lowest_entry <= self.stall_speed:
            raise ValueError(f"options entry_speed = {self.entry_speed} and stall_speed = "
                             f"{self.stall_speed} are incompatible: the entry speed must stay "
                             f"above stall_speed (m/s), else every episode ends 'stalled'")

    def _mix_configs(self) -> tuple[CornerConfig, ...]:
        """The validated configs of the ``mix`` entries (each: these options plus the
        entry's)."""
        if self.mix is None:
            return ()
        how = ("expected a non-empty list of option dicts, e.g. [{'mu': (0.45, 0.65)}, "
               "{'split_mu': 0.5}]")
        if isinstance(self.mix, Mapping | str) or not isinstance(self.mix, Sequence) or (
                not self.mix):
            raise ValueError(f"option mix = {self.mix!r} is invalid: {how}")
        known = {f.name for f in option_fields()} - {"mix", *CONSTRUCTOR_ONLY}
        configs = []
        for k, entry in enumerate(self.mix):
            if not isinstance(entry, Mapping):
                raise ValueError(f"option mix[{k}] = {entry!r} is invalid: {how}")
            bad = sorted(set(entry) - known)
            if bad:
                raise ValueError(f"option mix[{k}] has unknown or fixed keys {bad}: a mix entry "
                                 f"takes the scenario options {sorted(known)}")
            configs.append(replace(self, mix=None, **dict(entry)))
        return tuple(configs)

    # ------------------------------------------------------------------------------------
    @property
    def n_sub(self) -> int:
        """Physics steps per control step."""
        return int(round(1.0 / (self.control_hz * self.physics_dt)))

    @property
    def driver_params(self) -> DriverParams:
        """The driver model's parameters (the defaults with the ``driver`` option applied)."""
        return self._driver

    @property
    def weights(self) -> dict[str, float]:
        """The reward weights, one per term (the defaults with ``reward_weights`` applied)."""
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
        known = {f.name for f in option_fields()}
        bad = sorted(set(options) - known)
        if bad:
            raise ValueError(f"unknown option(s) {bad}: the options are {sorted(known)}")
        fixed = sorted(set(options) & set(CONSTRUCTOR_ONLY))
        if fixed:
            raise ValueError(f"option(s) {fixed} can only be set when the environment is made "
                             f"(gym.make keyword arguments), not in reset(options=...)")
        return replace(self, **dict(options))


_PRESET_CACHE: dict[str, VehicleParams] = {}


def option_fields() -> tuple[Field[Any], ...]:
    """The fields of :class:`CornerConfig` that are options (each with its :class:`Option`
    under ``metadata["option"]``), in declaration order."""
    return tuple(f for f in fields(CornerConfig) if "option" in f.metadata)


#: options that fix array shapes or the time step: constructor only, not reset(options)
CONSTRUCTOR_ONLY: tuple[str, ...] = tuple(
    f.name for f in option_fields() if f.metadata["option"].constructor_only)


def _default_text(f: Field[Any]) -> str:
    opt, value = f.metadata["option"], f.default
    if opt.default_text is not None:
        return opt.default_text
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, tuple):
        return "(" + ", ".join(f"{x:g}" for x in value) + ")"
    return "None" if value is None else f"{value:g}"


def _description(opt: Option) -> str:
    text = opt.doc
    if opt.bounds_text is not None:
        text += f", {opt.bounds_text}"
    elif opt.kind != "other":
        low = f"> {opt.low:g}" if opt.low_open else f"{opt.low:g}"
        text += f", {low}..{opt.high:g}" + (f" {opt.unit}" if opt.unit else "")
    if opt.constructor_only:
        text += " (constructor only)"
    return text


def options_doc(extra: tuple[tuple[str, str, str, str], ...] = ()) -> str:
    """The Markdown table of every option (Parameter, Type, Default, Description), built
    from :class:`CornerConfig`'s fields; ``extra`` rows (e.g. ``render_mode``) follow."""
    rows = [(f.name, f.metadata["option"].type_name, _default_text(f),
             _description(f.metadata["option"])) for f in option_fields()]
    rows += list(extra)
    return markdown_table(("Parameter", "Type", "Default", "Description"), rows)


def options_signature(leading: tuple[inspect.Parameter, ...]) -> inspect.Signature:
    """``__init__`` signature: ``leading`` parameters (``self`` first), then every option
    as a keyword-only parameter with its default and type."""
    opts = tuple(inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default,
                                   annotation=f.type) for f in option_fields())
    return inspect.Signature((*leading, *opts), return_annotation=None)


def config_from_kwargs(kwargs: Mapping[str, Any]) -> CornerConfig:
    """Build a :class:`CornerConfig`, naming unknown keyword arguments."""
    known = {f.name for f in option_fields()}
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
    config: CornerConfig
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
                **({"mix_index": self.mix_index} if self.mix_index >= 0 else {})}


def top_speed_estimate(params: VehicleParams) -> float:
    """Road speed (m/s) at 90 % of the rev limit in top gear, wheels rolling."""
    d = params.driveline
    return 0.9 * d.rev_limit * d.tau(d.n_gears) * params.tyres.rear.radius


def draw_scenario(rng: np.random.Generator, cfg: CornerConfig) -> Scenario:
    """Draw one episode's scenario from ``rng``; with a ``mix``, first the entry
    (uniformly), then that entry's scenario (:func:`_draw_one`)."""
    if cfg._mix:
        k = int(rng.integers(len(cfg._mix)))
        return replace(_draw_one(rng, cfg._mix[k]), mix_index=k)
    return _draw_one(rng, cfg)


def _draw_one(rng: np.random.Generator, cfg: CornerConfig) -> Scenario:
    """Draw one episode's scenario from ``rng`` (always in the same order: radius,
    turn angle, direction, mu, aggressiveness, entry speed, track width, the driver's
    ranged parameters in name order, actuator lag, actuator rate, sensor noise, the patch
    (friction, start, length) and the second corner (radius, angle, link); a fixed option
    draws nothing, and the patch and the second corner draw nothing when absent)."""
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
    if min(v_entry, v_apex) <= cfg.stall_speed:
        raise ValueError(f"option stall_speed = {cfg.stall_speed} m/s is not below this "
                         f"scenario's entry speed {v_entry:.3g} m/s and apex speed "
                         f"{v_apex:.3g} m/s: every episode would end 'stalled'; lower "
                         f"stall_speed or raise entry_speed / radius / mu")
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
    a_brake = 0.7 * drv.brake_share * mu_eff * G_ACC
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
                    patch=patch, config=cfg)

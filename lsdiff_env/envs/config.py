"""Options of the cornering environment: validation, defaults and the docs table.

:class:`CornerConfig` is the one options table: each field carries an :class:`Option`
(type, bounds, unit, doc) from which validation, the environments' signatures
(:func:`options_signature`) and the docs table (:func:`options_doc`) are derived.  It holds
every option of :class:`~lsdiff_env.envs.corner.LSDiffCornerEnv`
(the same names are the ``gym.make`` keyword arguments and the ``reset(options=...)`` keys).
Randomized options accept a number (fixed) or a ``(low, high)`` pair (drawn uniformly at
every reset from the environment's ``np_random``).
:func:`lsdiff_env.scenario.draw.draw_scenario` does the drawing from a :class:`CornerConfig`
(the scenario layer reads it through its :class:`~lsdiff_env.scenario.draw.ScenarioOptions`
protocol); single and vector environments share it, so a vector lane seeded like a single
env draws the same episode.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping, Sequence
from dataclasses import Field, dataclass, field, fields, replace
from typing import Any

from ..records import Column
from ..scenario.driver import DriverParams
from ..validation import ValueOrRange, check_option_number, check_option_range
from ..vehicle import VehicleParams, get_preset
from ..vehicle.presets import PRESETS
from .doc_tables import markdown_table
from .reward import DEFAULT_WEIGHTS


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
    ``reset(options=...)``; a ``kernel`` option (a ``"number"``, or a ``"range"`` drawn per
    episode after every other draw) is read by the compiled step: it is a column of every
    lane's ``E`` row, ``ENV.<name>`` (its unit and doc from here, :data:`KERNEL_OPTIONS`),
    written at each reset with the episode's value.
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
    kernel: bool = False


def _option(default: Any, kind: str, type_name: str, doc: str, **meta: Any) -> Any:
    return field(default=default, metadata={"option": Option(kind, type_name, doc, **meta)})


@dataclass(frozen=True)
class CornerConfig:
    """Every option of the cornering environment, each field carrying its :class:`Option`
    (type, bounds, unit, doc): the env's signature and its Arguments table come from here.
    """

    vehicle: str | VehicleParams = _option(
        "sports", "other", "str/params", f"preset ({', '.join(PRESETS)}) or a VehicleParams")
    radius: ValueOrRange = _option((30.0, 70.0), "range", "range", "arc radius R",
                                   low=5.0, high=1000.0, unit="m")
    turn_angle: ValueOrRange = _option(math.pi / 2, "range", "range", "corner angle theta",
                                       low=0.05, high=math.pi, unit="rad", default_text="pi/2",
                                       bounds_text="0.05..pi rad")
    direction: str = _option("random", "other", "str", '"left", "right" or "random"')
    mu: ValueOrRange = _option((0.7, 1.0), "range", "range", "road friction scale (all wheels)",
                               low=0.1, high=1.5)
    entry_speed: ValueOrRange | None = _option(
        None, "range", "range/None", "entry speed (None: from entry_speed_factor; at most 0.9 "
        "x top speed)", low=3.0, high=120.0, unit="m/s")
    entry_speed_factor: ValueOrRange = _option((1.25, 1.5), "range", "range",
                                               "entry speed / the driver's apex speed",
                                               low=1.0, high=3.0)
    aggressiveness: ValueOrRange = _option((0.92, 0.98), "range", "range",
                                           "the driver's apex speed / grip-limit speed",
                                           low=0.3, high=1.2)
    track_width: ValueOrRange = _option(9.0, "range", "range", "road width", low=4.0, high=40.0,
                                        unit="m")
    clothoid_share: float = _option(0.3, "number", "float", "share of theta turned in the "
                                    "clothoids", low=0.0, high=1.0)
    exit_distance: float = _option(40.0, "number", "float", "exit line after the corner's end",
                                   low=5.0, high=500.0, unit="m")
    split_mu: float = _option(1.0, "number", "float", "friction scale of the road's inner "
                              "half after the apex", low=0.0, high=1.0, low_open=True)
    patch_mu: ValueOrRange = _option(1.0, "range", "range", "friction scale of a "
                                     "low-friction patch across the road (1: no patch)",
                                     low=0.1, high=1.0)
    patch_at: ValueOrRange = _option(0.0, "range", "range", "start of the patch after the (final) "
                                     "apex", low=-100.0, high=200.0, unit="m")
    patch_length: ValueOrRange = _option(15.0, "range", "range", "length of the patch", low=1.0,
                                         high=200.0, unit="m")
    second_radius: ValueOrRange | None = _option(
        None, "range", "range/None", "arc radius of a second corner turning the other way "
        "(an S-bend; None: one corner)", low=5.0, high=1000.0, unit="m")
    second_turn_angle: ValueOrRange = _option(math.pi / 2, "range", "range", "angle of the second "
                                              "corner", low=0.05, high=math.pi, unit="rad",
                                              default_text="pi/2", bounds_text="0.05..pi rad")
    link_length: ValueOrRange = _option(10.0, "range", "range", "straight between the two corners",
                                        low=0.0, high=500.0, unit="m")
    driver: Mapping[str, ValueOrRange] | DriverParams | None = _option(
        None, "other", "dict/params", "DriverParams fields, each a number or a range (None: "
        "the defaults)")
    control_hz: float = _option(50.0, "number", "float", "control rate", low=1.0, high=1000.0,
                                unit="Hz", constructor_only=True)
    physics_dt: float = _option(1e-3, "number", "float", "physics step", low=1e-4, high=1e-2,
                                unit="s", constructor_only=True)
    actuator_tau: ValueOrRange | None = _option(None, "range", "range/None",
                                                "actuator lag (None: the vehicle's)",
                                                low=1e-3, high=2.0, unit="s")
    actuator_rate: ValueOrRange | None = _option(None, "range", "range/None",
                                                 "actuator rate limit (None: the vehicle's)",
                                                 low=1.0, high=1e9, unit="N/s")
    sensor_noise: ValueOrRange = _option(0.0, "range", "range", "observation noise std "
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
                                        bounds_text="0..0.5 rad", kernel=True)
    spin_sideslip: float = _option(math.radians(30.0), "number", "float",
                                   "sideslip that ends the episode (spin)",
                                   low=math.radians(25.0), high=math.pi / 2, unit="rad",
                                   default_text="30 deg", bounds_text="25..90 deg",
                                   kernel=True)
    spin_heading: float = _option(math.radians(60.0), "number", "float",
                                  "heading error that ends the episode (spin)",
                                  low=math.radians(25.0), high=math.radians(170.0),
                                  unit="rad", default_text="60 deg",
                                  bounds_text="25..170 deg", kernel=True)
    stall_speed: float = _option(2.0, "number", "float", "speed below which the car has "
                                 "stalled", low=0.5, high=20.0, unit="m/s", kernel=True)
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
                put(self, f.name, check_option_range(f.name, value, opt.low, opt.high, opt.unit,
                                                     allow_none=f.default is None))
            elif opt.kind == "number":
                put(self, f.name, check_option_number(f.name, value, opt.low, opt.high, opt.unit,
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
                    ranges[k] = check_option_range(f"driver[{k!r}]", tuple(v), 0.0, 1e6, "")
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
                weights[k] = check_option_number(f"reward_weights[{k!r}]", w, 0.0, 1e6, "")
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
    def driver_ranges(self) -> tuple[tuple[str, tuple[float, float]], ...]:
        """The driver's ranged parameters, ``(name, (low, high))`` in name order."""
        return self._driver_ranges

    @property
    def kernel_options(self) -> tuple[tuple[str, ValueOrRange], ...]:
        """The options the compiled step reads (:data:`KERNEL_OPTIONS`), ``(name, value)``
        in declaration order, each a number or a ``(low, high)`` range."""
        return tuple((name, getattr(self, name)) for name in KERNEL_OPTIONS)

    @property
    def mix_configs(self) -> tuple[CornerConfig, ...]:
        """The validated options of each ``mix`` entry (empty without a mix)."""
        return self._mix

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


def kernel_option_columns() -> tuple[Column, ...]:
    """The ``E`` columns of the options with ``Option.kernel``: name, unit and doc of each,
    in declaration order. Raises ``TypeError`` for a kernel option that is not a
    ``"number"`` or a ``"range"``, or whose default is None (a lane's value is one number
    each episode)."""
    columns = []
    for f in option_fields():
        opt = f.metadata["option"]
        if opt.kernel:
            if opt.kind not in ("number", "range") or f.default is None:
                raise TypeError(f"CornerConfig.{f.name}: kernel=True needs kind 'number' or "
                                f"'range' and a default that is not None (one number a "
                                f"lane and episode), not kind {opt.kind!r}, default "
                                f"{f.default!r}")
            columns.append(Column(f.name, opt.unit, opt.doc))
    return tuple(columns)


#: the options the compiled step reads, each a column of ``E`` (``Option.kernel``)
KERNEL_OPTIONS: tuple[str, ...] = tuple(c.name for c in kernel_option_columns())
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

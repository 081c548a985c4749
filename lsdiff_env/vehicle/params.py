"""Vehicle parameters: frozen, validated dataclasses (thesis symbols, SI units).

Every group validates itself on construction and raises a ``ValueError`` that names the
field, the value it got, its unit and the range it accepts.  The ranges are physical (from a
kart to a heavy truck, each preset well inside), so a number in the wrong unit (mm for m,
tonnes for kg, rpm for rad/s, kN for N) is refused rather than simulated; booleans, strings
and ``None`` are refused where a number is expected.  Presets live in
:mod:`lsdiff_env.vehicle.presets`; TOML load/save in :mod:`lsdiff_env.vehicle.io`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..validation import (
    Bounds,
    as_float_tuple,
    bounded,
    check_bounded_fields,
    check_each,
    check_field,
    check_in_range,
    check_number,
)
from .brakes import wheel_brake_torques
from .tyre import TyreModel, peak_friction, slip_stiffness

G_ACC = 9.81  # m/s^2, gravitational acceleration used throughout


# --- physical ranges --------------------------------------------------------------------
# Each parameter declares its range with its field (validation.bounded). Each range admits
# every preset (compact, sports, gt, f1) with a wide margin and anything from a kart to a
# heavy truck, and refuses the same number in a usual wrong unit (mm or cm instead of m,
# tonnes instead of kg, rpm instead of rad/s, kN instead of N).

# engine map speeds: presets 105-1990 rad/s; a map in rpm (up to 6800, say) is refused
_ENGINE_SPEED = Bounds(0.0, 3000.0, "rad/s", "engine speeds in rad/s: are they in rpm?")
# full-throttle torques: presets up to 672 N m (gt); a truck engine about 3000 N m
_ENGINE_TORQUE = Bounds(0.0, 1e4, "N m", "full-throttle torque in N m")
# gear ratios: presets 0.8-4.06; a truck's crawler gear is below 20
_GEAR_RATIO = Bounds(0.2, 20.0, "", "gearbox ratios (engine speed over output speed)")


@dataclass(frozen=True)
class Chassis:
    """Rigid body and suspension data [thesis 1.32-1.38, 4.1-4.3, 4.11-4.15].

    Attributes
    ----------
    m : total mass, kg.
    J : yaw moment of inertia about G, kg m^2.
    a1, a2 : distances of G from the front and rear axles, m (wheelbase l = a1 + a2).
    t1, t2 : front and rear track widths, m.
    h : height of G above the ground, m.
    d1, d2 : front and rear roll-centre heights, m.
    k_phi1, k_phi2 : front and rear roll stiffnesses, N m/rad.
    """

    # presets 660-1500 kg; 50 kg is below any car with its driver (1.25 is tonnes),
    # 50 t a loaded truck (a mass in grams is far above)
    m: float = bounded(50.0, 5e4, "kg", "a car's mass in kg: is it in tonnes?")
    # presets 450-2400 kg m^2; a kart about 20, a truck about 5e5
    J: float = bounded(10.0, 1e6, "kg m^2", "yaw inertia in kg m^2: is it in t m^2?")
    # presets 1.22-1.8 m; a value in mm or cm is 100-1000 times larger
    a1: float = bounded(0.1, 10.0, "m", "axle distance in m: is it in mm or cm?")
    a2: float = bounded(0.1, 10.0, "m", "axle distance in m: is it in mm or cm?")
    # presets 1.46-1.58 m; karts about 1 m, trucks 2.5 m
    t1: float = bounded(0.3, 3.5, "m", "track width in m: is it in mm or cm?")
    t2: float = bounded(0.3, 3.5, "m", "track width in m: is it in mm or cm?")
    # presets 0.30-0.55 m; a truck's G is below 3 m
    h: float = bounded(0.05, 3.0, "m", "height of G in m: is it in mm or cm?")
    d1: float
    d2: float
    # presets 3.2e4-1.5e5 N m/rad; a value in kN m/rad or per degree is far smaller
    k_phi1: float = bounded(1e3, 1e7, "N m/rad",
                            "roll stiffness in N m/rad: is it in kN m or per deg?")
    k_phi2: float = bounded(1e3, 1e7, "N m/rad",
                            "roll stiffness in N m/rad: is it in kN m or per deg?")

    def __post_init__(self) -> None:
        check_bounded_fields(self)
        check_number("Chassis", "d1", self.d1, "m")
        check_number("Chassis", "d2", self.d2, "m")
        check_field(self, "d1", 0 <= self.d1 < self.h, f"0 <= d1 < h = {self.h}")
        check_field(self, "d2", 0 <= self.d2 < self.h, f"0 <= d2 < h = {self.h}")

    @property
    def l(self) -> float:  # noqa: E743 - thesis symbol
        """Wheelbase a1 + a2, m."""
        return self.a1 + self.a2

    @property
    def d(self) -> float:
        """Roll-axis height under G, d = (a2 d1 + a1 d2) / l, m [1.37, 4.12]."""
        return (self.a2 * self.d1 + self.a1 * self.d2) / self.l

    @property
    def load_transfer(self) -> tuple[float, float]:
        """Lateral load-transfer coefficients (B1, B2), m/m: dFz_i = m B_i ay [1.37, 4.12].

        B1 = (a2 d1 / l + k_phi1 / k_phi (h - d)) / t1, B2 likewise with a1, d2, k_phi2, t2.
        """
        k_phi = self.k_phi1 + self.k_phi2
        b1 = (self.a2 * self.d1 / self.l + self.k_phi1 / k_phi * (self.h - self.d)) / self.t1
        b2 = (self.a1 * self.d2 / self.l + self.k_phi2 / k_phi * (self.h - self.d)) / self.t2
        return b1, b2


@dataclass(frozen=True)
class TyreParams:
    """Isotropic Magic Formula tyre of one axle [thesis 1.25-1.29, 4.6-4.10].

    ``mu = q1 Fz + q2`` is the peak friction coefficient at load Fz (q1 < 0 < q2; q1 in
    1/N), ``BCD = q3 sin(2 atan(Fz / q4))`` the slip stiffness (N per unit slip; q3 and q4
    in N), C the shape factor and E the curvature factor (E <= 1).  ``radius`` is the
    rolling radius R1 or R2, m.  ``model`` selects the force law
    (:class:`~lsdiff_env.vehicle.tyre.TyreModel`, a member, its value or its name): the
    Magic Formula by default.
    """

    # presets 0.30-0.33 m; kart tyres about 0.13 m, tractor tyres below 1.5 m
    radius: float = bounded(0.1, 1.5, "m", "rolling radius in m: is it in mm or cm, or a diameter?")
    # presets -6e-5 to -2.0e-5 1/N; at -1e-3 the friction is gone at about 1 kN (per kN: -0.025)
    q1: float = bounded(-1e-3, 0.0, "1/N", "friction falls with load: q1 < 0, per N (not per kN)",
                        open_hi=True)
    # presets 1.10-1.85; a road or racing tyre's peak friction stays below 4
    q2: float = bounded(0.0, 4.0, "", "the peak friction coefficient at zero load", open_lo=True)
    # presets 4.0e4-8.0e4 N; a value in kN is 1000 times smaller
    q3: float = bounded(1e3, 1e7, "N", "slip stiffness scale in N: is it in kN?")
    # presets 4000-5500 N
    q4: float = bounded(100.0, 1e6, "N", "slip stiffness knee load in N: is it in kN?")
    # Magic Formula shape factor: 0 < C < 2 (lateral tyres about 1.3-1.6)
    C: float = bounded(0.0, 2.0, "", "the Magic Formula shape factor", default=1.5, open_lo=True,
                       open_hi=True)
    # curvature factor: above 1 the force reverses at large slip; fitted tyres stay above -10
    E: float = bounded(-10.0, 1.0, "", "the Magic Formula curvature factor", default=0.0)
    model: TyreModel = TyreModel.MAGIC_FORMULA

    def __post_init__(self) -> None:
        model = self.model
        try:
            if isinstance(model, bool):  # TyreModel(True) would be model 1
                raise ValueError
            model = TyreModel[model.upper()] if isinstance(model, str) else TyreModel(model)
        except (KeyError, ValueError):
            raise ValueError(f"TyreParams.model = {self.model!r} is invalid: expected one of "
                             f"{[m.name.lower() for m in TyreModel]} or its number") from None
        object.__setattr__(self, "model", model)
        check_bounded_fields(self)

    @property
    def max_load(self) -> float:
        """Load (N) at which q1 Fz + q2 reaches zero: the model's validity limit."""
        return -self.q2 / self.q1

    def friction(self, fz: float) -> float:
        """Peak friction coefficient q1 Fz + q2 at load ``fz`` (N) [1.26], clipped beyond
        the load range as the tyre model clips it (:func:`~.tyre.peak_friction`)."""
        return peak_friction(fz, self.q1, self.q2)

    def slip_stiffness(self, fz: float) -> float:
        """BCD = q3 sin(2 atan(Fz/q4)), N per unit slip [1.27] (:func:`~.tyre.slip_stiffness`)."""
        return slip_stiffness(fz, self.q3, self.q4)


@dataclass(frozen=True)
class Tyres:
    """Front and rear axle tyres (they may differ)."""

    front: TyreParams
    rear: TyreParams

    def __post_init__(self) -> None:
        for axle in ("front", "rear"):
            value = getattr(self, axle)
            if not isinstance(value, TyreParams):
                raise ValueError(f"Tyres.{axle} = {value!r} is invalid: expected a TyreParams")


@dataclass(frozen=True)
class Aero:
    """Aerodynamics: drag 0.5 rho S cx u|u| and downforce 0.5 rho S cz u^2 [4.1, 4.14].

    ``balance`` is the front share of the downforce (our choice; the thesis only says
    downforce adds to the loads); ``drag_height`` the height of the drag line above the
    ground (0 = the thesis' choice, no pitching moment), m.  ``S`` frontal area, m^2; ``cx``,
    ``cz`` drag and downforce coefficients (dimensionless); ``rho`` air density, kg/m^3.
    """

    # presets 1.5-2.0 m^2; a truck about 10 m^2 (a value in cm^2 is 1e4 times larger)
    S: float = bounded(0.1, 20.0, "m^2", "frontal area in m^2: is it in cm^2?")
    # presets 0.32-0.9; a bluff truck about 1
    cx: float = bounded(0.0, 3.0, "", "the drag coefficient")
    # presets 0-3.0 (f1); the highest-downforce racing cars stay below 6
    cz: float = bounded(0.0, 6.0, "", "the downforce coefficient (downforce positive)", default=0.0)
    balance: float = bounded(0.0, 1.0, "", "the front share of the downforce", default=0.5)
    # presets 1.2 kg/m^3; air at altitude or in the cold stays within 0.3-2
    rho: float = bounded(0.3, 2.0, "kg/m^3", "air density in kg/m^3", default=1.2)
    drag_height: float = bounded(0.0, 3.0, "m", "height of the drag line in m: is it in mm or cm?",
                                 default=0.0)

    def __post_init__(self) -> None:
        check_bounded_fields(self)

    @property
    def half_rho_s(self) -> float:
        """0.5 rho S, N per (m/s)^2 and unit coefficient: drag = half_rho_s cx u|u| [4.1]."""
        return 0.5 * self.rho * self.S


@dataclass(frozen=True)
class Driveline:
    """Engine map, gearbox and inertias [thesis 4.17-4.29].

    The engine torque at full throttle is the piecewise-linear curve
    ``engine_torque(engine_speed)`` (N m over rad/s, held flat outside the table); at
    throttle psi the engine gives ``psi * T_full - (1 - psi) * T_drag`` with the closed-throttle
    drag ``T_drag = drag_torque0 + drag_coeff * We`` (engine braking; N m and N m s/rad).
    Above ``rev_limit`` (rad/s; ``idle_speed`` likewise) the fuel is cut (only the drag
    torque remains).  The overall ratio of gear g is
    ``tau = 1 / (gear_ratios[g-1] * final_drive)`` (case speed over engine speed, < 1).

    Inertias: Je flywheel (engine, clutch, gearbox), Jc differential case, Ja one rear
    half-axle with wheel and side gear, Jw one front wheel; kg m^2.
    """

    engine_speed: tuple[float, ...]
    engine_torque: tuple[float, ...]
    # closed-throttle drag: presets 10-20 N m and 0.02-0.06 N m s/rad
    drag_torque0: float = bounded(0.0, 1e3, "N m", "engine drag torque in N m")
    drag_coeff: float = bounded(0.0, 10.0, "N m s/rad", "engine drag per rad/s: is it per rpm?")
    # presets 89-419 rad/s (850-4000 rpm); 850 rpm written as 850 is refused
    idle_speed: float = bounded(20.0, 700.0, "rad/s", "idle speed in rad/s: is it in rpm?")
    # presets 712-1990 rad/s (6800-19000 rpm); 3000 rad/s is about 28600 rpm, beyond any
    # car engine, and below any rev limit written in rpm
    rev_limit: float = bounded(50.0, 3000.0, "rad/s", "rev limit in rad/s: is it in rpm?")
    gear_ratios: tuple[float, ...]
    # presets 3.15-6.0
    final_drive: float = bounded(1.0, 15.0, "", "the final-drive ratio")
    # inertias, presets: Je 0.04-0.25, Jc 0.05-0.08, Ja 0.9-1.3, Jw 0.7-1.2 kg m^2
    Je: float = bounded(0.005, 5.0, "kg m^2", "flywheel inertia in kg m^2: is it in g m^2?")
    Jc: float = bounded(0.005, 5.0, "kg m^2", "differential case inertia in kg m^2")
    Ja: float = bounded(0.05, 20.0, "kg m^2", "half-axle and wheel inertia in kg m^2")
    Jw: float = bounded(0.05, 20.0, "kg m^2", "wheel inertia in kg m^2")

    MAX_MAP_POINTS = 16
    MAX_GEARS = 8

    def __post_init__(self) -> None:
        for name, unit in (("engine_speed", "rad/s"), ("engine_torque", "N m"),
                           ("gear_ratios", "")):
            object.__setattr__(self, name, as_float_tuple(self, name, unit))
        check_bounded_fields(self)
        n = len(self.engine_speed)
        check_field(self, "engine_speed", 2 <= n <= self.MAX_MAP_POINTS,
                    f"between 2 and {self.MAX_MAP_POINTS} points")
        check_field(self, "engine_torque", len(self.engine_torque) == n,
                    f"as many points as engine_speed ({n})")
        speeds = self.engine_speed
        check_field(self, "engine_speed",
                    all(b > a for a, b in zip(speeds, speeds[1:], strict=False)),
                    "strictly increasing speeds in rad/s")
        check_each(self, "engine_speed", _ENGINE_SPEED)
        check_each(self, "engine_torque", _ENGINE_TORQUE)
        check_field(self, "rev_limit", self.rev_limit > self.idle_speed,
                    f"> idle_speed = {self.idle_speed} rad/s")
        check_field(self, "gear_ratios", 1 <= len(self.gear_ratios) <= self.MAX_GEARS,
                    f"1 to {self.MAX_GEARS} ratios")
        check_each(self, "gear_ratios", _GEAR_RATIO)
        ratios = self.gear_ratios
        check_field(self, "gear_ratios",
                    all(b < a for a, b in zip(ratios, ratios[1:], strict=False)),
                    "ratios falling from first gear to top gear")

    @property
    def n_gears(self) -> int:
        """Number of forward gears."""
        return len(self.gear_ratios)

    def tau(self, gear: int) -> float:
        """Overall ratio tau = Wc/We of gear ``gear`` (1-based) [4.17]."""
        if not 1 <= gear <= self.n_gears:
            raise ValueError(f"gear = {gear} is invalid: expected 1..{self.n_gears}")
        return 1.0 / (self.gear_ratios[gear - 1] * self.final_drive)


@dataclass(frozen=True)
class Differential:
    """Clutch-pack limited-slip differential [thesis 4.21-4.35] and its hydraulic actuator.

    ``ld``, ``hd``: pinion geometry (m); the wheel-torque difference is Tf ld/hd [4.24].
    ``ks``, ``kc``: static and kinetic clutch capacities, Tf = k p (m, torque per newton of
    clamp force). ``p_max``: largest clamp force the hydraulics can set, N. ``eps``: speed
    difference (rad/s) below which an approaching slipping axle locks. ``actuator_tau``
    (s) and ``actuator_rate`` (N/s): first-order lag and rate limit of the hydraulic
    circuit that sets p (used by the environment).
    """

    # pinion geometry: presets 0.08 / 0.04 m; a value in mm is 1000 times larger
    ld: float = bounded(0.005, 0.5, "m", "pinion geometry in m: is it in mm?")
    hd: float = bounded(0.005, 0.5, "m", "pinion geometry in m: is it in mm?")
    ks: float
    # clutch capacity k = n mu r: presets 0.03-0.04 m (static 1.1 times that); 20 plates,
    # mu 0.2, r 0.15 m give 0.6
    kc: float = bounded(0.0, 1.0, "m", "kinetic capacity (torque per N of clamp force) in m",
                        open_lo=True)
    # presets 15-32 kN; a value in kN is refused; the top admits a spool (a huge p_max)
    p_max: float = bounded(100.0, 1e9, "N", "largest clamp force in N: is it in kN?")
    # lock threshold: presets 0.05 rad/s
    eps: float = bounded(0.0, 10.0, "rad/s", "lock threshold in rad/s", default=0.05, open_lo=True)
    # hydraulic lag: presets 0.03 s; a value in ms is 1000 times larger
    actuator_tau: float = bounded(1e-4, 10.0, "s", "actuator time constant in s: is it in ms?",
                                  default=0.03)
    # rate limit: presets 2e5 N/s
    actuator_rate: float = bounded(1.0, 1e12, "N/s", "actuator rate limit in N/s", default=2.0e5)

    def __post_init__(self) -> None:
        check_bounded_fields(self)
        check_in_range("Differential", "ks", self.ks,
                       Bounds(self.kc, 1.0, "m", f"static capacity >= kinetic kc = {self.kc}"))


@dataclass(frozen=True)
class Brakes:
    """Brake system: total torque at full pedal (N m, all four wheels) and front share."""

    # presets 5-10 kN m at full pedal; a truck about 1e5 N m; a value in kN m is refused
    max_torque: float = bounded(100.0, 1e5, "N m", "total brake torque in N m: is it in kN m?")
    front_bias: float = bounded(0.0, 1.0, "", "the front share of the brake torque")

    def __post_init__(self) -> None:
        check_bounded_fields(self)

    def wheel_torques(self, pedal: float) -> tuple[float, float, float, float]:
        """Brake torques (N m) on wheels 11, 12, 21, 22 at pedal position 0..1."""
        if not 0.0 <= pedal <= 1.0:
            raise ValueError(f"brake pedal = {pedal!r} is invalid: expected 0 <= pedal <= 1")
        front, rear = wheel_brake_torques(pedal, self.max_torque, self.front_bias)
        return (front, front, rear, rear)


@dataclass(frozen=True)
class VehicleParams:
    """A whole car: every group above plus a name."""

    chassis: Chassis
    tyres: Tyres
    aero: Aero
    driveline: Driveline
    differential: Differential
    brakes: Brakes
    name: str = field(default="custom")

    def __post_init__(self) -> None:
        groups = {"chassis": Chassis, "tyres": Tyres, "aero": Aero, "driveline": Driveline,
                  "differential": Differential, "brakes": Brakes}
        for name, cls in groups.items():
            value = getattr(self, name)
            if not isinstance(value, cls):
                raise ValueError(f"VehicleParams.{name} = {value!r} is invalid: expected a "
                                 f"{cls.__name__}")
        if not isinstance(self.name, str):
            raise ValueError(f"VehicleParams.name = {self.name!r} is invalid: expected a string")
        axles = zip(("front", "rear"), (self.tyres.front, self.tyres.rear),
                    self.static_loads(), strict=True)
        for axle, tyre, static in axles:
            if static >= tyre.max_load:
                raise ValueError(
                    f"tyres.{axle}: static load {static:.0f} N exceeds the load "
                    f"{tyre.max_load:.0f} N where q1 Fz + q2 reaches zero; make q1 closer to 0"
                )

    def static_loads(self) -> tuple[float, float]:
        """Static vertical load of one front and one rear tyre, N [1.39, 4.15]."""
        c = self.chassis
        return (c.m * G_ACC * c.a2 / (2 * c.l), c.m * G_ACC * c.a1 / (2 * c.l))

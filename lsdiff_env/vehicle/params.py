"""Vehicle parameters: frozen, validated dataclasses (thesis symbols, SI units).

Every group validates itself on construction and raises a ``ValueError`` that names the
field, the value it got and the range it accepts.  Presets live in
:mod:`lsdiff_env.vehicle.presets`; TOML load/save in :mod:`lsdiff_env.vehicle.io`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from .brakes import wheel_brake_torques
from .tyre import TyreModel, peak_friction, slip_stiffness

G_ACC = 9.81  # m/s^2, gravitational acceleration used throughout


def _check(obj: object, name: str, ok: bool, allowed: str) -> None:
    if not ok:
        value = getattr(obj, name)
        raise ValueError(
            f"{type(obj).__name__}.{name} = {value!r} is invalid: expected {allowed}"
        )


def _check_finite(obj: object) -> None:
    for f in fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, f.name)
        values = value if isinstance(value, tuple) else (value,)
        for x in values:
            if isinstance(x, float | int) and not math.isfinite(x):
                raise ValueError(
                    f"{type(obj).__name__}.{f.name} = {value!r} is invalid: expected finite numbers"
                )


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

    m: float
    J: float
    a1: float
    a2: float
    t1: float
    t2: float
    h: float
    d1: float
    d2: float
    k_phi1: float
    k_phi2: float

    def __post_init__(self) -> None:
        _check_finite(self)
        for name in ("m", "J", "a1", "a2", "t1", "t2", "h", "k_phi1", "k_phi2"):
            _check(self, name, getattr(self, name) > 0, "a positive number")
        _check(self, "d1", 0 <= self.d1 < self.h, f"0 <= d1 < h = {self.h}")
        _check(self, "d2", 0 <= self.d2 < self.h, f"0 <= d2 < h = {self.h}")

    @property
    def l(self) -> float:  # noqa: E743 - thesis symbol
        """Wheelbase a1 + a2, m."""
        return self.a1 + self.a2

    @property
    def d(self) -> float:
        """Roll-axis height under G, d = (a2 d1 + a1 d2) / l, m [4.13]."""
        return (self.a2 * self.d1 + self.a1 * self.d2) / self.l

    @property
    def load_transfer(self) -> tuple[float, float]:
        """Lateral load-transfer coefficients (B1, B2), m/m: dFz_i = m B_i ay [4.12, 4.13].

        B1 = (a2 d1 / l + k_phi1 / k_phi (h - d)) / t1, B2 likewise with a1, d2, k_phi2, t2.
        """
        k_phi = self.k_phi1 + self.k_phi2
        b1 = (self.a2 * self.d1 / self.l + self.k_phi1 / k_phi * (self.h - self.d)) / self.t1
        b2 = (self.a1 * self.d2 / self.l + self.k_phi2 / k_phi * (self.h - self.d)) / self.t2
        return b1, b2


@dataclass(frozen=True)
class TyreParams:
    """Isotropic Magic Formula tyre of one axle [thesis 1.25-1.29, 4.6-4.10].

    ``mu = q1 Fz + q2`` is the peak friction coefficient at load Fz (q1 < 0 < q2),
    ``BCD = q3 sin(2 atan(Fz / q4))`` the slip stiffness (N per unit slip), C the shape
    factor and E the curvature factor (E <= 1).  ``radius`` is the rolling radius R1 or R2, m.
    ``model`` selects the force law (:class:`~lsdiff_env.vehicle.tyre.TyreModel`, a member,
    its value or its name): the Magic Formula by default.
    """

    radius: float
    q1: float
    q2: float
    q3: float
    q4: float
    C: float = 1.5
    E: float = 0.0
    model: TyreModel = TyreModel.MAGIC_FORMULA

    def __post_init__(self) -> None:
        model = self.model
        try:
            model = TyreModel[model.upper()] if isinstance(model, str) else TyreModel(model)
        except (KeyError, ValueError):
            raise ValueError(f"TyreParams.model = {self.model!r} is invalid: expected one of "
                             f"{[m.name.lower() for m in TyreModel]} or its number") from None
        object.__setattr__(self, "model", model)
        _check_finite(self)
        _check(self, "radius", self.radius > 0, "a positive rolling radius in m")
        _check(self, "q1", self.q1 < 0, "q1 < 0 (friction falls with load)")
        _check(self, "q2", self.q2 > 0, "q2 > 0 (friction at zero load)")
        _check(self, "q3", self.q3 > 0, "q3 > 0, N")
        _check(self, "q4", self.q4 > 0, "q4 > 0, N")
        _check(self, "C", 0 < self.C < 2, "0 < C < 2")
        _check(self, "E", self.E <= 1, "E <= 1 (else the force reverses at large slip)")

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


@dataclass(frozen=True)
class Aero:
    """Aerodynamics: drag 0.5 rho S cx u|u| and downforce 0.5 rho S cz u^2 [4.1, 4.14].

    ``balance`` is the front share of the downforce (our choice; the thesis only says
    downforce adds to the loads); ``drag_height`` the height of the drag line above the
    ground (0 = the thesis' choice, no pitching moment), m.
    """

    S: float
    cx: float
    cz: float = 0.0
    balance: float = 0.5
    rho: float = 1.2
    drag_height: float = 0.0

    def __post_init__(self) -> None:
        _check_finite(self)
        _check(self, "S", self.S > 0, "a positive frontal area in m^2")
        _check(self, "cx", self.cx >= 0, "cx >= 0")
        _check(self, "cz", self.cz >= 0, "cz >= 0 (downforce positive)")
        _check(self, "balance", 0 <= self.balance <= 1, "0 <= balance <= 1")
        _check(self, "rho", self.rho > 0, "rho > 0, kg/m^3")
        _check(self, "drag_height", self.drag_height >= 0, "drag_height >= 0, m")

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
    drag ``T_drag = drag_torque0 + drag_coeff * We`` (engine braking).  Above ``rev_limit``
    the fuel is cut (only the drag torque remains).  The overall ratio of gear g is
    ``tau = 1 / (gear_ratios[g-1] * final_drive)`` (case speed over engine speed, < 1).

    Inertias: Je flywheel (engine, clutch, gearbox), Jc differential case, Ja one rear
    half-axle with wheel and side gear, Jw one front wheel; kg m^2.
    """

    engine_speed: tuple[float, ...]
    engine_torque: tuple[float, ...]
    drag_torque0: float
    drag_coeff: float
    idle_speed: float
    rev_limit: float
    gear_ratios: tuple[float, ...]
    final_drive: float
    Je: float
    Jc: float
    Ja: float
    Jw: float

    MAX_MAP_POINTS = 16
    MAX_GEARS = 8

    def __post_init__(self) -> None:
        object.__setattr__(self, "engine_speed", tuple(float(x) for x in self.engine_speed))
        object.__setattr__(self, "engine_torque", tuple(float(x) for x in self.engine_torque))
        object.__setattr__(self, "gear_ratios", tuple(float(x) for x in self.gear_ratios))
        _check_finite(self)
        n = len(self.engine_speed)
        _check(self, "engine_speed", 2 <= n <= self.MAX_MAP_POINTS,
               f"between 2 and {self.MAX_MAP_POINTS} points")
        _check(self, "engine_torque", len(self.engine_torque) == n,
               f"as many points as engine_speed ({n})")
        _check(self, "engine_speed",
               all(b > a for a, b in zip(self.engine_speed, self.engine_speed[1:], strict=False)),
               "strictly increasing speeds in rad/s")
        _check(self, "engine_torque", all(t >= 0 for t in self.engine_torque),
               "non-negative full-throttle torques in N m")
        _check(self, "drag_torque0", self.drag_torque0 >= 0, ">= 0, N m")
        _check(self, "drag_coeff", self.drag_coeff >= 0, ">= 0, N m s/rad")
        _check(self, "idle_speed", self.idle_speed > 0, "> 0, rad/s")
        _check(self, "rev_limit", self.rev_limit > self.idle_speed,
               f"> idle_speed = {self.idle_speed} rad/s")
        _check(self, "gear_ratios", 1 <= len(self.gear_ratios) <= self.MAX_GEARS
               and all(g > 0 for g in self.gear_ratios),
               f"1 to {self.MAX_GEARS} positive ratios")
        _check(self, "gear_ratios",
               all(b < a for a, b in zip(self.gear_ratios, self.gear_ratios[1:], strict=False)),
               "ratios falling from first gear to top gear")
        for name in ("final_drive", "Je", "Jc", "Ja", "Jw"):
            _check(self, name, getattr(self, name) > 0, "a positive number")

    @property
    def n_gears(self) -> int:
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

    ld: float
    hd: float
    ks: float
    kc: float
    p_max: float
    eps: float = 0.05
    actuator_tau: float = 0.03
    actuator_rate: float = 2.0e5

    def __post_init__(self) -> None:
        _check_finite(self)
        for name in ("ld", "hd", "kc", "p_max", "eps", "actuator_tau", "actuator_rate"):
            _check(self, name, getattr(self, name) > 0, "a positive number")
        _check(self, "ks", self.ks >= self.kc, f"ks >= kc = {self.kc} (static >= kinetic)")

    @property
    def max_torque_difference(self) -> float:
        """Largest locked wheel-torque difference ks p_max ld/hd, N m [4.24]."""
        return self.ks * self.p_max * self.ld / self.hd


@dataclass(frozen=True)
class Brakes:
    """Brake system: total torque at full pedal (N m, all four wheels) and front share."""

    max_torque: float
    front_bias: float

    def __post_init__(self) -> None:
        _check_finite(self)
        _check(self, "max_torque", self.max_torque > 0, "a positive torque in N m")
        _check(self, "front_bias", 0 <= self.front_bias <= 1, "0 <= front_bias <= 1")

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
        axles = zip(("front", "rear"), (self.tyres.front, self.tyres.rear),
                    self.static_loads(), strict=True)
        for axle, tyre, static in axles:
            if static >= tyre.max_load:
                raise ValueError(
                    f"tyres.{axle}: static load {static:.0f} N exceeds the load "
                    f"{tyre.max_load:.0f} N where q1 Fz + q2 reaches zero; make q1 closer to 0"
                )

    def static_loads(self) -> tuple[float, float]:
        """Static vertical load of one front and one rear tyre, N [1.38]."""
        c = self.chassis
        return (c.m * G_ACC * c.a2 / (2 * c.l), c.m * G_ACC * c.a1 / (2 * c.l))

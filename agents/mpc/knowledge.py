"""What a model-based controller knows about an episode, and the model it builds from it.

An episode of a scenario id is its draws: the road (corner geometry, width), the friction,
the driver's aggressiveness and entry speed, the car (the flagship mixes cars), the driver's
ranged parameters (the lift-off's timing), a low-grip patch and a split-friction exit.
The environment's observation shows none of them; a model-predictive controller needs all
of them to simulate the episode's future. :data:`KNOWLEDGE` says, draw by draw, where each
controller's value comes from, and :func:`model_scenario` builds the scenario a model lane
simulates from exactly those sources:

* **measured**: the road ahead (the geometry: a map, as an engine-control unit with
  navigation data has) and the car's state (wheel speeds, yaw rate, accelerations,
  position and heading on the road, the driver's pedals and steer, the actuator's force,
  the differential's mode: a full state estimate), copied from the environment at every
  decision; the entry speed is the car's speed at the start;
* **estimated**: friction, aggressiveness and the car, from the observation history
  (:mod:`agents.mpc.estimator`);
* **nominal**: what cannot be inferred before it happens (a patch: none; the lift-off's
  timing: the middle of its range; for the flagship, the other slices' features: those of
  the slice that drives the estimated car first);
* **true**: told by the environment (``mpc_privileged``'s static draws).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from lsdiff_env.envs import VARIANTS
from lsdiff_env.envs.config import CornerConfig, config_from_kwargs
from lsdiff_env.scenario.draw import Scenario, corner_speeds

#: the static hidden draws a hypothesis names; ``mpc_privileged`` is told these
STATIC_DRAWS: tuple[str, ...] = ("mu", "aggressiveness", "car")

#: draw -> where each controller's value comes from (docs/controllers.md's table); the
#: observation-only controllers (the rules, ``ppo``, ``mpc_distilled``) see the road through
#: the observation's curvature preview and distance to the exit
KNOWLEDGE: dict[str, dict[str, str]] = {
    "road geometry": {"observation-only": "preview in the observation",
                      "mpc": "measured (map)", "mpc_privileged": "measured (map)",
                      "oracle": "true"},
    "car state": {"observation-only": "observation", "mpc": "measured (full state)",
                  "mpc_privileged": "measured (full state)", "oracle": "true"},
    "entry speed": {"observation-only": "observation at the start",
                    "mpc": "measured at the start", "mpc_privileged": "measured at the start",
                    "oracle": "true"},
    "friction mu": {"observation-only": "-", "mpc": "estimated", "mpc_privileged": "true",
                    "oracle": "true"},
    "aggressiveness": {"observation-only": "-", "mpc": "estimated", "mpc_privileged": "true",
                       "oracle": "true"},
    "car (flagship mix)": {"observation-only": "calibration of the id's car",
                           "mpc": "estimated", "mpc_privileged": "true", "oracle": "true"},
    "lift-off timing": {"observation-only": "-", "mpc": "nominal (mid-range)",
                        "mpc_privileged": "nominal (mid-range)", "oracle": "true"},
    "low-grip patch": {"observation-only": "-", "mpc": "nominal (none)",
                       "mpc_privileged": "nominal (none)", "oracle": "true"},
    "slice's road features (flagship)": {"observation-only": "-", "mpc": "nominal",
                                         "mpc_privileged": "nominal", "oracle": "true"},
    "options the kernel reads (thresholds)": {"observation-only": "-",
                                              "mpc": "nominal (mid-range where drawn)",
                                              "mpc_privileged": "nominal (mid-range where drawn)",
                                              "oracle": "true"},
}
#: the columns of :data:`KNOWLEDGE`
KNOWERS: tuple[str, ...] = ("observation-only", "mpc", "mpc_privileged", "oracle")


def knowledge_table() -> str:
    """:data:`KNOWLEDGE` as a Markdown table (docs/controllers.md holds it)."""
    lines = ["| draw | " + " | ".join(KNOWERS) + " |", "|---" * (len(KNOWERS) + 1) + "|"]
    lines += [f"| {draw} | " + " | ".join(src[w] for w in KNOWERS) + " |"
              for draw, src in KNOWLEDGE.items()]
    return "\n".join(lines)


@dataclass(frozen=True)
class Hypothesis:
    """Values of the static hidden draws: road friction scale ``mu`` (-), the driver's
    ``aggressiveness`` (apex speed over grip-limit speed, -) and the ``car`` (a preset)."""

    mu: float
    aggressiveness: float
    car: str


def _car_of(cfg: CornerConfig) -> str:
    if not isinstance(cfg.vehicle, str):
        raise ValueError("a model-based controller needs the scenario's car as a preset name, "
                         "not a custom VehicleParams")
    return cfg.vehicle


def id_config(env_id: str) -> CornerConfig:
    """The options of a registered id (the calibration a controller is made for)."""
    if env_id not in VARIANTS:
        raise ValueError(f"env id {env_id!r} is not registered: choose one of "
                         f"{', '.join(VARIANTS)}")
    return config_from_kwargs(VARIANTS[env_id])


def slices(env_id: str) -> tuple[CornerConfig, ...]:
    """The options an episode of ``env_id`` is drawn from: its mix's entries, or itself."""
    cfg = id_config(env_id)
    return cfg.mix_configs or (cfg,)


def cars(env_id: str) -> tuple[str, ...]:
    """The cars an episode of ``env_id`` may drive, in the order of its slices."""
    return tuple(dict.fromkeys(_car_of(c) for c in slices(env_id)))


def nominal_config(env_id: str, car: str) -> CornerConfig:
    """The options a model of ``env_id`` with ``car`` is built from: the first slice that
    drives that car (the id itself without a mix)."""
    for cfg in slices(env_id):
        if _car_of(cfg) == car:
            return cfg
    raise ValueError(f"{env_id} never drives the car {car!r}: it drives {', '.join(cars(env_id))}")


def draw_range(env_id: str, car: str, name: str) -> tuple[float, float]:
    """The range (low, high) of the option ``name`` (``mu`` or ``aggressiveness``) over
    ``env_id``'s slices that drive ``car``."""
    lows, highs = [], []
    for cfg in slices(env_id):
        if _car_of(cfg) != car:
            continue
        value = getattr(cfg, name)
        lo, hi = value if isinstance(value, tuple) else (value, value)
        lows.append(lo)
        highs.append(hi)
    return min(lows), max(highs)


def truth(sc: Scenario) -> Hypothesis:
    """The static hidden draws of a drawn scenario (what ``mpc_privileged`` is told)."""
    return Hypothesis(mu=sc.mu, aggressiveness=sc.aggressiveness, car=_car_of(sc.config))


def model_scenario(real: Scenario, hyp: Hypothesis, env_id: str) -> Scenario:
    """The scenario a model lane simulates: ``real``'s road and entry speed (measured),
    the static draws of ``hyp``, and nominal values for the rest (:data:`KNOWLEDGE`).

    The driver's target speeds follow from ``hyp`` as in the draw itself
    (:func:`lsdiff_env.scenario.draw.corner_speeds`).
    """
    cfg = nominal_config(env_id, hyp.car)
    geom = real.geometry
    v_grip, mu_eff, v_apex = corner_speeds(cfg.vehicle_params(), hyp.mu, hyp.aggressiveness,
                                           geom.radius, geom.second_radius)
    driver = cfg.driver_params
    if cfg.driver_ranges:
        driver = replace(driver, **{k: 0.5 * (lo + hi) for k, (lo, hi) in cfg.driver_ranges})
    kernel_values = tuple((name, 0.5 * (value[0] + value[1]) if isinstance(value, tuple)
                           else float(value)) for name, value in cfg.kernel_options)
    return replace(real, mu=hyp.mu, aggressiveness=hyp.aggressiveness, v_grip=v_grip,
                   mu_eff=mu_eff, v_apex=v_apex, driver=driver, patch=(1.0, 0.0, 0.0),
                   split_mu=cfg.split_mu, config=cfg, kernel_values=kernel_values,
                   mix_index=-1)

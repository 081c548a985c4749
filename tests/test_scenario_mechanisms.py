"""The scenario mechanisms behind the benchmark's slices: S-bend geometry, the ISO 9816
lift-off, the low-grip patch, the flagship mix, and the driver's parameter ranges."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import fields

import gymnasium as gym
import numpy as np
import pytest

import lsdiff_env  # noqa: F401 - registers the ids
from lsdiff_env.envs.config import CornerConfig
from lsdiff_env.envs.registration import FLAGSHIP_SLICES, VARIANTS
from lsdiff_env.scenario import PHASES
from lsdiff_env.scenario.draw import draw_scenario
from lsdiff_env.scenario.driver import DRIVER, DriverParams
from lsdiff_env.scenario.track import DS, NTR, ROAD, CornerGeometry, build_centreline
from lsdiff_env.validation import field_bounds
from lsdiff_env.vehicle.layout import INPUT


def test_s_bend_turns_one_way_then_back_by_the_second_angle() -> None:
    g = CornerGeometry(radius=30.0, turn_angle=1.0, direction=1, clothoid_share=0.3,
                       entry_length=50.0, exit_distance=30.0, half_width=4.5,
                       second_radius=60.0, second_turn_angle=0.8, link_length=10.0)
    st = g.stations()
    n = g.n_points()
    tab = np.zeros((n, NTR))
    build_centreline(tab, n, st["s0"], *g.lengths(1), 1 / 30.0, st["s_second"], *g.lengths(2),
                     -1 / 60.0)
    j_link = int((st["s_second"] - 5.0) / DS)
    assert tab[j_link, ROAD.heading] == pytest.approx(1.0, abs=1e-9)  # first corner done
    assert tab[j_link, ROAD.kappa] == 0.0  # the straight link
    assert tab[-1, ROAD.heading] == pytest.approx(1.0 - 0.8, abs=1e-9)
    j_apex = int(st["s_apex"] / DS)
    assert tab[j_apex, ROAD.kappa] == pytest.approx(-1 / 60.0)  # the apex is the second's
    assert g.final_direction == -1
    assert st["s0"] < st["s1"] < st["s_second"] < st["s_apex"] < st["s2"] < st["s3"]


def _run(env_id: str, seed: int, **options: object) -> list[dict[str, float]]:
    """Per control step: driver throttle, road friction at a front and a rear wheel."""
    env = gym.make(env_id, **options)
    env.reset(seed=seed)
    b = env.unwrapped.batch
    rows = []
    while True:
        *_, term, trunc, info = env.step(np.array([1.0], np.float32))
        rows.append({"throttle": b.D[0, DRIVER.throttle], "mu_front": b.vehicle.C[0, INPUT.mu11],
                     "mu_rear": b.vehicle.C[0, INPUT.mu21], "phase": info["phase"]})
        if term or trunc:
            env.close()
            return rows


def test_lift_off_closes_the_throttle_for_its_duration_after_the_apex() -> None:
    rows = _run("LSDiffCornerExit-v0", 3, driver={"liftoff_delay": 1.0, "liftoff_time": 0.6})
    base = _run("LSDiffCornerExit-v0", 3)
    k_apex = next(k for k, r in enumerate(rows) if PHASES[r["phase"]] == "traction")
    dt = 0.02
    window = range(k_apex + round(1.0 / dt) + 1, k_apex + round(1.6 / dt) - 1)
    assert all(rows[k]["throttle"] == 0.0 for k in window)  # closed 1.0-1.6 s after it
    assert max(base[k]["throttle"] for k in window) > 0.2  # where the driver was on it
    after = range(window[-1] + 5, min(window[-1] + 50, len(rows)))
    assert max(rows[k]["throttle"] for k in after) > 0.2  # and squeezes it on again


def test_low_grip_patch_scales_front_then_rear_friction() -> None:
    rows = _run("LSDiffCornerExit-v0", 4, mu=0.9, radius=40.0, patch_mu=0.5, patch_at=10.0,
                patch_length=10.0)
    front = [r["mu_front"] for r in rows]
    rear = [r["mu_rear"] for r in rows]
    assert set(np.round(front, 9)) == {0.9, 0.45} and set(np.round(rear, 9)) == {0.9, 0.45}
    k_front, k_rear = front.index(0.45), rear.index(0.45)
    assert k_front <= k_rear  # the front axle reaches it first
    assert sum(1 for m in front if m == 0.45) < 50  # 10 m at 15-30 m/s: under 1 s


def test_flagship_mix_draws_every_slice_with_its_own_options() -> None:
    cfg = CornerConfig(**VARIANTS["LSDiffCorner-v0"])
    rng = np.random.default_rng(0)
    drawn = [draw_scenario(rng, cfg) for _ in range(400)]
    counts = Counter(sc.mix_index for sc in drawn)
    assert set(counts) == set(range(len(FLAGSHIP_SLICES)))
    assert min(counts.values()) > 25  # uniform: 50 expected of each
    for sc in drawn:
        slice_kwargs = VARIANTS[FLAGSHIP_SLICES[sc.mix_index]]
        assert sc.config.vehicle == slice_kwargs.get("vehicle", "sports")
        assert sc.geometry.is_chicane == ("second_radius" in slice_kwargs)
        assert (sc.patch[0] < 1.0) == ("patch_mu" in slice_kwargs)


def test_mix_entries_are_validated_when_the_env_is_made() -> None:
    with pytest.raises(ValueError, match=r"mix\[1\] has unknown or fixed keys \['wheels'\]"):
        gym.make("LSDiffCorner-v0", mix=[{}, {"wheels": 4}])
    with pytest.raises(ValueError, match="mix"):
        gym.make("LSDiffCorner-v0", mix={"mu": 0.5})
    with pytest.raises(ValueError, match="mu"):
        gym.make("LSDiffCorner-v0", mix=[{"mu": 5.0}])


def test_every_driver_parameter_has_a_physical_range() -> None:
    assert set(field_bounds(DriverParams)) == {f.name for f in fields(DriverParams)}
    with pytest.raises(ValueError, match="liftoff_time"):
        DriverParams(liftoff_time=math.inf)


STABILITY_TESTS = ("LSDiffPowerSplit-v0", "LSDiffPowerChicane-v0", "LSDiffPowerLiftOff-v0")


@pytest.mark.parametrize("env_id", STABILITY_TESTS)
def test_gt_stability_tests_crash_every_fixed_rule_but_not_state_feedback(env_id: str) -> None:
    """What the three stability ids are for (issue: scenarios with headroom): on 40 tuning
    seeds open, locked and the phase rule each lose at least 3 cars, the slip-feedback
    rule (lock on the rear speed difference, release on a yaw-rate excess) fewer than any
    of them."""
    from agents import make_controller
    from agents.bench.rollout import run_episodes

    ctrls = [make_controller("open"), make_controller("locked"),
             make_controller("phase_rule", env_id=env_id),
             make_controller("slip_feedback", env_id=env_id)]
    infos = run_episodes(ctrls, env_id, range(40))
    *fixed, feedback = [sum(fi["outcome"] != "exit" for fi in g) for g in infos]
    assert min(fixed) >= 3, fixed
    assert feedback < min(fixed), (fixed, feedback)


def test_stability_tests_stay_out_of_the_flagship_mix() -> None:
    assert set(STABILITY_TESTS) <= set(VARIANTS)
    assert not set(STABILITY_TESTS) & set(FLAGSHIP_SLICES)
    mix = VARIANTS["LSDiffCorner-v0"]["mix"]
    assert len(mix) == len(FLAGSHIP_SLICES) == 8

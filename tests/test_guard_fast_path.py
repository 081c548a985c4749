"""The per-step fast paths of the input guards accept exactly what the full checks accept.

``simulate``'s per-interval ``Inputs`` check, ``automatic_gear``'s engine speed check and
``LSDiffCornerEnv.step``'s action check each take the common case with plain type tests
and float comparisons; everything else goes to the full check and its message
(``tests/test_bad_input.py``).  Here the fast path must never accept what the full check
refuses, and the values at and around every bound must give the full check's verdict.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import lsdiff_env
from lsdiff_env.envs.corner import LSDiffCornerEnv
from lsdiff_env.vehicle.core import CLUTCH_RANGE
from lsdiff_env.vehicle.driveline import automatic_gear
from lsdiff_env.vehicle.simulator import (
    STEER_RANGE,
    THROTTLE_RANGE,
    Inputs,
    _brake_range,
    _check_inputs,
    _inputs_ok,
)

SPORTS = lsdiff_env.get_preset("sports")
BRAKE = _brake_range(SPORTS)
N_GEARS = SPORTS.driveline.n_gears


def _around(rng: object) -> list[object]:
    lo, hi = rng.lo, rng.hi  # type: ignore[attr-defined]
    values: list[object] = [lo, np.nextafter(lo, -math.inf), np.nextafter(lo, math.inf),
                            math.nan, math.inf, -math.inf, True, None, "1", np.float32(lo),
                            np.int64(0), int(lo) if math.isfinite(lo) else 0]
    if math.isfinite(hi):
        values += [hi, np.nextafter(hi, math.inf), np.nextafter(hi, -math.inf)]
    else:
        values += [1e300]
    return values


def _full_ok(inp: object) -> bool:
    try:
        _check_inputs(inp, 0.0, SPORTS, BRAKE)
    except ValueError:
        return False
    return True


def _cases() -> list[object]:
    cases: list[object] = [Inputs(), Inputs(0.1, 0.5, (1.0, 2.0, 3.0, 4.0), 100.0, 2),
                           (0.0, 0.0, (0.0,) * 4, 0.0, None), None,
                           Inputs(brake=[0.0] * 4), Inputs(brake=np.zeros(4)),
                           Inputs(brake=(0.0,) * 3), Inputs(brake=0.0)]
    cases += [Inputs(steer=x) for x in _around(STEER_RANGE)]
    cases += [Inputs(throttle=x) for x in _around(THROTTLE_RANGE)]
    cases += [Inputs(p=x) for x in _around(CLUTCH_RANGE)]
    cases += [Inputs(brake=(0.0, x, 0.0, 0.0)) for x in _around(BRAKE)]
    cases += [Inputs(gear=g) for g in (0, 1, N_GEARS, N_GEARS + 1, True, 2.0, np.int64(2))]
    return cases


@pytest.mark.parametrize("inp", _cases(), ids=repr)
def test_inputs_fast_path_agrees(inp: object) -> None:
    full = _full_ok(inp)
    if _inputs_ok(inp, BRAKE.hi, N_GEARS):
        assert full, f"fast path accepts {inp!r}, which the full check refuses"


def test_inputs_fast_path_takes_the_common_case() -> None:
    assert _inputs_ok(Inputs(0.1, 0.5, (1.0, 2.0, 3.0, 4.0), 100.0, None), BRAKE.hi, N_GEARS)
    assert _inputs_ok(Inputs(np.float64(0.1), 1, [0, 0, 0, 0], np.float32(5.0)), BRAKE.hi,
                      N_GEARS)


@pytest.mark.parametrize("we", [math.nan, math.inf, -math.inf, np.float64(math.nan), None,
                                True, "500"])
def test_automatic_gear_still_refuses(we: object) -> None:
    with pytest.raises(ValueError, match="automatic_gear.we"):
        automatic_gear(SPORTS, 2, we)  # type: ignore[arg-type]


def test_automatic_gear_fast_path_same_gear() -> None:
    for we in (0.0, 100.0, 400.0, 700.0, 1e4):
        for gear in range(1, N_GEARS + 1):
            expect = automatic_gear(SPORTS, gear, np.float32(we))  # the full check's path
            assert automatic_gear(SPORTS, gear, we) == expect
            assert automatic_gear(SPORTS, gear, np.float64(we)) == expect


@pytest.mark.parametrize("action", [np.array([math.nan], np.float32),
                                    np.array([math.inf]), np.array([-math.inf], np.float16),
                                    np.array([math.nan], np.longdouble)])
def test_step_fast_path_refuses_non_finite(action: np.ndarray) -> None:
    env = LSDiffCornerEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="not finite"):
        env.step(action)


def test_step_fast_path_same_as_full_check() -> None:
    fast = LSDiffCornerEnv()
    slow = LSDiffCornerEnv()
    fast.reset(seed=3)
    slow.reset(seed=3)
    for k in range(40):
        a = np.array([math.sin(k) * 1.5], np.float32)  # outside [-1, 1] too: clipped later
        o1, r1, *_ = fast.step(a)
        o2, r2, *_ = slow.step([float(a[0])])  # a list: the full check
        assert np.array_equal(o1, o2) and r1 == r2

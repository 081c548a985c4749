"""The tables that drive the environment (reward terms, observations, options) are the
only copies: the kernel's columns, the defaults and the env's docstring follow them."""

from __future__ import annotations

import numpy as np

from lsdiff_env.envs import kernel, reward
from lsdiff_env.envs.config import CornerConfig
from lsdiff_env.envs.corner import LSDiffCornerEnv
from lsdiff_env.scenario.driver import DRIVER, SCENARIO


def test_reward_table_drives_weights_columns_and_docs() -> None:
    assert reward.TERM_NAMES == tuple(t.name for t in reward.TERMS)
    assert CornerConfig().weights == {t.name: t.weight for t in reward.TERMS}
    assert sorted(kernel.WEIGHT_COLUMNS.values()) == list(range(reward.NTERM))
    assert kernel.ENV_ROW.columns[0].length == reward.NTERM  # the weights block
    for t in reward.TERMS:
        assert getattr(reward, f"TERM_{t.name.upper()}") == reward.TERM_NAMES.index(t.name)
        assert kernel.WEIGHT_COLUMNS[t.name] == kernel.ENV.w + reward.TERM_NAMES.index(t.name)
        assert f"``{t.name}`` [{t.weight:g}]" in LSDiffCornerEnv.__doc__


def test_reward_weights_reach_their_columns() -> None:
    from lsdiff_env.envs.batch import CornerBatch

    weights = {name: 1.0 + k for k, name in enumerate(reward.TERM_NAMES)}
    batch = CornerBatch(1, CornerConfig(reward_weights=weights))
    batch.reset_lane(0, np.random.default_rng(0))
    for name, w in weights.items():
        assert batch.E[0, kernel.WEIGHT_COLUMNS[name]] == w


def test_options_table_lists_every_option_with_its_default() -> None:
    import inspect

    from lsdiff_env.envs.config import option_fields, options_doc
    from lsdiff_env.envs.vector import LSDiffCornerVectorEnv

    opts = option_fields()
    table = options_doc().splitlines()[2:]
    assert [row.split("|")[1].strip() for row in table] == [f.name for f in opts]
    doc = LSDiffCornerEnv.__doc__
    for f in opts:
        assert f"| {f.name} " in doc, f.name
    for cls in (LSDiffCornerEnv, LSDiffCornerVectorEnv):
        sig = inspect.signature(cls).parameters
        for f in opts:
            assert sig[f.name].default == f.default, (cls.__name__, f.name)
            assert sig[f.name].kind is inspect.Parameter.KEYWORD_ONLY


def test_option_bounds_are_what_validation_enforces() -> None:
    import dataclasses
    import math

    import pytest

    from lsdiff_env.envs.config import option_fields

    for f in option_fields():
        opt = f.metadata["option"]
        if opt.kind == "other" or f.name in ("control_hz", "physics_dt"):
            continue  # validated by hand / jointly (a whole number of physics steps)
        above = opt.high * 1.5 + 1.0 if math.isfinite(opt.high) else None
        if above is not None:
            with pytest.raises(ValueError, match=f.name):
                dataclasses.replace(CornerConfig(), **{f.name: above})


def test_observation_table_matches_what_observe_writes() -> None:
    from lsdiff_env.envs.batch import CornerBatch
    from lsdiff_env.vehicle.layout import INPUT, PARAM, STATE

    assert kernel.OBS_NAMES == tuple(o.name for o in kernel.OBS)
    assert kernel.NOBS == len(kernel.OBS)
    for o in kernel.OBS:
        assert f"| {o.name} " in LSDiffCornerEnv.__doc__
    batch = CornerBatch(1, CornerConfig(radius=40.0, mu=0.9, aggressiveness=0.95))
    batch.reset_lane(0, np.random.default_rng(0), p0=2000.0)
    batch.act[0] = 0.3
    for _ in range(200):
        batch.step()
    obs, vb = batch.obs[0], batch.vehicle
    names = kernel.OBS_NAMES
    assert obs[names.index("throttle")] == np.float32(vb.C[0, INPUT.throttle])
    assert obs[names.index("p")] == np.float32(vb.S[0, STATE.p_act] / vb.P[0, PARAM.pmax])
    d = (batch.Q[0, SCENARIO.s_exit] - batch.D[0, DRIVER.s]) / kernel.DIST_SCALE
    assert obs[names.index("distance_to_exit")] == np.float32(d)



def test_lane_fields_drive_the_record_its_types_and_its_docs() -> None:
    """``LANE_FIELDS`` is the one declaration of the kernels' lane arrays: the record's
    fields, their numba types, the docstring's table and the arrays a batch allocates (each
    of the declared dtype and dimensions) follow it."""
    from lsdiff_env import native
    from lsdiff_env.envs.batch import CornerBatch

    names = tuple(f.name for f in kernel.LANE_FIELDS)
    assert kernel.LaneArrays._fields == names
    assert kernel.LaneArrays.NUMBA_TYPES == tuple(f.numba_type for f in kernel.LANE_FIELDS)
    doc = kernel.LaneArrays.__doc__
    for f in kernel.LANE_FIELDS:
        assert f"``{f.name}``" in doc and f.meaning in doc
    batch = CornerBatch(2, CornerConfig())
    [(record, types)] = native.parse_arguments("void(LaneArrays)",
                                               {"LaneArrays": kernel.LaneArrays})
    assert record is kernel.LaneArrays
    for array, (dtype, ndim), name in zip(batch.lanes, types, names, strict=True):
        assert (array.dtype, array.ndim) == (dtype, ndim), name
        assert getattr(batch, name) is array

"""The tables that drive the environment (reward terms, observations, options) are the
only copies: the kernel's columns, the defaults and the env's docstring follow them."""

from __future__ import annotations

import numpy as np

from lsdiff_env.envs import kernel, reward
from lsdiff_env.envs.config import CornerConfig
from lsdiff_env.envs.corner import LSDiffCornerEnv


def test_reward_table_drives_weights_columns_and_docs() -> None:
    assert reward.TERM_NAMES == tuple(t.name for t in reward.TERMS)
    assert CornerConfig().weights == {t.name: t.weight for t in reward.TERMS}
    assert sorted(kernel.WEIGHT_COLUMNS.values()) == list(range(reward.NTERM))
    for t in reward.TERMS:
        assert getattr(reward, f"TERM_{t.name.upper()}") == reward.TERM_NAMES.index(t.name)
        assert kernel.E_NAMES[kernel.WEIGHT_COLUMNS[t.name]] == f"w_{t.name}"
        assert f"``{t.name}`` [{t.weight:g}]" in LSDiffCornerEnv.__doc__


def test_reward_weights_reach_their_columns() -> None:
    from lsdiff_env.envs.batch import CornerBatch

    weights = {name: 1.0 + k for k, name in enumerate(reward.TERM_NAMES)}
    batch = CornerBatch(1, CornerConfig(reward_weights=weights))
    batch.reset_lane(0, np.random.default_rng(0))
    for name, w in weights.items():
        assert batch.E[0, kernel.WEIGHT_COLUMNS[name]] == w

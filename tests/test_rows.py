"""Every compiled row is declared once as a names tuple: sizes and column constants agree.

The compiled code indexes plain float arrays with module constants (``S_U``, ``Q_MU``, ...)
and numba does not check bounds, so a name without its constant, a stale constant or a
hand-kept count would write past a row silently.  For every row module this checks that
the row's size equals its names (plus array blocks, for P) and that every integer constant
with the row's prefix is the index of the name it spells (``X_FOO_BAR`` for ``"foo_bar"``,
underscores and case ignored), with no name left without a constant.
"""

from __future__ import annotations

import importlib
from types import ModuleType

import pytest

from lsdiff_env.envs import kernel, reward
from lsdiff_env.scenario import driver, track
from lsdiff_env.vehicle import layout

# the package re-exports a function of the same name, so import the module by path
steady_state = importlib.import_module("lsdiff_env.analysis.steady_state")

#: (module, names tuple, constant prefix, size constant, array blocks ((name, length), ...)
#: after the names, a leading block (name, length) of names that one constant indexes)
ROWS = [
    (layout, "PARAM_NAMES", "P_", "NP", layout.P_BLOCKS, None),
    (layout, "STATE_NAMES", "S_", "NS", (), None),
    (layout, "INPUT_NAMES", "C_", "NC", (), None),
    (layout, "TEL_NAMES", "T_", "NT", (), None),
    (track, "TR_NAMES", "TR_", "NTR", (), None),
    (driver, "Q_NAMES", "Q_", "NQ", (), None),
    (driver, "D_NAMES", "D_", "ND", (), None),
    (kernel, "E_NAMES", "E_", "NE", (), ("w", reward.NTERM)),  # the reward weights
    (kernel, "A_NAMES", "A_", "NA", (), None),
    (steady_state, "IN_NAMES", "I_", "N_IN", (), None),
    (steady_state, "OUT_NAMES", "O_", "N_OUT", (), None),
]


def _key(name: str) -> str:
    return name.replace("_", "").upper()


def _constants(module: ModuleType, prefix: str) -> dict[str, int]:
    """Integer constants of ``module`` named ``prefix...`` and defined there (not imported
    row constants of another module, which have their own prefix)."""
    return {k: v for k, v in vars(module).items()
            if k.startswith(prefix) and k[len(prefix):].isupper() and type(v) is int}


@pytest.mark.parametrize(("module", "names_attr", "prefix", "size_attr", "blocks", "leading"),
                         ROWS, ids=[f"{m.__name__.rsplit('.', 1)[1]}.{n}" for m, n, *_ in ROWS])
def test_row_constants_match_names(module: ModuleType, names_attr: str, prefix: str,
                                   size_attr: str, blocks: tuple,
                                   leading: tuple[str, int] | None) -> None:
    names = getattr(module, names_attr)
    keys = [_key(n) for n in names]
    assert len(set(keys)) == len(keys), f"{names_attr} has names that spell the same constant"
    assert getattr(module, size_attr) == len(names) + sum(n for _, n in blocks)

    first = 0 if leading is None else leading[1]
    expected = {_key(n): j for j, n in enumerate(names) if j >= first}
    if leading is not None:
        expected[_key(leading[0])] = 0
    offset = len(names)
    for block, length in blocks:
        expected[_key(block)] = offset
        offset += length
    found = {_key(k[len(prefix):]): v for k, v in _constants(module, prefix).items()}
    stale = sorted(set(found) - set(expected))
    assert not stale, f"constants {prefix}{stale} of {module.__name__} name no column"
    missing = sorted(set(expected) - set(found))
    assert not missing, f"{names_attr} names {missing} have no {prefix}* constant"
    wrong = {k: (found[k], j) for k, j in expected.items() if found[k] != j}
    assert not wrong, f"{prefix}* constants at the wrong index (have, want): {wrong}"


def test_driver_columns_are_the_driver_parameters() -> None:
    from dataclasses import fields

    import numpy as np

    d = driver.DriverParams(preview_time=0.61, countersteer_beta=0.021)
    q = np.zeros(driver.NQ)
    driver.write_driver_row(q, d)
    for f in fields(driver.DriverParams):
        assert q[driver.Q_NAMES.index(f.name)] == getattr(d, f.name)
    assert not q[:len(driver.SCENARIO_NAMES)].any()

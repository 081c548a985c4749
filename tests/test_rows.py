"""Every compiled row is declared once (a table of a ``rows.toml``, read into a Record):
indices, sizes and the arrays agree; a bad row file is refused naming its row and entry.

The compiled code indexes plain float arrays with the records' indices (``S[STATE.u]``,
``Q[SCENARIO.mu]``, ...) and numba does not check bounds, so an index out of order, a block
counted wrong or an array allocated with another size would write past a row silently.
For every record this checks that its index runs 0 .. size - 1 in declaration order (a
block spanning its length), that every column has a unit and a meaning, that the kept size
names are the records' sizes and that the arrays the code allocates have them.
"""

from __future__ import annotations

import importlib
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from lsdiff_env import get_preset
from lsdiff_env.envs import kernel
from lsdiff_env.records import Column, Record, load_records
from lsdiff_env.scenario import driver, track
from lsdiff_env.vehicle import layout

# the package re-exports a function of the same name, so import the module by path
steady_state = importlib.import_module("lsdiff_env.analysis.steady_state")

#: (module, record) of every compiled row
RECORDS = [
    (layout, "PARAM_ROW"), (layout, "STATE_ROW"), (layout, "INPUT_ROW"), (layout, "TEL_ROW"),
    (track, "ROAD_ROW"), (driver, "SCENARIO_ROW"), (driver, "DRIVER_ROW"),
    (kernel, "ENV_ROW"), (kernel, "EPISODE_ROW"),
    (steady_state, "SOLVER_IN_ROW"), (steady_state, "SOLVER_OUT_ROW"),
]
_IDS = [name for _, name in RECORDS]


@pytest.mark.parametrize(("module", "name"), RECORDS, ids=_IDS)
def test_index_runs_over_the_row_in_declaration_order(module: object, name: str) -> None:
    record = getattr(module, name)
    index = getattr(module, name.removesuffix("_ROW"))  # the compiled code's namespace
    assert index is record.index
    assert index._fields == record.names == tuple(c.name for c in record.columns)
    k = 0
    for column, at in zip(record.columns, index, strict=True):
        assert type(at) is int and at == k, (column.name, at, k)
        k += column.length
    assert record.size == k


@pytest.mark.parametrize(("module", "name"), RECORDS, ids=_IDS)
def test_every_column_has_a_unit_and_a_meaning(module: object, name: str) -> None:
    for column in getattr(module, name).columns:
        assert isinstance(column.unit, str), column
        assert column.meaning.strip(), column


def test_kept_size_names_are_the_records_sizes() -> None:
    assert layout.NT == layout.TEL_ROW.size
    assert track.NTR == track.ROAD_ROW.size
    assert steady_state.N_OUT == steady_state.SOLVER_OUT_ROW.size


def test_the_arrays_the_code_allocates_have_the_records_sizes() -> None:
    from lsdiff_env.envs.batch import CornerBatch
    from lsdiff_env.envs.config import CornerConfig
    from lsdiff_env.vehicle.core import VehicleBatch

    params = get_preset("sports")
    assert layout.pack_params(params).shape == (layout.PARAM_ROW.size,)
    car = VehicleBatch(params, n=2)
    assert car.P.shape == (2, layout.PARAM_ROW.size)
    assert car.S.shape == (2, layout.STATE_ROW.size)
    assert car.C.shape == (2, layout.INPUT_ROW.size)
    batch = CornerBatch(2, CornerConfig())
    assert batch.P.shape == (2, layout.PARAM_ROW.size)
    assert batch.TR.shape[2] == track.ROAD_ROW.size
    assert batch.Q.shape == (2, driver.SCENARIO_ROW.size)
    assert batch.D.shape == (2, driver.DRIVER_ROW.size)
    assert batch.E.shape == (2, kernel.ENV_ROW.size)
    assert batch.A.shape == (2, kernel.EPISODE_ROW.size)
    assert batch.tel.shape[2] == layout.TEL_ROW.size
    row = steady_state.pack(params)
    assert row.shape == (steady_state.SOLVER_IN_ROW.size,)
    q = steady_state.quantities(np.array([0.01, 0.5, 30.0, 0.01, 0.01]), row, 0, 5.0, 0.01)
    assert q.shape == (steady_state.SOLVER_OUT_ROW.size,)


def test_blocks_follow_their_tables() -> None:
    from lsdiff_env.envs.reward import NTERM
    from lsdiff_env.vehicle.params import Driveline

    lengths = {c.name: c.length for c in layout.PARAM_ROW.columns if c.length > 1}
    assert lengths == {"map_w": Driveline.MAX_MAP_POINTS, "map_t": Driveline.MAX_MAP_POINTS,
                       "gear": Driveline.MAX_GEARS}
    assert kernel.ENV_ROW.columns[0] == Column("w", "", kernel.ENV_ROW.columns[0].meaning, NTERM)
    assert kernel.ENV.w == 0


@pytest.mark.parametrize(("columns", "message"), [
    ((Column("a", "m", "x"), Column("a", "m", "y")), "duplicate"),
    ((Column("not a name", "m", "x"),), "identifier"),
    ((Column("class", "", "x"),), "identifier"),
    ((Column("_hidden", "", "x"),), "identifier"),
    ((Column("a", "m", "x", length=0),), "length"),
])
def test_record_refuses_a_bad_declaration(columns: tuple[Column, ...], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Record("bad", columns)


@pytest.mark.parametrize(("text", "message"), [
    ('[R]\ntitle = "r"\ncolumns = [["a", "m"]]\n', "invalid"),
    ('[R]\ntitle = "r"\ncolumns = [["a", "m", "x", "NOPE"]]\n', "names no constant"),
    ('[R]\ntitle = "r"\ncolumns = [["a", "m", "x", 1.5]]\n', "integer"),
    ('[R]\ncolumns = [["a", "m", "x"]]\n', "title"),
    ('[R]\ntitle = "r"\ncolumns = [["a", "m", "x"], ["a", "s", "y"]]\n', "duplicate"),
])
def test_a_bad_row_file_names_its_row_and_entry(tmp_path: Path, text: str,
                                                message: str) -> None:
    path = tmp_path / "rows.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        load_records(path, {"K": 3})
    assert "rows.toml" in str(info.value)


def test_a_row_file_gives_its_records_with_named_lengths(tmp_path: Path) -> None:
    path = tmp_path / "rows.toml"
    path.write_text('[R]\ntitle = "r"\ncolumns = [["a", "m", "x"], ["b", "", "y", "K"], '
                    '["c", "s", "z", 2]]\n')
    record = load_records(path, {"K": 3})["R"]
    assert record.title == "r" and record.size == 6 and tuple(record.index) == (0, 1, 4)


def test_table_lists_every_column_with_its_unit() -> None:
    record = Record("demo", (Column("a", "m", "first"), Column("b", "", "a | b", length=3),
                             Column("c", "s", "last")))
    assert record.size == 5 and tuple(record.index) == (0, 1, 4)
    assert record.table().splitlines() == [
        "| index | name | unit | meaning |", "|---|---|---|---|",
        "| 0 | `a` | `m` | first |", "| 1-3 | `b` | - | a \\| b |", "| 4 | `c` | `s` | last |"]


def test_driver_columns_are_the_driver_parameters() -> None:
    d = driver.DriverParams(preview_time=0.61, countersteer_beta=0.021)
    q = np.zeros(driver.SCENARIO_ROW.size)
    driver.write_driver_row(q, d)
    n_scenario = len(driver.SCENARIO_NAMES)
    assert driver.SCENARIO_ROW.names[n_scenario:] == tuple(f.name for f in fields(d))
    for f in fields(driver.DriverParams):
        assert q[getattr(driver.SCENARIO, f.name)] == getattr(d, f.name)
    assert not q[:n_scenario].any()


def test_an_edited_row_file_gives_a_fresh_compile_cache(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """The kernels read the row layouts as constants, so the compile cache's folder (named
    after the package's hash) must change with a row file, as it does with a module."""
    import shutil

    from lsdiff_env.vehicle import _jit

    copy = tmp_path / "lsdiff_env"
    shutil.copytree(_jit._PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(_jit, "_PACKAGE", copy)
    before = _jit._source_hash()
    rows = copy / "vehicle" / "rows.toml"
    rows.write_text(rows.read_text().replace('["t", "s", "time"],',
                                             '["t", "s", "time"],\n    ["extra", "m", "x"],'))
    assert _jit._source_hash() != before


def _option_field(name: str, default: object, kind: str) -> object:
    import dataclasses

    from lsdiff_env.envs import config

    made = dataclasses.field(default=default, metadata={"option": config.Option(
        kind, kind, "an option", unit="m", kernel=True)})
    made.name = name
    return made


@pytest.mark.parametrize(("default", "kind"), [({"a": 1}, "other"), (None, "range")])
def test_a_kernel_option_is_one_number_each_episode(monkeypatch: pytest.MonkeyPatch,
                                                    default: object, kind: str) -> None:
    """An option the kernel reads is a column of ``E``: a number, or a range drawn per
    episode; anything else, or a range that may be None, is refused."""
    from lsdiff_env.envs import config

    fields_ = (_option_field("fixed", 1.0, "number"), _option_field("drawn", (1.0, 2.0), "range"))
    monkeypatch.setattr(config, "option_fields", lambda: fields_)
    assert [c.name for c in config.kernel_option_columns()] == ["fixed", "drawn"]
    monkeypatch.setattr(config, "option_fields", lambda: (_option_field("bad", default, kind),))
    with pytest.raises(TypeError, match="bad: kernel=True needs kind 'number' or 'range'"):
        config.kernel_option_columns()
    assert [c.name for c in kernel.ENV_ROW.columns[-len(config.KERNEL_OPTIONS):]] == list(
        config.KERNEL_OPTIONS)


@pytest.mark.parametrize(("text", "message"), [
    ('fields = [["P", "f8[:, :]", "(N,)"]]', "fields[0]"),
    ('fields = [["P", "f8[:, :]", "(N,)", 3]]', "four strings"),
    ('lanes = []', "a list 'fields'"),
])
def test_a_bad_lane_file_names_its_entry(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "lanes.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message.replace("[", r"\[")) as err:
        kernel.load_lane_fields(path)
    assert "lanes.toml" in str(err.value)

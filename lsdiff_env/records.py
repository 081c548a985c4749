"""Named records: the column layout of every compiled row, declared once.

The compiled kernels work on plain float64 rows (a car's parameters, its state, a lane's
scenario, ...).  Each row is declared once as a :class:`Record` of :class:`Column` values,
each with its name, unit and meaning; a block (``length > 1``, e.g. the engine map) takes
that many consecutive columns and is indexed at its first.  From the declaration come:

* :attr:`Record.index`, a NamedTuple *instance* of ints whose fields are the column names.
  numba reads the attributes of a global namedtuple as compile-time constants, so
  ``S[STATE.u]`` compiles to the same code as ``S[0]``;
* :attr:`Record.size` (the row length, blocks counted) and :attr:`Record.names`;
* :meth:`Record.table`, the Markdown table of the columns (``docs/design.md``).

The declarations are data: each layer keeps its rows in a ``rows.toml`` beside its code
(``vehicle/``, ``scenario/``, ``envs/``, ``analysis/``), read by :func:`load_records`.
Adding a column is one line there: the indices after it, the size and the documentation
follow (and a fresh compile cache: its folder is named after a hash that covers the row
files, :mod:`lsdiff_env.vehicle._jit`).
"""

from __future__ import annotations

import keyword
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from itertools import accumulate
from pathlib import Path
from typing import Any, NamedTuple


@dataclass(frozen=True)
class Column:
    """One column (or block of ``length`` columns) of a compiled row: ``name`` (a Python
    identifier, the index's field), ``unit`` (SI, ``""`` if dimensionless) and
    ``meaning`` (what the value is, with the thesis equation where there is one)."""

    name: str
    unit: str
    meaning: str
    length: int = 1


class Record:
    """The layout of one compiled row: ``title`` and its ``columns`` in order.

    Raises ``ValueError`` for a duplicate name, a name that is not an identifier (or is a
    keyword, or starts with ``_``, which a NamedTuple field may not) and a length below 1.
    """

    def __init__(self, title: str, columns: Iterable[Column]) -> None:
        self.title = title
        self.columns: tuple[Column, ...] = tuple(columns)
        names = [c.name for c in self.columns]
        for c in self.columns:
            if not c.name.isidentifier() or keyword.iskeyword(c.name) or c.name[0] == "_":
                raise ValueError(f"{title}: column name {c.name!r} is not a valid identifier")
            if c.length < 1:
                raise ValueError(f"{title}: column {c.name!r} has length {c.length} < 1")
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"{title}: duplicate column names {duplicates}")
        *starts, size = accumulate((c.length for c in self.columns), initial=0)
        #: the column names, in order (a block is one name)
        self.names: tuple[str, ...] = tuple(names)
        #: the row's length, every block counted
        self.size: int = size
        index_type: Any = NamedTuple("Index", [(n, int) for n in names])
        #: a NamedTuple instance: ``index.x`` is the column of ``x`` (a block's first)
        self.index: Any = index_type(*starts)

    def __repr__(self) -> str:
        return f"Record({self.title!r}, {len(self.columns)} columns, size {self.size})"

    def table(self) -> str:
        """The columns as a Markdown table: index (a block as its range), name, unit and
        meaning."""
        rows = ["| index | name | unit | meaning |", "|---|---|---|---|"]
        for c, k in zip(self.columns, self.index, strict=True):
            at = str(k) if c.length == 1 else f"{k}-{k + c.length - 1}"
            unit = f"`{c.unit}`" if c.unit else "-"
            meaning = c.meaning.replace("|", "\\|")  # a literal | in a Markdown cell
            rows.append(f"| {at} | `{c.name}` | {unit} | {meaning} |")
        return "\n".join(rows)


def _column(entry: Any, lengths: Mapping[str, int], where: str) -> Column:
    """A :class:`Column` from a ``[name, unit, meaning(, length)]`` entry of a row file."""
    if (not isinstance(entry, list) or len(entry) not in (3, 4)
            or not all(isinstance(x, str) for x in entry[:3])):
        raise ValueError(f"{where}: column {entry!r} is invalid: expected [name, unit, "
                         f"meaning] or [name, unit, meaning, length]")
    name, unit, meaning, *rest = entry
    length = rest[0] if rest else 1
    if isinstance(length, str):
        if length not in lengths:
            raise ValueError(f"{where}: column {name!r} has length {length!r}, which names "
                             f"no constant: expected a number or one of {sorted(lengths)}")
        length = lengths[length]
    if isinstance(length, bool) or not isinstance(length, int):
        raise ValueError(f"{where}: column {name!r} has length {length!r}: expected an "
                         f"integer")
    return Column(name, unit, meaning, length)


def load_records(path: Path | str, lengths: Mapping[str, int] | None = None
                 ) -> dict[str, Record]:
    """Every :class:`Record` of the row file ``path``, by its table's key.

    A table a row: ``title`` and ``columns``, a list of ``[name, unit, meaning]`` or
    ``[name, unit, meaning, length]`` entries; a length is a number or names one of
    ``lengths`` (e.g. ``{"MAX_GEARS": 8}``). Raises ``ValueError`` naming the file, the
    row and the entry for anything else, and :class:`Record`'s errors likewise.
    """
    path = Path(path)
    with path.open("rb") as f:
        data = tomllib.load(f)
    records = {}
    for key, table in data.items():
        where = f"{path.name} [{key}]"
        if (not isinstance(table, dict) or set(table) != {"title", "columns"}
                or not isinstance(table["columns"], list)):
            raise ValueError(f"{where}: expected a table of exactly `title` and `columns` "
                             f"(a list of columns)")
        columns = [_column(entry, lengths or {}, where) for entry in table["columns"]]
        try:
            records[key] = Record(str(table["title"]), columns)
        except ValueError as err:
            raise ValueError(f"{path.name}: {err}") from None
    return records


__all__ = ["Column", "Record", "load_records"]

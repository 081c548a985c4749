"""Load and save :class:`VehicleParams` as TOML (one table per parameter group).

Values are in the units of :mod:`lsdiff_env.vehicle.params` (SI); a ``[driveline]`` table
may give its engine speeds in rpm instead, as ``engine_speed_rpm``, ``idle_speed_rpm`` and
``rev_limit_rpm`` (the presets' files in ``lsdiff_env/vehicle/cars/`` do).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomli_w

from .params import Aero, Brakes, Chassis, Differential, Driveline, TyreParams, Tyres, VehicleParams

#: rad/s per rpm
RPM = 2.0 * math.pi / 60.0
#: keys of a [driveline] table in rpm: each one's field, in rad/s
_RPM_KEYS: dict[str, str] = {"engine_speed_rpm": "engine_speed", "idle_speed_rpm": "idle_speed",
                             "rev_limit_rpm": "rev_limit"}
#: the tables that may give speeds in rpm, with their keys
_RPM_TABLES: dict[str, dict[str, str]] = {"driveline": _RPM_KEYS}

_GROUPS: dict[str, type] = {
    "chassis": Chassis,
    "aero": Aero,
    "driveline": Driveline,
    "differential": Differential,
    "brakes": Brakes,
}


def params_to_dict(params: VehicleParams) -> dict[str, Any]:
    """Plain nested dict of ``params`` (tuples become lists)."""
    def plain(obj: Any) -> Any:
        if dataclasses.is_dataclass(obj):
            return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
        if isinstance(obj, tuple):
            return list(obj)
        return obj

    return plain(params)


def _from_rpm(table: dict[str, Any], where: str, source: str, rpm_keys: Mapping[str, str]
              ) -> tuple[dict[str, Any], dict[str, str]]:
    """``table`` with each of its ``rpm_keys`` (key in rpm -> field in rad/s) given as
    the field, and the text ``key = value`` of each field so given (for the messages)."""
    out, given = dict(table), {}
    for key, name in rpm_keys.items():
        if key not in out:
            continue
        if name in out:
            raise ValueError(f"{source}: [{where}] gives both {name} (rad/s) and {key} "
                             "(rpm); keep one")
        value = out.pop(key)
        items = value if isinstance(value, list) else [value]
        if not all(isinstance(x, int | float) and not isinstance(x, bool) for x in items):
            raise ValueError(f"{source}: [{where}] {key} = {value!r} is invalid: expected "
                             "engine speeds in rpm (numbers)")
        converted = [x * RPM for x in items]
        out[name] = converted if isinstance(value, list) else converted[0]
        given[name] = f"{key} = {value!r}"
    return out, given


def _build(cls: type, table: Any, where: str, source: str,
           rpm_keys: Mapping[str, str] | None = None) -> Any:
    """``cls`` from the TOML ``table`` [``where``] of ``source``; ``rpm_keys``: the keys
    the table may give in rpm instead, each with its field in rad/s."""
    if not isinstance(table, dict):
        raise ValueError(f"{source}: [{where}] must be a TOML table, got {table!r}")
    rpm_keys = rpm_keys or {}
    table, in_rpm = _from_rpm(table, where, source, rpm_keys)
    aliases = {field: key for key, field in rpm_keys.items()}
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(table) - set(names))
    if unknown:
        allowed = names + sorted(aliases.values())
        raise ValueError(f"{source}: [{where}] has unknown keys {unknown}; allowed: {allowed} "
                         "(check the spelling)")
    missing = [f.name + (f" (or {aliases[f.name]})" if f.name in aliases else "")
               for f in dataclasses.fields(cls)
               if f.name not in table and f.default is dataclasses.MISSING]
    if missing:
        raise ValueError(f"{source}: [{where}] lacks the keys {missing}; add them (a complete "
                         "file is written by lsdiff_env.vehicle.io.save_params)")
    try:
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in table.items()})
    except ValueError as exc:
        rpm = [text for name, text in in_rpm.items() if f"{cls.__name__}.{name}" in str(exc)]
        note = f" (the file gives {rpm[0]} rpm)" if rpm else ""
        raise ValueError(f"{source}: [{where}] {exc}{note}") from None


def params_from_dict(data: dict[str, Any], source: str = "vehicle description") -> VehicleParams:
    """Inverse of :func:`params_to_dict`, validating every group.

    ``source`` (a file name, say) starts every error message.
    """
    if not isinstance(data, dict):
        raise ValueError(f"{source}: expected a table of parameter groups, got {data!r}")
    tables = [*_GROUPS, "tyres"]
    unknown = sorted(set(data) - {*tables, "name"})
    if unknown:
        raise ValueError(f"{source}: unknown tables or keys {unknown}; allowed: "
                         f"{['name', *tables]} (check the spelling)")
    missing = [g for g in tables if g not in data]
    if missing:
        raise ValueError(f"{source}: the vehicle description lacks the tables {missing}; "
                         "add them (a complete file is written by save_params)")
    groups = {name: _build(cls, data[name], name, source, _RPM_TABLES.get(name))
              for name, cls in _GROUPS.items()}
    tyres = data["tyres"]
    if not isinstance(tyres, dict) or set(tyres) != {"front", "rear"}:
        got = sorted(tyres) if isinstance(tyres, dict) else repr(tyres)
        raise ValueError(f"{source}: [tyres] must hold exactly the tables [tyres.front] and "
                         f"[tyres.rear], got {got}")
    groups["tyres"] = Tyres(front=_build(TyreParams, tyres["front"], "tyres.front", source),
                            rear=_build(TyreParams, tyres["rear"], "tyres.rear", source))
    name = data.get("name", "custom")
    if not isinstance(name, str):
        raise ValueError(f"{source}: name = {name!r} is invalid: expected a string, e.g. "
                         'name = "my_car"')
    return VehicleParams(name=name, **groups)


def save_params(params: VehicleParams, path: str | Path) -> None:
    """Write ``params`` to ``path`` as TOML."""
    Path(path).write_text(tomli_w.dumps(params_to_dict(params)))


def load_params(path: str | Path) -> VehicleParams:
    """Read a vehicle from the TOML file ``path`` (as written by :func:`save_params`).

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist (the message names it).
    ValueError
        The file cannot be read, is not valid TOML or does not describe a valid vehicle; the
        message names the file, the table and key, and what is expected.
    """
    path = Path(path)
    if not path.is_file():
        what = "is a folder, not a file" if path.is_dir() else "does not exist"
        raise FileNotFoundError(f"vehicle file {str(path)!r} {what}: give the path of a TOML "
                                "file written by save_params, or use a preset")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the vehicle file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text file (expected UTF-8 TOML)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from None
    return params_from_dict(data, source=str(path))

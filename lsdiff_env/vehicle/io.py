"""Load and save :class:`VehicleParams` as TOML (one table per parameter group)."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

import tomli_w

from .params import Aero, Brakes, Chassis, Differential, Driveline, TyreParams, Tyres, VehicleParams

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


def _build(cls: type, table: Any, where: str) -> Any:
    if not isinstance(table, dict):
        raise ValueError(f"[{where}] must be a TOML table")
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = set(table) - known
    if unknown:
        raise ValueError(f"[{where}] has unknown keys {sorted(unknown)}; allowed: {sorted(known)}")
    try:
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in table.items()})
    except TypeError as exc:
        raise ValueError(f"[{where}]: {exc}") from None


def params_from_dict(data: dict[str, Any]) -> VehicleParams:
    """Inverse of :func:`params_to_dict`, validating every group."""
    missing = [g for g in (*_GROUPS, "tyres") if g not in data]
    if missing:
        raise ValueError(f"vehicle description lacks the tables {missing}")
    groups = {name: _build(cls, data[name], name) for name, cls in _GROUPS.items()}
    tyres = data["tyres"]
    if not isinstance(tyres, dict) or set(tyres) != {"front", "rear"}:
        raise ValueError("[tyres] must hold exactly the tables [tyres.front] and [tyres.rear]")
    groups["tyres"] = Tyres(front=_build(TyreParams, tyres["front"], "tyres.front"),
                            rear=_build(TyreParams, tyres["rear"], "tyres.rear"))
    return VehicleParams(name=str(data.get("name", "custom")), **groups)


def save_params(params: VehicleParams, path: str | Path) -> None:
    """Write ``params`` to ``path`` as TOML."""
    Path(path).write_text(tomli_w.dumps(params_to_dict(params)))


def load_params(path: str | Path) -> VehicleParams:
    """Read a vehicle from the TOML file ``path`` (as written by :func:`save_params`)."""
    with open(path, "rb") as fh:
        try:
            data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{path}: not valid TOML ({exc})") from None
    return params_from_dict(data)

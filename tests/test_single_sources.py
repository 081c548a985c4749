"""Facts the compiled core and the Python helpers share are computed in one place."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import lsdiff_env
from lsdiff_env.vehicle.layout import PARAM, pack_params
from lsdiff_env.vehicle.tyre import MIN_FRICTION_SHARE, magic_formula


@pytest.mark.parametrize("preset", lsdiff_env.PRESETS)
def test_packed_row_holds_the_parameters_derived_values(preset: str) -> None:
    car = lsdiff_env.get_preset(preset)
    row = pack_params(car)
    assert (row[PARAM.fz1_static], row[PARAM.fz2_static]) == car.static_loads()
    assert row[PARAM.half_rho_s] == car.aero.half_rho_s
    c = car.chassis
    assert 2.0 * row[PARAM.fz2_static] == c.m * lsdiff_env.vehicle.params.G_ACC * c.a1 / c.l


def test_friction_is_clipped_like_the_tyre_model_beyond_its_load_range() -> None:
    tyre = lsdiff_env.get_preset("sports").tyres.front
    fz = 1.5 * tyre.max_load
    assert tyre.friction(fz) == MIN_FRICTION_SHARE * tyre.q2
    # large-slip force of the Magic Formula (C = 1.5 -> sin(C pi/2)) at the clipped peak
    s = 1e3
    ft = magic_formula(s, fz, 1.0, tyre.q1, tyre.q2, tyre.q3, tyre.q4, tyre.C, 0.0) * s
    assert ft <= tyre.friction(fz) * fz * (1 + 1e-12)


def test_brake_split_matches_the_bias() -> None:
    b = lsdiff_env.get_preset("sports").brakes
    front, front2, rear, rear2 = b.wheel_torques(0.4)
    assert front == front2 and rear == rear2
    assert front + front2 + rear + rear2 == pytest.approx(0.4 * b.max_torque)
    assert (front + front2) == pytest.approx(0.4 * b.max_torque * b.front_bias)


_PACKAGE = Path(lsdiff_env.__file__).parent


def _type_names(path: Path) -> list[str]:
    """The class and type-alias names ``path`` defines at module level (CamelCase)."""
    names = []
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ClassDef):
            names.append(node.name)
        elif isinstance(node, ast.Assign):
            names += [t.id for t in node.targets if isinstance(t, ast.Name)]
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.append(node.target.id)
    return [n for n in names if re.fullmatch(r"_?[A-Z][a-z]\w*", n)]


def test_every_class_and_type_name_means_one_thing() -> None:
    """A class or type alias is defined in one module of the package (``Range``, the
    parameters' bounds and the options' value-or-range, were two; now ``Bounds`` and
    ``ValueOrRange``; the solver's ``DifferentialKind`` and ``TyreKind`` are not the
    vehicle's ``Differential`` and ``TyreModel``)."""
    where: dict[str, list[str]] = {}
    for path in sorted(_PACKAGE.rglob("*.py")):
        for name in _type_names(path):
            where.setdefault(name, []).append(str(path.relative_to(_PACKAGE)))
    assert {n: p for n, p in where.items() if len(p) > 1} == {}


def test_the_validation_helpers_live_in_one_module() -> None:
    """Every boundary check is defined in ``lsdiff_env/validation.py`` and imported from
    there: no other module of the package or of ``agents`` defines a generic checker."""
    generic = re.compile(r"^def _?(check_(number|in_range|int|threads|option_\w+|min_max)|"
                         r"is_(number|real|integer)|check_range|check_unit|check_positive)\(",
                         re.M)
    roots = (_PACKAGE, _PACKAGE.parent / "agents")
    offenders = [str(p) for root in roots for p in sorted(root.rglob("*.py"))
                 if p.name != "validation.py" and generic.search(p.read_text())]
    assert offenders == []

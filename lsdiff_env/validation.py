"""The checks of values that come in from outside: one home for every boundary message.

Each check returns the value it accepted (normalised: a float, an int, a tuple) or raises a
``ValueError`` that names the value, what it got and what it accepts, with its unit.  The
vehicle's parameters, the simulator's arguments and inputs, the environment's options, the
command lines and the controllers all check through these, so the same mistake reads the
same everywhere.  Booleans, strings and ``None`` are refused where a number is expected:
``m = true`` in a TOML file would otherwise be a 1 kg car.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

#: an option drawn per episode: one value, or a (low, high) pair drawn uniformly
ValueOrRange = float | tuple[float, float]


class Bounds(NamedTuple):
    """The physical range of one parameter: ``lo <= value <= hi`` in ``unit``.

    ``open_lo`` / ``open_hi`` make the bound strict; ``why`` says what a value outside the
    range usually is (a value in the wrong unit, most often), shown in the error message.
    """

    lo: float
    hi: float
    unit: str
    why: str = ""
    open_lo: bool = False
    open_hi: bool = False

    def describe(self, name: str) -> str:
        """The range as text for an error message, e.g. ``0 < m <= 1e+05 kg``."""
        lo_op = "<" if self.open_lo else "<="
        hi_op = "<" if self.open_hi else "<="
        if math.isinf(self.hi):
            text = f"{name} {'>' if self.open_lo else '>='} {self.lo:g}"
        else:
            text = f"{self.lo:g} {lo_op} {name} {hi_op} {self.hi:g}"
        return f"{text} {self.unit}".rstrip()

    def contains(self, x: float) -> bool:
        """Whether ``x`` lies inside the range (its open ends excluded)."""
        above = x > self.lo if self.open_lo else x >= self.lo
        below = x < self.hi if self.open_hi else x <= self.hi
        return above and below


def is_real(x: object) -> bool:
    """Whether ``x`` is a real number (Python or NumPy, float or integer), not a bool."""
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def is_integer(x: object) -> bool:
    """Whether ``x`` is an integer (Python or NumPy), not a bool."""
    return isinstance(x, numbers.Integral) and not isinstance(x, bool)


def check_number(owner: str, name: str, value: object, unit: str = "") -> float:
    """``owner.name``'s ``value`` as a float if it is a finite real number (any real: Python
    or NumPy, float or integer), else ``ValueError`` naming it and ``unit``."""
    where = f"{owner}.{name} = {value!r}"
    in_unit = f" in {unit}" if unit else ""
    if not is_real(value):
        kind = type(value).__name__
        raise ValueError(f"{where} is invalid: expected a number{in_unit}, got {kind}")
    if not math.isfinite(value):  # type: ignore[arg-type]
        raise ValueError(f"{where} is invalid: expected a finite number{in_unit}")
    return float(value)  # type: ignore[arg-type]


def check_in_range(owner: str, name: str, value: object, bounds: Bounds) -> float:
    """``value`` as a float if it is a finite number inside ``bounds``, else ``ValueError``
    naming ``owner.name``, the value, its unit and the range, and saying what a value
    outside it usually is (``bounds.why``)."""
    x = check_number(owner, name, value, bounds.unit)
    if not bounds.contains(x):
        unit = f" {bounds.unit}" if bounds.unit else ""
        hint = f" ({bounds.why})" if bounds.why else ""
        raise ValueError(f"{owner}.{name} = {value!r}{unit} is invalid: expected "
                         f"{bounds.describe(name)}{hint}")
    return x


def check_field(obj: object, name: str, ok: bool, allowed: str) -> None:
    """``ValueError`` naming field ``name`` of ``obj`` and its value unless ``ok``;
    ``allowed`` says what it accepts."""
    if not ok:
        value = getattr(obj, name)
        raise ValueError(
            f"{type(obj).__name__}.{name} = {value!r} is invalid: expected {allowed}"
        )


def check_fields(obj: object, bounds: Mapping[str, Bounds]) -> None:
    """Check every scalar field of ``obj`` named in ``bounds`` against its entry."""
    owner = type(obj).__name__
    for name, field_bounds in bounds.items():
        check_in_range(owner, name, getattr(obj, name), field_bounds)


def bounded(lo: float, hi: float, unit: str, why: str = "", *, default: Any = dataclasses.MISSING,
            open_lo: bool = False, open_hi: bool = False) -> Any:
    """A dataclass field (default ``default``, none: required) that declares its range,
    :class:`Bounds` ``(lo, hi, unit, why, open_lo, open_hi)``: the field, its unit and its
    range in one line, checked by :func:`check_bounded_fields`."""
    bounds = Bounds(lo, hi, unit, why, open_lo, open_hi)
    return dataclasses.field(default=default, metadata={"bounds": bounds})


def field_bounds(cls: Any) -> dict[str, Bounds]:
    """The :class:`Bounds` of each field of the dataclass ``cls`` declared with
    :func:`bounded`, by name, in declaration order."""
    return {f.name: f.metadata["bounds"] for f in dataclasses.fields(cls)
            if "bounds" in f.metadata}


def check_bounded_fields(obj: Any) -> None:
    """Check every field of the dataclass instance ``obj`` declared with :func:`bounded`
    against its range (:func:`check_in_range`: the message names the class, the field,
    the value and the range with its unit)."""
    check_fields(obj, field_bounds(type(obj)))


def as_float_tuple(obj: object, name: str, unit: str) -> tuple[float, ...]:
    """Field ``name`` of ``obj`` (a list or tuple of numbers in ``unit``) as a tuple of
    checked floats."""
    owner = type(obj).__name__
    value = getattr(obj, name)
    if not isinstance(value, list | tuple):
        in_unit = f" in {unit}" if unit else ""
        raise ValueError(f"{owner}.{name} = {value!r} is invalid: expected a list of "
                         f"numbers{in_unit}, got {type(value).__name__}")
    return tuple(check_number(owner, f"{name}[{k}]", x, unit) for k, x in enumerate(value))


def check_each(obj: object, name: str, bounds: Bounds) -> None:
    """Check every element of the sequence field ``name`` of ``obj`` against ``bounds``."""
    owner = type(obj).__name__
    for k, x in enumerate(getattr(obj, name)):
        check_in_range(owner, f"{name}[{k}]", x, bounds)


def check_option_range(name: str, value: object, lo: float, hi: float, unit: str,
                       allow_none: bool = False) -> ValueOrRange | None:
    """Option ``name``: a number or a (low, high) pair inside [lo, hi] ``unit``, returned as
    a float or a tuple of floats (None where ``allow_none`` and it is None)."""
    if value is None and allow_none:
        return None
    how = (f"expected a number or a (low, high) pair with {lo} <= low <= high <= {hi}"
           f"{' ' + unit if unit else ''}")
    if is_real(value):
        v = float(value)  # type: ignore[arg-type]
        if not (math.isfinite(v) and lo <= v <= hi):
            raise ValueError(f"option {name} = {value!r} is out of range: {how}")
        return v
    if isinstance(value, tuple | list) and len(value) == 2 and all(map(is_real, value)):
        a, b = float(value[0]), float(value[1])
        if not (math.isfinite(a) and math.isfinite(b) and lo <= a <= b <= hi):
            raise ValueError(f"option {name} = {value!r} is out of range: {how}")
        return (a, b)
    raise ValueError(f"option {name} = {value!r} is invalid: {how}")


def check_option_number(name: str, value: object, lo: float, hi: float, unit: str,
                        lo_open: bool = False) -> float:
    """Option ``name``: one finite number in [lo, hi] ``unit`` (``lo`` excluded where
    ``lo_open``), returned as a float."""
    ok = is_real(value) and math.isfinite(float(value))  # type: ignore[arg-type]
    if ok:
        v = float(value)  # type: ignore[arg-type]
        ok = (lo < v if lo_open else lo <= v) and v <= hi
    if not ok:
        bound = f"{lo} {'<' if lo_open else '<='} value <= {hi}"
        raise ValueError(f"option {name} = {value!r} is invalid: expected a number with "
                         f"{bound}{' ' + unit if unit else ''}")
    return float(value)  # type: ignore[arg-type]


def check_min_max(name: str, values: Sequence[float], low: float) -> tuple[float, float]:
    """A command line's ``min,max`` pair with ``low < min < max``, as a tuple."""
    if len(values) != 2 or not low < values[0] < values[1]:
        raise ValueError(f"{name} = {','.join(map(str, values))}: "
                         f"expected min,max with {low} < min < max")
    return values[0], values[1]


def check_int(name: str, value: Any, minimum: int, hint: str) -> int:
    """``value`` as an int if it is an integer (not a bool) >= ``minimum``; ``hint`` says
    what it counts."""
    if not is_integer(value) or value < minimum:
        raise ValueError(f"{name} = {value!r} is invalid: expected an integer >= {minimum} "
                         f"({hint})")
    return int(value)


def check_threads(threads: Any, who: str) -> int | None:
    """A thread count >= 1 for ``who``, or None (the library's own setting)."""
    if threads is None:
        return None
    if not is_integer(threads) or threads < 1:
        raise ValueError(f"{who}: threads = {threads!r}: expected a thread count >= 1 or None "
                         f"(the library's own setting)")
    return int(threads)


def check_unit_interval(name: str, value: float, quantity: str) -> float:
    """``value`` as a float in [0, 1], else ``ValueError`` naming ``name`` and what the
    ``quantity`` is."""
    v = float(value)
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"{name} = {value!r} is out of range: expected {quantity} in [0, 1]")
    return v


def check_non_negative(name: str, value: float, unit: str, allow_zero: bool = True) -> float:
    """``value`` as a finite float >= 0 (> 0 unless ``allow_zero``) in ``unit``, else
    ``ValueError``."""
    v = float(value)
    if not math.isfinite(v) or v < 0.0 or (v == 0.0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} = {value!r} is invalid: expected a finite number {bound} "
                         f"({unit})")
    return v

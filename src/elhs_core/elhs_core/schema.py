"""Declaring a parameter once: type, unit, default, range, description, runtime change.

Every parameter of the suite, core sections and node parameters alike, is a field
of a frozen dataclass declared with :func:`param`. The declaration is the single
source of:

* validation (:func:`validate`, called by each dataclass's ``__post_init__``):
  type, finiteness, range and choices, with a one-line
  :class:`~elhs_core.errors.ParameterError` naming ``<section>.<field>``;
* the generated parameter files (``config/*.yaml``) and the parameter reference
  (``docs/parameters.md``), see :mod:`elhs_core.paramfile`;
* the ROS parameter descriptors of the nodes (description, unit, range, type,
  read-only), see ``elhs_ros.parameters``.

Relations between fields (``rho0_m > rho_inf_m``) stay in the dataclass's own
``__post_init__``, after :func:`validate`.

The idea is that of ROS 2's generate_parameter_library, in plain Python.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, NamedTuple

from elhs_core.errors import ParameterError

__all__ = ["Leaf", "Spec", "fields_of", "leaves", "param", "spec_of", "validate", "value_at"]

_KEY = "elhs_spec"


@dataclass(frozen=True)
class Spec:
    """What a parameter is and what it may be.

    ``minimum``/``maximum`` are inclusive unless ``exclusive_minimum`` /
    ``exclusive_maximum``; for a tuple they apply to every item. ``zero_or`` lets an
    integer be 0 (off) or at least ``minimum``. ``runtime``: may change while a node
    runs (``ros2 param set``); everything else is read-only after start-up.
    """

    description: str
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    exclusive_maximum: bool = False
    choices: tuple[str, ...] | None = None
    runtime: bool = False
    zero_or: bool = False

    def allowed(self) -> str:
        """The allowed values in words, as the error messages and the reference say them."""
        if self.choices is not None:
            return "one of " + ", ".join(self.choices)
        lo, hi = self.minimum, self.maximum
        lo_op = ">" if self.exclusive_minimum else ">="
        hi_op = "<" if self.exclusive_maximum else "<="
        if self.zero_or and lo is not None:
            return f"0 (off) or >= {_num(lo)}"
        if lo is not None and hi is not None:
            left = "(" if self.exclusive_minimum else "["
            right = ")" if self.exclusive_maximum else "]"
            return f"in {left}{_num(lo)}, {_num(hi)}{right}"
        if lo is not None:
            return f"{lo_op} {_num(lo)}"
        if hi is not None:
            return f"{hi_op} {_num(hi)}"
        return "any"


def _num(v: float) -> str:
    return f"{v:g}"


def param(
    default: Any,
    description: str,
    unit: str = "",
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    choices: tuple[str, ...] | None = None,
    runtime: bool = False,
    zero_or: bool = False,
) -> Any:
    """A dataclass field carrying its :class:`Spec` (``ge``/``gt``/``le``/``lt``: bounds)."""
    if (ge is not None and gt is not None) or (le is not None and lt is not None):
        raise ValueError("give one lower and one upper bound at most")
    spec = Spec(
        description=description,
        unit=unit,
        minimum=ge if ge is not None else gt,
        maximum=le if le is not None else lt,
        exclusive_minimum=gt is not None,
        exclusive_maximum=lt is not None,
        choices=choices,
        runtime=runtime,
        zero_or=zero_or,
    )
    return dataclasses.field(default=default, metadata={_KEY: spec})


def spec_of(field: dataclasses.Field[Any]) -> Spec | None:
    spec = field.metadata.get(_KEY)
    return spec if isinstance(spec, Spec) else None


def fields_of(cls: type) -> Iterator[tuple[dataclasses.Field[Any], Any, Spec]]:
    """(field, resolved annotation, spec) of every declared leaf of a params dataclass."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        spec = spec_of(f)
        if spec is not None:
            yield f, hints[f.name], spec


class Leaf(NamedTuple):
    """One declared parameter of a params dataclass tree."""

    name: str  # full dotted name, ``controller.pid.kp``
    path: tuple[str, ...]  # field names from the tree's root, ``("pid", "kp")``
    annotation: Any
    spec: Spec


def leaves(cls: type, prefix: str = "", path: tuple[str, ...] = ()) -> Iterator[Leaf]:
    """Every declared leaf of a params dataclass tree, nested sections included."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        annotation = hints[f.name]
        if dataclasses.is_dataclass(annotation):
            yield from leaves(annotation, f"{prefix}{f.name}.", (*path, f.name))  # type: ignore[arg-type]
            continue
        spec = spec_of(f)
        if spec is not None:
            yield Leaf(f"{prefix}{f.name}", (*path, f.name), annotation, spec)


def value_at(obj: Any, path: tuple[str, ...]) -> Any:
    """The value of ``obj`` at a leaf's ``path``."""
    for part in path:
        obj = getattr(obj, part)
    return obj


def _check_number(name: str, value: Any, spec: Spec, integer: bool) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(name, value, "must be an integer" if integer else "must be a number")
    if integer and not isinstance(value, int):
        raise ParameterError(name, value, "must be an integer")
    if not math.isfinite(value):
        raise ParameterError(name, value, "must be a finite number")
    if spec.zero_or and value == 0:
        return
    lo, hi = spec.minimum, spec.maximum
    bad_lo = lo is not None and (value <= lo if spec.exclusive_minimum else value < lo)
    bad_hi = hi is not None and (value >= hi if spec.exclusive_maximum else value > hi)
    if bad_lo or bad_hi:
        raise ParameterError(name, value, "must be " + spec.allowed())


def check_value(name: str, annotation: Any, spec: Spec, value: Any) -> None:
    """Refuse ``value`` for the parameter ``name`` unless its declaration allows it."""
    if annotation is bool:
        if not isinstance(value, bool):
            raise ParameterError(name, value, "must be true or false")
    elif annotation is int:
        _check_number(name, value, spec, integer=True)
    elif annotation is float:
        _check_number(name, value, spec, integer=False)
    elif annotation is str:
        if not isinstance(value, str):
            raise ParameterError(name, value, "must be a string")
        if spec.choices is not None and value not in spec.choices:
            raise ParameterError(name, value, "must be " + spec.allowed())
    elif typing.get_origin(annotation) is tuple:
        args = typing.get_args(annotation)
        if not isinstance(value, tuple) or len(value) != len(args):
            raise ParameterError(name, value, f"must be a list of {len(args)} numbers")
        for i, (a, v) in enumerate(zip(args, value, strict=True)):
            check_value(f"{name}[{i}]", a, spec, v)
    else:  # pragma: no cover - a declaration error, not a user error
        raise TypeError(f"{name}: unsupported parameter type {annotation!r}")


def validate(obj: Any) -> None:
    """Check every declared field of ``obj`` (``obj.SECTION`` prefixes the names)."""
    section = getattr(obj, "SECTION", "")
    prefix = f"{section}." if section else ""
    for f, annotation, spec in fields_of(type(obj)):
        check_value(prefix + f.name, annotation, spec, getattr(obj, f.name))

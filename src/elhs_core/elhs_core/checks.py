"""Small checks that raise :class:`ParameterError` with a one-line message."""

from __future__ import annotations

import math

from elhs_core.errors import ParameterError

__all__ = ["finite", "positive"]


def finite(name: str, value: object) -> float:
    """Return ``value`` as a float; refuse non-numbers, NaN and Inf."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(name, value, "must be a finite number")
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(name, value, "must be a finite number")
    return v


def positive(name: str, value: object) -> float:
    """Refuse anything but a finite number > 0."""
    v = finite(name, value)
    if v <= 0.0:
        raise ParameterError(name, value, "must be > 0")
    return v

"""Field checks shared by the activation classes; every message names class, field and value."""

from __future__ import annotations

import math
from typing import Any

from carpus.errors import SpecError


def _bad(obj: Any, name: str, value: Any, rule: str) -> SpecError:
    return SpecError(f"{type(obj).__name__}.{name} must be {rule}; got {value!r}")


def _finite(obj: Any, name: str) -> float:
    """``getattr(obj, name)`` as a float, raising unless it is finite."""
    value = getattr(obj, name)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise _bad(obj, name, value, "a number") from None
    if not math.isfinite(v):
        raise _bad(obj, name, value, "finite")
    return v


def finite(obj: Any, *names: str) -> None:
    """Raise unless each field ``names`` of ``obj`` is a finite number (checked in order)."""
    for name in names:
        _finite(obj, name)


def positive(obj: Any, *names: str) -> None:
    """Raise unless each field ``names`` of ``obj`` is finite and > 0 (checked in order)."""
    for name in names:
        if _finite(obj, name) <= 0:
            raise _bad(obj, name, getattr(obj, name), "> 0")


def nonnegative(obj: Any, *names: str) -> None:
    """Raise unless each field ``names`` of ``obj`` is finite and >= 0 (checked in order)."""
    for name in names:
        if _finite(obj, name) < 0:
            raise _bad(obj, name, getattr(obj, name), ">= 0")


def in_open(obj: Any, name: str, lo: float, hi: float) -> float:
    """Finite and in the open interval ``(lo, hi)``."""
    v = _finite(obj, name)
    if not lo < v < hi:
        raise _bad(obj, name, getattr(obj, name), f"in ({lo}, {hi})")
    return v


def in_half_open(obj: Any, name: str, lo: float, hi: float) -> float:
    """Finite and in ``(lo, hi]``."""
    v = _finite(obj, name)
    if not lo < v <= hi:
        raise _bad(obj, name, getattr(obj, name), f"in ({lo}, {hi}]")
    return v


def in_closed(obj: Any, name: str, lo: float, hi: float) -> float:
    """Finite and in ``[lo, hi]``."""
    v = _finite(obj, name)
    if not lo <= v <= hi:
        raise _bad(obj, name, getattr(obj, name), f"in [{lo}, {hi}]")
    return v

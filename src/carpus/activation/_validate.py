"""Field checks shared by the activation classes; every message names class, field and value."""

from __future__ import annotations

import math
from typing import Any

from carpus.errors import SpecError


def _bad(obj: Any, name: str, value: Any, rule: str) -> SpecError:
    return SpecError(f"{type(obj).__name__}.{name} must be {rule}; got {value!r}")


def finite(obj: Any, name: str) -> float:
    """Return ``getattr(obj, name)`` as a float, raising unless it is finite."""
    value = getattr(obj, name)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise _bad(obj, name, value, "a number") from None
    if not math.isfinite(v):
        raise _bad(obj, name, value, "finite")
    return v


def positive(obj: Any, name: str) -> float:
    """Finite and > 0."""
    v = finite(obj, name)
    if v <= 0:
        raise _bad(obj, name, getattr(obj, name), "> 0")
    return v


def nonnegative(obj: Any, name: str) -> float:
    """Finite and >= 0."""
    v = finite(obj, name)
    if v < 0:
        raise _bad(obj, name, getattr(obj, name), ">= 0")
    return v


def in_open(obj: Any, name: str, lo: float, hi: float) -> float:
    """Finite and in the open interval ``(lo, hi)``."""
    v = finite(obj, name)
    if not lo < v < hi:
        raise _bad(obj, name, getattr(obj, name), f"in ({lo}, {hi})")
    return v


def in_half_open(obj: Any, name: str, lo: float, hi: float) -> float:
    """Finite and in ``(lo, hi]``."""
    v = finite(obj, name)
    if not lo < v <= hi:
        raise _bad(obj, name, getattr(obj, name), f"in ({lo}, {hi}]")
    return v


def in_closed(obj: Any, name: str, lo: float, hi: float) -> float:
    """Finite and in ``[lo, hi]``."""
    v = finite(obj, name)
    if not lo <= v <= hi:
        raise _bad(obj, name, getattr(obj, name), f"in [{lo}, {hi}]")
    return v

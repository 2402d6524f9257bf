"""Turn CLI strings into validated values (degrees become radians here)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from carpus.errors import CarpusError
from carpus.model import Model

__all__ = ["parse_range_deg", "parse_assignments_deg"]


def parse_range_deg(text: str, option: str = "--range", degrees: bool = True) -> NDArray[np.float64]:
    """``"START:STOP:STEP"`` in degrees (or m with ``degrees=False``), STOP included → SI."""
    parts = text.split(":")
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise CarpusError(
            f"invalid {option} {text!r}: expected START:STOP:STEP in degrees, e.g. -70:70:5"
        ) from None
    if not all(np.isfinite([start, stop, step])) or step <= 0 or stop < start:
        raise CarpusError(
            f"invalid {option} {text!r}: need finite START <= STOP and STEP > 0 (degrees)"
        )
    n = int(np.floor((stop - start) / step + 1e-9)) + 1
    if n > 1_000_000:
        raise CarpusError(f"invalid {option} {text!r}: {n} values is too many (limit 1000000)")
    values = start + step * np.arange(n)
    return np.deg2rad(values) if degrees else values


def parse_assignments_deg(model: Model, items: list[str], option: str = "--set") -> dict[str, float]:
    """``["deviation=10", ...]`` in degrees → ``{"deviation": rad}``, names checked."""
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep:
            raise CarpusError(f"invalid {option} {item!r}: expected NAME=DEGREES, e.g. deviation=0")
        j = model.coordinate(name)
        try:
            out[name] = float(model.from_display(float(value), j))
        except ValueError:
            raise CarpusError(f"invalid {option} {item!r}: {value!r} is not a number of degrees") from None
    return out

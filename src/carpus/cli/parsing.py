"""Turn CLI strings into validated values (degrees become radians here)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from carpus.errors import CarpusError
from carpus.model import Model

__all__ = ["parse_range_deg", "parse_assignments_deg", "parse_model_options", "MODEL_OPTION_HELP"]

MODEL_OPTION_HELP = ("Option of a built-in model, KEY=VALUE (repeatable), e.g. wrap_rule=opensim; "
                     "VALUE is a number, true/false, a comma list or a string.")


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


def _option_value(text: str):
    """A CLI option value: bool, int, float, a tuple of these (comma list) or the string."""
    text = text.strip()
    if "," in text:
        return tuple(_option_value(v) for v in text.split(","))
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_model_options(items: list[str], option: str = "--option") -> dict:
    """``["wrap_rule=opensim", "sigma_max=4e5"]`` → ``{"wrap_rule": "opensim", "sigma_max": 400000.0}``.

    Raises
    ------
    CarpusError
        For an item without ``KEY=`` or a key given twice.
    """
    out: dict = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise CarpusError(f"invalid {option} {item!r}: expected KEY=VALUE, e.g. wrap_rule=opensim")
        if key in out:
            raise CarpusError(f"invalid {option}: {key!r} is given twice")
        out[key] = _option_value(value)
    return out

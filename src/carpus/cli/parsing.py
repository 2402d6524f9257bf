"""Turn CLI strings into validated values (degrees become radians here).

Also the one check every command applies to the angles it is given
(:func:`check_angles_in_range`): outside a coordinate's range is one warning line on
stderr, or with ``--strict`` a :class:`~carpus.errors.CarpusError` (exit code 2).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any, TextIO

import numpy as np
from numpy.typing import NDArray

from carpus.errors import CarpusError
from carpus.model import Model

__all__ = ["split_assignment", "parse_range_deg", "parse_assignments_deg", "parse_model_options", "check_angles_in_range",
           "MODEL_OPTION_HELP", "STRICT_HELP", "RANGE_TOLERANCE"]

STRICT_HELP = "Make angles outside a coordinate's range an error (default: one warning line)."
RANGE_TOLERANCE = 1e-9  # rad (m for sliders): rounding of a degree value at a range end is not "outside"

MODEL_OPTION_HELP = ("Option of a built-in model, KEY=VALUE (repeatable), e.g. wrap_rule=opensim; "
                     "VALUE is a number, true/false, a comma list or a string.")


def split_assignment(item: str, option: str, expected: str,
                     valid: Callable[[str], bool] | None = None) -> tuple[str, str]:
    """``"NAME=VALUE"`` → ``("NAME", "VALUE")``, the name stripped.

    Raises
    ------
    CarpusError
        ``invalid OPTION 'ITEM': expected EXPECTED`` for an item without ``=`` or (with
        ``valid``) a name that ``valid`` refuses.
    """
    name, sep, value = item.partition("=")
    name = name.strip()
    if not sep or (valid is not None and not valid(name)):
        raise CarpusError(f"invalid {option} {item!r}: expected {expected}")
    return name, value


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
        name, value = split_assignment(item, option, "NAME=DEGREES, e.g. deviation=0")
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
        key, value = split_assignment(item, option, "KEY=VALUE, e.g. wrap_rule=opensim", str.isidentifier)
        if key in out:
            raise CarpusError(f"invalid {option}: {key!r} is given twice")
        out[key] = _option_value(value)
    return out


def check_angles_in_range(model: Model, q: Any, *, strict: bool = False, source: str = "angles",
                          coordinates: Sequence[str] | None = None,
                          stream: TextIO | None = None) -> str | None:
    """Check poses against the coordinates' ranges; one warning line, or an error.

    Parameters
    ----------
    model : Model
    q : (..., n_dof) rad (m for sliding coordinates), or (..., len(coordinates))
        The poses, in the model's internal units (what :func:`parse_range_deg`,
        :func:`parse_assignments_deg` and the motion readers return). Non-finite values
        are the readers' business and are not reported here.
    strict : bool
        Raise instead of warning (the CLI's ``--strict``).
    source : str
        What the values came from, for the message (``"--pose"``, ``"--range"``, a file).
    coordinates : sequence of str, optional
        The names of ``q``'s last axis when it holds only some coordinates; default all.
    stream : text stream, optional
        Where the warning line goes; default ``sys.stderr``.

    Returns
    -------
    str or None
        The message (also printed as ``carpus: warning: ...``), None when every value is
        within ``range ± RANGE_TOLERANCE``.

    Raises
    ------
    CarpusError
        With ``strict`` when a value is outside; when ``q``'s last axis does not match.

    Examples
    --------
    ``moment-arms monsabert2018 --range -170:170:5`` on ``flexion`` (range -90..90 deg):
    ``--range: flexion -170..170 deg (69 of 69 values) is outside its range -90..90 deg``.
    """
    names = list(model.coordinate_names) if coordinates is None else list(coordinates)
    idx = [model.coordinate(n) for n in names]
    arr = np.asarray(q, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != len(idx):
        raise CarpusError(f"{source}: expected poses with {len(idx)} values ({', '.join(names)}); "
                          f"got shape {arr.shape}")
    flat = arr.reshape(-1, len(idx))
    parts = []
    for col, (name, j) in enumerate(zip(names, idx, strict=True)):
        lo, hi = (float(v) for v in model.coordinate_range[j])
        v = flat[:, col]
        v = v[np.isfinite(v)]
        out = (v < lo - RANGE_TOLERANCE) | (v > hi + RANGE_TOLERANCE)
        if not out.any():
            continue
        shown = np.array([v.min(), v.max(), lo, hi])
        if model.coordinate_rotational[j]:
            shown = np.rad2deg(shown)
        unit = model.display_unit(j)
        given = f"{shown[0]:g}" if v.size == 1 else f"{shown[0]:g}..{shown[1]:g}"
        count = "" if v.size == 1 else f" ({int(out.sum())} of {v.size} values)"
        parts.append(f"{name} {given} {unit}{count} is outside its range {shown[2]:g}..{shown[3]:g} {unit}")
    if not parts:
        return None
    message = f"{source}: " + "; ".join(parts)
    if strict:
        raise CarpusError(message + " (--strict)")
    print(f"carpus: warning: {message} (--strict makes this an error)", file=stream or sys.stderr)
    return message

"""Prescribed motions: coordinates with their first and second time derivatives.

A :class:`Motion` is what inverse dynamics and static optimisation consume. It
comes from an analytic law (Monsabert 2018's task: FE = 70° sin(2π t) over 1 s,
spec 3.9) or from a table (``.mot``/``.sto``/CSV), differentiated with a cubic
spline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from carpus.errors import CarpusError, FileFormatError
from carpus.model import Model

__all__ = ["Motion", "sine_motion", "motion_from_table"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True, kw_only=True)
class Motion:
    """A trajectory of the model's coordinates.

    Attributes
    ----------
    t : (n,) s, strictly increasing.
    q : (n, n_dof) rad (m for sliding coordinates).
    qdot : (n, n_dof) per s.
    qddot : (n, n_dof) per s^2.
    """

    t: FloatArray
    q: FloatArray
    qdot: FloatArray
    qddot: FloatArray

    def __post_init__(self) -> None:
        for name in ("t", "q", "qdot", "qddot"):
            a = np.array(getattr(self, name), dtype=np.float64)
            if not np.all(np.isfinite(a)):
                raise CarpusError(f"Motion: {name} contains NaN or infinite values")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if self.t.ndim != 1 or len(self.t) == 0:
            raise CarpusError(f"Motion: t must be a non-empty 1-D array; got shape {self.t.shape}")
        if np.any(np.diff(self.t) <= 0):
            k = int(np.flatnonzero(np.diff(self.t) <= 0)[0])
            raise CarpusError(f"Motion: time must increase; t[{k}]={self.t[k]} >= t[{k + 1}]={self.t[k + 1]}")
        shape = (len(self.t), self.q.shape[-1] if self.q.ndim == 2 else -1)
        for name in ("q", "qdot", "qddot"):
            if getattr(self, name).shape != shape:
                raise CarpusError(f"Motion: {name} must have shape {shape}; got {getattr(self, name).shape}")


def _times(duration: float, rate: float) -> FloatArray:
    if not (np.isfinite(rate) and rate > 0):
        raise CarpusError(f"sampling rate must be > 0 Hz; got {rate!r}")
    if not (np.isfinite(duration) and duration > 0):
        raise CarpusError(f"duration must be > 0 s; got {duration!r}")
    n = int(round(duration * rate)) + 1
    return np.arange(n) / rate


def sine_motion(
    model: Model,
    coordinate: str = "flexion",
    amplitude: float = np.deg2rad(70.0),
    frequency: float = 1.0,
    duration: float = 1.0,
    rate: float = 100.0,
) -> Motion:
    """``q_c(t) = amplitude sin(2π f t)``, other coordinates at their defaults.

    Defaults are Monsabert 2018's task (spec 3.9): 70° of flexion at 0.25 s and of
    extension at 0.75 s, sampled at 100 Hz (the sampling rate is a [DEFAULT]).
    """
    j = model.coordinate(coordinate)
    t = _times(duration, rate)
    w = 2.0 * np.pi * frequency
    q = np.tile(model.coordinate_default, (len(t), 1))
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    q[:, j] = amplitude * np.sin(w * t)
    qd[:, j] = amplitude * w * np.cos(w * t)
    qdd[:, j] = -amplitude * w**2 * np.sin(w * t)
    return Motion(t=t, q=q, qdot=qd, qddot=qdd)


def motion_from_table(model: Model, table: object, source: str = "motion") -> Motion:
    """A motion from a :class:`carpus.io.Table` with a ``time`` column.

    Columns named after the model's coordinates are used (rotational ones converted
    from degrees when the table says ``inDegrees=yes``; sliders stay in m); missing coordinates stay at their defaults
    only if they are locked, otherwise it is an error. Derivatives come from a
    not-a-knot cubic spline through the samples.
    """
    from scipy.interpolate import CubicSpline

    labels = tuple(table.labels)  # type: ignore[attr-defined]
    if "time" not in labels:
        raise FileFormatError(f"{source}: no 'time' column (columns: {', '.join(labels)})")
    t = np.asarray(table.column("time"), dtype=np.float64)  # type: ignore[attr-defined]
    if len(t) < 4:
        raise FileFormatError(f"{source}: at least 4 rows are needed to differentiate; got {len(t)}")
    if np.any(~np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise FileFormatError(f"{source}: column 'time' must be finite and strictly increasing")
    missing = [c for c, locked in zip(model.coordinate_names, model.coordinate_locked, strict=True)
               if c not in labels and not locked]
    if missing:
        raise FileFormatError(f"{source}: missing coordinate columns: {', '.join(missing)}")
    in_degrees = bool(getattr(table, "in_degrees", False))
    q = np.tile(model.coordinate_default, (len(t), 1))
    for j, c in enumerate(model.coordinate_names):
        scale = np.pi / 180.0 if in_degrees and model.coordinate_rotational[j] else 1.0
        if c in labels:
            col = np.asarray(table.column(c), dtype=np.float64)  # type: ignore[attr-defined]
            if not np.all(np.isfinite(col)):
                k = int(np.flatnonzero(~np.isfinite(col))[0])
                raise FileFormatError(f"{source}: column {c!r} row {k + 1}: value {col[k]!r} is not finite")
            q[:, j] = col * scale
    spline = CubicSpline(t, q, axis=0)
    return Motion(t=t, q=q, qdot=spline(t, 1), qddot=spline(t, 2))

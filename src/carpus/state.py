"""The frozen state: only what changes over time.

Geometry functions take ``q`` (and ``qdot``) arrays directly; a :class:`State`
bundles them for the workflows that carry more (activations, fibre lengths).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from carpus._types import FloatArray
from carpus.errors import SpecError
from carpus.model import Model

__all__ = ["State", "default_state"]


@dataclass(frozen=True, slots=True, kw_only=True)
class State:
    """What changes over time, for one instant (or a batch of them).

    Attributes
    ----------
    q : (..., n_dof) rad (m for sliding coordinates).
    qdot : (..., n_dof) rad/s (m/s).
    activation : (..., n_mus) unit-free, or None (not part of this state).
    fiber_length : (..., n_mus) m, NaN for a muscle without a fibre state, or None.
    fitness : (..., n_mus) Yao's FES fatigue state ``p`` (1: fresh), or None.
    time : s, or None.
    """

    q: FloatArray
    qdot: FloatArray
    activation: FloatArray | None = None
    fiber_length: FloatArray | None = None
    fitness: FloatArray | None = None
    time: float | None = None

    def __post_init__(self) -> None:
        q = np.array(self.q, dtype=np.float64)
        qd = np.array(self.qdot, dtype=np.float64)
        if q.shape != qd.shape:
            raise SpecError(f"State: q has shape {q.shape} but qdot has shape {qd.shape}")
        q.setflags(write=False)
        qd.setflags(write=False)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "qdot", qd)
        shape = None
        for name in ("activation", "fiber_length", "fitness"):
            val = getattr(self, name)
            if val is None:
                continue
            a = np.array(val, dtype=np.float64)
            if a.shape[:-1] != q.shape[:-1] or (shape is not None and a.shape != shape):
                raise SpecError(f"State: {name} has shape {a.shape}, which does not match q "
                                f"{q.shape} (leading axes) and the other muscle arrays")
            shape = a.shape
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if self.time is not None:
            t = float(self.time)
            if not np.isfinite(t):
                raise SpecError(f"State: time must be finite; got {self.time!r}")
            object.__setattr__(self, "time", t)


def default_state(model: Model) -> State:
    """The model at its default coordinates, at rest."""
    return State(q=model.coordinate_default.copy(), qdot=np.zeros(model.n_dof))

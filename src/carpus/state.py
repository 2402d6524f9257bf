"""The frozen state: only what changes over time.

Geometry functions take ``q`` (and ``qdot``) arrays directly; a :class:`State`
bundles them for the workflows that carry more (activations, fibre lengths).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from carpus.errors import SpecError
from carpus.model import Model

__all__ = ["State", "default_state"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True, kw_only=True)
class State:
    """Coordinates ``q`` (..., n_dof) rad and speeds ``qdot`` (..., n_dof) rad/s."""

    q: FloatArray
    qdot: FloatArray

    def __post_init__(self) -> None:
        q = np.array(self.q, dtype=np.float64)
        qd = np.array(self.qdot, dtype=np.float64)
        if q.shape != qd.shape:
            raise SpecError(f"State: q has shape {q.shape} but qdot has shape {qd.shape}")
        q.setflags(write=False)
        qd.setflags(write=False)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "qdot", qd)


def default_state(model: Model) -> State:
    """The model at its default coordinates, at rest."""
    return State(q=model.coordinate_default.copy(), qdot=np.zeros(model.n_dof))

"""Passive joint moments.

Only the model of Goislard de Monsabert et al. 2018 (eq. 8, Table 1) lives here so
far; the muscle-library issue adds the Edrich/Riener law of Yao 2012 beside it.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from carpus.errors import SpecError
from carpus.model import Model

__all__ = [
    "AbstractPassiveMoment",
    "ExponentialBranch",
    "MonsabertPassiveMoment",
    "passive_moments",
]

FloatArray = NDArray[np.float64]


class AbstractPassiveMoment(abc.ABC):
    """A passive moment about one coordinate, ``M(theta, thetadot)`` (N m)."""

    coordinate: str

    @abc.abstractmethod
    def moment(self, theta: FloatArray, theta_dot: FloatArray | None = None) -> FloatArray:
        """Moment (N m) at angle ``theta`` (rad) and speed ``theta_dot`` (rad/s), any shape."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ExponentialBranch:
    """One side of eq. 8 of Monsabert 2018.

    ``M(θ) = -k θ + (M_max / exp(ζ)) (exp(ζ θ / θ_max) - 1)``, with ``θ`` and
    ``θ_max`` in rad, ``k`` in N m/rad and ``M_max`` in N m.
    """

    m_max: float
    theta_max: float
    k: float
    zeta: float

    def __post_init__(self) -> None:
        if self.theta_max == 0 or not np.isfinite(self.theta_max):
            raise SpecError(f"passive moment branch: theta_max must be non-zero; got {self.theta_max}")
        if self.k < 0:
            raise SpecError(f"passive moment branch: k must be >= 0; got {self.k}")

    def __call__(self, theta: FloatArray) -> FloatArray:
        expo = np.exp(np.minimum(self.zeta * theta / self.theta_max, 700.0))
        return -self.k * theta + self.m_max * np.exp(-self.zeta) * (expo - 1.0)


@dataclass(frozen=True, slots=True, kw_only=True)
class MonsabertPassiveMoment(AbstractPassiveMoment):
    """Two-branch exponential passive moment (Monsabert 2018, eq. 8 and Table 1).

    ``positive`` applies for ``θ > 0``, ``negative`` for ``θ < 0``; both give 0 at 0.

    Departures from the published model
    -----------------------------------
    Table 1 prints ``k`` in N m/°; it is applied per radian here, the only reading
    consistent with the reported muscle forces (spec 3.7, 3.12.8). An optional
    viscous ``damping`` (N m s/rad, default 0, not in the paper) can be added.
    """

    coordinate: str
    positive: ExponentialBranch
    negative: ExponentialBranch
    damping: float = 0.0

    def moment(self, theta: FloatArray, theta_dot: FloatArray | None = None) -> FloatArray:
        """Passive moment (N m), resisting the motion; broadcasts over ``theta``."""
        theta = np.asarray(theta, dtype=np.float64)
        m = np.where(theta > 0, self.positive(theta), self.negative(theta))
        if theta_dot is not None and self.damping:
            m = m - self.damping * np.asarray(theta_dot, dtype=np.float64)
        return m


def passive_moments(model: Model, q: FloatArray, qdot: FloatArray | None = None) -> FloatArray:
    """Sum of the model's passive moments per coordinate, shape ``(..., n_dof)`` (N m)."""
    q = model.check_q(q)
    out = np.zeros(q.shape)
    for p in model.passive_moments:
        j = model.coordinate(p.coordinate)
        out[..., j] += p.moment(q[..., j], None if qdot is None else np.asarray(qdot)[..., j])
    return out

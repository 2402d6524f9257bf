"""Passive joint moments.

* :class:`MonsabertPassiveMoment`: Goislard de Monsabert et al. 2018, eq. 8 and
  Table 1, one exponential branch per direction (spec 3.7).
* :class:`EdrichPassiveMoment`: the Edrich/Riener double exponential with damping
  used by Yao et al. 2012 (spec 1.4), with per-DoF default constants.

Both satisfy :class:`AbstractPassiveMoment` and can be put in
``ModelSpec.passive_moments``.
"""

from __future__ import annotations

import abc
import numbers
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from carpus.errors import SpecError, unknown
from carpus.model import Model

__all__ = [
    "YAO2012_EDRICH_CONSTANTS",
    "AbstractPassiveMoment",
    "CosineMoment",
    "EdrichPassiveMoment",
    "ExponentialBranch",
    "LinearSpringMoment",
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


#: Default Edrich/Riener constants ``(k1, k2, k3, k4, k5)`` per DoF (spec 1.4,
#: ``yao2012_parameters.csv``): ``k2, k4`` in 1/deg, ``k5`` in N m. Yao's printed
#: values are lost; FE and RUD are least-squares fits to the Monsabert 2018 curves
#: (FE over -75..75 deg, rms 0.05 N m; RUD, ulnar +, over -25..35 deg, rms 0.02 N m);
#: PS is a placeholder equal to FE (no source).
YAO2012_EDRICH_CONSTANTS: dict[str, tuple[float, float, float, float, float]] = {
    "FE": (-15.47, -0.2212, -4.458, 0.065, -0.001075),
    "RUD": (-4.283, -0.2175, -7.034, 0.2316, -0.02316),
    "PS": (-15.47, -0.2212, -4.458, 0.065, -0.001075),
}
_DEFAULT_COORDINATE = {"FE": "flexion", "RUD": "deviation", "PS": "pronation"}
_EXP_CAP = 700.0  # exp(700) ~ 1e304: keeps huge angles finite instead of overflowing


@dataclass(frozen=True, slots=True, kw_only=True)
class EdrichPassiveMoment(AbstractPassiveMoment):
    """Edrich/Riener double-exponential passive moment with damping (Yao 2012, spec 1.4).

    ``M(θ, θdot) = exp(k1 + k2 θdeg) - exp(k3 + k4 θdeg) + k5 - B θdot`` (N m), with
    ``θdeg = θ · 180/π``: the input ``θ`` is in rad and converted to degrees inside
    the formula, where the published constants live (Edrich, Riener & Quintern 2000).

    Attributes
    ----------
    coordinate : str
        The coordinate the moment acts about.
    k1, k3 : float
        Unit-free exponent offsets.
    k2, k4 : float
        Exponent slopes, 1/deg.
    k5 : float
        Constant offset, N m.
    damping : float
        ``B`` (N m s/rad), >= 0. [DEFAULT 0.03 N m s/rad: order of magnitude of wrist
        damping, not recovered from Yao 2012.] Spec 1.4 notes that the published
        accelerations suggest a much larger value (1-3 N m s/rad).

    Departures from the published model
    -----------------------------------
    Yao's constants are lost. :meth:`yao2012` gives fits to the Monsabert 2018
    curves (FE, RUD) and reuses FE for PS (placeholder). Exponents are capped at
    700 so that absurd angles give huge but finite moments.
    """

    coordinate: str
    k1: float
    k2: float
    k3: float
    k4: float
    k5: float
    damping: float = 0.03

    def __post_init__(self) -> None:
        name = type(self).__name__
        for f in ("k1", "k2", "k3", "k4", "k5", "damping"):
            val = getattr(self, f)
            if not isinstance(val, numbers.Real) or not np.isfinite(val):
                raise SpecError(f"{name}.{f} must be a finite number; got {val!r}")
        if self.damping < 0:
            raise SpecError(f"{name}.damping must be >= 0 N m s/rad; got {self.damping!r}")
        if not isinstance(self.coordinate, str) or not self.coordinate:
            raise SpecError(f"{name}.coordinate must be a non-empty name; got {self.coordinate!r}")

    @classmethod
    def yao2012(
        cls, dof: str, *, coordinate: str | None = None, damping: float = 0.03
    ) -> EdrichPassiveMoment:
        """Default constants for ``dof`` in ``{"FE", "RUD", "PS"}`` (spec 1.4).

        Signs follow Yao: flexion +, ulnar deviation + (the carpus convention).
        ``coordinate`` defaults to ``"flexion"``, ``"deviation"``, ``"pronation"``.
        """
        if dof not in YAO2012_EDRICH_CONSTANTS:
            raise unknown("Yao 2012 degree of freedom", dof, YAO2012_EDRICH_CONSTANTS)
        k1, k2, k3, k4, k5 = YAO2012_EDRICH_CONSTANTS[dof]
        return cls(coordinate=coordinate or _DEFAULT_COORDINATE[dof], k1=k1, k2=k2, k3=k3, k4=k4,
                   k5=k5, damping=damping)

    @classmethod
    def flexion_extension(
        cls, *, coordinate: str = "flexion", damping: float = 0.03
    ) -> EdrichPassiveMoment:
        """Yao 2012 FE default (flexion +); see :meth:`yao2012`."""
        return cls.yao2012("FE", coordinate=coordinate, damping=damping)

    @classmethod
    def radial_ulnar_deviation(
        cls, *, coordinate: str = "deviation", damping: float = 0.03
    ) -> EdrichPassiveMoment:
        """Yao 2012 RUD default (ulnar deviation +); see :meth:`yao2012`."""
        return cls.yao2012("RUD", coordinate=coordinate, damping=damping)

    @classmethod
    def pronation_supination(
        cls, *, coordinate: str = "pronation", damping: float = 0.03
    ) -> EdrichPassiveMoment:
        """Yao 2012 PS placeholder (= FE constants, no source); see :meth:`yao2012`."""
        return cls.yao2012("PS", coordinate=coordinate, damping=damping)

    def elastic(self, theta: FloatArray) -> FloatArray:
        """The elastic part ``M_e(θ)`` (N m) for ``θ`` in rad, any shape."""
        deg = np.rad2deg(np.asarray(theta, dtype=np.float64))
        e1 = np.exp(np.minimum(self.k1 + self.k2 * deg, _EXP_CAP))
        e2 = np.exp(np.minimum(self.k3 + self.k4 * deg, _EXP_CAP))
        return e1 - e2 + self.k5

    def moment(self, theta: FloatArray, theta_dot: FloatArray | None = None) -> FloatArray:
        """Passive moment (N m) at ``theta`` (rad) and ``theta_dot`` (rad/s), broadcast."""
        m = self.elastic(theta)
        if theta_dot is not None and self.damping:
            m = m - self.damping * np.asarray(theta_dot, dtype=np.float64)
        return m


def _finite_fields(obj: object, names: tuple[str, ...]) -> None:
    for f in names:
        val = getattr(obj, f)
        if not isinstance(val, numbers.Real) or not np.isfinite(val):
            raise SpecError(f"{type(obj).__name__}.{f} must be a finite number; got {val!r}")
    if not isinstance(obj.coordinate, str) or not obj.coordinate:  # type: ignore[attr-defined]
        raise SpecError(f"{type(obj).__name__}.coordinate must be a non-empty name; got "
                        f"{obj.coordinate!r}")  # type: ignore[attr-defined]


@dataclass(frozen=True, slots=True, kw_only=True)
class LinearSpringMoment(AbstractPassiveMoment):
    """A linear torsional spring and damper: ``M = -k (θ - θ_rest) - B θdot`` (N m).

    Yao 2012's joint stiffness ``K_j θ_j`` (spec 1.1) is one with ``θ_rest = 0``.

    Attributes
    ----------
    coordinate : str
    stiffness : N m/rad, >= 0.
    damping : N m s/rad, >= 0.
    rest : rad, the angle of zero moment.
    """

    coordinate: str
    stiffness: float
    damping: float = 0.0
    rest: float = 0.0

    def __post_init__(self) -> None:
        _finite_fields(self, ("stiffness", "damping", "rest"))
        for f in ("stiffness", "damping"):
            if getattr(self, f) < 0:
                raise SpecError(f"LinearSpringMoment.{f} must be >= 0; got {getattr(self, f)!r}")

    def moment(self, theta: FloatArray, theta_dot: FloatArray | None = None) -> FloatArray:
        """Moment (N m) at ``theta`` (rad) and ``theta_dot`` (rad/s), broadcast."""
        m = -self.stiffness * (np.asarray(theta, dtype=np.float64) - self.rest)
        if theta_dot is not None and self.damping:
            m = m - self.damping * np.asarray(theta_dot, dtype=np.float64)
        return m


@dataclass(frozen=True, slots=True, kw_only=True)
class CosineMoment(AbstractPassiveMoment):
    """``M = amplitude cos(θ + phase)`` (N m): a gravity moment written in joint space.

    Yao 2012 (spec 1.1) adds ``m g d cos θ_RUD`` to the RUD balance of a hinge whose
    inertia ``J_RUD`` does not include ``m d^2``; no rigid body has both, so that term
    is a moment of its own here.

    Attributes
    ----------
    coordinate : str
    amplitude : N m.
    phase : rad.
    """

    coordinate: str
    amplitude: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        _finite_fields(self, ("amplitude", "phase"))

    def moment(self, theta: FloatArray, theta_dot: FloatArray | None = None) -> FloatArray:
        """Moment (N m) at ``theta`` (rad); independent of the speed."""
        return self.amplitude * np.cos(np.asarray(theta, dtype=np.float64) + self.phase)


def passive_moments(model: Model, q: FloatArray, qdot: FloatArray | None = None) -> FloatArray:
    """Sum of the model's passive moments per coordinate, shape ``(..., n_dof)`` (N m)."""
    q = model.check_q(q)
    out = np.zeros(q.shape)
    for p in model.passive_moments:
        j = model.coordinate(p.coordinate)
        out[..., j] += p.moment(q[..., j], None if qdot is None else np.asarray(qdot)[..., j])
    return out

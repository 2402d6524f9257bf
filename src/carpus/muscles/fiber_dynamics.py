"""Fibre-velocity rules: how each OpenSim muscle class moves its fibre-length state.

With an elastic tendon the fibre length ``l_m`` is a state and its derivative comes
from the force balance between tendon and fibre. Every OpenSim muscle class solves
that balance in its own way; a *rule* here is one of them, a small frozen record
behind :class:`AbstractFiberVelocity`:

========================== ==========================================================
rule                       OpenSim source (4.6)
========================== ==========================================================
:class:`InverseForceVelocity`  carpus's generic rule (spec 2.4.3): invert
                               ``a f_A f_V(v~) + d v~ = f_T/cos φ - f_P`` on [-1, 1]
:class:`Thelen2003FiberVelocity`  ``Thelen2003Muscle::calcFiberVelocityInfo`` and
                               ``calcdlceN`` (Thelen 2003 eqs. 6-7, linearly extrapolated)
:class:`Millard2012FiberVelocity`  ``Millard2012EquilibriumMuscle::calcFiberVelocityInfo``:
                               the inverse force-velocity curve (undamped) or a Newton
                               solve of the damped balance (Millard et al. 2013 eq. 8)
:class:`Schutte1993FiberVelocity`  ``Schutte1993Muscle_Deprecated::computeActuation`` and
                               ``calcFiberVelocity`` (closed-form quadratic, time scale)
:class:`RigidTendon`           no fibre state: the fibre follows the MTU
========================== ==========================================================

Each rule packs into ``kernel -> (code, fp)``, an integer rule code and a float
parameter vector, evaluated for ONE muscle by the compiled :func:`fiber_state`
together with that muscle's row of :attr:`MuscleTendonParameters._packed`
(curves ``kinds (4,)``, ``cp (4, w)`` and the float table ``mp (N_PARAM,)``).
:func:`fiber_velocity` is the vectorised Python wrapper.

Units: lengths m, speeds m/s, forces N, activation unit-free.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from carpus.errors import SpecError
from carpus.muscles.curves import MillardForceVelocity, MillardForceVelocityInverse

__all__ = [
    "AbstractFiberVelocity",
    "InverseForceVelocity",
    "Thelen2003FiberVelocity",
    "Millard2012FiberVelocity",
    "Schutte1993FiberVelocity",
    "RigidTendon",
]

FloatArray = NDArray[np.float64]

# rule codes of :func:`fiber_state`
RULE_INVERSE_FV = 0  # fp = [damping]
RULE_THELEN = 1  # fp = [af, flen, fv_linear_extrap_threshold, minimum_activation, max_pennation]
RULE_MILLARD = 2  # fp = [fiber_damping, minimum_activation, max_pennation,
#                        min_norm_active_fiber_length, inverse-FV kind, inverse-FV params...]
RULE_SCHUTTE = 3  # fp = [damping, time_scale]
RULE_RIGID = 4  # fp = []

# column indices of each rule's fp
M_DAMPING, M_AMIN, M_MAXPEN, M_LMIN_ACTIVE, M_INV_KIND = range(5)
M_INV_PARAMS = 5


def _finite(obj: object, name: str) -> float:
    value = getattr(obj, name)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SpecError(f"{type(obj).__name__}.{name} must be a number; got {value!r}") from None
    if not np.isfinite(v):
        raise SpecError(f"{type(obj).__name__}.{name} must be finite; got {value!r}")
    return v


def _check(obj: object, name: str, ok: bool, rule: str) -> None:
    if not ok:
        raise SpecError(f"{type(obj).__name__}.{name} must be {rule}; got {getattr(obj, name)!r}")


class AbstractFiberVelocity(abc.ABC):
    """A fibre-velocity rule: ``(l_m, l_MT, v_MT, a) -> (dl_m/dt, F_tendon)``.

    Concrete rules are frozen dataclasses; :attr:`kernel` packs one for the
    compiled :func:`fiber_state`.
    """

    __slots__ = ()

    @property
    @abc.abstractmethod
    def kernel(self) -> tuple[int, FloatArray]:
        """``(code, fp)``: the rule code and its float parameter vector."""

    @property
    def has_fiber_state(self) -> bool:
        """True when the fibre length is a state of the muscle (elastic tendon)."""
        return True


@dataclass(frozen=True, slots=True, kw_only=True)
class InverseForceVelocity(AbstractFiberVelocity):
    """carpus's generic rule: invert the muscle's own force-velocity curve.

    Solves ``a f_A(l~_a) f_V(v~) + d v~ = f_T(ε)/cos φ - f_P(l~)`` for ``v~`` in
    [-1, 1] (safeguarded Newton; saturating at ±1 where no root lies inside),
    ``dl_m/dt = v~ v_max l_opt``; what
    :func:`carpus.muscles.fiber_length_derivative` computes (spec 2.4.3).

    Attributes
    ----------
    damping : fibre damping ``d`` (1, multiplies ``s F_max v~``), >= 0, default 0.
        This rule's damping replaces the ``damping`` column of the parameters.
    """

    damping: float = 0.0

    def __post_init__(self) -> None:
        _check(self, "damping", _finite(self, "damping") >= 0.0, ">= 0")

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return RULE_INVERSE_FV, np.array([float(self.damping)])


@dataclass(frozen=True, slots=True, kw_only=True)
class Thelen2003FiberVelocity(AbstractFiberVelocity):
    """OpenSim's ``Thelen2003Muscle`` fibre velocity (Thelen 2003, J Biomech Eng 125:70).

    ``Thelen2003Muscle::calcFiberVelocityInfo`` (OpenSim 4.6, ``Thelen2003Muscle.cpp``):
    with the fibre length clamped at its minimum ``h / sin(φ_max)``
    (``MuscleFixedWidthPennationModel``) and the activation clamped to
    ``[minimum_activation, 1]``, the force ``F = f_T/cos φ - f_P`` (normalised)
    gives the velocity by Thelen's eqs. 6-7 (``calcdlceN``)::

        F <= a f_L:   v~ = (0.25 + 0.75 a) (F - a f_L) / (a f_L + F/A_f)
        F >  a f_L:   v~ = (0.25 + 0.75 a) (F - a f_L) (F_len - 1)
                           / ((2 + 2/A_f) (a f_L F_len - F))

    continued linearly (value and slope) below ``F = 0`` and above
    ``F = fv_linear_extrap_threshold a f_L F_len``; ``dl_m/dt = v~ v_max l_opt``.
    Where the fibre sits at its minimum length and would shorten, ``dl_m/dt = 0``.
    The curves f_A, f_P, f_T come from the muscle's :class:`CurveSet`; its
    force-velocity curve is not used.

    Attributes
    ----------
    Af : A_f (1), > 0, OpenSim default 0.25.
    Flen : F_len (1), > 1, OpenSim default 1.4.
    fv_linear_extrap_threshold : (1), > 1/F_len, OpenSim default 0.95.
    minimum_activation : (1), in [0.01, 1), OpenSim default 0.01.
    maximum_pennation_angle : φ_max (rad), in (0, π/2], OpenSim default acos(0.1).
    """

    Af: float = 0.25
    Flen: float = 1.4
    fv_linear_extrap_threshold: float = 0.95
    minimum_activation: float = 0.01
    maximum_pennation_angle: float = float(np.arccos(0.1))

    def __post_init__(self) -> None:
        _check(self, "Af", _finite(self, "Af") > 0.0, "> 0")
        _check(self, "Flen", _finite(self, "Flen") > 1.0, "> 1")
        _check(self, "fv_linear_extrap_threshold",
               _finite(self, "fv_linear_extrap_threshold") > 1.0 / self.Flen, "> 1/Flen")
        amin = _finite(self, "minimum_activation")
        _check(self, "minimum_activation", 0.01 <= amin < 1.0, "in [0.01, 1) (OpenSim's rule)")
        pmax = _finite(self, "maximum_pennation_angle")
        _check(self, "maximum_pennation_angle", 0.0 <= pmax <= np.pi / 2, "in [0, pi/2]")

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return RULE_THELEN, np.array([self.Af, self.Flen, self.fv_linear_extrap_threshold,
                                      self.minimum_activation, self.maximum_pennation_angle],
                                     dtype=np.float64)


def _default_inverse() -> MillardForceVelocityInverse:
    # OpenSim builds the inverse from the forward curve with the end slopes
    # replaced by half the slopes near v_max (extendFinalizeFromProperties)
    fv = MillardForceVelocity()
    return MillardForceVelocityInverse(
        concentric_slope_at_vmax=0.5 * fv.concentric_slope_near_vmax,
        eccentric_slope_at_vmax=0.5 * fv.eccentric_slope_near_vmax)


@dataclass(frozen=True, slots=True, kw_only=True)
class Millard2012FiberVelocity(AbstractFiberVelocity):
    """OpenSim's ``Millard2012EquilibriumMuscle`` fibre velocity (Millard et al. 2013).

    ``Millard2012EquilibriumMuscle::calcFiberVelocityInfo`` (OpenSim 4.6):
    the fibre length is clamped at ``max(min_norm_active_fiber_length l_opt,
    h / sin(φ_max))`` and the activation to ``[minimum_activation, 1]``.

    * Undamped (``fiber_damping < 0.001``, OpenSim's switch): ``v~ = f_V^-1(f)``
      with ``f = (f_T/cos φ - f_P)/(a f_A)`` and the inverse force-velocity curve
      :attr:`inverse` (Millard 2013 eq. 6).
    * Damped: Newton's method on ``(a f_A f_V(v~) + f_P + β v~) cos φ - f_T = 0``
      (eq. 8) with the muscle's forward force-velocity curve, started from the
      inverse curve at the undamped multiplier (arguments floored at 0.01) clipped
      to [-1, 1], at most 20 iterations, tolerance ``1e-10 F_max`` on the force,
      exactly as ``calcDampedNormFiberVelocity``.

    ``dl_m/dt = v~ v_max l_opt``, and 0 where the fibre sits at its minimum length
    and would shorten.

    Attributes
    ----------
    fiber_damping : β (1), >= 0, OpenSim default 0.1.
    minimum_activation : (1), in [0, 1); OpenSim default 0.01 (>= 0.01 undamped).
    maximum_pennation_angle : φ_max (rad), in [0, π/2], OpenSim default acos(0.1).
    min_norm_active_fiber_length : (1), the active force-length curve's
        ``min_norm_active_fiber_length`` (OpenSim default 0.4441), part of the
        fibre-length clamp.
    inverse : the inverse force-velocity curve. OpenSim builds it from the
        forward curve's parameters with the slopes at ±v_max replaced by half the
        slopes near v_max (default: that of the default forward curve, 0.125 and
        0.075); :meth:`from_force_velocity` does the same for any forward curve.
        The packed parameter table holds the forward curve only, so the inverse's
        kernel parameters travel in this rule's vector.
    """

    fiber_damping: float = 0.1
    minimum_activation: float = 0.01
    maximum_pennation_angle: float = float(np.arccos(0.1))
    min_norm_active_fiber_length: float = 0.4441
    inverse: MillardForceVelocityInverse = field(default_factory=_default_inverse)

    def __post_init__(self) -> None:
        _check(self, "fiber_damping", _finite(self, "fiber_damping") >= 0.0, ">= 0")
        amin = _finite(self, "minimum_activation")
        if self.damped:
            _check(self, "minimum_activation", 0.0 <= amin < 1.0, "in [0, 1)")
        else:
            _check(self, "minimum_activation", 0.01 <= amin < 1.0,
                   "in [0.01, 1) without fibre damping (OpenSim's rule)")
        pmax = _finite(self, "maximum_pennation_angle")
        _check(self, "maximum_pennation_angle", 0.0 <= pmax <= np.pi / 2, "in [0, pi/2]")
        _check(self, "min_norm_active_fiber_length",
               _finite(self, "min_norm_active_fiber_length") >= 0.0, ">= 0")
        if not isinstance(self.inverse, MillardForceVelocityInverse):
            raise SpecError(f"Millard2012FiberVelocity.inverse must be a "
                            f"MillardForceVelocityInverse; got {self.inverse!r}")

    @property
    def damped(self) -> bool:
        """True when OpenSim uses the damped model (``fiber_damping >= 0.001``)."""
        return self.fiber_damping >= 0.001

    @classmethod
    def from_force_velocity(cls, force_velocity: MillardForceVelocity, *,
                            fiber_damping: float = 0.1, minimum_activation: float = 0.01,
                            maximum_pennation_angle: float = float(np.arccos(0.1)),
                            min_norm_active_fiber_length: float = 0.4441,
                            ) -> Millard2012FiberVelocity:
        """The rule with OpenSim's inverse curve built from ``force_velocity``.

        As ``Millard2012EquilibriumMuscle::extendFinalizeFromProperties``: the
        inverse takes the forward curve's parameters with the slopes at ±v_max
        set to half the slopes near v_max.
        """
        if not isinstance(force_velocity, MillardForceVelocity):
            raise SpecError(f"Millard2012FiberVelocity.from_force_velocity: force_velocity must "
                            f"be a MillardForceVelocity; got {force_velocity!r}")
        fv = force_velocity
        inv = MillardForceVelocityInverse(
            concentric_slope_at_vmax=0.5 * fv.concentric_slope_near_vmax,
            concentric_slope_near_vmax=fv.concentric_slope_near_vmax,
            isometric_slope=fv.isometric_slope,
            eccentric_slope_at_vmax=0.5 * fv.eccentric_slope_near_vmax,
            eccentric_slope_near_vmax=fv.eccentric_slope_near_vmax,
            max_eccentric_velocity_force_multiplier=fv.max_eccentric_velocity_force_multiplier,
            concentric_curviness=fv.concentric_curviness,
            eccentric_curviness=fv.eccentric_curviness)
        return cls(fiber_damping=fiber_damping, minimum_activation=minimum_activation,
                   maximum_pennation_angle=maximum_pennation_angle,
                   min_norm_active_fiber_length=min_norm_active_fiber_length, inverse=inv)

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        kind, p = self.inverse.kernel
        head = np.array([self.fiber_damping if self.damped else 0.0, self.minimum_activation,
                         self.maximum_pennation_angle, self.min_norm_active_fiber_length,
                         float(kind)])
        return RULE_MILLARD, np.concatenate([head, np.asarray(p, dtype=np.float64)])


@dataclass(frozen=True, slots=True, kw_only=True)
class Schutte1993FiberVelocity(AbstractFiberVelocity):
    """OpenSim's ``Schutte1993Muscle_Deprecated`` fibre velocity (Schutte et al. 1993).

    ``Schutte1993Muscle_Deprecated::computeActuation`` and ``calcFiberVelocity``
    (OpenSim 4.6): with ``F = max(f_T/cos φ - f_P, 0)`` and ``A = a max(f_A, 0)``
    (normalised forces, ``a`` not clamped), the normalised fibre velocity is the
    root of Schutte's damped hyperbola (constants kv = 0.15, slope_k = 0.13,
    fmax = 1.4, damping d)::

        F < A:  v = (-b - sqrt(b² - 4c))/2,  c = kv (F - A)/d,
                                             b = -kv (F/kv + A + d)/d
        else:   v = (-b + sqrt(b² - 4c))/2,  c = -slope_k kv (F - A)/(d (kv + 1)),
                                             b = -(F/d - fmax A/d - slope_k kv/(kv + 1))

    in optimal fibre lengths per ``time_scale`` seconds:
    ``dl_m/dt = v l_opt / time_scale`` (the muscle's v_max is not used). Where
    cos φ = 0 (fibre no longer than its height) OpenSim switches to a stiff-tendon
    estimate, reproduced here.

    Attributes
    ----------
    damping : d (1), > 0, OpenSim default 0.1.
    time_scale : (s), > 0, OpenSim default 0.1.
    """

    damping: float = 0.1
    time_scale: float = 0.1

    def __post_init__(self) -> None:
        _check(self, "damping", _finite(self, "damping") > 0.0, "> 0")
        _check(self, "time_scale", _finite(self, "time_scale") > 0.0, "> 0")

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return RULE_SCHUTTE, np.array([self.damping, self.time_scale], dtype=np.float64)


@dataclass(frozen=True, slots=True, kw_only=True)
class RigidTendon(AbstractFiberVelocity):
    """Inextensible tendon: no fibre state, the fibre follows the MTU.

    :func:`fiber_state` returns ``dl_m/dt = 0`` (meaningless: there is no state)
    and the rigid-tendon force of :class:`carpus.muscles.RigidTendonModel`, which
    needs the MTU lengthening speed ``v_MT``.
    """

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return RULE_RIGID, np.zeros(0)

    @property
    def has_fiber_state(self) -> bool:
        return False

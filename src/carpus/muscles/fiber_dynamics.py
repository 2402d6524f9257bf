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

The rules read from the packed table what OpenSim's classes read from their own
properties: ``F_MAX`` times ``STRENGTH`` is OpenSim's ``max_isometric_force``,
``HEIGHT`` = ``l_opt sin φ0`` is the parallelogram height of
``MuscleFixedWidthPennationModel``, ``V_MAX`` its ``max_contraction_velocity``;
the curves are the muscle's :class:`~carpus.muscles.CurveSet`. Fibre damping is
a field of each rule (OpenSim's ``fiber_damping``, Schutte's ``damping``); the
``damping`` column of the table is not read here.

Departures from OpenSim
-----------------------
* Where OpenSim throws (Millard's damped Newton iteration not converging, the
  undamped Millard balance singular), :func:`fiber_state` returns an error
  status (:data:`STATUS_NOT_CONVERGED`, :data:`STATUS_INVALID`) with a zero
  derivative, and :func:`fiber_velocity` raises :class:`~carpus.CarpusError`.
* carpus's activation-dependent optimal length ``l_opt(a) = l_opt (γ (1 - a) + 1)``
  (CEINMS) enters the active force-length argument of every rule; with the
  default γ = 0 the rules are OpenSim's.
* :class:`RigidTendon` is carpus's rigid tendon (:class:`~carpus.muscles.RigidTendonSolver`),
  not the ``ignore_tendon_compliance`` branch of each OpenSim class (Millard's,
  for instance, zeroes the fibre velocity of a buckled tendon and saturates
  compressive damping forces).
"""

from __future__ import annotations

import abc
import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from carpus._types import FloatArray
from carpus.errors import CarpusError, SpecError
from carpus.muscles import _kernels as K
from carpus.muscles.curves import MillardForceVelocity, MillardForceVelocityInverse
from carpus.muscles.params import MuscleTendonParameters

__all__ = [
    "STATUS_CLAMPED",
    "STATUS_INVALID",
    "STATUS_NOT_CONVERGED",
    "STATUS_OK",
    "STATUS_UNKNOWN_RULE",
    "AbstractFiberVelocity",
    "InverseForceVelocity",
    "Millard2012FiberVelocity",
    "RigidTendon",
    "Schutte1993FiberVelocity",
    "Thelen2003FiberVelocity",
    "fiber_state",
    "fiber_state_many",
    "fiber_velocity",
    "pack_rules",
]


# rule codes of :func:`fiber_state`
RULE_INVERSE_FV = 0  # fp = [damping]
RULE_THELEN = 1  # fp = [af, flen, fv_linear_extrap_threshold, minimum_activation, max_pennation]
RULE_MILLARD = 2  # fp = [fiber_damping, minimum_activation, max_pennation,
#                        min_norm_active_fiber_length, inverse-FV kind, inverse-FV params...]
RULE_SCHUTTE = 3  # fp = [damping, time_scale]
RULE_RIGID = 4  # fp = []

# column indices of the Millard rule's fp
M_DAMPING, M_AMIN, M_MAXPEN, M_LMIN_ACTIVE, M_INV_KIND = range(5)
M_INV_PARAMS = 5

# status codes of :func:`fiber_state`
STATUS_OK = 0
"""The derivative and force are valid."""
STATUS_CLAMPED = 1
"""Valid, and the fibre sits at its minimum length (OpenSim sets dl_m/dt = 0 when it
would shorten further), or a rigid tendon is slack (l_MT <= l_ts)."""
STATUS_INVALID = 2
"""Invalid state: non-finite input, l_m <= 0, or (rules without a clamp) l_m <= the
fibre height l_opt sin φ0, or a singular undamped Millard balance."""
STATUS_NOT_CONVERGED = 3
"""Millard's damped Newton iteration did not converge (OpenSim throws)."""
STATUS_UNKNOWN_RULE = 4
"""The rule code is not one of this module's."""

EPS = 2.220446049250313e-16  # SimTK::Eps
SIGNIFICANT_REAL = EPS ** 0.875  # SimTK::SignificantReal
ROUNDOFF_ERROR = 2e-13  # OpenSim SimmMacros.h, used by EQUAL_WITHIN_ERROR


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

    def equilibrium_curves(self, curves: Any) -> Any:
        """The curves this muscle class uses for its initial static equilibrium.

        The same as its dynamic curves, except where the OpenSim class solves its
        equilibrium with other ones (see :class:`Schutte1993FiberVelocity`).
        """
        return curves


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

    The muscle's :class:`CurveSet` must hold Schutte's curves: the active
    force-length and tendon force-strain SimmSplines of the muscle (the rule sets
    the tendon force to 0 below zero strain and floors ``f_A`` at 0, as OpenSim),
    and as passive curve either the muscle's ``passive_force_length_curve`` or,
    when that property is left at its default, OpenSim's replacement
    ``exp(8 (l~ - 1)) / exp(4)`` (packed curve kind ``EXP_PASSIVE`` with
    parameters ``[4, 0.5, 0, -inf]``). The force-velocity curve is not used.

    Attributes
    ----------
    damping : d (1), > 0, OpenSim default 0.1.
    time_scale : (s), > 0, OpenSim default 0.1.

    Departures from the published model
    -----------------------------------
    None from OpenSim 4.6, including its stiff-tendon branch at 90° pennation,
    which subtracts the tendon slack length in metres from the normalised MTU
    length (reproduced as written).
    """

    damping: float = 0.1
    time_scale: float = 0.1

    def __post_init__(self) -> None:
        _check(self, "damping", _finite(self, "damping") > 0.0, "> 0")
        _check(self, "time_scale", _finite(self, "time_scale") > 0.0, "> 0")

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return RULE_SCHUTTE, np.array([self.damping, self.time_scale], dtype=np.float64)

    def equilibrium_curves(self, curves: Any) -> Any:
        """Active and passive curves clipped at 0, as ``computeIsometricForce``.

        OpenSim's ``equilibrateMuscles`` clips them (its dynamic equation does not);
        a curve without a ``floor`` field is returned unchanged.
        """
        out = {}
        for name in ("active_force_length", "passive_force_length"):
            c = getattr(curves, name)
            if hasattr(c, "floor") and c.floor is None:
                out[name] = dataclasses.replace(c, floor=0.0)
        return dataclasses.replace(curves, **out) if out else curves


@dataclass(frozen=True, slots=True, kw_only=True)
class RigidTendon(AbstractFiberVelocity):
    """Inextensible tendon: no fibre state, the fibre follows the MTU.

    :func:`fiber_state` returns ``dl_m/dt = 0`` (meaningless: there is no state)
    and the rigid-tendon force of :class:`carpus.muscles.RigidTendonSolver`, which
    needs the MTU lengthening speed ``v_MT``.
    """

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return RULE_RIGID, np.zeros(0)

    @property
    def has_fiber_state(self) -> bool:
        return False


# ----------------------------------------------------------------------------------------
# Compiled kernels
# ----------------------------------------------------------------------------------------
@njit(cache=True)
def _pennation_minimum(h, lopt, maxpen):
    """Minimum fibre length (m) of OpenSim's ``MuscleFixedWidthPennationModel``."""
    if maxpen > SIGNIFICANT_REAL:
        return h / math.sin(maxpen)
    return 0.01 * lopt


@njit(cache=True)
def _pennation(h, lopt, maxpen, lmin, lm):
    """``MuscleFixedWidthPennationModel::calcPennationAngle`` (rad)."""
    if math.asin(min(h / lopt, 1.0)) > EPS:
        if lm > lmin:
            sphi = h / lm
            return math.asin(sphi) if sphi < math.sin(maxpen) else maxpen
        return maxpen
    return 0.0


@njit(cache=True, error_model="numpy")
def _thelen_dlcen(a, fal, fm, af, flen, thr):
    """``Thelen2003Muscle::calcdlceN``: normalised velocity from ``F = a f_L f_V``.

    Where ``a f_L`` vanishes (a fibre far off its force-length curve, in a trial state of
    an integrator step) the division gives inf or NaN, as in OpenSim, instead of raising:
    the right-hand side then reports a non-finite derivative and the step is retried
    smaller.
    """
    afl = a * fal
    asy_e = afl * flen
    scale = 0.25 + 0.75 * a
    if fm > 0.0 and fm < asy_e * thr:
        if fm <= afl:
            b = afl + fm / af
        else:
            b = ((2.0 + 2.0 / af) * (afl * flen - fm)) / (flen - 1.0)
        return scale * (fm - afl) / b
    if fm <= 0.0:
        fm0 = 0.0
        b = afl + fm0 / af
        db = 1.0 / af
    else:
        fm0 = thr * asy_e
        b = ((2.0 + 2.0 / af) * (afl * flen - fm0)) / (flen - 1.0)
        db = ((2.0 + 2.0 / af) * (-1.0)) / (flen - 1.0)
    dlce0 = scale * (fm0 - afl) / b
    dlce_dfm = scale / b - (scale * (fm0 - afl) / (b * b)) * db
    return dlce0 + dlce_dfm * (fm - fm0)


@njit(cache=True)
def _schutte_velocity(a, active, vdf, d):
    """``Schutte1993Muscle_Deprecated::calcFiberVelocity`` (normalised, per time scale)."""
    kv = 0.15
    slope_k = 0.13
    fmax = 1.4
    if vdf < -d:
        return vdf / d
    if vdf < a * active:
        c = kv * (vdf - a * active) / d
        b = -kv * (vdf / kv + a * active + d) / d
        return (-b - math.sqrt(b * b - 4.0 * c)) / 2.0
    c = -(slope_k * kv / (d * (kv + 1.0))) * (vdf - a * active)
    b = -(vdf / d - fmax * a * active / d - slope_k * kv / (kv + 1.0))
    return (-b + math.sqrt(b * b - 4.0 * c)) / 2.0


@njit(cache=True)
def _inverse_fv(kinds, cp, mp, damp, lm, lmt, a):
    h = mp[K.HEIGHT]
    lopt = mp[K.L_OPT]
    lts = mp[K.L_TS]
    sf = mp[K.STRENGTH] * mp[K.F_MAX]
    if not lm > h:
        return 0.0, 0.0, STATUS_INVALID
    along = math.sqrt(lm * lm - h * h)
    cphi = along / lm
    eps = (lmt - along - lts) / lts
    ft, _ = K.curve_eval(kinds[K.TENDON], cp[K.TENDON], eps)
    lopt_a = lopt * (mp[K.GAMMA] * (1.0 - a) + 1.0)
    fa, _ = K.curve_eval(kinds[K.ACTIVE], cp[K.ACTIVE], lm / lopt_a)
    fp, _ = K.curve_eval(kinds[K.PASSIVE], cp[K.PASSIVE], lm / lopt)
    target = (ft / cphi - fp) if cphi > 1e-12 else math.inf
    v = K._fv_invert(kinds, cp, a * fa, target, damp, 200)
    return v * lopt * mp[K.V_MAX], sf * ft, STATUS_OK


@njit(cache=True, inline="always")
def _fiber_forces(kinds, cp, mp, lm, lmt, a, amin, maxpen, penmin, lmin):
    """The fibre geometry and normalised curve forces that Thelen and Millard share.

    Parameters
    ----------
    kinds, cp, mp : one muscle's packed curve kinds, curve parameters and parameters.
    lm, lmt : m, fibre and MTU length.
    a : activation; clamped to [amin, 1].
    amin, maxpen : the rule's minimum activation and maximum pennation (rad).
    penmin : m, the fibre length at the maximum pennation.
    lmin : m, the fibre's lower length bound (>= penmin).

    Returns
    -------
    lmc : m, ``lm`` clamped at ``lmin``.
    cphi : cos of the pennation angle at ``lmc``.
    fse, ac, fal, fpe : normalised tendon force, clamped activation, active
        force-length (at the activation-dependent optimum) and passive force-length.
    """
    lopt = mp[K.L_OPT]
    lmc = max(lm, lmin)
    cphi = math.cos(_pennation(mp[K.HEIGHT], lopt, maxpen, penmin, lmc))
    lt = lmt - lmc * cphi
    fse, _ = K.curve_eval(kinds[K.TENDON], cp[K.TENDON], lt / mp[K.L_TS] - 1.0)
    ac = min(max(a, amin), 1.0)
    lopt_a = lopt * (mp[K.GAMMA] * (1.0 - ac) + 1.0)
    fal, _ = K.curve_eval(kinds[K.ACTIVE], cp[K.ACTIVE], lmc / lopt_a)
    fpe, _ = K.curve_eval(kinds[K.PASSIVE], cp[K.PASSIVE], lmc / lopt)
    return lmc, cphi, fse, ac, fal, fpe


@njit(cache=True)
def _thelen(fp, kinds, cp, mp, lm, lmt, a):
    af = fp[0]
    flen = fp[1]
    thr = fp[2]
    amin = fp[3]
    maxpen = fp[4]
    h = mp[K.HEIGHT]
    lopt = mp[K.L_OPT]
    sf = mp[K.STRENGTH] * mp[K.F_MAX]
    lmin = _pennation_minimum(h, lopt, maxpen)
    _, cphi, fse, ac, fal, fpe = _fiber_forces(kinds, cp, mp, lm, lmt, a, amin, maxpen,
                                               lmin, lmin)
    dlcen = _thelen_dlcen(ac, fal, fse / cphi - fpe, af, flen, thr)
    if lm <= lmin and dlcen <= 0.0:
        return 0.0, sf * fse, STATUS_CLAMPED
    return dlcen * mp[K.V_MAX] * lopt, sf * fse, STATUS_OK


@njit(cache=True)
def _millard(fp, kinds, cp, mp, lm, lmt, a):
    beta = fp[M_DAMPING]
    amin = fp[M_AMIN]
    maxpen = fp[M_MAXPEN]
    inv_kind = int(fp[M_INV_KIND])
    inv_p = fp[M_INV_PARAMS:]
    h = mp[K.HEIGHT]
    lopt = mp[K.L_OPT]
    fiso = mp[K.STRENGTH] * mp[K.F_MAX]
    penmin = _pennation_minimum(h, lopt, maxpen)
    lmin = max(SIGNIFICANT_REAL, max(fp[M_LMIN_ACTIVE] * lopt, penmin))
    lmc, cphi, fse, ac, fal, fpe = _fiber_forces(kinds, cp, mp, lm, lmt, a, amin, maxpen,
                                                 penmin, lmin)
    status = STATUS_OK
    if beta == 0.0:
        # classic Hill model: the inverse force-velocity curve (Millard 2013 eq. 6)
        if not (cphi > SIGNIFICANT_REAL and ac > SIGNIFICANT_REAL and fal > SIGNIFICANT_REAL):
            return 0.0, fiso * fse, STATUS_INVALID
        fv = (fse / cphi - fpe) / (ac * fal)
        v, _ = K.curve_eval(inv_kind, inv_p, fv)
    else:
        # damped model: calcDampedNormFiberVelocity (eq. 8), Newton from the inverse curve
        tol = max(1.0e-10 * fiso, SIGNIFICANT_REAL * 100.0)
        fv0 = (fse / max(cphi, 0.01) - fpe) / (max(ac, 0.01) * max(fal, 0.01))
        v, _ = K.curve_eval(inv_kind, inv_p, fv0)
        v = min(max(v, -1.0), 1.0)
        err = 1.0e10
        it = 0
        while abs(err) > tol and it < 20:
            fvv, dfv = K.curve_eval(kinds[K.VELOCITY], cp[K.VELOCITY], v)
            err = fiso * (ac * fal * fvv + fpe + beta * v) * cphi - fse * fiso
            derr = fiso * (ac * fal * dfv + beta) * cphi
            if abs(err) > tol and abs(derr) > SIGNIFICANT_REAL:
                v = v - err / derr
            elif abs(derr) < SIGNIFICANT_REAL:
                # OpenSim perturbs randomly here; it cannot happen for beta > 0
                break
            it += 1
        if not abs(err) <= tol:
            v = -1.0
            status = STATUS_NOT_CONVERGED
    dlce = v * lopt * mp[K.V_MAX]
    if lmc <= lmin and dlce <= 0.0:
        return 0.0, fiso * fse, STATUS_CLAMPED if status == STATUS_OK else status
    return dlce, fiso * fse, status


@njit(cache=True)
def _schutte_pennation(lmn, sin0):
    """``ActivationFiberLengthMuscle_Deprecated::calcPennation`` with l_opt = 1."""
    if lmn < EPS:
        return 0.0
    value = sin0 / lmn
    if value <= 0.0:
        return 0.0
    if value >= 1.0:
        return math.pi / 2.0
    return math.asin(value)


@njit(cache=True)
def _schutte(fp, kinds, cp, mp, lm, lmt, vmt, a):
    d = fp[0]
    ts = fp[1]
    lopt = mp[K.L_OPT]
    lts = mp[K.L_TS]
    h = mp[K.HEIGHT]
    sf = mp[K.STRENGTH] * mp[K.F_MAX]
    sin0 = h / lopt
    lmn = lm / lopt
    ca = math.cos(_schutte_pennation(lmn, sin0))
    nmtl = lmt / lopt
    ntl = nmtl - lmn * ca
    nrest = lts / lopt
    strain = (ntl - nrest) / nrest
    tf = 0.0
    if strain >= 0.0:
        tf, _ = K.curve_eval(kinds[K.TENDON], cp[K.TENDON], strain)
    passive, _ = K.curve_eval(kinds[K.PASSIVE], cp[K.PASSIVE], lmn)
    active, _ = K.curve_eval(kinds[K.ACTIVE], cp[K.ACTIVE], lmn)
    active = max(active, 0.0)
    if abs(ca) <= ROUNDOFF_ERROR:
        if abs(tf) <= ROUNDOFF_ERROR:
            dv = 0.0
        else:
            # OpenSim's stiff-tendon estimate; it subtracts l_ts (m) from l_MT / l_opt
            hh = nmtl - lts
            new_length = math.sqrt(hh * hh + h * h) / lopt
            new_ca = math.cos(_schutte_pennation(new_length, sin0))
            dv = vmt * ts / lopt * new_ca
    else:
        vdf = max(tf / ca - passive, 0.0)
        dv = _schutte_velocity(a, active, vdf, d)
    return dv * lopt / ts, sf * tf, STATUS_OK


@njit(cache=True)
def fiber_state(code, fp, kinds, cp, mp, lm, lmt, vmt, a):
    """Fibre-length derivative, tendon force and status of ONE muscle.

    Parameters
    ----------
    code, fp : a rule's :attr:`AbstractFiberVelocity.kernel`.
    kinds : (4,) int, cp : (4, w), mp : (N_PARAM,) — one row of
        :attr:`MuscleTendonParameters._packed`.
    lm : fibre length (m), the state (ignored by :class:`RigidTendon`).
    lmt : MTU length (m).
    vmt : MTU lengthening speed (m/s), used by :class:`RigidTendon` (and by
        Schutte's stiff-tendon branch at 90° pennation) only.
    a : activation (1).

    Returns
    -------
    (dl_m/dt in m/s, tendon force in N, status): status is :data:`STATUS_OK`,
    :data:`STATUS_CLAMPED` (valid, see there) or an error code >= 2, with the
    derivative then 0.
    """
    if not (math.isfinite(lm) and math.isfinite(lmt) and math.isfinite(vmt)
            and math.isfinite(a)):
        return 0.0, 0.0, STATUS_INVALID
    if code == RULE_RIGID:
        out = np.empty(K.N_OUT)
        if not lmt > 0.0:
            return 0.0, 0.0, STATUS_INVALID
        K._one(kinds, cp, mp, lmt, vmt, a, False, True, 0.0, 0.0, 0.0, 0, out)
        return 0.0, out[K.O_FT], STATUS_OK if out[K.O_OK] > 0.5 else STATUS_CLAMPED
    if not lm > 0.0:
        return 0.0, 0.0, STATUS_INVALID
    if code == RULE_INVERSE_FV:
        return _inverse_fv(kinds, cp, mp, fp[0], lm, lmt, a)
    if code == RULE_THELEN:
        return _thelen(fp, kinds, cp, mp, lm, lmt, a)
    if code == RULE_MILLARD:
        return _millard(fp, kinds, cp, mp, lm, lmt, a)
    if code == RULE_SCHUTTE:
        return _schutte(fp, kinds, cp, mp, lm, lmt, vmt, a)
    return 0.0, 0.0, STATUS_UNKNOWN_RULE


@njit(cache=True)
def fiber_state_many(codes, fps, kinds, cp, mp, lm, lmt, vmt, act, dlm, ft, status):
    """:func:`fiber_state` over ``(n_rows, n_mus)`` arrays.

    ``codes`` (n_mus,) int and ``fps`` (n_mus, w) from :func:`pack_rules`;
    ``kinds, cp, mp`` the full packed tables; ``lm, lmt, vmt, act`` inputs and
    ``dlm`` (m/s), ``ft`` (N), ``status`` (int) outputs, all (n_rows, n_mus).
    """
    n_rows, n_mus = lm.shape
    for r in range(n_rows):
        for m in range(n_mus):
            dlm[r, m], ft[r, m], status[r, m] = fiber_state(
                codes[m], fps[m], kinds[m], cp[m], mp[m], lm[r, m], lmt[r, m], vmt[r, m],
                act[r, m])


def pack_rules(rules: AbstractFiberVelocity | Sequence[AbstractFiberVelocity],
               n_muscles: int) -> tuple[NDArray[np.int64], FloatArray]:
    """``(codes (n_mus,) int, fps (n_mus, w))``: one rule per muscle, zero-padded.

    ``rules`` is one rule for every muscle or a sequence of ``n_muscles`` rules.
    """
    if isinstance(rules, AbstractFiberVelocity):
        rules = (rules,) * n_muscles
    rules = tuple(rules)
    if len(rules) != n_muscles or not all(isinstance(r, AbstractFiberVelocity) for r in rules):
        raise CarpusError(f"rules must be one AbstractFiberVelocity or {n_muscles} of them; "
                          f"got {len(rules)} item(s)")
    packed = [r.kernel for r in rules]
    width = max(1, max(p.size for _, p in packed))
    codes = np.array([c for c, _ in packed], dtype=np.int64)
    fps = np.zeros((n_muscles, width))
    for i, (_, p) in enumerate(packed):
        fps[i, :p.size] = p
    return codes, fps


_STATUS_TEXT = {
    STATUS_INVALID: "invalid state (non-finite input, fibre length <= 0 or <= its height "
                    "l_opt sin(phi0), or a singular undamped balance)",
    STATUS_NOT_CONVERGED: "the damped fibre-velocity Newton iteration did not converge",
    STATUS_UNKNOWN_RULE: "unknown rule code",
}


def fiber_velocity(rule: AbstractFiberVelocity | Sequence[AbstractFiberVelocity],
                   params: MuscleTendonParameters, lm: FloatArray, lmt: FloatArray,
                   a: FloatArray, vmt: FloatArray | float = 0.0,
                   ) -> tuple[FloatArray, FloatArray]:
    """Fibre-length derivative and tendon force of each muscle, vectorised.

    Parameters
    ----------
    rule : one rule for every muscle, or a sequence of ``n_mus`` rules.
    params : the muscles (curves and the packed parameter table).
    lm : (..., n_mus) m, fibre length (ignored by :class:`RigidTendon`).
    lmt : (..., n_mus) m, MTU length.
    a : (..., n_mus) activation, in [0, 1].
    vmt : (..., n_mus) m/s, MTU lengthening speed (used by :class:`RigidTendon`).

    Returns
    -------
    dlm_dt : (..., n_mus) m/s, 0 where there is no fibre state or the fibre is
        clamped at its minimum length.
    tendon_force : (..., n_mus) N.

    Raises
    ------
    CarpusError
        Inputs that do not broadcast to ``(..., n_mus)``, an activation outside
        [0, 1], or any element whose status is an error (>= 2), naming the muscle
        and the element.
    """
    if not isinstance(params, MuscleTendonParameters):
        raise CarpusError(f"params must be MuscleTendonParameters; got {type(params).__name__}")
    n = params.n_muscles
    codes, fps = pack_rules(rule, n)
    arrays = [np.asarray(x, dtype=np.float64) for x in (lm, lmt, vmt, a)]
    try:
        shape = np.broadcast_shapes(*(x.shape for x in arrays), (n,))
    except ValueError:
        raise CarpusError(f"lm, lmt, vmt, a must broadcast to (..., {n}); got shapes "
                          f"{[x.shape for x in arrays]}") from None
    if shape[-1] != n:
        raise CarpusError(f"the last axis must be n_mus = {n}; got shape {shape}")
    act = arrays[3]
    if np.any(~(act >= 0.0) | ~(act <= 1.0)):
        raise CarpusError("a (activation) must lie in [0, 1]")
    rows = int(np.prod(shape[:-1], dtype=np.int64))
    flat = [np.ascontiguousarray(np.broadcast_to(x, shape)).reshape(rows, n) for x in arrays]
    kinds, cp, mp = params._packed
    dlm = np.empty((rows, n))
    ft = np.empty((rows, n))
    status = np.empty((rows, n), dtype=np.int64)
    fiber_state_many(codes, fps, kinds, cp, mp, flat[0], flat[1], flat[2], flat[3], dlm, ft,
                     status)
    bad = status >= STATUS_INVALID
    if np.any(bad):
        r, m = (int(i) for i in np.argwhere(bad)[0])
        idx = np.unravel_index(r, shape[:-1]) if shape[:-1] else ()
        raise CarpusError(
            f"fiber_velocity: muscle {params.names[m]!r} at element {tuple(map(int, idx))}: "
            f"{_STATUS_TEXT.get(int(status[r, m]), 'error')} (lm = {flat[0][r, m]!r} m, "
            f"lmt = {flat[1][r, m]!r} m, a = {flat[3][r, m]!r}, rule code {int(codes[m])})")
    return dlm.reshape(shape), ft.reshape(shape)

"""Normalised muscle and tendon curves, each with its analytic derivative.

Every curve is a small frozen dataclass behind :class:`AbstractCurve`:
``value(x)`` and ``derivative(x)`` broadcast over any shape and return float64
arrays of the same shape. The abscissae are

* force-length curves: normalised fibre length ``l~ = l_m / l_opt`` (1);
* force-velocity curves: normalised fibre velocity ``v~ = v_m / (v_max l_opt)``
  (1; ``v~ < 0`` shortening, ``v~ = -1`` shortening at ``v_max``);
* tendon curves: tendon strain ``eps = (l_t - l_ts) / l_ts`` (1).

The ordinates are forces normalised by the maximum isometric force.

The families (spec ``EQUATIONS.md`` sections 1.3, 2.3, 2.4):

* Yao 2012: :class:`GaussianForceLength`, :class:`ArctanForceVelocity`;
* CEINMS: :class:`NaturalSplineCurve` through the point lists of
  ``data/ceinms_default_curves.csv`` (:func:`ceinms_curves`);
* Thelen 2003 (J Biomech Eng 125:70-77): :class:`ThelenActiveForceLength`,
  :class:`ThelenPassiveForceLength`, :class:`ThelenForceVelocity`,
  :class:`ThelenTendonForceStrain`;
* De Groote et al. 2016 (Ann Biomed Eng 44:2922-2936, supplementary material):
  :class:`DeGrooteActiveForceLength`, :class:`DeGrootePassiveForceLength`,
  :class:`DeGrooteForceVelocity`, :class:`DeGrooteTendonForceStrain`.

A :class:`CurveSet` groups the four curves of one muscle; :func:`curve_set` returns
the set for a family tag.

Each curve also exposes ``kernel``, the ``(kind, parameters)`` pair that the
compiled muscle-tendon solver evaluates; ``value`` and ``derivative`` call the same
compiled code, so there is one implementation of each formula.
"""

from __future__ import annotations

import abc
import csv
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from carpus.errors import SpecError, unknown
from carpus.muscles import _kernels as K

__all__ = [
    "AbstractCurve",
    "ConstantCurve",
    "GaussianForceLength",
    "ArctanForceVelocity",
    "NaturalSplineCurve",
    "ThelenActiveForceLength",
    "ThelenPassiveForceLength",
    "ThelenForceVelocity",
    "ThelenTendonForceStrain",
    "DeGrooteActiveForceLength",
    "DeGrootePassiveForceLength",
    "DeGrooteForceVelocity",
    "DeGrooteTendonForceStrain",
    "CurveSet",
    "CURVE_FAMILIES",
    "curve_set",
    "yao2012_curves",
    "ceinms_curves",
    "thelen2003_curves",
    "degroote2016_curves",
]

FloatArray = NDArray[np.float64]


def _positive(obj: object, name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise SpecError(f"{type(obj).__name__}: {name} must be > 0; got {value}")


def _finite(obj: object, name: str, value: float) -> None:
    if not math.isfinite(value):
        raise SpecError(f"{type(obj).__name__}: {name} must be finite; got {value}")


class AbstractCurve(abc.ABC):
    """A normalised curve ``y = f(x)`` with its derivative ``f'(x)``.

    Subclasses provide :attr:`kernel`; :meth:`value` and :meth:`derivative`
    evaluate it with the compiled kernel used by the muscle-tendon solver.
    """

    __slots__ = ()

    @property
    @abc.abstractmethod
    def kernel(self) -> tuple[int, FloatArray]:
        """``(kind, parameters)`` evaluated by :func:`carpus.muscles._kernels.curve_eval`."""

    def evaluate(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(f(x), f'(x))``, both with the shape of ``x``."""
        xa = np.asarray(x, dtype=np.float64)
        flat = np.ascontiguousarray(xa).reshape(-1)
        val = np.empty_like(flat)
        der = np.empty_like(flat)
        kind, p = self.kernel
        K.curve_eval_array(kind, p, flat, val, der)
        return val.reshape(xa.shape), der.reshape(xa.shape)

    def value(self, x: FloatArray) -> FloatArray:
        """f(x), same shape as ``x`` (unitless)."""
        return self.evaluate(x)[0]

    def derivative(self, x: FloatArray) -> FloatArray:
        """df/dx, same shape as ``x``."""
        return self.evaluate(x)[1]


@dataclass(frozen=True, slots=True, kw_only=True)
class ConstantCurve(AbstractCurve):
    """``f(x) = level``; the zero passive curve of a model without passive fibre force."""

    level: float = 0.0

    def __post_init__(self) -> None:
        _finite(self, "level", self.level)

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return K.CONSTANT, np.array([self.level])


# ----------------------------------------------------------------------------------------
# Yao 2012
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class GaussianForceLength(AbstractCurve):
    """Gaussian active force-length ``f_l(l~) = exp(-((l~ - centre)/width)^2)``.

    Yao, Zhang, Hayashibe 2012 (EMBC), spec 1.3 (form recovered from a garbled
    equation). ``width`` is ε; the paper's value is lost, the default 0.4 is the
    spec's [DEFAULT] (the unlabeled "0.4" of Yao's Table 3). ``centre`` = 1.
    """

    width: float = 0.4
    centre: float = 1.0

    def __post_init__(self) -> None:
        _positive(self, "width", self.width)
        _finite(self, "centre", self.centre)

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return K.GAUSSIAN, np.array([self.centre, self.width])


@dataclass(frozen=True, slots=True, kw_only=True)
class ArctanForceVelocity(AbstractCurve):
    """Arctan force-velocity ``f_v(v~) = gain atan(slope v~ + offset) + shift``.

    Yao 2012 via Zhang 2011, spec 1.3 (form recovered, confidence medium):
    0.54 atan(5.69 v~ + 0.51) + 0.745, giving f_v(0) = 0.9997, f_v(-1) = 0
    (shortening at v_max) and f_v(1) = 1.51.
    """

    gain: float = 0.54
    slope: float = 5.69
    offset: float = 0.51
    shift: float = 0.745

    def __post_init__(self) -> None:
        _positive(self, "gain", self.gain)
        _positive(self, "slope", self.slope)
        _finite(self, "offset", self.offset)
        _finite(self, "shift", self.shift)

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return K.ARCTAN, np.array([self.gain, self.slope, self.offset, self.shift])


# ----------------------------------------------------------------------------------------
# CEINMS natural cubic splines
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class NaturalSplineCurve(AbstractCurve):
    """Natural cubic spline through the points ``(x, y)`` (CEINMS curves, spec 2.3).

    CEINMS interpolates its point lists with natural cubic splines
    (``lib/Curve/ceinms/Curve.cpp``); the coefficients come from
    ``scipy.interpolate.CubicSpline(x, y, bc_type="natural")``.

    Departures from the published model
    -----------------------------------
    Outside ``[x[0], x[-1]]`` the curve is continued linearly with the end slope
    (the natural spline has zero curvature there), so it never blows up. The
    CEINMS default point lists reach far beyond the physiological range, so this
    choice does not matter for them.

    With ``zero_at_or_below`` set, ``f(x) = 0`` for ``x`` at or below it. CEINMS
    tendon forces are zero for non-positive strain (spec 2.4), while the natural
    spline through the manual's points rings slightly below zero there;
    :func:`ceinms_curves` sets ``zero_at_or_below = 0`` on the tendon curve.
    """

    x: tuple[float, ...]
    y: tuple[float, ...]
    name: str = ""
    zero_at_or_below: float | None = None
    _packed: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        xs = np.asarray(self.x, dtype=np.float64)
        ys = np.asarray(self.y, dtype=np.float64)
        if xs.ndim != 1 or xs.shape != ys.shape or xs.size < 3:
            raise SpecError(
                f"NaturalSplineCurve: x and y must be 1-D of equal length >= 3; "
                f"got {xs.shape} and {ys.shape}"
            )
        if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(ys))):
            raise SpecError("NaturalSplineCurve: x and y must be finite")
        if np.any(np.diff(xs) <= 0):
            raise SpecError(f"NaturalSplineCurve: x must be strictly increasing; got {tuple(xs)}")
        object.__setattr__(self, "x", tuple(float(v) for v in xs))
        object.__setattr__(self, "y", tuple(float(v) for v in ys))
        c = CubicSpline(xs, ys, bc_type="natural").c  # (4, n-1), highest power first
        if self.zero_at_or_below is not None and math.isnan(self.zero_at_or_below):
            raise SpecError("NaturalSplineCurve: zero_at_or_below must not be NaN")
        below = -np.inf if self.zero_at_or_below is None else float(self.zero_at_or_below)
        packed = np.concatenate([[float(xs.size), below], xs, c.T.reshape(-1)])
        packed.setflags(write=False)
        object.__setattr__(self, "_packed", packed)

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return K.SPLINE, self._packed


# ----------------------------------------------------------------------------------------
# Thelen 2003
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class ThelenActiveForceLength(AbstractCurve):
    """Thelen 2003 eq. 4: ``f_l(l~) = exp(-(l~ - 1)^2 / shape)``, ``shape`` = γ = 0.45."""

    shape: float = 0.45

    def __post_init__(self) -> None:
        _positive(self, "shape", self.shape)

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return K.GAUSSIAN, np.array([1.0, math.sqrt(self.shape)])


@dataclass(frozen=True, slots=True, kw_only=True)
class ThelenPassiveForceLength(AbstractCurve):
    """Thelen 2003 eq. 3: ``f_PE = (exp(k_PE (l~ - 1)/ε0M) - 1) / (exp(k_PE) - 1)``.

    ``shape`` = k_PE = 4 and ``strain_at_one`` = ε0M = 0.6 (young adults), the
    values of Thelen 2003 (OpenSim's ``Thelen2003Muscle`` defaults to k_PE = 5).

    Departures from the published model
    -----------------------------------
    With ``zero_below_optimal`` (default True, as OpenSim's ``Thelen2003Muscle``)
    the force is 0 for ``l~ < 1``; the formula alone gives small negative values
    there (down to -1/(exp(k_PE) - 1)). Set it to False for the bare formula.
    """

    shape: float = 4.0
    strain_at_one: float = 0.6
    zero_below_optimal: bool = True

    def __post_init__(self) -> None:
        _positive(self, "shape", self.shape)
        _positive(self, "strain_at_one", self.strain_at_one)

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        below = 1.0 if self.zero_below_optimal else -np.inf
        return K.EXP_PASSIVE, np.array([self.shape, self.strain_at_one, 1.0, below])


@dataclass(frozen=True, slots=True, kw_only=True)
class ThelenTendonForceStrain(AbstractCurve):
    """Thelen 2003 eq. 1 tendon curve: exponential toe, then linear.

    ``f_T = F_toe/(exp(k_toe) - 1) (exp(k_toe ε/ε_toe) - 1)`` for ``0 < ε ≤ ε_toe``,
    ``f_T = k_lin (ε - ε_toe) + F_toe`` above, 0 for ``ε ≤ 0``; F_toe = 0.33,
    k_toe = 3, ``strain_at_one`` = ε0T = 0.04 (Thelen 2003; OpenSim defaults to 0.033).

    The paper prints the rounded ε_toe = 0.609 ε0T and k_lin = 1.712/ε0T; here
    the exact values making the curve C¹ and pass through (ε0T, 1) are used, as
    in OpenSim: ε_toe = 99 ε0T e³ / (166 e³ - 67), k_lin = 0.67 / (ε0T - ε_toe)
    (see :attr:`toe_strain` for general k_toe, F_toe).
    """

    strain_at_one: float = 0.04
    toe_shape: float = 3.0
    toe_force: float = 0.33

    def __post_init__(self) -> None:
        _positive(self, "strain_at_one", self.strain_at_one)
        _positive(self, "toe_shape", self.toe_shape)
        if not (math.isfinite(self.toe_force) and 0.0 < self.toe_force < 1.0):
            raise SpecError(
                f"ThelenTendonForceStrain: toe_force must be in (0, 1); got {self.toe_force}")

    @property
    def toe_strain(self) -> float:
        """ε_toe (1): ``F_toe k e^k ε0T / ((1 - F_toe)(e^k - 1) + F_toe k e^k)``, k = k_toe.

        The strain where the C¹ toe meets the line through (ε0T, 1); for
        k_toe = 3, F_toe = 0.33 it is OpenSim's 99 ε0T e³ / (166 e³ - 67).
        """
        k, f = self.toe_shape, self.toe_force
        ek = math.exp(k)
        return f * k * ek * self.strain_at_one / ((1.0 - f) * (ek - 1.0) + f * k * ek)

    @property
    def linear_stiffness(self) -> float:
        """k_lin (1 per unit strain), ``(1 - F_toe) / (ε0T - ε_toe)``."""
        return (1.0 - self.toe_force) / (self.strain_at_one - self.toe_strain)

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return K.THELEN_TENDON, np.array(
            [self.toe_strain, self.linear_stiffness, self.toe_force, self.toe_shape]
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class ThelenForceVelocity(AbstractCurve):
    """Thelen 2003 force-velocity (eqs. 6-7) written as ``f_v(v~)``.

    Thelen gives the fibre velocity as a function of force; solving his eqs. 6-7
    for the multiplier ``f_v = F / (a f_l)`` gives

    * shortening (``-1 < v~ ≤ 0``): ``f_v = A_f (1 + v~) / (A_f - v~)``;
    * lengthening (``v~ > 0``): ``f_v = (1 + c F_len v~)/(1 + c v~)`` with
      ``c = (2 + 2/A_f)/(F_len - 1)``, approaching F_len;
    * ``f_v = 0`` for ``v~ ≤ -1``.

    ``af`` = A_f = 0.25 and ``flen`` = F_len = 1.4 (Thelen 2003; OpenSim's default
    F_len is 1.8). OpenSim's ``Thelen2003Muscle`` uses the inverse (velocity from
    force) with a linear extrapolation near the asymptotes, and scales v_max by
    (0.25 + 0.75 a).

    Departures from the published model
    -----------------------------------
    The activation-dependent maximum velocity of Thelen's eq. 6 is not applied:
    ``v~`` is normalised by the muscle's fixed ``v_max`` (spec 2.3).
    """

    af: float = 0.25
    flen: float = 1.4

    def __post_init__(self) -> None:
        _positive(self, "af", self.af)
        if not (math.isfinite(self.flen) and self.flen > 1.0):
            raise SpecError(f"ThelenForceVelocity: flen must be > 1; got {self.flen}")

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return K.THELEN_FV, np.array([self.af, self.flen])


# ----------------------------------------------------------------------------------------
# De Groote 2016
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class DeGrooteActiveForceLength(AbstractCurve):
    """Sum of three Gaussian-like terms (De Groote et al. 2016, supplement eq. S1).

    ``f_l(l~) = Σ_i b1i exp(-0.5 (l~ - b2i)^2 / (b3i + b4i l~)^2)`` with the
    published coefficients (defaults). OpenSim's ``DeGrooteFregly2016Muscle``
    uses the full-precision values of https://simtk.org/projects/optcntrlmuscle
    with b11 adjusted so that f_l(1) = 1: :meth:`opensim`.
    """

    b11: float = 0.815
    b21: float = 1.055
    b31: float = 0.162
    b41: float = 0.063
    b12: float = 0.433
    b22: float = 0.717
    b32: float = -0.030
    b42: float = 0.200
    b13: float = 0.100
    b23: float = 1.000
    b33: float = 0.354
    b43: float = 0.000

    def __post_init__(self) -> None:
        for name in ("b11", "b12", "b13"):
            _positive(self, name, getattr(self, name))
        for name in ("b21", "b31", "b41", "b22", "b32", "b42", "b23", "b33", "b43"):
            _finite(self, name, getattr(self, name))

    @classmethod
    def opensim(cls) -> DeGrooteActiveForceLength:
        """The coefficients of OpenSim 4's ``DeGrooteFregly2016Muscle``."""
        return cls(b11=0.8150671134243542, b21=1.055033428970575, b31=0.162384573599574,
                   b41=0.063303448465465, b12=0.433004984392647, b22=0.716775413397760,
                   b32=-0.029947116970696, b42=0.200356847296188, b13=0.1, b23=1.0,
                   b33=0.353553390593274, b43=0.0)

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return K.DEGROOTE_ACTIVE, np.array([
            self.b11, self.b21, self.b31, self.b41, self.b12, self.b22, self.b32, self.b42,
            self.b13, self.b23, self.b33, self.b43])


@dataclass(frozen=True, slots=True, kw_only=True)
class DeGrootePassiveForceLength(AbstractCurve):
    """De Groote 2016 passive curve ``(exp(k (l~ - 1)/e0) - c) / (exp(k) - c)``.

    ``shape`` = k_pe = 4, ``strain_at_one`` = e0 = 0.6 (De Groote 2016). With
    ``zero_length`` = 1 (default, the paper) ``c = 1`` and the curve passes through
    (1, 0), going slightly negative below; OpenSim uses ``zero_length`` = 0.2 so
    that ``c = exp(k (0.2 - 1)/e0)`` and the force is 0 at l~ = 0.2.
    """

    shape: float = 4.0
    strain_at_one: float = 0.6
    zero_length: float = 1.0

    def __post_init__(self) -> None:
        _positive(self, "shape", self.shape)
        _positive(self, "strain_at_one", self.strain_at_one)
        if not (math.isfinite(self.zero_length) and 0.0 <= self.zero_length <= 1.0):
            raise SpecError(
                f"DeGrootePassiveForceLength: zero_length must be in [0, 1]; got {self.zero_length}"
            )

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        off = math.exp(self.shape * (self.zero_length - 1.0) / self.strain_at_one)
        return K.EXP_PASSIVE, np.array([self.shape, self.strain_at_one, off, -np.inf])


@dataclass(frozen=True, slots=True, kw_only=True)
class DeGrooteForceVelocity(AbstractCurve):
    """De Groote 2016 ``f_v = d1 log(d2 v~ + d3 + sqrt((d2 v~ + d3)^2 + 1)) + d4``.

    Published d1 = -0.318, d2 = -8.149, d3 = -0.374, d4 = 0.886 (defaults);
    :meth:`opensim` gives OpenSim's d1, d4, re-solved so that the curve passes
    through (-1, 0) and (0, 1). Evaluated as ``d1 asinh(d2 v~ + d3) + d4``
    (the same function, without cancellation).
    """

    d1: float = -0.318
    d2: float = -8.149
    d3: float = -0.374
    d4: float = 0.886

    def __post_init__(self) -> None:
        if not (math.isfinite(self.d1) and math.isfinite(self.d2) and self.d1 * self.d2 > 0):
            raise SpecError(
                f"DeGrooteForceVelocity: d1 * d2 must be > 0 (increasing curve); "
                f"got d1={self.d1}, d2={self.d2}"
            )
        _finite(self, "d3", self.d3)
        _finite(self, "d4", self.d4)

    @classmethod
    def opensim(cls) -> DeGrooteForceVelocity:
        """The constants of OpenSim 4's ``DeGrooteFregly2016Muscle``."""
        return cls(d1=-0.3211346127989808, d2=-8.149, d3=-0.374, d4=0.8825327733249912)

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return K.DEGROOTE_FV, np.array([self.d1, self.d2, self.d3, self.d4])


@dataclass(frozen=True, slots=True, kw_only=True)
class DeGrooteTendonForceStrain(AbstractCurve):
    """De Groote 2016 tendon ``f_T = c1 exp(kT (l~_T - c2)) - c3``, ``l~_T = 1 + ε``.

    Published c1 = 0.2, c2 = 0.995, c3 = 0.25, kT = ``stiffness`` = 35 (defaults);
    with these f_T(0) = -0.012. OpenSim uses c2 = 1, c3 = 0.2 (f_T(0) = 0) and
    kT = ln((1 + c3)/c1) / ε_1 from the strain at unit force ε_1 (default 0.049):
    :meth:`opensim`.

    Departures from the published model
    -----------------------------------
    The exponent is clipped at 700 to keep the force finite for absurd strains.
    """

    c1: float = 0.2
    c2: float = 0.995
    c3: float = 0.25
    stiffness: float = 35.0

    def __post_init__(self) -> None:
        _positive(self, "c1", self.c1)
        _positive(self, "stiffness", self.stiffness)
        _finite(self, "c2", self.c2)
        _finite(self, "c3", self.c3)

    @classmethod
    def opensim(cls, strain_at_one: float = 0.049) -> DeGrooteTendonForceStrain:
        """OpenSim 4's curve for ``tendon_strain_at_one_norm_force`` = ``strain_at_one``."""
        if not (math.isfinite(strain_at_one) and strain_at_one > 0):
            raise SpecError(
                f"DeGrooteTendonForceStrain: strain_at_one must be > 0; got {strain_at_one}"
            )
        return cls(c1=0.2, c2=1.0, c3=0.2, stiffness=math.log(1.2 / 0.2) / strain_at_one)

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return K.DEGROOTE_TENDON, np.array([self.c1, self.c2, self.c3, self.stiffness])


# ----------------------------------------------------------------------------------------
# Sets
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class CurveSet:
    """The four curves of one muscle-tendon unit.

    Attributes
    ----------
    active_force_length : f_A(l~_a), argument l_m / l_opt(a).
    passive_force_length : f_P(l~), argument l_m / l_opt.
    force_velocity : f_V(v~), argument v_m / (v_max l_opt).
    tendon_force_strain : f_T(ε), argument (l_t - l_ts) / l_ts.
    family : tag of the published family ("" for a custom set).
    """

    active_force_length: AbstractCurve
    passive_force_length: AbstractCurve
    force_velocity: AbstractCurve
    tendon_force_strain: AbstractCurve
    family: str = ""

    def __post_init__(self) -> None:
        for name in ("active_force_length", "passive_force_length", "force_velocity",
                     "tendon_force_strain"):
            if not isinstance(getattr(self, name), AbstractCurve):
                raise SpecError(
                    f"CurveSet: {name} must be an AbstractCurve; got {getattr(self, name)!r}"
                )

    @property
    def kernels(self) -> tuple[tuple[int, FloatArray], ...]:
        """The four ``(kind, parameters)`` pairs, in the order active, passive, FV, tendon."""
        return (self.active_force_length.kernel, self.passive_force_length.kernel,
                self.force_velocity.kernel, self.tendon_force_strain.kernel)


def yao2012_curves(*, width: float = 0.4) -> CurveSet:
    """Yao 2012 (spec 1.3): Gaussian FL of width ``width``, arctan FV.

    Departures from the published model
    -----------------------------------
    Yao's muscles have no passive fibre force and no tendon (the passive joint
    behaviour is lumped in the joint moment), so the passive curve is
    :class:`ConstantCurve` 0. A tendon curve is still needed by the common
    interface: the Thelen 2003 curve is used, and Yao's model is reproduced with
    :func:`carpus.muscles.rigid_tendon`, which ignores it.
    """
    return CurveSet(active_force_length=GaussianForceLength(width=width),
                    passive_force_length=ConstantCurve(level=0.0),
                    force_velocity=ArctanForceVelocity(),
                    tendon_force_strain=ThelenTendonForceStrain(),
                    family="yao2012")


_CEINMS_NAMES = {
    "activeForceLength": "active_force_length",
    "passiveForceLength": "passive_force_length",
    "forceVelocity": "force_velocity",
    "tendonForceStrain": "tendon_force_strain",
}


def _read_ceinms_points() -> dict[str, dict[str, list[tuple[int, float, float]]]]:
    text = resources.files("carpus.muscles").joinpath("data/ceinms_default_curves.csv").read_text()
    out: dict[str, dict[str, list[tuple[int, float, float]]]] = {}
    for row in csv.DictReader(text.splitlines()):
        source, curve = row["source:curve"].split(":")
        out.setdefault(source, {}).setdefault(curve, []).append(
            (int(row["point_index"]), float(row["x"]), float(row["y"])))
    return out


def ceinms_curves(source: str = "ceinms_manual") -> CurveSet:
    """CEINMS spline curves from ``data/ceinms_default_curves.csv`` (spec 2.3).

    Parameters
    ----------
    source : "ceinms_manual" (default: the CEINMS manual ``mtuDefault`` example,
        the CEINMS-2015 default) or "ceinms2" (``lib/modeling/Lloyd2003Muscle.cpp``).
        A source without some curve takes it from "ceinms_manual".
    """
    points = _read_ceinms_points()
    if source not in points:
        raise unknown("CEINMS curve source", source, points)
    curves = {}
    for csv_name, field_name in _CEINMS_NAMES.items():
        rows = points[source].get(csv_name) or points["ceinms_manual"][csv_name]
        rows = sorted(rows)
        curves[field_name] = NaturalSplineCurve(
            x=tuple(r[1] for r in rows), y=tuple(r[2] for r in rows), name=f"{source}:{csv_name}",
            zero_at_or_below=0.0 if csv_name == "tendonForceStrain" else None)
    return CurveSet(**curves, family="ceinms")


def thelen2003_curves(*, tendon_strain_at_one: float = 0.04) -> CurveSet:
    """Thelen 2003 curves (J Biomech Eng 125:70-77) with the paper's constants."""
    return CurveSet(active_force_length=ThelenActiveForceLength(),
                    passive_force_length=ThelenPassiveForceLength(),
                    force_velocity=ThelenForceVelocity(),
                    tendon_force_strain=ThelenTendonForceStrain(strain_at_one=tendon_strain_at_one),
                    family="thelen2003")


def degroote2016_curves(variant: str = "paper") -> CurveSet:
    """De Groote et al. 2016 curves.

    Parameters
    ----------
    variant : "paper" (published coefficients, kT = 35) or "opensim" (OpenSim 4's
        ``DeGrooteFregly2016Muscle``: refined b, d coefficients, c2 = 1, c3 = 0.2,
        passive force zero at l~ = 0.2, and kT = 35 here; OpenSim's own default
        strain at unit force 0.049 corresponds to kT = 36.6).
    """
    if variant == "paper":
        return CurveSet(active_force_length=DeGrooteActiveForceLength(),
                        passive_force_length=DeGrootePassiveForceLength(),
                        force_velocity=DeGrooteForceVelocity(),
                        tendon_force_strain=DeGrooteTendonForceStrain(),
                        family="degroote2016")
    if variant == "opensim":
        return CurveSet(active_force_length=DeGrooteActiveForceLength.opensim(),
                        passive_force_length=DeGrootePassiveForceLength(zero_length=0.2),
                        force_velocity=DeGrooteForceVelocity.opensim(),
                        tendon_force_strain=DeGrooteTendonForceStrain.opensim(
                            strain_at_one=math.log(6.0) / 35.0),
                        family="degroote2016")
    raise unknown("De Groote 2016 variant", variant, ("paper", "opensim"))


CURVE_FAMILIES: Mapping[str, Callable[[], CurveSet]] = MappingProxyType({
    "yao2012": yao2012_curves,
    "ceinms": ceinms_curves,
    "thelen2003": thelen2003_curves,
    "degroote2016": degroote2016_curves,
})
"""Family tag → factory of its default :class:`CurveSet` (read-only)."""


def curve_set(family: str) -> CurveSet:
    """The default :class:`CurveSet` of a family tag.

    ``family`` is one of "yao2012", "ceinms", "thelen2003", "degroote2016"; an
    unknown tag raises :class:`carpus.UnknownNameError` listing them.
    """
    try:
        factory = CURVE_FAMILIES[family]
    except KeyError:
        raise unknown("curve family", family, CURVE_FAMILIES) from None
    return factory()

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
  :class:`DeGrooteForceVelocity`, :class:`DeGrooteTendonForceStrain`;
* Millard et al. 2013 (J Biomech Eng 135:021005; OpenSim's
  ``Millard2012EquilibriumMuscle``): segmented quintic Bezier curves
  :class:`MillardActiveForceLength`, :class:`MillardPassiveForceLength`,
  :class:`MillardForceVelocity` (and :class:`MillardForceVelocityInverse`),
  :class:`MillardTendonForceStrain`, built as OpenSim 4's
  ``SmoothSegmentedFunctionFactory`` builds them.

A :class:`CurveSet` groups the four curves of one muscle; :func:`curve_set` returns
the set for a family tag.

Each curve also exposes ``kernel``, the ``(kind, parameters)`` pair that the
compiled muscle-tendon solver evaluates; ``value`` and ``derivative`` call the same
compiled code, so there is one implementation of each formula.
"""

from __future__ import annotations

import abc
import csv
import itertools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from types import MappingProxyType
from typing import Any

import numpy as np

from carpus._types import FloatArray
from carpus.errors import SpecError, unknown
from carpus.geometry.functions import SimmSpline
from carpus.muscles import _kernels as K

__all__ = [
    "CURVE_FAMILIES",
    "AbstractCurve",
    "ArctanForceVelocity",
    "ConstantCurve",
    "CurveSet",
    "DeGrooteActiveForceLength",
    "DeGrooteForceVelocity",
    "DeGrootePassiveForceLength",
    "DeGrooteTendonForceStrain",
    "GaussianForceLength",
    "MillardActiveForceLength",
    "SimmSplineCurve",
    "MillardForceVelocity",
    "MillardForceVelocityInverse",
    "MillardPassiveForceLength",
    "MillardTendonForceStrain",
    "NaturalSplineCurve",
    "ThelenActiveForceLength",
    "ThelenForceVelocity",
    "ThelenPassiveForceLength",
    "ThelenTendonForceStrain",
    "KERNEL_KINDS",
    "ceinms_curves",
    "check_kernel",
    "curve_set",
    "degroote2016_curves",
    "millard2012_curves",
    "register_curve_family",
    "thelen2003_curves",
    "unregister_curve_family",
    "yao2012_curves",
]


def _positive(obj: object, name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise SpecError(f"{type(obj).__name__}: {name} must be > 0; got {value}")


def _require(obj: object, *, positive: tuple[str, ...] = (), finite: tuple[str, ...] = ()) -> None:
    """Check the named fields of ``obj``: ``positive`` ones finite and > 0, ``finite`` ones finite."""
    for name in positive:
        _positive(obj, name, getattr(obj, name))
    for name in finite:
        _finite(obj, name, getattr(obj, name))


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
        _require(self, positive=("width",), finite=("centre",))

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
        _require(self, positive=("gain", "slope"), finite=("offset", "shift"))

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
        from scipy.interpolate import CubicSpline  # on first use: keeps scipy out of import carpus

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
# OpenSim SimmSpline curves (Schutte 1993, RigidTendonMuscle)
# ----------------------------------------------------------------------------------------
def _polish(raw: Any, y: float, b: float, c: float, d: float, h: float) -> list[float]:
    """The real ones of ``raw`` (complex roots) in (0, h), polished by Newton's method on
    the unscaled cubic ``y + b t + c t^2 + d t^3``."""
    out: list[float] = []
    for r in raw:
        if abs(r.imag) > 1e-7 * max(h, 1.0):
            continue
        t = float(r.real)
        for _ in range(4):
            f = y + t * (b + t * (c + t * d))
            df = b + t * (2.0 * c + 3.0 * t * d)
            if df == 0.0:
                break
            t -= f / df
        if 0.0 < t < h:
            out.append(t)
    return sorted(set(out))


def _cubic_roots(y: float, b: float, c: float, d: float, h: float) -> list[float]:
    """Real roots in (0, h) of ``y + b t + c t^2 + d t^3``, polished by Newton's method."""
    scale = max(abs(y), abs(b) * h, abs(c) * h * h, abs(d) * h ** 3)
    if scale == 0.0:
        return []
    coef = np.array([d, c, b, y]) / scale
    nz = np.flatnonzero(np.abs(coef) > 1e-300)
    if nz.size == 0 or nz[0] == 3:
        return []
    return _polish(np.roots(coef[nz[0]:]), y, b, c, d, h)


def _cubic_roots_many(pieces: Any) -> list[list[float]]:
    """:func:`_cubic_roots` of every row ``(y, b, c, d, h)`` of ``pieces`` (n, 5).

    Compiled (:func:`carpus.muscles._cubic_roots.cubic_roots_into`): monotone intervals
    between the zeros of the derivative, a bracketed Newton solve in each that changes
    sign. Equal to :func:`_cubic_roots` (companion-matrix eigenvalues, polished) to
    rounding, without the per-call cost of the eigenvalue route.
    """
    from carpus.muscles._cubic_roots import MAX_ROOTS, cubic_roots_into

    rows = np.ascontiguousarray(np.asarray(pieces, dtype=np.float64).reshape(-1, 5))
    roots = np.empty((rows.shape[0], MAX_ROOTS))
    count = np.empty(rows.shape[0], np.int64)
    cubic_roots_into(rows, roots, count)
    return [roots[k, :count[k]].tolist() for k in range(rows.shape[0])]


def _clip_pieces(pieces: list[tuple[float, float, float, float, float, float]],
                 level: float, keep_above: bool) -> list[tuple[float, ...]]:
    """Replace, in ``pieces`` (x0, x1, y, b, c, d), the parts on the wrong side of ``level``.

    ``keep_above``: the result is ``max(f, level)``; otherwise ``min(f, level)``. Each
    piece is cut at the roots of ``f - level`` and re-expanded about the cut (Taylor
    shift); the parts beyond ``level`` become the constant ``level``.
    """
    out: list[tuple[float, ...]] = []
    roots = _cubic_roots_many([(y - level, b, c, d, x1 - x0) for x0, x1, y, b, c, d in pieces])
    for (x0, x1, y, b, c, d), found in zip(pieces, roots, strict=True):
        h = x1 - x0
        cuts = [0.0, *found, h]
        for t0, t1 in itertools.pairwise(cuts):
            if t1 - t0 <= 0.0:
                continue
            tm = 0.5 * (t0 + t1)
            fm = y + tm * (b + tm * (c + tm * d))
            wrong = fm < level if keep_above else fm > level
            if wrong:
                out.append((x0 + t0, x0 + t1, level, 0.0, 0.0, 0.0))
                continue
            ys = y + t0 * (b + t0 * (c + t0 * d))
            if t0 > 0.0:
                ys = level  # a cut: the value is the level exactly
            bs = b + t0 * (2.0 * c + 3.0 * t0 * d)
            cs = c + 3.0 * d * t0
            out.append((x0 + t0, x0 + t1, ys, bs, cs, d))
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class SimmSplineCurve(AbstractCurve):
    """OpenSim's ``SimmSpline`` through ``(x, y)`` as a muscle curve (Schutte 1993).

    The Forsythe-Malcolm-Moler cubic spline of :class:`carpus.geometry.functions.SimmSpline`
    (OpenSim ``SimmSpline.cpp``: end conditions from the third divided differences of
    the first and last four points, two points give a line), continued linearly
    with the end slopes outside ``[x[0], x[-1]]``, as OpenSim evaluates it. The
    coefficients are packed into the compiled piecewise cubic (``SPLINE``) in power
    form about each knot, evaluated with the same Horner scheme as OpenSim, so the
    value agrees with OpenSim's to rounding (measured <= 4e-16 absolute on the
    ``wrist.osim`` curves, ``tests/io/test_osim_muscles.py``).

    Attributes
    ----------
    x, y : knots (strictly increasing x), at least 2.
    zero_below : f = 0 at or below this abscissa (None: never). Schutte's tendon
        force is zero for negative strain (``calcTendonForce``): 0.0 there.
    floor, ceiling : clip the curve to ``max(f, floor)`` / ``min(f, ceiling)``
        (None: no clip). Schutte's isometric equilibrium clips its active and
        passive forces at 0 (``computeIsometricForce``), ``RigidTendonMuscle`` its
        passive multiplier to [0, 10]. The clip is exact: each cubic piece is cut
        at the roots of ``f - floor`` (``f - ceiling``) and the outer parts replaced
        by the constant, so the packed curve holds more pieces than knots.
    name : the OpenSim property the curve came from (information only).
    """

    x: tuple[float, ...]
    y: tuple[float, ...]
    zero_below: float | None = None
    floor: float | None = None
    ceiling: float | None = None
    name: str = ""
    _packed: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            spline = SimmSpline(x=tuple(self.x), y=tuple(self.y))
        except SpecError as exc:
            raise SpecError(f"SimmSplineCurve {self.name!r}: {exc}") from None
        xs = np.asarray(spline.x, dtype=np.float64)
        ys = np.asarray(spline.y, dtype=np.float64)
        object.__setattr__(self, "x", tuple(float(v) for v in xs))
        object.__setattr__(self, "y", tuple(float(v) for v in ys))
        for fname in ("zero_below", "floor", "ceiling"):
            v = getattr(self, fname)
            if v is not None and not math.isfinite(v):
                raise SpecError(f"SimmSplineCurve {self.name!r}: {fname} must be finite; got {v}")
        if self.floor is not None and self.ceiling is not None and not self.floor < self.ceiling:
            raise SpecError(f"SimmSplineCurve {self.name!r}: need floor < ceiling; got "
                            f"{self.floor}, {self.ceiling}")
        b, c, d = spline._coef
        pieces = [(xs[i], xs[i + 1], ys[i], b[i], c[i], d[i]) for i in range(xs.size - 1)]
        if self.floor is not None or self.ceiling is not None:
            pieces = self._extended(pieces, xs, ys, b)
            if self.floor is not None:
                pieces = _clip_pieces(pieces, float(self.floor), keep_above=True)
            if self.ceiling is not None:
                pieces = _clip_pieces(pieces, float(self.ceiling), keep_above=False)
        knots = np.array([p[0] for p in pieces] + [pieces[-1][1]])
        coef = np.array([[p[5], p[4], p[3], p[2]] for p in pieces])  # highest power first
        below = -np.inf if self.zero_below is None else float(self.zero_below)
        packed = np.concatenate([[float(knots.size), below], knots, coef.reshape(-1)])
        packed.setflags(write=False)
        object.__setattr__(self, "_packed", packed)

    def _extended(self, pieces: list[tuple[float, ...]], xs: FloatArray, ys: FloatArray,
                  b: FloatArray) -> list[tuple[float, ...]]:
        """``pieces`` with the two linear extrapolations added as pieces wide enough to
        hold every crossing of the clip levels (so the packed curve's own linear
        continuation of its outer pieces is the clipped extrapolation)."""
        span = float(xs[-1] - xs[0])
        width = span
        for level in (self.floor, self.ceiling):
            if level is None:
                continue
            for x_end, y_end, slope in ((xs[0], ys[0], b[0]), (xs[-1], ys[-1], b[-1])):
                if slope != 0.0:
                    width = max(width, 2.0 * abs((level - y_end) / slope))
        left = (xs[0] - width, xs[0], ys[0] - width * b[0], b[0], 0.0, 0.0)
        right = (xs[-1], xs[-1] + width, ys[-1], b[-1], 0.0, 0.0)
        return [left, *pieces, right]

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
        _require(self, positive=("shape", "strain_at_one"))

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
        _require(self, positive=("strain_at_one", "toe_shape"))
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
    width_scale: float = 1.0

    def __post_init__(self) -> None:
        _require(self, positive=("b11", "b12", "b13"),
                 finite=("b21", "b31", "b41", "b22", "b32", "b42", "b23", "b33", "b43"))
        if not (math.isfinite(self.width_scale) and self.width_scale >= 1.0):
            raise SpecError(f"DeGrooteActiveForceLength: width_scale must be >= 1 (OpenSim's "
                            f"active_force_width_scale); got {self.width_scale}")

    @classmethod
    def opensim(cls, width_scale: float = 1.0) -> DeGrooteActiveForceLength:
        """The coefficients of OpenSim 4's ``DeGrooteFregly2016Muscle``.

        ``width_scale`` is OpenSim's ``active_force_width_scale``: the curve is
        evaluated at ``1 + (l~ - 1) / width_scale`` (``calcActiveForceLengthMultiplier``).
        """
        return cls(b11=0.8150671134243542, b21=1.055033428970575, b31=0.162384573599574,
                   b41=0.063303448465465, b12=0.433004984392647, b22=0.716775413397760,
                   b32=-0.029947116970696, b42=0.200356847296188, b13=0.1, b23=1.0,
                   b33=0.353553390593274, b43=0.0, width_scale=width_scale)

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        # the width scale s enters as 1 + (l - 1)/s; each term's ratio
        # (x' - b2)/(b3 + b4 x') equals (l - b2')/(b3' + b4 l) with
        # b2' = 1 + s (b2 - 1), b3' = s b3 + b4 (s - 1)
        sc = self.width_scale
        rows = ((self.b11, self.b21, self.b31, self.b41), (self.b12, self.b22, self.b32, self.b42),
                (self.b13, self.b23, self.b33, self.b43))
        p = []
        for b1, b2, b3, b4 in rows:
            if sc != 1.0:
                b2, b3 = 1.0 + sc * (b2 - 1.0), sc * b3 + b4 * (sc - 1.0)
            p.extend((b1, b2, b3, b4))
        return K.DEGROOTE_ACTIVE, np.array(p)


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
        _require(self, positive=("shape", "strain_at_one"))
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
        _require(self, finite=("d3", "d4"))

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
        _require(self, positive=("c1", "stiffness"), finite=("c2", "c3"))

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
# Millard 2012 (segmented quintic Bezier curves)
# ----------------------------------------------------------------------------------------
_ROOT_EPS = math.sqrt(np.finfo(np.float64).eps)
# Bernstein -> power basis: a = _BERNSTEIN_TO_POWER @ P for control points P0..P5
_BERNSTEIN_TO_POWER = np.array([
    [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-5.0, 5.0, 0.0, 0.0, 0.0, 0.0],
    [10.0, -20.0, 10.0, 0.0, 0.0, 0.0],
    [-10.0, 30.0, -30.0, 10.0, 0.0, 0.0],
    [5.0, -20.0, 30.0, -20.0, 5.0, 0.0],
    [-1.0, 5.0, -10.0, 10.0, -5.0, 1.0],
])


def _scale_curviness(curviness: float) -> float:
    """OpenSim's ``SmoothSegmentedFunctionFactory::scaleCurviness``: 0.1 + 0.8 c."""
    return 0.1 + 0.8 * curviness


def _corner(owner: object, x0: float, y0: float, dydx0: float, x1: float, y1: float,
            dydx1: float, c: float) -> FloatArray:
    """Control points (2, 6) of a quintic Bezier "corner" from (x0, y0) to (x1, y1).

    The corner follows ``calcQuinticBezierCornerControlPoints`` of OpenSim's
    ``SegmentedQuinticBezierToolkit`` (Millard et al. 2013, appendix): the two
    tangent lines meet at (xC, yC); the inner control points sit, doubled, at the
    fraction ``c`` (scaled curviness) of the way from each end towards it.
    """
    if abs(dydx0 - dydx1) > _ROOT_EPS:
        xc = (y1 - y0 - x1 * dydx1 + x0 * dydx0) / (dydx0 - dydx1)
    else:
        xc = 0.5 * (x1 + x0)
    yc = (xc - x1) * dydx1 + y1
    a = (xc - x0) ** 2 + (yc - y0) ** 2
    b = (xc - x1) ** 2 + (yc - y1) ** 2
    d = (x1 - x0) ** 2 + (y1 - y0) ** 2
    if not (d > a and d > b):
        raise SpecError(
            f"{type(owner).__name__}: the parameters give no C-shaped Bezier corner from "
            f"({x0:.6g}, {y0:.6g}) with slope {dydx0:.6g} to ({x1:.6g}, {y1:.6g}) with "
            f"slope {dydx1:.6g}")
    x0m, y0m = x0 + c * (xc - x0), y0 + c * (yc - y0)
    x1m, y1m = x1 + c * (xc - x1), y1 + c * (yc - y1)
    return np.array([[x0, x0m, x0m, x1m, x1m, x1], [y0, y0m, y0m, y1m, y1m, y1]])


def _pack_bezier(points: FloatArray, dydx_lo: float, dydx_hi: float,
                 *, swap: bool = False, shift: float = 0.0) -> FloatArray:
    """Kernel parameters of a segmented quintic Bezier curve (``K.BEZIER``).

    ``points`` (n_seg, 2, 6) control points; ``swap`` exchanges x and y (the
    inverse curve); ``shift`` is subtracted from x (normalised tendon length ->
    strain). Outside the first and last control point the curve is continued
    linearly with the slopes ``dydx_lo`` and ``dydx_hi``, as OpenSim's
    ``SmoothSegmentedFunction``.
    """
    pts = points[:, ::-1, :] if swap else points
    xs = pts[:, 0, :] - shift
    ys = pts[:, 1, :]
    n = pts.shape[0]
    head = [float(n), xs[0, 0], xs[-1, -1], ys[0, 0], ys[-1, -1], dydx_lo, dydx_hi]
    segs = np.concatenate([xs[:, :1], xs[:, -1:], xs @ _BERNSTEIN_TO_POWER.T,
                           ys @ _BERNSTEIN_TO_POWER.T], axis=1)
    assert segs.shape[1] == K.BEZIER_STRIDE
    packed = np.concatenate([head, segs.reshape(-1)])
    packed.setflags(write=False)
    return packed


def _in_unit(owner: object, name: str, value: float) -> None:
    if not (math.isfinite(value) and 0.0 <= value <= 1.0):
        raise SpecError(f"{type(owner).__name__}: {name} must be in [0, 1]; got {value}")


def _set_bezier(obj: object, points: FloatArray, packed: FloatArray) -> None:
    points.setflags(write=False)
    object.__setattr__(obj, "_points", points)
    object.__setattr__(obj, "_packed", packed)


class _BezierMixin:
    """Shared accessors of the Millard curves (``_points``, ``_packed`` fields)."""

    __slots__ = ()

    @property
    def control_points(self) -> FloatArray:
        """(n_seg, 2, 6) control points (x row, y row) in OpenSim's own abscissa.

        Normalised fibre length, normalised velocity, or normalised tendon length
        ``1 + ε`` for the tendon curve; read-only.
        """
        return self._points  # type: ignore[attr-defined]

    @property
    def kernel(self) -> tuple[int, FloatArray]:
        return K.BEZIER, self._packed  # type: ignore[attr-defined]


@dataclass(frozen=True, slots=True, kw_only=True)
class MillardActiveForceLength(_BezierMixin, AbstractCurve):
    """Millard 2012 active force-length curve: five quintic Bezier corners.

    OpenSim 4's ``ActiveForceLengthCurve`` (built by
    ``SmoothSegmentedFunctionFactory::createFiberActiveForceLengthCurve`` with the
    optimum at ``l~ = 1`` and curviness 1); Millard, Uchida, Seth, Delp 2013,
    J Biomech Eng 135:021005. Argument ``l~ = l_m / l_opt``.

    The curve rises from ``minimum_value`` at ``min_norm_active_fiber_length``
    (the steep ascending limb ends at ``transition_norm_fiber_length``), follows
    the shallow ascending limb of slope ``shallow_ascending_slope``, has its
    maximum 1 with zero slope at 1, and descends to ``minimum_value`` at
    ``max_norm_active_fiber_length``; outside that range it is constant
    ``minimum_value``. C2 throughout. The defaults are OpenSim's (Gordon, Huxley,
    Julian 1966 sarcomere data; ``0.4441 = 0.47 - 0.0259``).

    Attributes
    ----------
    min_norm_active_fiber_length : l~ where the steep ascending limb starts (1).
    transition_norm_fiber_length : l~ of the steep-to-shallow transition (1).
    max_norm_active_fiber_length : l~ where the descending limb ends (1).
    shallow_ascending_slope : slope of the shallow ascending limb (1).
    minimum_value : value outside the active range (1), in [0, 1).
    curviness : corner bend in [0, 1]; OpenSim fixes it at 1.

    Departures from the published model
    -----------------------------------
    ``curviness`` is exposed (OpenSim hard-codes 1.0); with the default the curve
    is OpenSim's. The Bezier parameter is found by a safeguarded Newton iteration
    to machine precision, where OpenSim seeds Newton from a spline fit; both give
    the curve to rounding error.
    """

    min_norm_active_fiber_length: float = 0.4441
    transition_norm_fiber_length: float = 0.73
    max_norm_active_fiber_length: float = 1.8123
    shallow_ascending_slope: float = 0.8616
    minimum_value: float = 0.1
    curviness: float = 1.0
    _points: FloatArray = field(init=False, repr=False, compare=False)
    _packed: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        name = type(self).__name__
        x0 = self.min_norm_active_fiber_length
        x1 = self.transition_norm_fiber_length
        x2 = 1.0
        x3 = self.max_norm_active_fiber_length
        for fname in ("min_norm_active_fiber_length", "transition_norm_fiber_length",
                      "max_norm_active_fiber_length", "shallow_ascending_slope"):
            _finite(self, fname, getattr(self, fname))
        if not (x0 >= 0 and x1 > x0 + _ROOT_EPS and x2 > x1 + _ROOT_EPS
                and x3 > x2 + _ROOT_EPS):
            raise SpecError(
                f"{name}: need 0 <= min_norm_active_fiber_length < "
                f"transition_norm_fiber_length < 1 < max_norm_active_fiber_length; got "
                f"{x0}, {x1}, {x3}")
        ylow = self.minimum_value
        if not (math.isfinite(ylow) and 0.0 <= ylow < 1.0):
            raise SpecError(f"{name}: minimum_value must be in [0, 1); got {ylow}")
        dydx = self.shallow_ascending_slope
        upper = (1.0 - ylow) / (x2 - x1)
        if not (0.0 <= dydx < upper):
            raise SpecError(
                f"{name}: shallow_ascending_slope must be in [0, {upper:.6g}); got {dydx}")
        _in_unit(self, "curviness", self.curviness)
        c = _scale_curviness(self.curviness)
        # createFiberActiveForceLengthCurve (OpenSim 4)
        x_delta = 0.05 * x2
        xs = x2 - x_delta
        y0, dydx0 = 0.0, 0.0
        y1 = 1.0 - dydx * (xs - x1)
        dydx01 = 1.25 * (y1 - y0) / (x1 - x0)
        x01 = x0 + 0.5 * (x1 - x0)
        y01 = y0 + 0.5 * (y1 - y0)
        x1s = x1 + 0.5 * (xs - x1)
        y1s = y1 + 0.5 * (1.0 - y1)
        y2, dydx2 = 1.0, 0.0
        y3 = 0.0
        x23 = (x2 + x_delta) + 0.5 * (x3 - (x2 + x_delta))
        y23 = y2 + 0.5 * (y3 - y2)
        dydx23 = (y3 - y2) / ((x3 - x_delta) - (x2 + x_delta))
        pts = np.stack([
            _corner(self, x0, ylow, dydx0, x01, y01, dydx01, c),
            _corner(self, x01, y01, dydx01, x1s, y1s, dydx, c),
            _corner(self, x1s, y1s, dydx, x2, y2, dydx2, c),
            _corner(self, x2, y2, dydx2, x23, y23, dydx23, c),
            _corner(self, x23, y23, dydx23, x3, ylow, 0.0, c),
        ])
        _set_bezier(self, pts, _pack_bezier(pts, 0.0, 0.0))


@dataclass(frozen=True, slots=True, kw_only=True)
class MillardPassiveForceLength(_BezierMixin, AbstractCurve):
    """Millard 2012 passive (fibre) force-length curve: two quintic Bezier corners.

    OpenSim 4's ``FiberForceLengthCurve`` (``createFiberForceLengthCurve``),
    Millard et al. 2013. Argument ``l~ = l_m / l_opt``. Zero up to
    ``1 + strain_at_zero_force``, then a toe of slope ``stiffness_at_low_force``
    and a stiffening bend reaching 1 with slope ``stiffness_at_one_norm_force``
    at ``1 + strain_at_one_norm_force``; linear beyond.

    Attributes
    ----------
    strain_at_zero_force : fibre strain where the force starts (1), default 0.
    strain_at_one_norm_force : fibre strain at unit force (1), default 0.7.
    stiffness_at_low_force : slope at the end of the toe (1); None -> 0.2.
    stiffness_at_one_norm_force : slope at unit force (1); None ->
        ``2 / (strain_at_one_norm_force - strain_at_zero_force)``.
    curviness : in [0, 1]; None -> 0.75.

    The None defaults are those OpenSim computes when the optional properties are
    empty (:attr:`stiffness_at_low_force_in_use` etc. give the values used).

    Departures from the published model
    -----------------------------------
    OpenSim requires the three optional properties to be set all together or not
    at all; here each None takes its own default independently.
    """

    strain_at_zero_force: float = 0.0
    strain_at_one_norm_force: float = 0.7
    stiffness_at_low_force: float | None = None
    stiffness_at_one_norm_force: float | None = None
    curviness: float | None = None
    _points: FloatArray = field(init=False, repr=False, compare=False)
    _packed: FloatArray = field(init=False, repr=False, compare=False)

    @property
    def stiffness_at_low_force_in_use(self) -> float:
        """k_low (1): :attr:`stiffness_at_low_force` or OpenSim's default 0.2."""
        k = self.stiffness_at_low_force
        return 0.2 if k is None else float(k)

    @property
    def stiffness_at_one_norm_force_in_use(self) -> float:
        """k_iso (1): :attr:`stiffness_at_one_norm_force` or OpenSim's ``2 / (e1 - e0)``."""
        k = self.stiffness_at_one_norm_force
        if k is None:
            return 2.0 / (self.strain_at_one_norm_force - self.strain_at_zero_force)
        return float(k)

    @property
    def curviness_in_use(self) -> float:
        """Curviness: :attr:`curviness` or OpenSim's default 0.75."""
        return 0.75 if self.curviness is None else float(self.curviness)

    def __post_init__(self) -> None:
        name = type(self).__name__
        e0, e1 = self.strain_at_zero_force, self.strain_at_one_norm_force
        _finite(self, "strain_at_zero_force", e0)
        _finite(self, "strain_at_one_norm_force", e1)
        if not e1 > e0:
            raise SpecError(f"{name}: strain_at_one_norm_force must exceed "
                            f"strain_at_zero_force ({e0}); got {e1}")
        k_low = self.stiffness_at_low_force_in_use
        k_iso = self.stiffness_at_one_norm_force_in_use
        if not (math.isfinite(k_iso) and k_iso > 1.0 / (e1 - e0)):
            raise SpecError(f"{name}: stiffness_at_one_norm_force must be > "
                            f"1/(e1 - e0) = {1.0 / (e1 - e0):.6g}; got {k_iso}")
        if not (math.isfinite(k_low) and 0.0 < k_low < 1.0 / (e1 - e0)):
            raise SpecError(f"{name}: stiffness_at_low_force must be in "
                            f"(0, {1.0 / (e1 - e0):.6g}); got {k_low}")
        _in_unit(self, "curviness", self.curviness_in_use)
        c = _scale_curviness(self.curviness_in_use)
        x_zero, y_zero = 1.0 + e0, 0.0
        x_iso, y_iso = 1.0 + e1, 1.0
        delta = min(0.1 / k_iso, 0.1 * (x_iso - x_zero))
        x_low = x_zero + delta
        x_foot = x_zero + 0.5 * (x_low - x_zero)
        y_low = k_low * (x_low - x_foot)
        pts = np.stack([
            _corner(self, x_zero, y_zero, 0.0, x_low, y_low, k_low, c),
            _corner(self, x_low, y_low, k_low, x_iso, y_iso, k_iso, c),
        ])
        _set_bezier(self, pts, _pack_bezier(pts, 0.0, k_iso))


def _fv_points(owner: object, fmax_e: float, dydx_c: float, dydx_near_c: float,
               dydx_iso: float, dydx_e: float, dydx_near_e: float, conc_curviness: float,
               ecc_curviness: float) -> FloatArray:
    """Control points (4, 2, 6) of ``createFiberForceVelocityCurve`` (OpenSim 4)."""
    c_c = _scale_curviness(conc_curviness)
    c_e = _scale_curviness(ecc_curviness)
    x_c, y_c = -1.0, 0.0
    x_near_c = -0.9
    y_near_c = y_c + 0.5 * dydx_near_c * (x_near_c - x_c) + 0.5 * dydx_c * (x_near_c - x_c)
    x_iso, y_iso = 0.0, 1.0
    x_e, y_e = 1.0, fmax_e
    x_near_e = 0.9
    y_near_e = y_e + 0.5 * dydx_near_e * (x_near_e - x_e) + 0.5 * dydx_e * (x_near_e - x_e)
    return np.stack([
        _corner(owner, x_c, y_c, dydx_c, x_near_c, y_near_c, dydx_near_c, c_c),
        _corner(owner, x_near_c, y_near_c, dydx_near_c, x_iso, y_iso, dydx_iso, c_c),
        _corner(owner, x_iso, y_iso, dydx_iso, x_near_e, y_near_e, dydx_near_e, c_e),
        _corner(owner, x_near_e, y_near_e, dydx_near_e, x_e, y_e, dydx_e, c_e),
    ])


def _fv_validate(obj: object, *, strict_ends: bool) -> None:
    """OpenSim's argument checks of the (inverse) force-velocity factory."""
    name = type(obj).__name__
    fields = ("concentric_slope_at_vmax", "concentric_slope_near_vmax", "isometric_slope",
              "eccentric_slope_at_vmax", "eccentric_slope_near_vmax",
              "max_eccentric_velocity_force_multiplier")
    for f in fields:
        _finite(obj, f, getattr(obj, f))
    fmax_e = obj.max_eccentric_velocity_force_multiplier  # type: ignore[attr-defined]
    dc = obj.concentric_slope_at_vmax  # type: ignore[attr-defined]
    dnc = obj.concentric_slope_near_vmax  # type: ignore[attr-defined]
    de = obj.eccentric_slope_at_vmax  # type: ignore[attr-defined]
    dne = obj.eccentric_slope_near_vmax  # type: ignore[attr-defined]
    if not fmax_e > 1.0:
        raise SpecError(f"{name}: max_eccentric_velocity_force_multiplier must be > 1; "
                        f"got {fmax_e}")
    low = "(0, 1)" if strict_ends else "[0, 1)"
    if not ((dc > 0.0 if strict_ends else dc >= 0.0) and dc < 1.0):
        raise SpecError(f"{name}: concentric_slope_at_vmax must be in {low}; got {dc}")
    if not (dnc > dc and dnc <= 1.0):
        raise SpecError(f"{name}: concentric_slope_near_vmax must be in "
                        f"(concentric_slope_at_vmax, 1]; got {dnc}")
    if not obj.isometric_slope > 1.0:  # type: ignore[attr-defined]
        raise SpecError(f"{name}: isometric_slope must be > 1; "
                        f"got {obj.isometric_slope}")  # type: ignore[attr-defined]
    if not ((de > 0.0 if strict_ends else de >= 0.0) and de < fmax_e - 1.0):
        lo = "(0" if strict_ends else "[0"
        raise SpecError(f"{name}: eccentric_slope_at_vmax must be in {lo}, {fmax_e - 1.0:.6g});"
                        f" got {de}")
    if not (dne >= de and dne < fmax_e - 1.0):
        raise SpecError(f"{name}: eccentric_slope_near_vmax must be in "
                        f"[eccentric_slope_at_vmax, {fmax_e - 1.0:.6g}); got {dne}")
    _in_unit(obj, "concentric_curviness", obj.concentric_curviness)  # type: ignore[attr-defined]
    _in_unit(obj, "eccentric_curviness", obj.eccentric_curviness)  # type: ignore[attr-defined]


#: The parameters that :class:`MillardForceVelocity` and its inverse share, in the
#: order of :func:`_fv_points`.
_FV_FIELDS = ("max_eccentric_velocity_force_multiplier", "concentric_slope_at_vmax",
              "concentric_slope_near_vmax", "isometric_slope", "eccentric_slope_at_vmax",
              "eccentric_slope_near_vmax", "concentric_curviness", "eccentric_curviness")


def _fv_args(obj: object) -> tuple[float, ...]:
    return tuple(float(getattr(obj, f)) for f in _FV_FIELDS)


@dataclass(frozen=True, slots=True, kw_only=True)
class MillardForceVelocity(_BezierMixin, AbstractCurve):
    """Millard 2012 force-velocity curve: four quintic Bezier corners.

    OpenSim 4's ``ForceVelocityCurve`` (``createFiberForceVelocityCurve``),
    Millard et al. 2013. Argument ``v~ = v_m / (v_max l_opt)``. Passes through
    (-1, 0) with slope ``concentric_slope_at_vmax``, (-0.9, ·) with slope
    ``concentric_slope_near_vmax``, (0, 1) with slope ``isometric_slope``,
    (0.9, ·) with slope ``eccentric_slope_near_vmax`` and
    (1, ``max_eccentric_velocity_force_multiplier``) with slope
    ``eccentric_slope_at_vmax``; linear beyond ±1. Defaults are OpenSim 4.6's
    (slopes at ±v_max 0: the curve is flat, 0 and 1.4, beyond ±1).

    Attributes
    ----------
    concentric_slope_at_vmax : in [0, 1), default 0.
    concentric_slope_near_vmax : in (concentric_slope_at_vmax, 1], default 0.25.
    isometric_slope : > 1, default 5.
    eccentric_slope_at_vmax : in [0, F_e - 1), default 0.
    eccentric_slope_near_vmax : in [eccentric_slope_at_vmax, F_e - 1), default 0.15.
    max_eccentric_velocity_force_multiplier : F_e > 1, default 1.4.
    concentric_curviness, eccentric_curviness : in [0, 1], defaults 0.6, 0.9.

    :meth:`inverse` gives the matching :class:`MillardForceVelocityInverse`.

    Departures from the published model
    -----------------------------------
    None in the curve; the solver clips ``v~`` to [-1, 1] (spec 2.3).
    """

    concentric_slope_at_vmax: float = 0.0
    concentric_slope_near_vmax: float = 0.25
    isometric_slope: float = 5.0
    eccentric_slope_at_vmax: float = 0.0
    eccentric_slope_near_vmax: float = 0.15
    max_eccentric_velocity_force_multiplier: float = 1.4
    concentric_curviness: float = 0.6
    eccentric_curviness: float = 0.9
    _points: FloatArray = field(init=False, repr=False, compare=False)
    _packed: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _fv_validate(self, strict_ends=False)
        pts = _fv_points(self, *_fv_args(self))
        _set_bezier(self, pts, _pack_bezier(pts, self.concentric_slope_at_vmax,
                                            self.eccentric_slope_at_vmax))

    def inverse(self) -> MillardForceVelocityInverse:
        """The inverse curve with the same parameters (needs slopes at ±v_max > 0)."""
        return MillardForceVelocityInverse(**{f: getattr(self, f) for f in _FV_FIELDS})


@dataclass(frozen=True, slots=True, kw_only=True)
class MillardForceVelocityInverse(_BezierMixin, AbstractCurve):
    """Inverse of the Millard 2012 force-velocity curve: ``v~ = f_V^-1(f)``.

    OpenSim 4's ``ForceVelocityInverseCurve`` (``createFiberForceVelocityInverseCurve``):
    the control points of :class:`MillardForceVelocity` with x and y exchanged,
    continued linearly with slopes ``1 / concentric_slope_at_vmax`` below f = 0 and
    ``1 / eccentric_slope_at_vmax`` above f = F_e. The argument is the
    force-velocity multiplier (1), the value the normalised velocity (1). The
    slopes at ±v_max must be > 0; the defaults are OpenSim's (0.1 each, where
    the forward curve of OpenSim 4.6 uses 0). Not part of a :class:`CurveSet`;
    the solver inverts any force-velocity curve numerically.

    Attributes
    ----------
    The same as :class:`MillardForceVelocity`.
    """

    concentric_slope_at_vmax: float = 0.1
    concentric_slope_near_vmax: float = 0.25
    isometric_slope: float = 5.0
    eccentric_slope_at_vmax: float = 0.1
    eccentric_slope_near_vmax: float = 0.15
    max_eccentric_velocity_force_multiplier: float = 1.4
    concentric_curviness: float = 0.6
    eccentric_curviness: float = 0.9
    _points: FloatArray = field(init=False, repr=False, compare=False)
    _packed: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _fv_validate(self, strict_ends=True)
        if not self.concentric_slope_near_vmax < 1.0:
            raise SpecError(f"{type(self).__name__}: concentric_slope_near_vmax must be < 1; "
                            f"got {self.concentric_slope_near_vmax}")
        pts = _fv_points(self, *_fv_args(self))
        _set_bezier(self, pts, _pack_bezier(pts, 1.0 / self.concentric_slope_at_vmax,
                                            1.0 / self.eccentric_slope_at_vmax, swap=True))

    @property
    def control_points(self) -> FloatArray:
        """(4, 2, 6) control points, x row = force multiplier, y row = velocity."""
        return self._points[:, ::-1, :]


@dataclass(frozen=True, slots=True, kw_only=True)
class MillardTendonForceStrain(_BezierMixin, AbstractCurve):
    """Millard 2012 tendon force-strain curve: two quintic Bezier corners, then linear.

    OpenSim 4's ``TendonForceLengthCurve`` (``createTendonForceLengthCurve``),
    Millard et al. 2013, written in strain ``ε = l~_T - 1`` (OpenSim's argument is
    the normalised tendon length ``l~_T = l_t / l_ts``). Zero for ``ε ≤ 0``, a
    toe region up to the force ``norm_force_at_toe_end``, then the line of slope
    ``stiffness_at_one_norm_force`` through (``strain_at_one_norm_force``, 1).

    Attributes
    ----------
    strain_at_one_norm_force : ε at unit force (1), default 0.049 (Maganaris 2002).
    stiffness_at_one_norm_force : slope of the linear region (1); None ->
        ``1.375 / strain_at_one_norm_force``.
    norm_force_at_toe_end : force where the toe ends (1), in (0, 1); None -> 2/3.
    curviness : in [0, 1]; None -> 0.5.

    The None defaults are OpenSim's for empty optional properties.

    Departures from the published model
    -----------------------------------
    OpenSim requires the three optional properties all set or all empty; here
    each None takes its own default. The argument is strain, not ``1 + ε``.
    """

    strain_at_one_norm_force: float = 0.049
    stiffness_at_one_norm_force: float | None = None
    norm_force_at_toe_end: float | None = None
    curviness: float | None = None
    _points: FloatArray = field(init=False, repr=False, compare=False)
    _packed: FloatArray = field(init=False, repr=False, compare=False)

    @property
    def stiffness_at_one_norm_force_in_use(self) -> float:
        """k_iso (1): :attr:`stiffness_at_one_norm_force` or ``1.375 / ε_iso``."""
        k = self.stiffness_at_one_norm_force
        return 1.375 / self.strain_at_one_norm_force if k is None else float(k)

    @property
    def norm_force_at_toe_end_in_use(self) -> float:
        """F_toe (1): :attr:`norm_force_at_toe_end` or 2/3."""
        f = self.norm_force_at_toe_end
        return 2.0 / 3.0 if f is None else float(f)

    @property
    def curviness_in_use(self) -> float:
        """Curviness: :attr:`curviness` or 0.5."""
        return 0.5 if self.curviness is None else float(self.curviness)

    @property
    def toe_strain(self) -> float:
        """ε where the toe ends and the linear region starts (1)."""
        return (self.norm_force_at_toe_end_in_use - 1.0) / \
            self.stiffness_at_one_norm_force_in_use + self.strain_at_one_norm_force

    def __post_init__(self) -> None:
        name = type(self).__name__
        e_iso = self.strain_at_one_norm_force
        _positive(self, "strain_at_one_norm_force", e_iso)
        f_toe = self.norm_force_at_toe_end_in_use
        if not (math.isfinite(f_toe) and 0.0 < f_toe < 1.0):
            raise SpecError(f"{name}: norm_force_at_toe_end must be in (0, 1); got {f_toe}")
        k_iso = self.stiffness_at_one_norm_force_in_use
        if not (math.isfinite(k_iso) and k_iso > 1.0 / e_iso):
            raise SpecError(f"{name}: stiffness_at_one_norm_force must be > "
                            f"1/strain_at_one_norm_force = {1.0 / e_iso:.6g}; got {k_iso}")
        _in_unit(self, "curviness", self.curviness_in_use)
        c = _scale_curviness(self.curviness_in_use)
        x0, y0 = 1.0, 0.0
        x_iso, y_iso = 1.0 + e_iso, 1.0
        y_toe = f_toe
        x_toe = (y_toe - 1.0) / k_iso + x_iso
        x_foot = 1.0 + (x_toe - 1.0) / 10.0
        y_toe_mid = 0.5 * y_toe
        x_toe_mid = (y_toe_mid - y_iso) / k_iso + x_iso
        dydx_toe_mid = y_toe_mid / (x_toe_mid - x_foot)
        x_toe_ctrl = x_foot + 0.5 * (x_toe_mid - x_foot)
        y_toe_ctrl = dydx_toe_mid * (x_toe_ctrl - x_foot)
        pts = np.stack([
            _corner(self, x0, y0, 0.0, x_toe_ctrl, y_toe_ctrl, dydx_toe_mid, c),
            _corner(self, x_toe_ctrl, y_toe_ctrl, dydx_toe_mid, x_toe, y_toe, k_iso, c),
        ])
        _set_bezier(self, pts, _pack_bezier(pts, 0.0, k_iso, shift=1.0))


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


def thelen2003_curves(*, tendon_strain_at_one: float = 0.04, active_shape: float = 0.45,
                      passive_shape: float = 4.0, passive_strain_at_one: float = 0.6,
                      af: float = 0.25, flen: float = 1.4) -> CurveSet:
    """Thelen 2003 curves (J Biomech Eng 125:70-77); the defaults are the paper's constants.

    Parameters
    ----------
    tendon_strain_at_one : ε0T (1), OpenSim ``FmaxTendonStrain``.
    active_shape : γ (1), OpenSim ``KshapeActive``.
    passive_shape : k_PE (1), OpenSim ``KshapePassive`` (OpenSim 4.6's default is 5,
        the paper's 4).
    passive_strain_at_one : ε0M (1), OpenSim ``FmaxMuscleStrain``.
    af, flen : A_f and F_len of the force-velocity curve, OpenSim ``Af``, ``Flen``.

    :func:`carpus.io.osim_muscles.opensim_muscle` builds the set of a
    ``Thelen2003Muscle`` element, with OpenSim 4.6's defaults (``KshapePassive`` 5,
    ``FmaxTendonStrain`` 0.04, ``Flen`` 1.4) for the properties a file omits.
    """
    return CurveSet(active_force_length=ThelenActiveForceLength(shape=active_shape),
                    passive_force_length=ThelenPassiveForceLength(
                        shape=passive_shape, strain_at_one=passive_strain_at_one),
                    force_velocity=ThelenForceVelocity(af=af, flen=flen),
                    tendon_force_strain=ThelenTendonForceStrain(strain_at_one=tendon_strain_at_one),
                    family="thelen2003")


def degroote2016_curves(variant: str = "paper", *, active_force_width_scale: float = 1.0,
                        passive_fiber_strain_at_one_norm_force: float = 0.6,
                        tendon_strain_at_one_norm_force: float | None = None,
                        ignore_passive_fiber_force: bool = False) -> CurveSet:
    """De Groote et al. 2016 curves.

    Parameters
    ----------
    variant : "paper" (published coefficients, kT = 35) or "opensim" (OpenSim 4's
        ``DeGrooteFregly2016Muscle``: refined b, d coefficients, c2 = 1, c3 = 0.2,
        passive force zero at l~ = 0.2, and kT = 35 here; OpenSim's own default
        strain at unit force 0.049 corresponds to kT = 36.6).
    active_force_width_scale : OpenSim's ``active_force_width_scale`` (>= 1): the
        active curve is evaluated at ``1 + (l~ - 1)/scale``.
    passive_fiber_strain_at_one_norm_force : e0 of the passive curve (1).
    tendon_strain_at_one_norm_force : strain at unit tendon force (1); None keeps
        the variant's kT (35). With the "paper" variant it sets kT = ln((1 + c3)/c1)/ε.
    ignore_passive_fiber_force : a zero passive curve (OpenSim's property of that name).
    """
    if variant == "paper":
        fal = DeGrooteActiveForceLength(width_scale=active_force_width_scale)
        fpe = DeGrootePassiveForceLength(strain_at_one=passive_fiber_strain_at_one_norm_force)
        fv = DeGrooteForceVelocity()
        ft = DeGrooteTendonForceStrain()
        if tendon_strain_at_one_norm_force is not None:
            _positive(ft, "tendon_strain_at_one_norm_force", tendon_strain_at_one_norm_force)
            ft = DeGrooteTendonForceStrain(stiffness=math.log((1.0 + ft.c3) / ft.c1)
                                           / tendon_strain_at_one_norm_force)
    elif variant == "opensim":
        fal = DeGrooteActiveForceLength.opensim(width_scale=active_force_width_scale)
        fpe = DeGrootePassiveForceLength(strain_at_one=passive_fiber_strain_at_one_norm_force,
                                         zero_length=0.2)
        fv = DeGrooteForceVelocity.opensim()
        ft = DeGrooteTendonForceStrain.opensim(
            strain_at_one=math.log(6.0) / 35.0 if tendon_strain_at_one_norm_force is None
            else tendon_strain_at_one_norm_force)
    else:
        raise unknown("De Groote 2016 variant", variant, ("paper", "opensim"))
    if ignore_passive_fiber_force:
        fpe = ConstantCurve(level=0.0)
    return CurveSet(active_force_length=fal, passive_force_length=fpe, force_velocity=fv,
                    tendon_force_strain=ft, family="degroote2016")


def millard2012_curves(variant: str = "classic", *,
                       tendon_strain_at_one: float = 0.049,
                       active_force_length: MillardActiveForceLength | None = None,
                       force_velocity: MillardForceVelocity | None = None,
                       fiber_force_length: MillardPassiveForceLength | None = None,
                       tendon_force_length: MillardTendonForceStrain | None = None) -> CurveSet:
    """Millard 2012 curves as OpenSim 4's ``Millard2012EquilibriumMuscle`` uses them.

    OpenSim adjusts two curves to the muscle's formulation when the model is
    finalised (``Millard2012EquilibriumMuscle::extendFinalizeFromProperties``):

    * "classic" (``fiber_damping`` < 0.001 with an elastic tendon, carpus's
      default ``damping`` = 0): the active force-length minimum is raised to at
      least 0.1 and the force-velocity slopes at ±v_max to at least half the slopes
      near v_max (0.125 concentric, 0.075 eccentric with the defaults), so the
      classic Hill state equation stays invertible;
    * "damped" (OpenSim's default ``fiber_damping`` = 0.1, or a rigid tendon; use
      with ``MuscleTendonParameters(damping=...)``): active force-length minimum
      lowered to 0 and force-velocity slopes at ±v_max to 0.

    Parameters
    ----------
    variant : "classic" or "damped".
    tendon_strain_at_one : tendon strain at unit force (1), OpenSim's
        ``strain_at_one_norm_force``, default 0.049; used when
        ``tendon_force_length`` is None.
    active_force_length, force_velocity, fiber_force_length, tendon_force_length :
        the four curves as a file defines them (OpenSim's ``ActiveForceLengthCurve``,
        ``ForceVelocityCurve``, ``FiberForceLengthCurve``, ``TendonForceLengthCurve``
        properties); None gives OpenSim's defaults. The variant's adjustment is
        applied to the given active and force-velocity curves.

    Departures from the published model
    -----------------------------------
    OpenSim clamps the fibre length at its minimum
    ``max(min_norm_active_fiber_length l_opt, h / sin(φ_max))``; carpus's
    equilibrium does not clamp (its bracket starts at ``lower_bound l_opt``).
    Fibre damping is a muscle parameter in carpus (``damping``), not part of the
    curves; at zero fibre velocity it has no effect.
    """
    fal = active_force_length or MillardActiveForceLength()
    fv = force_velocity or MillardForceVelocity()
    if variant == "classic":
        fal = replace(fal, minimum_value=max(fal.minimum_value, 0.1))
        fv = replace(fv,
                     concentric_slope_at_vmax=max(fv.concentric_slope_at_vmax,
                                                  0.5 * fv.concentric_slope_near_vmax),
                     eccentric_slope_at_vmax=max(fv.eccentric_slope_at_vmax,
                                                 0.5 * fv.eccentric_slope_near_vmax))
    elif variant == "damped":
        fal = replace(fal, minimum_value=min(fal.minimum_value, 0.0))
        fv = replace(fv, concentric_slope_at_vmax=min(fv.concentric_slope_at_vmax, 0.0),
                     eccentric_slope_at_vmax=min(fv.eccentric_slope_at_vmax, 0.0))
    else:
        raise unknown("Millard 2012 variant", variant, ("classic", "damped"))
    return CurveSet(active_force_length=fal,
                    passive_force_length=fiber_force_length or MillardPassiveForceLength(),
                    force_velocity=fv,
                    tendon_force_strain=tendon_force_length or MillardTendonForceStrain(
                        strain_at_one_norm_force=tendon_strain_at_one),
                    family="millard2012")


_BUILT_IN_FAMILIES: dict[str, Callable[[], CurveSet]] = {
    "yao2012": yao2012_curves,
    "ceinms": ceinms_curves,
    "thelen2003": thelen2003_curves,
    "degroote2016": degroote2016_curves,
    "millard2012": millard2012_curves,
}
_FAMILIES: dict[str, Callable[[], CurveSet]] = dict(_BUILT_IN_FAMILIES)

CURVE_FAMILIES: Mapping[str, Callable[[], CurveSet]] = MappingProxyType(_FAMILIES)
"""Family tag → factory of its default :class:`CurveSet` (a read-only view: the built-in
families and those added by :func:`register_curve_family`)."""

#: The kernel's curve kinds (:mod:`carpus.muscles._kernels`), by name.
KERNEL_KINDS: Mapping[str, int] = MappingProxyType({
    "gaussian": K.GAUSSIAN, "arctan": K.ARCTAN, "exp_passive": K.EXP_PASSIVE,
    "thelen_tendon": K.THELEN_TENDON, "thelen_fv": K.THELEN_FV,
    "degroote_active": K.DEGROOTE_ACTIVE, "degroote_tendon": K.DEGROOTE_TENDON,
    "degroote_fv": K.DEGROOTE_FV, "spline": K.SPLINE, "constant": K.CONSTANT, "bezier": K.BEZIER,
})


def check_kernel(curve: AbstractCurve, what: str = "curve") -> None:
    """Refuse a curve whose ``kernel`` the compiled solver cannot evaluate: an unknown kind
    (the message lists :data:`KERNEL_KINDS`) or parameters that are not a 1-D float64
    array of finite numbers."""
    try:
        kind, params = curve.kernel
    except (TypeError, ValueError):
        raise SpecError(f"{what} {type(curve).__name__}: kernel must be a (kind, parameters) "
                        "pair") from None
    if isinstance(kind, bool) or not isinstance(kind, int | np.integer) \
            or int(kind) not in KERNEL_KINDS.values():
        known = ", ".join(f"{n}={k}" for n, k in KERNEL_KINDS.items())
        raise SpecError(f"{what} {type(curve).__name__}: unknown kernel kind {kind!r}; the "
                        f"compiled kernels evaluate {known}")
    p = np.asarray(params)
    if p.dtype != np.float64 or p.ndim != 1 or not np.all(np.isfinite(p)):
        raise SpecError(f"{what} {type(curve).__name__}: kernel parameters must be a 1-D float64 "
                        f"array of finite numbers; got {p.dtype} of shape {p.shape}")


def register_curve_family(tag: str, factory: Callable[[], CurveSet]) -> None:
    """Add a curve family: ``curve_set(tag)`` then returns ``factory()``, and a muscle whose
    ``curve_family`` is ``tag`` gets that set everywhere (equilibrium, forward dynamics,
    static optimisation with physiology, the EMG-driven model, ``carpus curves``).

    A family is one or more :class:`AbstractCurve` classes whose ``kernel`` packs the
    curve into one of the compiled kernel's kinds (:data:`KERNEL_KINDS`; a natural cubic
    spline or segmented quintic Bezier represents any smooth curve), and this call: no
    other file changes, and the compiled solver keeps its speed (it runs the same
    kernel). A formula no kind can represent needs a new kind in
    :mod:`carpus.muscles._kernels` (see CONTRIBUTING.md).

    Raises
    ------
    SpecError
        ``tag`` empty or already registered (the message lists the families), ``factory``
        not callable, or what it returns not a :class:`CurveSet` whose four curves pass
        :func:`check_kernel`.
    """
    if not isinstance(tag, str) or not tag.strip():
        raise SpecError(f"register_curve_family: tag must be a non-empty str; got {tag!r}")
    if tag in _FAMILIES:
        raise SpecError(f"register_curve_family: curve family {tag!r} is already registered "
                        f"(families: {', '.join(sorted(_FAMILIES))})")
    if not callable(factory):
        raise SpecError(f"register_curve_family: factory of {tag!r} must be callable; got {factory!r}")
    made = factory()
    if not isinstance(made, CurveSet):
        raise SpecError(f"register_curve_family: factory of {tag!r} must return a CurveSet; got "
                        f"{type(made).__name__}")
    for name in ("active_force_length", "passive_force_length", "force_velocity",
                 "tendon_force_strain"):
        check_kernel(getattr(made, name), f"curve family {tag!r} {name}")
    _FAMILIES[tag] = factory


def unregister_curve_family(tag: str) -> None:
    """Remove a family added by :func:`register_curve_family` (built-in ones stay)."""
    if tag in _BUILT_IN_FAMILIES:
        raise SpecError(f"unregister_curve_family: {tag!r} is a built-in family")
    if tag not in _FAMILIES:
        raise unknown("registered curve family", tag, sorted(set(_FAMILIES) - set(_BUILT_IN_FAMILIES)))
    del _FAMILIES[tag]


def curve_set(family: str) -> CurveSet:
    """The default :class:`CurveSet` of a family tag.

    ``family`` is one of "yao2012", "ceinms", "thelen2003", "degroote2016",
    "millard2012" or a tag added by :func:`register_curve_family`; an
    unknown tag raises :class:`carpus.UnknownNameError` listing them.
    """
    try:
        factory = CURVE_FAMILIES[family]
    except KeyError:
        raise unknown("curve family", family, CURVE_FAMILIES) from None
    return factory()

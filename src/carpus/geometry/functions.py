"""Scalar functions of one coordinate, with exact derivatives (vectorised).

They drive joint axes (OpenSim ``TransformAxis`` functions), coordinate couplers
and moving path points. Functions of several coordinates (:class:`AbstractMultiFunction`)
drive a joint axis that follows several coordinates (OpenSim's multi-coordinate
``TransformAxis``, and the translations of ``EllipsoidJoint``). Each is a small frozen dataclass behind
:class:`AbstractFunction`; ``value`` and ``derivative`` broadcast over any shape.

``SimmSpline`` is the Forsythe-Malcolm-Moler cubic spline (end conditions from
the third divided differences of the first and last four points), extrapolated
linearly with the end slopes, as OpenSim's ``SimmSpline`` and SIMM evaluate it.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from carpus._types import FloatArray
from carpus.errors import SpecError

__all__ = [
    "AbstractFunction",
    "Constant",
    "Linear",
    "Polynomial",
    "PiecewiseLinear",
    "SimmSpline",
    "NaturalCubicSpline",
    "Multiplier",
    "AbstractMultiFunction",
    "MultivariatePolynomial",
    "EllipsoidTranslation",
    "polynomial_exponents",
]


class AbstractFunction(abc.ABC):
    """f(x) with derivative f'(x), both broadcasting over ``x``."""

    @abc.abstractmethod
    def value(self, x: FloatArray) -> FloatArray:
        """f(x), same shape as ``x``."""

    @abc.abstractmethod
    def derivative(self, x: FloatArray) -> FloatArray:
        """df/dx, same shape as ``x``."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Constant(AbstractFunction):
    """f(x) = c."""

    c: float

    def value(self, x: FloatArray) -> FloatArray:
        return np.full(np.shape(x), float(self.c))

    def derivative(self, x: FloatArray) -> FloatArray:
        return np.zeros(np.shape(x))


@dataclass(frozen=True, slots=True, kw_only=True)
class Linear(AbstractFunction):
    """f(x) = slope x + intercept (OpenSim ``LinearFunction`` coefficients ``slope intercept``)."""

    slope: float = 1.0
    intercept: float = 0.0

    def value(self, x: FloatArray) -> FloatArray:
        return self.slope * np.asarray(x, dtype=np.float64) + self.intercept

    def derivative(self, x: FloatArray) -> FloatArray:
        return np.full(np.shape(x), float(self.slope))


@dataclass(frozen=True, slots=True, kw_only=True)
class Polynomial(AbstractFunction):
    """f(x) = sum_k coefficients[k] x^(n-1-k): highest order first, as OpenSim's ``PolynomialFunction``."""

    coefficients: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.coefficients) == 0:
            raise SpecError("Polynomial: coefficients must not be empty")

    def value(self, x: FloatArray) -> FloatArray:
        return np.polyval(np.asarray(self.coefficients, dtype=np.float64), np.asarray(x, dtype=np.float64))

    def derivative(self, x: FloatArray) -> FloatArray:
        c = np.polyder(np.asarray(self.coefficients, dtype=np.float64))
        return np.polyval(c, np.asarray(x, dtype=np.float64)) + np.zeros(np.shape(x))


def _knots(name: str, x: tuple[float, ...], y: tuple[float, ...], minimum: int) -> tuple[FloatArray, FloatArray]:
    xa, ya = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if xa.ndim != 1 or xa.shape != ya.shape:
        raise SpecError(f"{name}: x and y must be 1-D of equal length; got {xa.shape} and {ya.shape}")
    if len(xa) < minimum:
        raise SpecError(f"{name}: needs at least {minimum} points; got {len(xa)}")
    if not np.all(np.isfinite(xa)) or not np.all(np.isfinite(ya)):
        raise SpecError(f"{name}: x and y must be finite")
    if np.any(np.diff(xa) <= 0):
        k = int(np.flatnonzero(np.diff(xa) <= 0)[0])
        raise SpecError(f"{name}: x must be strictly increasing; x[{k}]={xa[k]!r} >= x[{k + 1}]={xa[k + 1]!r}")
    return xa, ya


@dataclass(frozen=True, slots=True, kw_only=True)
class PiecewiseLinear(AbstractFunction):
    """Linear interpolation through the points, linear extrapolation with the end slopes."""

    x: tuple[float, ...]
    y: tuple[float, ...]

    def __post_init__(self) -> None:
        _knots("PiecewiseLinear", self.x, self.y, 2)

    def _segments(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        xa, ya = np.asarray(self.x), np.asarray(self.y)
        xv = np.asarray(x, dtype=np.float64)
        i = np.clip(np.searchsorted(xa, xv, side="right") - 1, 0, len(xa) - 2)
        slope = (ya[i + 1] - ya[i]) / (xa[i + 1] - xa[i])
        return xv, xa[i], ya[i], slope

    def value(self, x: FloatArray) -> FloatArray:
        xv, x0, y0, slope = self._segments(x)
        return y0 + slope * (xv - x0)

    def derivative(self, x: FloatArray) -> FloatArray:
        return self._segments(x)[3]


def _line(x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Cubic-piece coefficients (b, c, d) of the straight line through two points."""
    s = (y[1] - y[0]) / (x[1] - x[0])
    return np.full(len(x), s), np.zeros(len(x)), np.zeros(len(x))


@dataclass(frozen=True, slots=True, kw_only=True)
class _CubicPieces(AbstractFunction):
    """Piecewise cubic ``y_i + b_i t + c_i t^2 + d_i t^3`` with linear extrapolation."""

    x: tuple[float, ...]
    y: tuple[float, ...]
    _coef: tuple[FloatArray, FloatArray, FloatArray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        xa, ya = _knots(type(self).__name__, self.x, self.y, 2)
        coef = _line(xa, ya) if len(xa) < 3 else self._coefficients(xa, ya)
        object.__setattr__(self, "_coef", coef)

    @staticmethod
    @abc.abstractmethod
    def _coefficients(x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """b, c, d per knot, for three knots or more (two give the straight line)."""

    def _eval(self, x: FloatArray, derivative: bool) -> FloatArray:
        xa, ya = np.asarray(self.x), np.asarray(self.y)
        b, c, d = self._coef
        xv = np.asarray(x, dtype=np.float64)
        n = len(xa)
        i = np.clip(np.searchsorted(xa, xv, side="right") - 1, 0, n - 2)
        t = xv - xa[i]
        below, above = xv < xa[0], xv > xa[-1]
        if derivative:
            inside = b[i] + t * (2.0 * c[i] + 3.0 * t * d[i])
            return np.where(below, b[0], np.where(above, b[-1], inside))
        inside = ya[i] + t * (b[i] + t * (c[i] + t * d[i]))
        return np.where(below, ya[0] + (xv - xa[0]) * b[0],
                        np.where(above, ya[-1] + (xv - xa[-1]) * b[-1], inside))

    def value(self, x: FloatArray) -> FloatArray:
        return self._eval(x, False)

    def derivative(self, x: FloatArray) -> FloatArray:
        return self._eval(x, True)


@dataclass(frozen=True, slots=True, kw_only=True)
class SimmSpline(_CubicPieces):
    """Forsythe-Malcolm-Moler cubic spline (OpenSim ``SimmSpline``); 2 points give a line."""

    @staticmethod
    def _coefficients(x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        n = len(x)
        h = np.diff(x)
        slope = np.diff(y) / h
        diag = np.empty(n)
        rhs = np.zeros(n)
        diag[1:-1] = 2.0 * (h[:-1] + h[1:])
        rhs[1:-1] = slope[1:] - slope[:-1]
        diag[0], diag[-1] = -h[0], -h[-1]
        if n > 3:
            r0 = rhs[2] / (x[3] - x[1]) - rhs[1] / (x[2] - x[0])
            rn = rhs[-2] / (x[-1] - x[-3]) - rhs[-3] / (x[-2] - x[-4])
            rhs[0] = r0 * h[0] ** 2 / (x[3] - x[0])
            rhs[-1] = -rn * h[-1] ** 2 / (x[-1] - x[-4])
        for i in range(1, n):  # forward elimination (off-diagonals are h)
            t = h[i - 1] / diag[i - 1]
            diag[i] -= t * h[i - 1]
            rhs[i] -= t * rhs[i - 1]
        sigma = np.empty(n)
        sigma[-1] = rhs[-1] / diag[-1]
        for i in range(n - 2, -1, -1):
            sigma[i] = (rhs[i] - h[i] * sigma[i + 1]) / diag[i]
        b = np.empty(n)
        c = 3.0 * sigma
        d = np.empty(n)
        b[:-1] = slope - h * (sigma[1:] + 2.0 * sigma[:-1])
        b[-1] = slope[-1] + h[-1] * (sigma[-2] + 2.0 * sigma[-1])
        d[:-1] = (sigma[1:] - sigma[:-1]) / h
        d[-1] = d[-2]
        return b, c, d


@dataclass(frozen=True, slots=True, kw_only=True)
class NaturalCubicSpline(_CubicPieces):
    """Natural cubic spline (zero second derivative at both ends), OpenSim ``NaturalCubicSpline``."""

    @staticmethod
    def _coefficients(x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        from scipy.interpolate import CubicSpline

        cs = CubicSpline(x, y, bc_type="natural")
        d3, d2, d1, _ = cs.c  # highest power first, per interval
        b = np.append(d1, cs(x[-1], 1))
        c = np.append(d2, 0.0)
        d = np.append(d3, 0.0)
        return b, c, d


@dataclass(frozen=True, slots=True, kw_only=True)
class Multiplier(AbstractFunction):
    """f(x) = scale * g(x) (OpenSim ``MultiplierFunction``)."""

    function: AbstractFunction
    scale: float = 1.0

    def value(self, x: FloatArray) -> FloatArray:
        return self.scale * self.function.value(x)

    def derivative(self, x: FloatArray) -> FloatArray:
        return self.scale * self.function.derivative(x)


class AbstractMultiFunction(abc.ABC):
    """f(x_1, ..., x_k) with its gradient, broadcasting over the leading axes of ``x``."""

    @property
    @abc.abstractmethod
    def n_arguments(self) -> int:
        """k, the number of arguments."""

    @abc.abstractmethod
    def value(self, x: FloatArray) -> FloatArray:
        """f at ``x`` of shape (..., k) -> (...)."""

    @abc.abstractmethod
    def gradient(self, x: FloatArray) -> FloatArray:
        """df/dx_j at ``x`` (..., k) -> (..., k)."""


def polynomial_exponents(dimension: int, order: int) -> list[list[int]]:
    """The terms of OpenSim's ``MultivariatePolynomialFunction`` in its coefficient order.

    All exponent tuples with sum <= ``order``, the first argument's exponent the most
    significant digit, ascending (``MultivariatePolynomialFunction.h``: for 3 arguments,
    (0,0,0), (0,0,1), ..., (0,0,order), (0,1,0), ...).
    """
    out: list[list[int]] = []

    def terms(prefix: list[int], left: int) -> None:
        if len(prefix) == dimension - 1:
            out.extend(prefix + [e] for e in range(left + 1))
            return
        for e in range(left + 1):
            terms(prefix + [e], left - e)

    if dimension < 1 or order < 0:
        raise SpecError(f"MultivariatePolynomial: need dimension >= 1 and order >= 0; got "
                        f"{dimension}, {order}")
    terms([], order)
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class MultivariatePolynomial(AbstractMultiFunction):
    """OpenSim's ``MultivariatePolynomialFunction``: sum_t c_t prod_j x_j^e_tj, the terms in
    the order of :func:`polynomial_exponents`."""

    dimension: int
    order: int
    coefficients: tuple[float, ...]
    exponents: NDArray[np.int64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        e = np.array(polynomial_exponents(int(self.dimension), int(self.order)), np.int64)
        if len(self.coefficients) != len(e):
            raise SpecError(f"MultivariatePolynomial: {self.dimension} arguments of order "
                            f"{self.order} need {len(e)} coefficients; got {len(self.coefficients)}")
        if not np.all(np.isfinite(np.asarray(self.coefficients, float))):
            raise SpecError("MultivariatePolynomial: coefficients must be finite")
        object.__setattr__(self, "exponents", e)

    @property
    def n_arguments(self) -> int:
        return int(self.dimension)

    def value(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=np.float64)
        c = np.asarray(self.coefficients, dtype=np.float64)
        terms = np.prod(x[..., None, :] ** self.exponents, axis=-1)  # (..., n_terms)
        return terms @ c

    def gradient(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=np.float64)
        c = np.asarray(self.coefficients, dtype=np.float64)
        out = np.empty(x.shape)
        for j in range(x.shape[-1]):
            e = self.exponents.copy()
            k = e[:, j].astype(np.float64)
            e[:, j] = np.maximum(e[:, j] - 1, 0)
            out[..., j] = (np.prod(x[..., None, :] ** e, axis=-1) * k) @ c
        return out


@dataclass(frozen=True, slots=True, kw_only=True)
class EllipsoidTranslation(AbstractMultiFunction):
    """One component of SimTK's ellipsoid mobilizer's translation, of the first two
    body-fixed X-Y-Z angles (q0, q1): ``semi * n[component]`` with n = Rx(q0) Ry(q1) z
    = (sin q1, -sin q0 cos q1, cos q0 cos q1), the M frame's z axis in F (Simbody's
    ``RBNodeEllipsoid::calcX_FM``; OpenSim's ``EllipsoidJoint``). ``semi`` in m."""

    component: int
    semi: float

    def __post_init__(self) -> None:
        if self.component not in (0, 1, 2):
            raise SpecError(f"EllipsoidTranslation: component must be 0, 1 or 2; got {self.component!r}")
        if not np.isfinite(self.semi):
            raise SpecError(f"EllipsoidTranslation: semi must be finite; got {self.semi!r}")

    @property
    def n_arguments(self) -> int:
        return 2

    def value(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=np.float64)
        a, b = x[..., 0], x[..., 1]
        if self.component == 0:
            return self.semi * np.sin(b)
        if self.component == 1:
            return -self.semi * np.sin(a) * np.cos(b)
        return self.semi * np.cos(a) * np.cos(b)

    def gradient(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=np.float64)
        a, b = x[..., 0], x[..., 1]
        if self.component == 0:
            g = (np.zeros(a.shape), self.semi * np.cos(b))
        elif self.component == 1:
            g = (-self.semi * np.cos(a) * np.cos(b), self.semi * np.sin(a) * np.sin(b))
        else:
            g = (-self.semi * np.sin(a) * np.cos(b), -self.semi * np.cos(a) * np.sin(b))
        return np.stack(g, axis=-1)

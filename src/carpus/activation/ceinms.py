"""CEINMS activation: recursive second-order EMG filter, delay and nonlinearity (spec 2.2).

Pipeline per channel, at a fixed sample rate ``fs``::

    e (excitation, clipped to [0, 1])
      -> u(k) = alpha e(k) - beta1 u(k-1) - beta2 u(k-2)      (neural activation)
      -> shift by the electromechanical delay d                 (u(t) <- u(t - d))
      -> a = nonlinearity(u)                                    (muscle activation)

Sources: Lloyd & Besier 2003; Buchanan et al. 2004; Manal & Buchanan 2003; the CEINMS
code ``lib/NMSmodel/Activation/ExponentialActivation.cpp`` and
``PiecewiseActivation.cpp`` (spec 2.2).
"""

from __future__ import annotations

import abc
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from carpus._types import FloatArray
from carpus.activation import _validate as v
from carpus.errors import CarpusError, SpecError
from carpus.status import StatusMixin, describe, element_name, finite_status

__all__ = [
    "ExcitationClippedWarning",
    "AbstractNonlinearity",
    "LinearNonlinearity",
    "ExponentialNonlinearity",
    "PiecewiseNonlinearity",
    "PiecewiseCoefficients",
    "CEINMSActivation",
    "CEINMSResult",
    "recursive_filter",
]

COS45 = 0.7071  # CEINMS writes cos(45 deg) with four decimals


class ExcitationClippedWarning(UserWarning):
    """Excitation samples outside ``[0, 1]`` were clipped, as CEINMS does."""


class AbstractNonlinearity(abc.ABC):
    """Neural activation ``u`` in ``[0, 1]`` → muscle activation ``a``.

    Every law has ``a(0) = 0`` and ``a(1) = scale``.
    """

    __slots__ = ()

    @abc.abstractmethod
    def __call__(self, u: FloatArray) -> FloatArray:
        """Activation, same shape as ``u`` (unit-free)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class LinearNonlinearity(AbstractNonlinearity):
    """``a = scale * u`` (the ``A → 0`` limit of the exponential law)."""

    scale: float = 1.0

    def __post_init__(self) -> None:
        v.positive(self, "scale")

    def __call__(self, u: FloatArray) -> FloatArray:
        return self.scale * np.asarray(u, dtype=np.float64)


@dataclass(frozen=True, slots=True, kw_only=True)
class ExponentialNonlinearity(AbstractNonlinearity):
    """Lloyd & Besier 2003: ``a = scale (exp(A u) - 1) / (exp(A) - 1)``.

    Attributes
    ----------
    shape : float
        Shape factor ``A`` in ``(-3, 0)`` (CEINMS calibration range). [DEFAULT -1.5,
        the middle of the range; A is calibrated per muscle.] The CEINMS wrist paper
        reports "shape factor 1", outside this range; it is not accepted (spec 2.2).
    scale : float
        Output scale ``s_a`` > 0 (``ceinms2`` ``ExponentialActivation``), default 1.
    """

    shape: float = -1.5
    scale: float = 1.0

    def __post_init__(self) -> None:
        v.in_open(self, "shape", -3.0, 0.0)
        v.positive(self, "scale")

    def __call__(self, u: FloatArray) -> FloatArray:
        u = np.asarray(u, dtype=np.float64)
        return self.scale * np.expm1(self.shape * u) / math.expm1(self.shape)


@dataclass(frozen=True, slots=True, kw_only=True)
class PiecewiseCoefficients:
    """Derived constants of :class:`PiecewiseNonlinearity` (spec 2.2 symbols)."""

    u0: float
    a0: float
    slope: float
    intercept: float
    alpha: float
    beta: float


@dataclass(frozen=True, slots=True, kw_only=True)
class PiecewiseNonlinearity(AbstractNonlinearity):
    """Manal & Buchanan 2003: logarithmic below ``u0``, linear above.

    ``u0 = 0.3085 - A cos45``, ``a0 = 0.3085 + A cos45``; for ``u < u0``,
    ``a = alpha ln(beta u + 1)``; for ``u >= u0``, ``a = m u + c`` with
    ``m = (1 - a0)/(1 - u0)``, ``c = a0 - m u0``; ``beta = (exp(a0/alpha) - 1)/u0``
    and ``alpha`` makes the slope continuous at ``u0``.

    Attributes
    ----------
    shape : float
        ``A`` in ``(0, 0.12]``. [DEFAULT 0.06, the middle of the range.]
    scale : float
        Output scale > 0, default 1.

    Departures from the published model
    -----------------------------------
    CEINMS finds ``alpha`` by Newton iteration from 0.05 with tolerance 1e-4; here
    the same equation, ``alpha (1 - exp(-a0/alpha)) = m u0``, is solved by a
    bracketed root finder to machine precision, so the slope is continuous to
    rounding (CEINMS's values differ by up to about 1e-4).
    """

    shape: float = 0.06
    scale: float = 1.0

    def __post_init__(self) -> None:
        v.in_half_open(self, "shape", 0.0, 0.12)
        v.positive(self, "scale")

    def coefficients(self) -> PiecewiseCoefficients:
        """The constants ``u0, a0, m, c, alpha, beta`` (computed on each call)."""
        u0 = 0.3085 - self.shape * COS45
        a0 = 0.3085 + self.shape * COS45
        m = (1.0 - a0) / (1.0 - u0)
        c = a0 - m * u0
        target = m * u0  # alpha (1 - exp(-a0/alpha)) is increasing from 0 to a0 > target

        def g(alpha: float) -> float:
            return alpha * -math.expm1(-a0 / alpha) - target

        hi = 1.0
        while g(hi) < 0:
            hi *= 2.0
        from scipy.optimize import brentq  # on first use: scipy.optimize costs ~1 s to import

        alpha = brentq(g, 1e-6, hi, xtol=1e-15, rtol=1e-15)
        beta = math.expm1(a0 / alpha) / u0
        return PiecewiseCoefficients(u0=u0, a0=a0, slope=m, intercept=c, alpha=alpha, beta=beta)

    def __call__(self, u: FloatArray) -> FloatArray:
        u = np.asarray(u, dtype=np.float64)
        k = self.coefficients()
        low = k.alpha * np.log1p(k.beta * np.clip(u, 0.0, k.u0))
        return self.scale * np.where(u < k.u0, low, k.slope * u + k.intercept)


@numba.njit(cache=True)
def _filter(e: Any, alpha: float, beta1: float, beta2: float) -> Any:  # pragma: no cover - compiled
    n_t, n_ch = e.shape
    u = np.empty((n_t, n_ch))
    for c in range(n_ch):
        u1 = 0.0
        u2 = 0.0
        for k in range(n_t):
            if k == 2:  # CEINMS: both past states become the mean of the first two inputs
                u1 = 0.5 * (e[0, c] + e[1, c])
                u2 = u1
            uk = alpha * e[k, c] - beta1 * u1 - beta2 * u2
            u[k, c] = uk
            u2 = u1
            u1 = uk
    return u


def recursive_filter(e: Any, c1: float, c2: float) -> FloatArray:
    """CEINMS's recursive second-order filter along axis 0, without delay or checks.

    ``u(k) = alpha e(k) - beta1 u(k-1) - beta2 u(k-2)``, ``beta1 = c1 + c2``,
    ``beta2 = c1 c2``, ``alpha = 1 + beta1 + beta2`` (unit static gain). Past states
    are 0 for the first two samples; at the third, both are set to the mean of the
    first two inputs (the CEINMS initialisation). ``e`` is ``(n_t, ...)``.
    """
    e = np.asarray(e, dtype=np.float64)
    beta1, beta2 = c1 + c2, c1 * c2
    alpha = 1.0 + beta1 + beta2
    flat = np.ascontiguousarray(e.reshape(e.shape[0], -1))
    return _filter(flat, alpha, beta1, beta2).reshape(e.shape)


@dataclass(frozen=True, slots=True, kw_only=True)
class CEINMSResult(StatusMixin):
    """Output of :meth:`CEINMSActivation.compute`; arrays ``(n_t, ...)`` on the input grid.

    Attributes
    ----------
    time : (n_t,) s, ``k / sample_rate`` (plus ``t0``).
    excitation : the input after clipping to ``[0, 1]``.
    neural_activation : ``u(t - d)``, the filtered excitation delayed by ``d``.
    activation : muscle activation, the nonlinearity of ``neural_activation``.
    delay_samples : float, ``d * sample_rate``.
    n_clipped : int, number of clipped excitation samples (a warning, not a failure).
    status : (...) int, per channel: 0, or :attr:`~carpus.status.StatusCode.NOT_FINITE`
        where its neural or muscle activation holds a NaN or an infinity
        (:mod:`carpus.status`); message : one line per channel (C order); ok : all 0.
    """

    time: FloatArray
    excitation: FloatArray
    neural_activation: FloatArray
    activation: FloatArray
    delay_samples: float
    n_clipped: int

    @property
    def status(self) -> NDArray[np.int64]:
        """(...) 0 where the channel's activations are finite."""
        return finite_status(self.neural_activation, self.activation, member_axes=-1)

    @property
    def message(self) -> str | tuple[str, ...]:
        """One line per channel: "ok" or what went wrong."""
        shape = np.shape(self.activation)[1:]
        return describe(self.status, detail=lambda k: element_name(k, shape))


@dataclass(frozen=True, slots=True, kw_only=True)
class CEINMSActivation:
    """The CEINMS excitation-to-activation model (spec 2.2).

    Attributes
    ----------
    c1, c2 : float
        Filter poles are ``z = -c1, -c2``; ``|c| < 1``. CEINMS calibrates them in
        ``[-0.95, -0.05]`` (negative = physiological). [DEFAULT -0.5 each, middle of
        the calibration bounds.]
    delay : float
        Electromechanical delay ``d`` (s), >= 0. [DEFAULT 0.015 s, CEINMS manual
        ``mtuDefault/emDelay``; not given in the paper.]
    nonlinearity : AbstractNonlinearity
        :class:`ExponentialNonlinearity` (default), :class:`PiecewiseNonlinearity`
        or :class:`LinearNonlinearity`.
    strict : bool
        If True, excitation outside ``[0, 1]`` raises instead of being clipped.

    Departures from the published model
    -----------------------------------
    CEINMS applies the delay by shifting time stamps (EMG at ``t`` drives the model
    at ``t + d``). Here the output stays on the input grid: ``u_out(t) = u(t - d)``,
    exact when ``d * fs`` is an integer (to 1e-9 samples) and linearly interpolated
    between samples otherwise; before ``t0 + d`` the neural activation is 0, the
    filter's initial state.
    """

    c1: float = -0.5
    c2: float = -0.5
    delay: float = 0.015
    nonlinearity: AbstractNonlinearity = ExponentialNonlinearity()
    strict: bool = False

    def __post_init__(self) -> None:
        v.in_open(self, "c1", -1.0, 1.0)
        v.in_open(self, "c2", -1.0, 1.0)
        v.nonnegative(self, "delay")
        if not isinstance(self.nonlinearity, AbstractNonlinearity):
            raise SpecError(
                f"{type(self).__name__}.nonlinearity must be an AbstractNonlinearity; "
                f"got {self.nonlinearity!r}"
            )

    @property
    def coefficients(self) -> tuple[float, float, float]:
        """``(alpha, beta1, beta2)`` of the recursion; ``alpha = 1 + beta1 + beta2``."""
        beta1, beta2 = self.c1 + self.c2, self.c1 * self.c2
        return 1.0 + beta1 + beta2, beta1, beta2

    def compute(
        self,
        excitation: Any,
        sample_rate: float,
        *,
        t0: float = 0.0,
        channel_names: Sequence[str] | None = None,
    ) -> CEINMSResult:
        """Run the filter, delay and nonlinearity on excitation ``(n_t, ...)``.

        Parameters
        ----------
        excitation : (n_t, ...) array
            Normalised excitation sampled at ``sample_rate``, time along axis 0;
            trailing axes are channels.
        sample_rate : float
            Hz, > 0 (CEINMS wrist pipeline: 100 Hz).
        t0 : float
            Time of the first sample (s).
        channel_names : sequence of str, optional
            Names for the flattened trailing axes, used in error messages.

        Raises
        ------
        CarpusError
            A NaN or infinite sample (naming channel, sample and time); in strict
            mode, any sample outside ``[0, 1]``.

        Warns
        -----
        ExcitationClippedWarning
            Samples outside ``[0, 1]`` were clipped (not strict).
        """
        fs = float(sample_rate)
        if not math.isfinite(fs) or fs <= 0:
            raise CarpusError(f"sample_rate must be finite and > 0 Hz; got {sample_rate!r}")
        e = np.array(excitation, dtype=np.float64)
        if e.ndim == 0 or e.shape[0] < 1:
            raise CarpusError(f"excitation must have shape (n_t, ...); got {e.shape}")
        n_t = e.shape[0]
        flat = e.reshape(n_t, -1)
        names = list(channel_names) if channel_names is not None else None
        if names is not None and len(names) != flat.shape[1]:
            raise CarpusError(f"{len(names)} channel names for {flat.shape[1]} channels")

        def where(k: int, c: int) -> str:
            label = (repr(names[c]) if names is not None
                     else str(tuple(int(i) for i in np.unravel_index(c, e.shape[1:]))))
            return f"channel {label}, sample {k} (t = {t0 + k / fs:.6g} s)"

        nonfinite = ~np.isfinite(flat)
        if np.any(nonfinite):
            k, c = np.argwhere(nonfinite)[0]
            raise CarpusError(f"excitation is {float(flat[k, c])!r} at {where(int(k), int(c))}")
        outside = (flat < 0.0) | (flat > 1.0)
        n_clipped = int(np.count_nonzero(outside))
        if n_clipped:
            k, c = np.argwhere(outside)[0]
            msg = (f"{n_clipped} excitation sample(s) outside [0, 1], first {float(flat[k, c])!r} "
                   f"at {where(int(k), int(c))}")
            if self.strict:
                raise CarpusError(msg + " (strict mode)")
            warnings.warn(msg + "; clipped as CEINMS does", ExcitationClippedWarning, stacklevel=2)
            flat = np.clip(flat, 0.0, 1.0)
        alpha, beta1, beta2 = self.coefficients
        u = _filter(np.ascontiguousarray(flat), alpha, beta1, beta2)
        shift = self.delay * fs
        u_delayed = _delay(u, shift)
        a = self.nonlinearity(u_delayed)
        shape = e.shape
        return CEINMSResult(
            time=t0 + np.arange(n_t) / fs,
            excitation=flat.reshape(shape),
            neural_activation=u_delayed.reshape(shape),
            activation=a.reshape(shape),
            delay_samples=shift,
            n_clipped=n_clipped,
        )


def _delay(u: FloatArray, shift: float) -> FloatArray:
    """``u(k - shift)`` along axis 0, zero before the start, linear between samples."""
    n = int(math.floor(shift + 1e-9))
    frac = shift - n
    if frac < 1e-9:
        frac = 0.0
    padded = np.concatenate([np.zeros((n + 1,) + u.shape[1:]), u], axis=0)
    # padded[j + n + 1] = u[j]; u(k - n) = padded[k + 1], u(k - n - 1) = padded[k]
    n_t = u.shape[0]
    out = padded[1 : n_t + 1]
    if frac:
        out = (1.0 - frac) * out + frac * padded[:n_t]
    return np.ascontiguousarray(out)

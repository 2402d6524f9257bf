"""Excitation-to-activation dynamics: first-order calcium dynamics and De Groote 2016.

Both laws share the form ``da/dt = k(a, u) (u - a)`` with a rate ``k >= 0``, so an
activation relaxes towards the excitation and stays in ``[0, 1]`` when ``u`` does.
:func:`integrate_activation` exploits this with an exponential integrator that is
exact for the first-order law under a held excitation, unconditionally stable and
second-order accurate for excitations sampled from a smooth signal.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from carpus.activation import _validate as v
from carpus.errors import CarpusError

__all__ = [
    "AbstractActivation",
    "FirstOrderActivation",
    "DeGrooteActivation",
    "ActivationTrajectory",
    "integrate_activation",
]

FloatArray = NDArray[np.float64]

_FIRST_ORDER = 0
_DE_GROOTE = 1


class AbstractActivation(abc.ABC):
    """Activation dynamics ``da/dt = f(a, u)`` with ``f = rate(a, u) (u - a)``.

    ``a`` (activation) and ``u`` (excitation) are unit-free, in ``[0, 1]``, of any
    broadcastable shapes; results broadcast likewise (1/s for rates and derivatives).
    """

    __slots__ = ()

    @abc.abstractmethod
    def rate(self, a: FloatArray, u: FloatArray) -> FloatArray:
        """The rate ``k(a, u) >= 0`` (1/s) with ``da/dt = k (u - a)``."""

    def derivative(self, a: FloatArray, u: FloatArray) -> FloatArray:
        """``da/dt`` (1/s) for activation ``a`` and excitation ``u`` (broadcast)."""
        a = np.asarray(a, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        return self.rate(a, u) * (u - a)

    def _kernel(self) -> tuple[int, FloatArray] | None:
        """Kernel id and parameters of the compiled integrator; ``None`` uses :meth:`rate`."""
        return None


@dataclass(frozen=True, slots=True, kw_only=True)
class FirstOrderActivation(AbstractActivation):
    """First-order calcium dynamics with separate rise and fall constants.

    ``da/dt = (u^2 - u a) / tau_act + (u - a) / tau_deact``, i.e. ``rate = u/tau_act +
    1/tau_deact`` (Zhang et al. 2011 as used by Yao et al. 2012; spec 1.5). The
    steady state is ``a = u``.

    Attributes
    ----------
    tau_act : float
        Activation time constant (s), > 0. Yao 2012 Table 3: 40 ms [PAPER].
    tau_deact : float
        Deactivation time constant (s), > 0. Yao 2012 Table 3: 70 ms [PAPER].
    """

    tau_act: float = 0.040
    tau_deact: float = 0.070

    def __post_init__(self) -> None:
        v.positive(self, "tau_act")
        v.positive(self, "tau_deact")

    def rate(self, a: FloatArray, u: FloatArray) -> FloatArray:
        u = np.asarray(u, dtype=np.float64)
        a = np.asarray(a, dtype=np.float64)
        return u / self.tau_act + 1.0 / self.tau_deact + np.zeros_like(a)

    def _kernel(self) -> tuple[int, FloatArray]:
        return _FIRST_ORDER, np.array([self.tau_act, self.tau_deact, 0.0])


@dataclass(frozen=True, slots=True, kw_only=True)
class DeGrooteActivation(AbstractActivation):
    """Smooth first-order activation of De Groote et al. 2016 (tanh blend).

    ``da/dt = [f / (tau_act (0.5 + 1.5 a)) + (0.5 + 1.5 a)(1 - f) / tau_deact] (u - a)``
    with ``f = 0.5 + 0.5 tanh(b (u - a))`` (De Groote, Kinney, Rao, Fregly 2016,
    Ann Biomed Eng 44:2922, supplementary eqs. 1-2).

    Attributes
    ----------
    tau_act : float
        Activation time constant (s), > 0; 15 ms in the paper.
    tau_deact : float
        Deactivation time constant (s), > 0; 60 ms in the paper.
    b : float
        Transition smoothness, > 0; 0.1 in the paper. With ``b = 0.1`` the blend
        ``f`` stays near 0.5 for ``|u - a| <= 1``, so activation and deactivation
        run at nearly the same rate; OpenSim's ``DeGrooteFregly2016Muscle`` uses 10
        for a sharper switch. Pass ``b=10.0`` to reproduce OpenSim.
    """

    tau_act: float = 0.015
    tau_deact: float = 0.060
    b: float = 0.1

    def __post_init__(self) -> None:
        v.positive(self, "tau_act")
        v.positive(self, "tau_deact")
        v.positive(self, "b")

    def rate(self, a: FloatArray, u: FloatArray) -> FloatArray:
        a = np.asarray(a, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        f = 0.5 + 0.5 * np.tanh(self.b * (u - a))
        s = 0.5 + 1.5 * a
        return f / (self.tau_act * s) + s * (1.0 - f) / self.tau_deact

    def _kernel(self) -> tuple[int, FloatArray]:
        return _DE_GROOTE, np.array([self.tau_act, self.tau_deact, self.b])


@dataclass(frozen=True, slots=True, kw_only=True)
class ActivationTrajectory:
    """Result of :func:`integrate_activation`.

    Attributes
    ----------
    time : (n_t,) s
    excitation : (n_t, ...) unit-free, the input ``u``.
    activation : (n_t, ...) unit-free.
    """

    time: FloatArray
    excitation: FloatArray
    activation: FloatArray


@numba.njit(cache=True)
def _rate(kind: int, p: Any, a: float, u: float) -> float:  # pragma: no cover - compiled
    if kind == 0:
        return u / p[0] + 1.0 / p[1]
    f = 0.5 + 0.5 * np.tanh(p[2] * (u - a))
    s = 0.5 + 1.5 * a
    return f / (p[0] * s) + s * (1.0 - f) / p[1]


@numba.njit(cache=True)
def _integrate(kind: int, p: Any, t: Any, u: Any, a0: Any) -> Any:  # pragma: no cover - compiled
    n_t, n_ch = u.shape
    out = np.empty((n_t, n_ch))
    for c in range(n_ch):
        a = a0[c]
        out[0, c] = a
        for n in range(n_t - 1):
            h = t[n + 1] - t[n]
            um = 0.5 * (u[n, c] + u[n + 1, c])
            k1 = _rate(kind, p, a, um)
            ah = um + (a - um) * np.exp(-0.5 * h * k1)
            k2 = _rate(kind, p, ah, um)
            a = um + (a - um) * np.exp(-h * k2)
            out[n + 1, c] = a
    return out


def _time_grid(t: Any) -> FloatArray:
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or t.size < 1:
        raise CarpusError(
            f"time grid must be a 1-D array with at least one sample; got shape {t.shape}"
        )
    if not np.all(np.isfinite(t)):
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise CarpusError(f"time grid contains a non-finite value at sample {k}")
    if t.size > 1 and np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise CarpusError(f"time grid must increase strictly; sample {k} (t = {t[k]!r} s) does not")
    return t


def integrate_activation(
    activation: AbstractActivation, u: Any, t: Any, a0: Any = 0.0
) -> ActivationTrajectory:
    """Integrate activation dynamics on a time grid, for whole batches at once.

    Parameters
    ----------
    activation : AbstractActivation
        The law, e.g. :class:`FirstOrderActivation` or :class:`DeGrooteActivation`.
    u : (n_t, ...) array
        Excitation in ``[0, 1]`` sampled at ``t``; trailing axes are channels
        (muscles, trials), all integrated independently.
    t : (n_t,) s
        Strictly increasing sample times (any spacing).
    a0 : float or array broadcastable to ``u.shape[1:]``
        Activation at ``t[0]``, in ``[0, 1]``.

    Returns
    -------
    ActivationTrajectory
        ``activation`` has the shape of ``u``.

    Notes
    -----
    Each step holds the excitation at the mean of its end samples ``u_m`` and
    solves ``da/dt = k (u_m - a)`` exponentially with the rate taken at a midpoint
    predictor: ``a_{n+1} = u_m + (a_n - u_m) exp(-h k(a_{n+1/2}, u_m))``. For the
    first-order law ``k`` does not depend on ``a`` and the step is exact for the
    held excitation. The scheme is second-order for smooth ``u``, unconditionally
    stable for any step, and keeps ``a`` between ``a_n`` and ``u_m``. Compiled
    with numba.

    Raises
    ------
    CarpusError
        Non-finite or out-of-range ``u`` or ``a0`` (naming the sample and channel),
        or a time grid that does not increase.
    """
    if not isinstance(activation, AbstractActivation):
        raise CarpusError(
            f"activation must be an AbstractActivation; got {type(activation).__name__}"
        )
    t = _time_grid(t)
    u = np.asarray(u, dtype=np.float64)
    if u.ndim == 0 or u.shape[0] != t.size:
        raise CarpusError(f"u must have shape (n_t={t.size}, ...); got {u.shape}")
    bad = ~np.isfinite(u) | (u < 0.0) | (u > 1.0)
    if np.any(bad):
        idx = tuple(int(i) for i in np.unravel_index(int(np.flatnonzero(bad)[0]), u.shape))
        raise CarpusError(
            f"excitation must be finite and in [0, 1]; got {float(u[idx])!r} at sample {idx[0]}, "
            f"channel {idx[1:]}"
        )
    a0 = np.broadcast_to(np.asarray(a0, dtype=np.float64), u.shape[1:])
    if np.any(~np.isfinite(a0) | (a0 < 0.0) | (a0 > 1.0)):
        raise CarpusError(f"a0 must be finite and in [0, 1]; got {a0!r}")
    flat = np.ascontiguousarray(u.reshape(t.size, -1))
    a_init = np.ascontiguousarray(a0.reshape(-1))
    kernel = activation._kernel()
    if kernel is not None:
        a = _integrate(kernel[0], kernel[1], t, flat, a_init)
    else:  # user-defined law: the same scheme, vectorised over channels in numpy
        a = np.empty_like(flat)
        a[0] = a_init
        for n in range(t.size - 1):
            h = t[n + 1] - t[n]
            um = 0.5 * (flat[n] + flat[n + 1])
            ah = um + (a[n] - um) * np.exp(-0.5 * h * activation.rate(a[n], um))
            a[n + 1] = um + (a[n] - um) * np.exp(-h * activation.rate(ah, um))
    return ActivationTrajectory(time=t, excitation=u, activation=a.reshape(u.shape))

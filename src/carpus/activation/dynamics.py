"""Excitation-to-activation dynamics: first-order, De Groote 2016, OpenSim's laws.

Every law has the form ``da/dt = k(a, u) (u - a)`` with a rate ``k >= 0``, so an
activation relaxes towards the excitation and stays in ``[0, 1]`` when ``u`` does.

* :class:`FirstOrderActivation` — Zhang 2011 / Yao 2012 calcium dynamics.
* :class:`DeGrooteActivation` — De Groote et al. 2016 (OpenSim's
  ``DeGrooteFregly2016Muscle`` with ``activation_dynamics_smoothing = b``).
* :class:`OpenSimFirstOrderActivation` — OpenSim's
  ``MuscleFirstOrderActivationDynamicModel`` (``Thelen2003Muscle``,
  ``Millard2012EquilibriumMuscle``), activation clamped to ``[a_min, 1]``.
* :class:`Schutte1993Activation` — ``Schutte1993Muscle_Deprecated::computeActuation``.

Each law packs into ``kernel -> (kind, params)`` for the compiled
:func:`activation_derivative` (one muscle, scalars) and :func:`integrate_activation`.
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

from carpus._deprecated import renamed
from carpus._types import FloatArray
from carpus.activation import _validate as v
from carpus.errors import CarpusError
from carpus.status import StatusMixin, describe, element_name, finite_status

__all__ = [
    "AbstractActivation",
    "ActivationResult",
    "DeGrooteActivation",
    "FirstOrderActivation",
    "OpenSimFirstOrderActivation",
    "Schutte1993Activation",
    "activation_derivative",
    "integrate_activation",
]


_FIRST_ORDER = 0  # p = [tau_act, tau_deact, 0]
_DE_GROOTE = 1  # p = [tau_act, tau_deact, b]
_OPENSIM_FIRST_ORDER = 2  # p = [tau_act, tau_deact, min_activation]
_SCHUTTE = 3  # p = [activation1, activation2, time_scale]


def _float64(a: FloatArray, u: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Activation ``a`` and excitation ``u`` as float64 arrays (of their own shapes)."""
    return np.asarray(a, dtype=np.float64), np.asarray(u, dtype=np.float64)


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
        a, u = _float64(a, u)
        return self.rate(a, u) * (u - a)

    def _kernel(self) -> tuple[int, FloatArray] | None:
        """Kernel id and parameters of the compiled integrator; ``None`` uses :meth:`rate`."""
        return None

    @property
    def kernel(self) -> tuple[int, FloatArray] | None:
        """``(kind, params)`` of the compiled :func:`activation_derivative`.

        ``None`` for a user-defined law without a compiled kernel.
        """
        return self._kernel()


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
        v.positive(self, "tau_act", "tau_deact")

    def rate(self, a: FloatArray, u: FloatArray) -> FloatArray:
        a, u = _float64(a, u)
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
        run at nearly the same rate. OpenSim's ``DeGrooteFregly2016Muscle`` calls
        it ``activation_dynamics_smoothing``: default 0.1 in OpenSim 4.6 (the
        paper's), 10 recommended there for a sharper switch. With the same
        ``b`` this law is OpenSim's ``computeStateVariableDerivatives`` (neither
        ``a`` nor ``u`` clamped).

    Notes
    -----
    OpenSim 4.6 reads the two time constants and ``b`` into function-level
    ``static const`` variables, so in one process every DeGrooteFregly2016Muscle
    uses the values of the first one whose derivative was computed.
    """

    tau_act: float = 0.015
    tau_deact: float = 0.060
    b: float = 0.1

    def __post_init__(self) -> None:
        v.positive(self, "tau_act", "tau_deact", "b")

    def rate(self, a: FloatArray, u: FloatArray) -> FloatArray:
        a, u = _float64(a, u)
        f = 0.5 + 0.5 * np.tanh(self.b * (u - a))
        s = 0.5 + 1.5 * a
        return f / (self.tau_act * s) + s * (1.0 - f) / self.tau_deact

    def _kernel(self) -> tuple[int, FloatArray]:
        return _DE_GROOTE, np.array([self.tau_act, self.tau_deact, self.b])


@dataclass(frozen=True, slots=True, kw_only=True)
class OpenSimFirstOrderActivation(AbstractActivation):
    """OpenSim's ``MuscleFirstOrderActivationDynamicModel`` (Thelen, Millard muscles).

    ``MuscleFirstOrderActivationDynamicModel::calcDerivative`` (OpenSim 4.6,
    ``MuscleFirstOrderActivationDynamicModel.cpp``), after Thelen 2003 eq. 5 and
    Winters 1995: with ``a_c = clamp(a, min_activation, 1)``::

        da/dt = (u - a_c) / (tau_act (0.5 + 1.5 a_c))     if u > a_c
        da/dt = (u - a_c) (0.5 + 1.5 a_c) / tau_deact     otherwise

    The excitation is not clamped. ``Thelen2003Muscle`` and
    ``Millard2012EquilibriumMuscle`` pass their own ``activation_time_constant``,
    ``deactivation_time_constant`` and ``minimum_activation`` to this model:
    :meth:`thelen2003` and :meth:`millard2012` give their defaults.

    Attributes
    ----------
    tau_act : activation time constant (s), > 0; OpenSim default 0.010.
    tau_deact : deactivation time constant (s), > 0; OpenSim default 0.040.
    min_activation : a_min (1), in [0, 1); OpenSim default 0.01.

    Departures from the published model
    -----------------------------------
    None in :meth:`derivative`. :meth:`rate` is ``da/dt / (u - a)`` with the
    clamped activation in the time constant, so :func:`integrate_activation`
    relaxes ``a`` towards ``u``; OpenSim's own state, below ``a_min``, moves at
    the rate of ``a_min``.
    """

    tau_act: float = 0.010
    tau_deact: float = 0.040
    min_activation: float = 0.01

    def __post_init__(self) -> None:
        v.positive(self, "tau_act", "tau_deact")
        v.finite(self, "min_activation")
        if not 0.0 <= self.min_activation < 1.0:
            raise CarpusError(f"OpenSimFirstOrderActivation.min_activation must be in [0, 1); "
                              f"got {self.min_activation!r}")

    @classmethod
    def thelen2003(cls) -> OpenSimFirstOrderActivation:
        """``Thelen2003Muscle``'s defaults: 15 ms, 50 ms, a_min = 0.01 (OpenSim 4.6)."""
        return cls(tau_act=0.015, tau_deact=0.050, min_activation=0.01)

    @classmethod
    def millard2012(cls) -> OpenSimFirstOrderActivation:
        """``Millard2012EquilibriumMuscle``'s defaults: 10 ms, 40 ms, a_min = 0.01."""
        return cls(tau_act=0.010, tau_deact=0.040, min_activation=0.01)

    def rate(self, a: FloatArray, u: FloatArray) -> FloatArray:
        a, u = _float64(a, u)
        ac = np.clip(a, self.min_activation, 1.0)
        s = 0.5 + 1.5 * ac
        return np.where(u > ac, 1.0 / (self.tau_act * s), s / self.tau_deact)

    def derivative(self, a: FloatArray, u: FloatArray) -> FloatArray:
        """``da/dt`` (1/s), OpenSim's: ``(u - a_c)`` over the time constant at ``a_c``."""
        a, u = _float64(a, u)
        ac = np.clip(a, self.min_activation, 1.0)
        return self.rate(ac, u) * (u - ac)

    def _kernel(self) -> tuple[int, FloatArray]:
        return _OPENSIM_FIRST_ORDER, np.array([self.tau_act, self.tau_deact,
                                               self.min_activation])


@dataclass(frozen=True, slots=True, kw_only=True)
class Schutte1993Activation(AbstractActivation):
    """Activation of OpenSim's ``Schutte1993Muscle_Deprecated`` (Schutte et al. 1993).

    ``Schutte1993Muscle_Deprecated::computeActuation`` (OpenSim 4.6)::

        da/dt = (u - a) (activation1 u + activation2) / time_scale   if u >= a
        da/dt = (u - a) activation2 / time_scale                     otherwise

    Neither ``a`` nor ``u`` is clamped.

    Attributes
    ----------
    activation1 : (1), > 0; OpenSim default 7.667.
    activation2 : (1), > 0; OpenSim default 1.459854.
    time_scale : (s), > 0; OpenSim default 0.1.
    """

    activation1: float = 7.667
    activation2: float = 1.459854
    time_scale: float = 0.1

    def __post_init__(self) -> None:
        v.positive(self, "activation1", "activation2", "time_scale")

    def rate(self, a: FloatArray, u: FloatArray) -> FloatArray:
        a, u = _float64(a, u)
        return np.where(u >= a, self.activation1 * u + self.activation2,
                        self.activation2 + 0.0 * u) / self.time_scale

    def _kernel(self) -> tuple[int, FloatArray]:
        return _SCHUTTE, np.array([self.activation1, self.activation2, self.time_scale])


@dataclass(frozen=True, slots=True, kw_only=True)
class ActivationResult(StatusMixin):
    """Result of :func:`integrate_activation`.

    Attributes
    ----------
    time : (n_t,) s
    excitation : (n_t, ...) unit-free, the input ``u``.
    activation : (n_t, ...) unit-free.
    status : (...) int, per channel: 0, or :attr:`~carpus.status.StatusCode.NOT_FINITE`
        where its activation holds a NaN or an infinity (:mod:`carpus.status`);
        message : one line per channel (C order); ok : all 0.
    """

    time: FloatArray
    excitation: FloatArray
    activation: FloatArray

    @property
    def status(self) -> NDArray[np.int64]:
        """(...) 0 where the channel's activation is finite."""
        return finite_status(self.activation, member_axes=-1)

    @property
    def message(self) -> str | tuple[str, ...]:
        """One line per channel: "ok" or what went wrong."""
        shape = np.shape(self.activation)[1:]
        return describe(self.status, detail=lambda k: element_name(k, shape))


@numba.njit(cache=True)
def _rate(kind: int, p: Any, a: float, u: float) -> float:  # pragma: no cover - compiled
    if kind == _FIRST_ORDER:
        return u / p[0] + 1.0 / p[1]
    if kind == _DE_GROOTE:
        f = 0.5 + 0.5 * np.tanh(p[2] * (u - a))
        s = 0.5 + 1.5 * a
        return f / (p[0] * s) + s * (1.0 - f) / p[1]
    if kind == _OPENSIM_FIRST_ORDER:
        ac = min(max(a, p[2]), 1.0)
        s = 0.5 + 1.5 * ac
        if u > ac:
            return 1.0 / (p[0] * s)
        return s / p[1]
    if kind == _SCHUTTE:
        if u >= a:
            return (p[0] * u + p[1]) / p[2]
        return p[1] / p[2]
    return np.nan


@numba.njit(cache=True)
def activation_derivative(kind: int, p: Any, a: float, u: float) -> float:  # pragma: no cover
    """``da/dt`` (1/s) of one muscle for activation ``a`` and excitation ``u``.

    ``(kind, p)`` is an activation law's :attr:`AbstractActivation.kernel`. For
    :class:`OpenSimFirstOrderActivation` the activation is clamped to
    ``[min_activation, 1]`` first, as OpenSim does; the other laws use ``a``
    as given. Compiled with numba (``cache=True``); an unknown ``kind`` gives NaN
    (the Python classes never pass one).
    """
    if kind == _OPENSIM_FIRST_ORDER:
        ac = min(max(a, p[2]), 1.0)
        return _rate(kind, p, ac, u) * (u - ac)
    return _rate(kind, p, a, u) * (u - a)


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
) -> ActivationResult:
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
    ActivationResult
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
    return ActivationResult(time=t, excitation=u, activation=a.reshape(u.shape))


#: Old names (issue 14) that still import, with a DeprecationWarning.
__getattr__ = renamed(__name__, {"ActivationTrajectory": "ActivationResult"})

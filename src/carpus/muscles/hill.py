"""Hill-type muscle-tendon units: rigid tendon, equilibrium elastic tendon, ODE form.

The force law (spec 2.3, CEINMS "Lloyd2003" muscle, which contains the Yao,
Thelen, De Groote and Millard 2012 laws as special cases; for Millard, ``d_m`` is
the fibre damping β of OpenSim's ``Millard2012EquilibriumMuscle``)::

    F_fibre = s F_max [ a f_A(l~_a) f_V(v~) + f_P(l~) + d_m v~ ]      (along the fibre)
    F_tendon = s F_max f_T(ε),   ε = (l_t - l_ts) / l_ts
    l_MT = l_t + l_m cos φ,      l_m sin φ = l_opt sin φ0  (constant thickness)
    l~_a = l_m / l_opt(a),  l_opt(a) = l_opt (γ (1 - a) + 1),  l~ = l_m / l_opt
    v~ = clip(v_m / (v_max l_opt), -1, 1)

Equilibrium: ``F_tendon = F_fibre cos φ``.

Every function broadcasts ``l_mt``, ``v_mt`` and ``activation`` over leading axes
to a common shape ``(..., n_mus)`` and returns a :class:`MuscleTendonResult`.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from carpus._deprecated import renamed
from carpus._readonly import read_only
from carpus._types import FloatArray
from carpus.errors import CarpusError, SpecError
from carpus.muscles import _kernels as K
from carpus.muscles.params import MuscleTendonParameters
from carpus.status import StatusCode, StatusMixin, describe

__all__ = [
    "MuscleTendonResult",
    "AbstractMuscleSolver",
    "RigidTendonSolver",
    "EquilibriumTendonSolver",
    "rigid_tendon",
    "equilibrium_elastic_tendon",
    "fiber_length_derivative",
    "pennation_angle",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class MuscleTendonResult(StatusMixin):
    """Muscle-tendon quantities, every array of shape ``(..., n_mus)``.

    Attributes
    ----------
    fiber_length : m.            fiber_velocity : m/s (+ lengthening).
    normalized_fiber_length : l_m / l_opt (1).
    normalized_fiber_velocity : clip(v_m / (v_max l_opt), -1, 1) (1).
    pennation_angle : rad.
    active_fiber_force : N, ``s F_max a f_A f_V`` along the fibre.
    passive_fiber_force : N, ``s F_max (f_P + d_m v~)`` along the fibre.
    fiber_force : N, active + passive, along the fibre.
    tendon_force : N (equals the MTU force; rigid tendon: ``fiber_force cos φ``).
    tendon_length : m.   tendon_strain : (l_t - l_ts)/l_ts (1; 0 for a rigid tendon).
    converged : bool; False where the equilibrium was not found (the element then
        holds the rigid-tendon solution) or where ``l_MT ≤ l_ts`` for a rigid tendon.
    residual : N, ``F_tendon - F_fibre cos φ`` at the returned equilibrium
        (0 for a rigid tendon; NaN where no bracket could be formed).
    iterations : int, root-finder iterations (0 for a rigid tendon).
    status : (..., n_mus) int per element (:mod:`carpus.status`): 0, or
        :attr:`~carpus.status.StatusCode.NOT_CONVERGED` where ``converged`` is False.
        message : one line per element (C order); ok : all 0.
    """

    fiber_length: FloatArray
    fiber_velocity: FloatArray
    normalized_fiber_length: FloatArray
    normalized_fiber_velocity: FloatArray
    pennation_angle: FloatArray
    active_fiber_force: FloatArray
    passive_fiber_force: FloatArray
    fiber_force: FloatArray
    tendon_force: FloatArray
    tendon_length: FloatArray
    tendon_strain: FloatArray
    converged: NDArray[np.bool_]
    residual: FloatArray
    iterations: NDArray[np.int64]

    @property
    def force(self) -> FloatArray:
        """MTU force (N), ``(..., n_mus)``: the tendon force."""
        return self.tendon_force

    @property
    def status(self) -> NDArray[np.int64]:
        """(..., n_mus) 0 where the equilibrium was found, NOT_CONVERGED elsewhere."""
        return np.where(self.converged, 0, int(StatusCode.NOT_CONVERGED)).astype(np.int64)

    @property
    def message(self) -> str | tuple[str, ...]:
        """"ok", or why the element holds the rigid-tendon solution (C order)."""
        res = np.asarray(self.residual).reshape(-1)
        return describe(self.status, {int(StatusCode.NOT_CONVERGED):
                                      "no tendon equilibrium (the element holds the rigid-tendon "
                                      "solution), or l_MT <= l_ts for a rigid tendon"},
                        lambda k: f"element {k}, residual {res[k]:.3g} N")


def _inputs(params: MuscleTendonParameters, l_mt, v_mt, activation,
            names: tuple[str, str, str] = ("l_mt", "v_mt", "activation")):
    n = params.n_muscles
    arrays = []
    for name, x in zip(names, (l_mt, v_mt, activation), strict=True):
        a = np.asarray(x, dtype=np.float64)
        if not np.all(np.isfinite(a)):
            raise CarpusError(f"{name} must be finite (no NaN or inf)")
        arrays.append(a)
    try:
        shape = np.broadcast_shapes(*(a.shape for a in arrays), (n,))
    except ValueError:
        raise CarpusError(
            f"{', '.join(names)} must broadcast to (..., {n}); got shapes "
            f"{[a.shape for a in arrays]}") from None
    if shape[-1] != n:
        raise CarpusError(f"the last axis must be n_mus = {n}; got shape {shape}")
    act = arrays[2]
    if np.any(act < 0) or np.any(act > 1):
        raise CarpusError("activation must lie in [0, 1]")
    if np.any(arrays[0] <= 0):
        raise CarpusError(f"{names[0]} must be > 0 (m)")
    rows = int(np.prod(shape[:-1], dtype=np.int64))
    flat = [np.ascontiguousarray(np.broadcast_to(a, shape)).reshape(rows, n) for a in arrays]
    return shape, flat


def _state(params: MuscleTendonParameters, shape, lmt, out) -> MuscleTendonResult:
    o = out.reshape(shape + (K.N_OUT,))
    lm = o[..., K.O_LM]
    vm = o[..., K.O_VM]
    lopt = params.optimal_fiber_length
    phi = o[..., K.O_PHI]
    fact = o[..., K.O_FACT]
    fpas = o[..., K.O_FPAS]
    lt = lmt.reshape(shape) - lm * np.cos(phi)
    return MuscleTendonResult(
        fiber_length=read_only(lm.copy()),
        fiber_velocity=read_only(vm.copy()),
        normalized_fiber_length=read_only(lm / lopt),
        normalized_fiber_velocity=read_only(np.clip(vm / (lopt * params.max_contraction_velocity),
                                              -1.0, 1.0)),
        pennation_angle=read_only(phi.copy()),
        active_fiber_force=read_only(fact.copy()),
        passive_fiber_force=read_only(fpas.copy()),
        fiber_force=read_only(fact + fpas),
        tendon_force=read_only(o[..., K.O_FT].copy()),
        tendon_length=read_only(lt),
        tendon_strain=read_only(o[..., K.O_EPS].copy()),
        converged=read_only(o[..., K.O_OK] > 0.5),
        residual=read_only(o[..., K.O_RES].copy()),
        iterations=read_only(o[..., K.O_ITER].astype(np.int64)),
    )


class AbstractMuscleSolver(abc.ABC):
    """A muscle-tendon solver: MTU length, speed and activation → :class:`MuscleTendonResult`
    (formerly ``AbstractMuscleModel``, a deprecated alias)."""

    __slots__ = ()

    @abc.abstractmethod
    def solve(self, params: MuscleTendonParameters, l_mt: FloatArray, v_mt: FloatArray,
              activation: FloatArray) -> MuscleTendonResult:
        """State for ``l_mt`` (m), ``v_mt`` (m/s) and ``activation`` (1), ``(..., n_mus)``."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RigidTendonSolver(AbstractMuscleSolver):
    """Inextensible tendon, ``l_t = l_ts`` (spec 2.4.1, CEINMS "stiff tendon"); formerly
    ``RigidTendonModel`` (a deprecated alias).

    ``l_m = sqrt((l_MT - l_ts)^2 + (l_opt sin φ0)^2)`` and
    ``v_m = v_MT (l_MT - l_ts) / l_m`` (= v_MT cos φ). The MTU force is
    ``F_fibre cos φ``; the tendon curve is not used. Elements with
    ``l_MT ≤ l_ts`` (no room for the fibre along the tendon) are flagged
    ``converged = False``.
    """

    def solve(self, params: MuscleTendonParameters, l_mt: FloatArray, v_mt: FloatArray,
              activation: FloatArray) -> MuscleTendonResult:
        shape, (lmt, vmt, act) = _inputs(params, l_mt, v_mt, activation)
        kinds, cp, mp = params._packed
        out = np.empty(lmt.shape + (K.N_OUT,))
        K.solve_many(kinds, cp, mp, lmt, vmt, act, False, True, 0.0, 0.0, 0.0, 0, out)
        return _state(params, shape, lmt, out)


@dataclass(frozen=True, slots=True, kw_only=True)
class EquilibriumTendonSolver(AbstractMuscleSolver):
    """Elastic tendon in static equilibrium (spec 2.4.2, CEINMS "EET"): the solver and its
    settings (formerly ``EquilibriumTendonModel``, a deprecated alias).

    Solves ``g(l_m) = F_tendon(l_m) - F_fibre(l_m) cos φ(l_m) = 0`` for every
    element with a bracketed, safeguarded Newton method (Newton steps that leave
    the current sign-change bracket are replaced by bisection), compiled with
    numba and run over whole arrays.

    The bracket is ``[max(lower_bound l_opt, h), min(upper_bound l_opt,
    sqrt(l_MT^2 + h^2))]`` (``h = l_opt sin φ0``; the upper end leaves a tendon of
    zero length). An element converges when ``|g| ≤ force_tolerance`` or the
    bracket has shrunk to 4 machine epsilons. Where ``g`` does not change sign on
    the bracket, or the iterations run out, the element holds the rigid-tendon
    solution and ``converged`` is False (never a silent NaN).

    Attributes
    ----------
    force_tolerance : N, default 1e-10 (CEINMS uses 1e-6 on its own scale).
    max_iterations : default 100.
    lower_bound, upper_bound : bracket in optimal fibre lengths, default
        [0.2, 2.0] as CEINMS's ``ElasticTendon_BiSec``.
    velocity : fibre velocity used inside the force balance.
        "rigid" (default): the rigid-tendon fibre velocity
        ``v_MT (l_MT - l_ts) / l_m,rigid``, i.e. the whole MTU lengthening
        assigned to the fibre; "zero": ``v_m = 0`` (isometric).

    Departures from the published model
    -----------------------------------
    CEINMS differentiates a spline through the fibre-length history to get v_m,
    and OpenSim's ``equilibrateMuscles`` splits the MTU speed between fibre and
    tendon by their stiffnesses. Both need a history or an iteration over
    velocity; this quasi-static equilibrium uses one of the two fixed choices
    above. With ``v_MT = 0`` every choice gives ``v_m = 0`` and matches OpenSim.
    """

    force_tolerance: float = 1e-10
    max_iterations: int = 100
    lower_bound: float = 0.2
    upper_bound: float = 2.0
    velocity: Literal["rigid", "zero"] = "rigid"

    def __post_init__(self) -> None:
        name = type(self).__name__
        if not (np.isfinite(self.force_tolerance) and self.force_tolerance > 0):
            raise SpecError(f"{name}: force_tolerance must be > 0; got {self.force_tolerance}")
        if int(self.max_iterations) != self.max_iterations or self.max_iterations < 1:
            raise SpecError(f"{name}: max_iterations must be an integer >= 1; "
                            f"got {self.max_iterations}")
        if not (0 < self.lower_bound < self.upper_bound and np.isfinite(self.upper_bound)):
            raise SpecError(f"{name}: need 0 < lower_bound < upper_bound; got "
                            f"{self.lower_bound}, {self.upper_bound}")
        if self.velocity not in ("rigid", "zero"):
            raise SpecError(f"{name}: velocity must be 'rigid' or 'zero'; got {self.velocity!r}")

    def solve(self, params: MuscleTendonParameters, l_mt: FloatArray, v_mt: FloatArray,
              activation: FloatArray) -> MuscleTendonResult:
        shape, (lmt, vmt, act) = _inputs(params, l_mt, v_mt, activation)
        kinds, cp, mp = params._packed
        out = np.empty(lmt.shape + (K.N_OUT,))
        K.solve_many(kinds, cp, mp, lmt, vmt, act, True, self.velocity == "rigid",
                     float(self.lower_bound), float(self.upper_bound),
                     float(self.force_tolerance), int(self.max_iterations), out)
        return _state(params, shape, lmt, out)


def rigid_tendon(params: MuscleTendonParameters, l_mt: FloatArray, v_mt: FloatArray,
                 activation: FloatArray) -> MuscleTendonResult:
    """Rigid-tendon state; see :class:`RigidTendonSolver`.

    Parameters
    ----------
    params : the muscles.
    l_mt : (..., n_mus) m, MTU length.
    v_mt : (..., n_mus) m/s, MTU lengthening speed.
    activation : (..., n_mus) in [0, 1].
    """
    return RigidTendonSolver().solve(params, l_mt, v_mt, activation)


def equilibrium_elastic_tendon(
    params: MuscleTendonParameters, l_mt: FloatArray, v_mt: FloatArray, activation: FloatArray,
    *, solver: EquilibriumTendonSolver | None = None,
) -> MuscleTendonResult:
    """Elastic-tendon equilibrium state; see :class:`EquilibriumTendonSolver`.

    Parameters
    ----------
    params : the muscles.
    l_mt : (..., n_mus) m.   v_mt : (..., n_mus) m/s.   activation : (..., n_mus) in [0, 1].
    solver : the solver settings (default ``EquilibriumTendonSolver()``).
    """
    return (solver or EquilibriumTendonSolver()).solve(params, l_mt, v_mt, activation)


def pennation_angle(params: MuscleTendonParameters, fiber_length: FloatArray) -> FloatArray:
    """Pennation angle (rad) ``asin(l_opt sin φ0 / l_m)``, π/2 where ``l_m ≤ h`` (spec 2.3).

    ``fiber_length`` (..., n_mus) m.
    """
    lm = np.asarray(fiber_length, dtype=np.float64)
    h = params.fiber_height
    ratio = np.divide(h, lm, out=np.ones(np.broadcast_shapes(lm.shape, h.shape)), where=lm > h)
    return np.arcsin(np.clip(ratio, 0.0, 1.0))


def fiber_length_derivative(params: MuscleTendonParameters, fiber_length: FloatArray,
                            l_mt: FloatArray, activation: FloatArray) -> FloatArray:
    """dl_m/dt (m/s) of the elastic tendon as an ODE state (spec 2.4.3).

    With the fibre length as state, the tendon force fixes the fibre force and
    the force-velocity relation is inverted for the velocity: solve
    ``a f_A(l~_a) f_V(v~) + d_m v~ = f_T(ε)/cos φ - f_P(l~)`` for ``v~`` in
    [-1, 1] by safeguarded Newton, then ``dl_m/dt = v~ v_max l_opt``. The
    inversion is numerical, so it works for every force-velocity curve (Thelen,
    De Groote, arctan, spline, Millard's Bezier), not only those with a
    closed-form inverse.

    Parameters
    ----------
    fiber_length : (..., n_mus) m, must exceed ``l_opt sin φ0``.
    l_mt : (..., n_mus) m.
    activation : (..., n_mus) in [0, 1].

    Returns
    -------
    (..., n_mus) m/s.

    Departures from the published model
    -----------------------------------
    With ``d_m = 0`` the inversion is singular where ``a f_A → 0`` (Millard et
    al. 2013 add damping, default 0.1, for this reason). Here the velocity is
    bounded to ``|v~| ≤ 1``: where no velocity in [-1, 1] balances the forces,
    the fibre moves at ``±v_max``. Set ``damping`` on the parameters for a
    smooth, non-singular ODE. CEINMS's IET uses the Schutte 1993 curve; here the
    muscle's own force-velocity curve is inverted.
    """
    shape, (lm, lmt, act) = _inputs(params, fiber_length, l_mt, activation,
                                    ("fiber_length", "l_mt", "activation"))
    if np.any(lm <= params.fiber_height):
        raise CarpusError("fiber_length must exceed the fibre height l_opt sin(phi0)")
    kinds, cp, mp = params._packed
    out = np.empty(lm.shape)
    K.fiber_velocity_many(kinds, cp, mp, lm, lmt, act, out)
    return out.reshape(shape)


#: Deprecated names (issue 14: solvers are named ``*Solver``, results ``*Result``) → the
#: current ones.
_DEPRECATED = {"AbstractMuscleModel": "AbstractMuscleSolver",
               "RigidTendonModel": "RigidTendonSolver",
               "EquilibriumTendonModel": "EquilibriumTendonSolver",
               "MuscleTendonState": "MuscleTendonResult"}

__getattr__ = renamed(__name__, _DEPRECATED)

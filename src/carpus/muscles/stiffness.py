"""Fibre, tendon, muscle-tendon and joint stiffness (spec 2.7, eq. 2 corrected).

With the force law of :mod:`carpus.muscles.hill`, velocity and activation held
fixed (ceinms2 ``Lloyd2003Muscle::calculate*Stiffness``; Sartori et al. 2015)::

    K^m   = dF^m/dl_m = (s F_max)[a f_V f_A'(l~_a)/l_opt(a) + f_P'(l~)/l_opt]
    K^m_∥ = d(F^m cos φ)/dl_m · cos φ = K^m cos²φ + F^m h² / l_m³     (h = l_opt sin φ0)
    K^t   = s F_max f_T'(ε) / l_ts
    K^MTU = (1/K^t + 1/K^m_∥)^-1       (rigid tendon: K^MTU = K^m_∥)
    K_joint = Σ_i [ r_i r_iᵀ K^MTU_i - (∂r_i/∂q) F_i ],   r = -∂l_MT/∂q

``K^m_∥`` is the stiffness of the fibre seen along the tendon, ``d(F^m cos φ)``
per unit ``d(l_m cos φ)`` under the constant-thickness rule. ``K_joint > 0`` is
restoring; with carpus's sign convention ``r = -dL/dq`` the moment-arm term
enters with a minus sign (Sartori et al. define r = +dL/dθ and write a plus).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from carpus._readonly import read_only
from carpus._types import FloatArray
from carpus.errors import CarpusError
from carpus.model import Model
from carpus.muscles.hill import MuscleTendonResult
from carpus.muscles.params import MuscleTendonParameters

__all__ = [
    "MuscleStiffness",
    "muscle_stiffness",
    "joint_stiffness",
    "moment_arm_derivative",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class MuscleStiffness:
    """Stiffnesses (N/m), every array ``(..., n_mus)``.

    Attributes
    ----------
    fiber : K^m, along the fibre.
    fiber_along_tendon : K^m_∥.
    tendon : K^t (``inf`` for a rigid tendon).
    muscle_tendon : K^MTU, series combination of ``tendon`` and ``fiber_along_tendon``.
    """

    fiber: FloatArray
    fiber_along_tendon: FloatArray
    tendon: FloatArray
    muscle_tendon: FloatArray


def muscle_stiffness(params: MuscleTendonParameters, state: MuscleTendonResult,
                     activation: FloatArray, *, rigid_tendon: bool = False) -> MuscleStiffness:
    """Fibre, tendon and MTU stiffness at a muscle-tendon state (spec 2.7).

    Parameters
    ----------
    params : the muscles.
    state : from :func:`~carpus.muscles.rigid_tendon` or
        :func:`~carpus.muscles.equilibrium_elastic_tendon`, arrays ``(..., n_mus)``.
    activation : (..., n_mus) in [0, 1], the activation the state was computed with.
    rigid_tendon : True if ``state`` comes from a rigid tendon (K^t = inf).
    """
    lm = state.fiber_length
    shape = lm.shape
    a = np.broadcast_to(np.asarray(activation, dtype=np.float64), shape)
    sf = params.strength * params.max_isometric_force
    lopt = params.optimal_fiber_length
    lopt_a = lopt * (params.gamma * (1.0 - a) + 1.0)
    vt = state.normalized_fiber_velocity
    dfa = np.empty(shape)
    fv = np.empty(shape)
    dfp = np.empty(shape)
    dft = np.empty(shape)
    for i, cs in enumerate(params.curves):
        dfa[..., i] = cs.active_force_length.derivative(lm[..., i] / lopt_a[..., i])
        fv[..., i] = cs.force_velocity.value(vt[..., i])
        dfp[..., i] = cs.passive_force_length.derivative(lm[..., i] / lopt[i])
        dft[..., i] = cs.tendon_force_strain.derivative(state.tendon_strain[..., i])
    km = sf * (a * fv * dfa / lopt_a + dfp / lopt)
    h = params.fiber_height
    cphi = np.cos(state.pennation_angle)
    km_par = km * cphi**2 + state.fiber_force * h**2 / lm**3
    if rigid_tendon:
        kt = np.full(shape, np.inf)
        kmtu = km_par.copy()
    else:
        kt = sf * dft / params.tendon_slack_length
        den = kt + km_par
        kmtu = np.divide(kt * km_par, den, out=np.zeros(shape), where=den != 0)
    return MuscleStiffness(fiber=read_only(km), fiber_along_tendon=read_only(km_par), tendon=read_only(kt),
                           muscle_tendon=read_only(kmtu))


def joint_stiffness(moment_arms: FloatArray, dr_dq: FloatArray, mtu_stiffness: FloatArray,
                    mtu_force: FloatArray) -> FloatArray:
    """Joint stiffness ``K = -dτ/dq`` (N m/rad), shape ``(..., n_dof, n_dof)`` (spec 2.7).

    ``K_jk = Σ_i [ r_ij r_ik K^MTU_i - (∂r_ij/∂q_k) F_i ]``.

    Parameters
    ----------
    moment_arms : (..., n_mus, n_dof) m, ``r = -dL/dq`` (:func:`carpus.moment_arms`).
    dr_dq : (..., n_mus, n_dof, n_dof) m/rad, ``dr_dq[..., i, j, k] = ∂r_ij/∂q_k``
        (analytic if available, else :func:`moment_arm_derivative`).
    mtu_stiffness : (..., n_mus) N/m, K^MTU.
    mtu_force : (..., n_mus) N, MTU (tendon) force.
    """
    r = np.asarray(moment_arms, dtype=np.float64)
    d = np.asarray(dr_dq, dtype=np.float64)
    k = np.asarray(mtu_stiffness, dtype=np.float64)
    f = np.asarray(mtu_force, dtype=np.float64)
    if r.ndim < 2 or d.shape[-3:] != r.shape[-2:] + (r.shape[-1],):
        raise CarpusError(
            f"dr_dq must have shape (..., n_mus, n_dof, n_dof) matching moment_arms "
            f"(..., n_mus, n_dof); got {d.shape} and {r.shape}")
    return (np.einsum("...ij,...ik,...i->...jk", r, r, k)
            - np.einsum("...ijk,...i->...jk", d, f))


def moment_arm_derivative(model: Model, q: FloatArray, *, step: float = 1e-6) -> FloatArray:
    """∂r/∂q (m/rad) by central differences of :func:`carpus.moment_arms`.

    Shape ``(..., n_mus, n_dof, n_dof)``.

    ``out[..., i, j, k] = (r_ij(q + step e_k) - r_ij(q - step e_k)) / (2 step)``.

    Parameters
    ----------
    q : (..., n_dof) rad.
    step : rad, default 1e-6. Paths are piecewise smooth: within ``step`` of a
        wrap engaging or a conditional point switching the difference straddles
        the kink, and the value there is the mean of the two one-sided slopes.
    """
    from carpus.geometry import moment_arms

    if not (np.isfinite(step) and step > 0):
        raise CarpusError(f"moment_arm_derivative: step must be > 0; got {step}")
    q = np.asarray(q, dtype=np.float64)
    n = q.shape[-1]
    eye = np.eye(n) * step
    qq = np.stack([q + eye[k] for k in range(n)] + [q - eye[k] for k in range(n)], axis=-2)
    r = moment_arms(model, qq)  # (..., 2n, n_mus, n_dof)
    diff = (r[..., :n, :, :] - r[..., n:, :, :]) / (2.0 * step)  # (..., k, i, j)
    return np.moveaxis(diff, -3, -1)

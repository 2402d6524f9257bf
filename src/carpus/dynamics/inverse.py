"""Inverse dynamics in generalised coordinates, vectorised over frames.

For each segment ``s`` with mass ``m``, centre of mass ``c`` and inertia ``I``
(world frame), the generalised force the actuators must supply is

    τ = Σ_s  J_c,sᵀ m_s (a_c,s − g)  +  J_ω,sᵀ (I_s ω̇_s + ω_s × I_s ω_s)  −  τ_ext

with ``a_c = J_c q̈ + J̇_c q̇`` and ``ω̇ = J_ω q̈ + J̇_ω q̇``. This is the
Huygens-Steiner form of Monsabert 2018 eq. 3 (inertia moved to the joint) written
for every coordinate at once, and it is what OpenSim's inverse dynamics and
static optimisation balance. ``J̇ q̇`` is a central difference of the exact
Jacobians along ``q̇`` (step ``h``; error O(h²)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from carpus._deprecated import renamed
from carpus.geometry.kinematics import cross, kinematics, point_jacobians, point_positions
from carpus.model import Model
from carpus.status import StatusCode, StatusMixin, describe

__all__ = ["ExternalLoad", "InverseDynamicsResult", "inverse_dynamics"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True, kw_only=True)
class ExternalLoad:
    """A force and a moment applied to a segment at a point fixed on it.

    Attributes
    ----------
    segment : str
    point : (3,) m, in the segment's frame.
    force : (..., 3) N, world frame (broadcast over frames).
    moment : (..., 3) N m, world frame (a free moment; default zero).
    """

    segment: str
    point: tuple[float, float, float]
    force: FloatArray
    moment: FloatArray | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class InverseDynamicsResult(StatusMixin):
    """Result of :func:`inverse_dynamics` (leading shape ``...`` of the inputs).

    Attributes
    ----------
    generalized_forces : (..., n_dof) N m (N for sliding coordinates)
        What muscles, passive structures and reserves must supply together.
    com_acceleration : (..., n_seg, 3) m/s^2, world frame.
    net_force : (..., n_seg, 3) N
        ``m (a_c − g)``: the force every other agent must apply to each segment.
    com : (..., n_seg, 3) m; angular_velocity, angular_acceleration : (..., n_seg, 3)
        rad/s, rad/s^2; inertia : (..., n_seg, 3, 3) kg m^2 about the centre of mass,
        all in the world frame.
    external_force, external_moment : (..., n_seg, 3)
        Sum of the external loads on each segment (N) and their moment about the world
        origin (N m).
    """

    generalized_forces: FloatArray
    com_acceleration: FloatArray
    net_force: FloatArray
    com: FloatArray
    angular_velocity: FloatArray
    angular_acceleration: FloatArray
    inertia: FloatArray
    external_force: FloatArray
    external_moment: FloatArray

    @property
    def status(self) -> IntArray:
        """(...,) int per pose: 0, or ``StatusCode.NOT_FINITE`` where a generalised force is
        NaN or infinite (a non-finite input: the closed form has no other failure)."""
        g = np.asarray(self.generalized_forces)
        return np.where(np.all(np.isfinite(g), axis=-1), StatusCode.OK,
                        StatusCode.NOT_FINITE).astype(np.int64)

    @property
    def message(self) -> str | tuple[str, ...]:
        """"ok" or what went wrong, per pose (one string for a single pose)."""
        return describe(self.status)


def _com_jacobians(model: Model, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    kin = kinematics(model, q)
    segs = np.arange(model.n_segments)
    com = point_positions(kin, segs, np.asarray(model.segment_com))
    return kin.rotation, com, point_jacobians(kin, segs, com), kin.angular_jacobian


def inverse_dynamics(
    model: Model,
    q: FloatArray,
    qdot: FloatArray,
    qddot: FloatArray,
    gravity: FloatArray | None = None,
    loads: tuple[ExternalLoad, ...] = (),
    h: float = 1e-6,
) -> InverseDynamicsResult:
    """Generalised forces for a motion.

    Parameters
    ----------
    model : Model
    q, qdot, qddot : (..., n_dof)
        Coordinates and their time derivatives.
    gravity : (3,) m/s^2, optional
        World gravity; default ``model.gravity`` (see
        :func:`carpus.dynamics.gravity.gravity_vector` for postures).
    loads : ExternalLoad records
        Known external forces and moments (Monsabert 2018's ``M_e`` beyond gravity);
        they are subtracted from what the actuators must supply.
    h : float
        Step (in units of ``q̇`` × s) of the central difference that gives ``J̇ q̇``.
    """
    q = model.check_q(q)
    qdot = model.check_q(qdot, "qdot")
    qddot = model.check_q(qddot, "qddot")
    g = np.asarray(model.gravity if gravity is None else gravity, dtype=np.float64)
    rot, com, jc, jw = _com_jacobians(model, q)
    _, _, jc_p, jw_p = _com_jacobians(model, q + h * qdot)
    _, _, jc_m, jw_m = _com_jacobians(model, q - h * qdot)
    qd = qdot[..., None, None, :]
    qdd = qddot[..., None, None, :]
    a_c = np.sum(jc * qdd, axis=-1) + np.sum((jc_p - jc_m) / (2 * h) * qd, axis=-1)
    omega = np.sum(jw * qd, axis=-1)
    alpha = np.sum(jw * qdd, axis=-1) + np.sum((jw_p - jw_m) / (2 * h) * qd, axis=-1)
    mass = model.segment_mass[:, None]
    net = mass * (a_c - g)
    inertia_world = rot @ model.segment_inertia @ np.swapaxes(rot, -1, -2)
    i_omega = (inertia_world @ omega[..., None])[..., 0]
    moment = (inertia_world @ alpha[..., None])[..., 0] + cross(omega, i_omega)
    tau = np.einsum("...sij,...si->...j", jc, net) + np.einsum("...sij,...si->...j", jw, moment)
    ext_f = np.zeros(net.shape)
    ext_m = np.zeros(net.shape)
    if loads:
        kin = kinematics(model, q)
        for load in loads:
            s = model.segment(load.segment)
            idx = np.array([s])
            p = point_positions(kin, idx, np.asarray(load.point, dtype=np.float64)[None])[..., 0, :]
            jp = point_jacobians(kin, idx, p[..., None, :])[..., 0, :, :]
            f = np.broadcast_to(np.asarray(load.force, dtype=np.float64), p.shape)
            mom = np.zeros(p.shape) if load.moment is None else \
                np.broadcast_to(np.asarray(load.moment, dtype=np.float64), p.shape)
            tau = tau - np.einsum("...ij,...i->...j", jp, f) \
                - np.einsum("...ij,...i->...j", kin.angular_jacobian[..., s, :, :], mom)
            ext_f[..., s, :] += f
            ext_m[..., s, :] += cross(p, f) + mom
    return InverseDynamicsResult(generalized_forces=tau, com_acceleration=a_c, net_force=net,
                                 com=com, angular_velocity=omega, angular_acceleration=alpha,
                                 inertia=inertia_world, external_force=ext_f,
                                 external_moment=ext_m)


#: Old names (issue 14) that still import, with a DeprecationWarning.
__getattr__ = renamed(__name__, {"InverseDynamics": "InverseDynamicsResult"})

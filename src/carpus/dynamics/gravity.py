"""Gravity: generalized forces and potential energy of a model's segments, per forearm posture.

The generalized gravity force on coordinate ``j`` is

    tau_j(q) = sum_s m_s g . dc_s/dq_j = -dV/dq_j,      V(q) = -sum_s m_s g . c_s(q)

with ``c_s`` the world position of segment ``s``'s centre of mass and ``g`` the world
gravity vector (m/s^2). For one horizontal hinge this is Yao's ``m g d cos(theta)``
(spec 1.1). The gravity direction encodes the forearm posture: see
:func:`gravity_vector`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from carpus.errors import SpecError
from carpus.geometry.kinematics import kinematics, point_jacobians, point_positions
from carpus.model import Model

__all__ = ["POSTURES", "gravity_moments", "gravity_potential", "gravity_vector"]

FloatArray = NDArray[np.float64]

#: The postures the built-in models name (``monsabert2018``: both; ``yao2012``: thumb-up).
#: A model's own are ``model.posture_names`` (:class:`carpus.spec.PostureSpec`).
POSTURES = ("palm-down", "thumb-up")


def gravity_vector(model: Model, posture: str | Any | None = None) -> FloatArray:
    """World gravity vector (3,) m/s^2 for a forearm posture.

    Parameters
    ----------
    model : Model
    posture : None, a posture name of the model, or a 3-vector (m/s^2)
        ``None`` and the model's ``gravity_posture`` give ``model.gravity``. A name in
        ``model.posture_names`` gives that posture's world direction
        (``model.posture_direction``, from :class:`carpus.spec.PostureSpec`) times
        ``|model.gravity|``; for ``monsabert2018``, ``"palm-down"`` is ``+x_r``
        (palmar) and ``"thumb-up"`` (forearm horizontal, thumb up, Yao 2012's posture)
        ``+z_r`` (ulnar) of its ``radius`` frame. A 3-vector is used as given.

        The direction is read from the model, never chosen by the model's name, so a
        renamed or edited copy keeps its postures.

    Notes
    -----
    Compatibility rule: on a model that names no ``"palm-down"`` posture (models read
    from ``.osim`` files, ``yao2012``), ``"palm-down"`` gives ``model.gravity``, as it
    always has: the CLI and the study workflows pass it as their default. For
    ``yao2012`` that is its thumb-up gravity.

    Raises
    ------
    SpecError
        A posture name the model does not define (the message lists the model's
        postures), or a vector that is not 3 finite numbers.
    """
    if posture is None:
        return np.array(model.gravity, dtype=np.float64)
    if isinstance(posture, str):
        if posture == model.gravity_posture:
            return np.array(model.gravity, dtype=np.float64)
        k = model.posture_index.get(posture)
        if k is not None:
            return float(np.linalg.norm(model.gravity)) * np.array(model.posture_direction[k])
        if posture == "palm-down":
            return np.array(model.gravity, dtype=np.float64)
        names = [*model.posture_names] + ([] if "palm-down" in model.posture_index else
                                          ["palm-down (model.gravity)"])
        raise SpecError(
            f"unknown posture {posture!r} for model {model.name!r}; its postures: "
            f"{', '.join(names)}, or give the gravity vector (3 numbers, m/s^2)"
        )
    try:
        g = np.asarray(posture, dtype=np.float64)
    except (TypeError, ValueError):
        raise SpecError(f"gravity must be a posture name or a 3-vector; got {posture!r}") from None
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise SpecError(f"gravity must be a finite 3-vector (m/s^2); got {posture!r}")
    return g


def _com(model: Model, q: Any) -> tuple[Any, FloatArray]:
    kin = kinematics(model, q)
    segs = np.arange(model.n_segments)
    return kin, point_positions(kin, segs, np.asarray(model.segment_com))


def gravity_moments(model: Model, q: Any, gravity: str | Any | None = None) -> FloatArray:
    """Generalized gravity forces ``(..., n_dof)`` (N m per rad of each coordinate).

    Parameters
    ----------
    model : Model
    q : (..., n_dof) rad
    gravity : None, posture name or (3,) m/s^2
        See :func:`gravity_vector`; default ``model.gravity``.

    Returns
    -------
    (..., n_dof) N m
        ``tau_j = sum_s m_s g . dc_s/dq_j``, from the segments' spatial Jacobians.
        Positive values accelerate the coordinate in its positive direction.
    """
    g = gravity_vector(model, gravity)
    kin, com = _com(model, q)
    jac = point_jacobians(kin, np.arange(model.n_segments), com)  # (..., n_seg, 3, n_dof)
    return np.einsum("s,...sij,i->...j", np.asarray(model.segment_mass), jac, g)


def gravity_potential(model: Model, q: Any, gravity: str | Any | None = None) -> FloatArray:
    """Gravitational potential energy ``V = -sum_s m_s g . c_s`` (J), shape ``q.shape[:-1]``.

    Zero reference at the world origin; ``gravity_moments = -dV/dq``.
    """
    g = gravity_vector(model, gravity)
    _, com = _com(model, q)
    return -np.einsum("s,...si,i->...", np.asarray(model.segment_mass), com, g)

"""Gravity: generalized forces and potential energy of a model's segments, per forearm posture.

The generalized gravity force on coordinate ``j`` is

    tau_j(q) = sum_s m_s g . dc_s/dq_j = -dV/dq_j,      V(q) = -sum_s m_s g . c_s(q)

with ``c_s`` the world position of segment ``s``'s centre of mass and ``g`` the world
gravity vector (m/s^2). For one horizontal hinge this is Yao's ``m g d cos(theta)``
(spec 1.1). The gravity direction encodes the forearm posture: see
:func:`gravity_vector`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from carpus.errors import SpecError
from carpus.geometry.kinematics import kinematics, point_jacobians, point_positions
from carpus.model import Model

__all__ = ["POSTURES", "gravity_vector", "gravity_moments", "gravity_potential"]

FloatArray = NDArray[np.float64]

#: Named forearm postures accepted by :func:`gravity_vector`.
POSTURES = ("palm-down", "thumb-up")


def _monsabert2018_thumb_up(model: Model) -> FloatArray:
    from carpus.models.monsabert2018 import _landmarks, radius_frame

    z_r = radius_frame(_landmarks())[2]  # toward the ulnar side
    return float(np.linalg.norm(model.gravity)) * z_r


#: Thumb-up gravity directions of the built-in models (model name → function of the model).
_THUMB_UP: dict[str, Callable[[Model], FloatArray]] = {"monsabert2018": _monsabert2018_thumb_up}


def gravity_vector(model: Model, posture: str | Any | None = None) -> FloatArray:
    """World gravity vector (3,) m/s^2 for a forearm posture.

    Parameters
    ----------
    model : Model
    posture : None, "palm-down", "thumb-up" or a 3-vector (m/s^2)
        ``None`` and ``"palm-down"`` give ``model.gravity`` (the built-in models are
        compiled palm-down: for ``monsabert2018`` gravity is along ``+x_r``, palmar).
        ``"thumb-up"`` (forearm horizontal, thumb up, Yao 2012's posture) points
        gravity to the ulnar side, ``+z_r`` of the radius frame for
        ``monsabert2018``, with the magnitude of ``model.gravity``. A 3-vector is
        used as given.

    Raises
    ------
    SpecError
        Unknown posture name, a model without a known thumb-up direction, or a
        vector that is not 3 finite numbers.
    """
    if posture is None or (isinstance(posture, str) and posture == "palm-down"):
        return np.array(model.gravity, dtype=np.float64)
    if isinstance(posture, str):
        if posture != "thumb-up":
            raise SpecError(
                f"unknown posture {posture!r}; available: {', '.join(POSTURES)} or a 3-vector"
            )
        if model.name not in _THUMB_UP:
            raise SpecError(
                f"no thumb-up gravity direction is known for model {model.name!r} "
                f"(known: {', '.join(sorted(_THUMB_UP))}); pass the gravity vector instead"
            )
        return _THUMB_UP[model.name](model)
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

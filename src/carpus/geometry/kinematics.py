"""Segment poses and velocity Jacobians for coordinates ``q`` of shape ``(..., n_dof)``.

Joints are chains of hinges composed as a product of exponentials (see
:mod:`carpus.spec`), so axes may be oblique and need not be orthogonal. Every
function broadcasts over the leading axes of ``q``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from carpus._types import FloatArray
from carpus.geometry._kernels import chain_kinematics
from carpus.model import Model

__all__ = [
    "Kinematics",
    "kinematics",
    "expand_coordinates",
    "segment_poses",
    "axis_rotation",
    "cross",
    "point_positions",
    "point_jacobians",
    "marker_positions",
]


@dataclass(frozen=True, slots=True)
class Kinematics:
    """Poses and spatial Jacobians of every segment.

    Attributes
    ----------
    rotation : (..., n_seg, 3, 3)
        Segment-to-world rotation.
    translation : (..., n_seg, 3) m
        Segment origin in the world frame.
    angular_jacobian : (..., n_seg, 3, n_dof) rad/rad
        Column j is the segment's angular velocity per unit ``qdot_j``.
    linear_jacobian : (..., n_seg, 3, n_dof) m/rad
        Spatial form: the velocity of a world point ``x`` moving with the segment
        is ``sum_j (W[:, j] x x + V[:, j]) qdot_j``.
    """

    rotation: FloatArray
    translation: FloatArray
    angular_jacobian: FloatArray
    linear_jacobian: FloatArray


def cross(a: FloatArray, b: FloatArray, axis: int = -1) -> FloatArray:
    """Cross product along ``axis`` with broadcasting (faster than ``np.cross``)."""
    a0, a1, a2 = np.moveaxis(a, axis, 0)
    b0, b1, b2 = np.moveaxis(b, axis, 0)
    out = np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=0)
    return np.moveaxis(out, 0, axis)


def axis_rotation(axis: FloatArray, angle: FloatArray) -> FloatArray:
    """Rotation matrices about a fixed unit ``axis`` (3,) by ``angle`` (...) rad → (..., 3, 3)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    k2 = k @ k
    s = np.sin(angle)[..., None, None]
    c = np.cos(angle)[..., None, None]
    return np.eye(3) + s * k + (1.0 - c) * k2


def expand_coordinates(model: Model, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """All coordinates, coupled ones included, and their Jacobian.

    Parameters
    ----------
    q : (..., n_dof) rad or m, the independent coordinates.

    Returns
    -------
    q_all : (..., n_all)
        ``model.all_coordinate_names`` order: ``q`` then the dependent coordinates.
    dq_all : (..., n_all, n_dof)
        d q_all / d q.
    """
    q = model.check_q(q)
    n_dof, n_all = model.n_dof, len(model.all_coordinate_names)
    q_all = np.empty(q.shape[:-1] + (n_all,))
    jac = np.zeros(q.shape[:-1] + (n_all, n_dof))
    q_all[..., :n_dof] = q
    jac[..., :n_dof, :] = np.eye(n_dof)
    for dep, ind, fn in zip(model.coupler_dependent, model.coupler_independent,
                            model.coupler_functions, strict=True):
        x = q_all[..., ind]
        q_all[..., dep] = fn.value(x)
        jac[..., dep, :] = fn.derivative(x)[..., None] * jac[..., ind, :]
    return q_all, jac


def _hinge_amounts(model: Model, q_all: FloatArray, dq_all: FloatArray) -> tuple[list, list]:
    """Per hinge: amount (...) and its gradient (..., n_dof) w.r.t. the independent q."""
    values, grads = [], []
    zero_grad = np.zeros(dq_all.shape[:-2] + (dq_all.shape[-1],))
    multi = model.hinge_arguments
    for k in range(len(model.hinge_segment)):
        c, fn, ratio = int(model.hinge_coordinate[k]), model.hinge_function[k], model.hinge_ratio[k]
        if multi and multi[k]:  # a function of several coordinates
            idx = list(multi[k])
            x = q_all[..., idx]
            g = fn.gradient(x)
            values.append(fn.value(x))
            grads.append(np.einsum("...j,...jd->...d", g, dq_all[..., idx, :]))
            continue
        if c < 0:
            values.append(fn.value(np.zeros(q_all.shape[:-1])))
            grads.append(zero_grad)
            continue
        x = q_all[..., c]
        if fn is None:
            values.append(ratio * x)
            grads.append(ratio * dq_all[..., c, :])
        else:
            values.append(fn.value(x))
            grads.append(fn.derivative(x)[..., None] * dq_all[..., c, :])
    return values, grads


def kinematics(model: Model, q: FloatArray) -> Kinematics:
    """Segment poses and spatial Jacobians.

    Parameters
    ----------
    model : Model
    q : (..., n_dof) rad (m for sliding coordinates)

    Returns
    -------
    Kinematics
        Arrays with leading shape ``q.shape[:-1]``; Jacobians are with respect to
        the independent coordinates, coupled motion included.
    """
    q_all, dq_all = expand_coordinates(model, q)
    batch = q_all.shape[:-1]
    n = int(np.prod(batch, dtype=np.int64))
    n_seg, n_dof, n_h = model.n_segments, model.n_dof, len(model.hinge_segment)
    amounts, grads = _hinge_amounts(model, q_all, dq_all)
    amount = np.empty((n, n_h))
    grad = np.empty((n, n_h, n_dof))
    for k in range(n_h):
        amount[:, k] = np.broadcast_to(amounts[k], batch).reshape(n)
        grad[:, k, :] = np.broadcast_to(grads[k], batch + (n_dof,)).reshape(n, n_dof)
    first = np.searchsorted(model.hinge_segment, np.arange(n_seg)).astype(np.int64)
    count = np.bincount(model.hinge_segment, minlength=n_seg).astype(np.int64)
    rot = np.empty((n, n_seg, 3, 3))
    trans = np.empty((n, n_seg, 3))
    wj = np.empty((n, n_seg, 3, n_dof))
    vj = np.empty((n, n_seg, 3, n_dof))
    chain_kinematics(model.segment_parent, first, count, model.hinge_axis, model.hinge_point,
                     model.hinge_translation, amount, grad, model.segment_rotation,
                     model.segment_offset, rot, trans, wj, vj)
    return Kinematics(rot.reshape(batch + (n_seg, 3, 3)), trans.reshape(batch + (n_seg, 3)),
                      wj.reshape(batch + (n_seg, 3, n_dof)), vj.reshape(batch + (n_seg, 3, n_dof)))


def segment_poses(model: Model, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Rotations ``(..., n_seg, 3, 3)`` and origins ``(..., n_seg, 3)`` (m) of every segment."""
    kin = kinematics(model, q)
    return kin.rotation, kin.translation


def point_positions(kin: Kinematics, segment: NDArray[np.int64], local: FloatArray) -> FloatArray:
    """World positions of points fixed on segments.

    ``segment`` has any shape ``S``; ``local`` is ``S + (3,)`` (m, segment frame).
    Returns ``(..., *S, 3)`` m.
    """
    r = np.take(kin.rotation, segment, axis=-3)
    t = np.take(kin.translation, segment, axis=-2)
    return (r @ local[..., None])[..., 0] + t


def point_jacobians(kin: Kinematics, segment: NDArray[np.int64], world: FloatArray) -> FloatArray:
    """d(point)/dq ``(..., *S, 3, n_dof)`` (m/rad) of world points ``(..., *S, 3)`` moving with ``segment``."""
    w = np.take(kin.angular_jacobian, segment, axis=-3)
    v = np.take(kin.linear_jacobian, segment, axis=-3)
    return cross(w, world[..., :, None], axis=-2) + v


def marker_positions(model: Model, q: FloatArray) -> FloatArray:
    """World positions ``(..., n_mark, 3)`` (m) of the model's markers."""
    kin = kinematics(model, q)
    return point_positions(kin, model.marker_segment, model.marker_position)

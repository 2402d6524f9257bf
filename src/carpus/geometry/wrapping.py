"""Shortest path over a cylinder with a fixed side (vectorised).

The path from ``P`` to ``Q`` must pass the cylinder on the half-space named by a
``side`` direction. Seen along the axis, the wrapped path is the one of the two
arcs around the circle that crosses the side direction; its tangent points follow
from the tangent lines through ``P`` and ``Q``. Unrolling the cylinder turns the
helical arc into a straight line, so the axial coordinate varies linearly with the
cross-sectional path length (Garner & Pandy 2000; Charlton & Johnson 2001, the
"shortest path method" cited by Goislard de Monsabert et al. 2018).

The wrap is active when the arc angle ``Δψ = Δφ - acos(r/ρ_P) - acos(r/ρ_Q)`` is
positive. This covers both a straight line that cuts the circle and one that has
crossed to the wrong side ("far-side" wrapping, as OpenSim's quadrant-constrained
cylinders do). At ``Δψ = 0`` the wrapped and the straight path coincide, so the
length and its gradient are continuous when a wrap engages. No wrap is computed
when an end point lies inside the cylinder.

Departures from the published model
-----------------------------------
Monsabert et al. 2018 state the "shortest path method" without its side rule. The
side is fixed per cylinder here (spec 3.12.1): choosing the side on which the
straight line passes makes it flip mid-range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from carpus.geometry.kinematics import cross

__all__ = ["WrapResult", "wrap_cylinder"]

FloatArray = NDArray[np.float64]
TWO_PI = 2.0 * np.pi


@dataclass(frozen=True, slots=True)
class WrapResult:
    """The path from P to Q over one cylinder (all arrays share the leading shape).

    Attributes
    ----------
    active : (...) bool
        Whether the path touches the cylinder.
    length : (...) m
        Path length P → Q (straight when inactive).
    arc_length : (...) m
        Length of the helical part on the surface (0 when inactive).
    tangent_in, tangent_out : (..., 3) m
        First and last contact points (equal to P when inactive).
    direction_at_start : (..., 3)
        Unit direction of the path leaving P (dL/dP = -this).
    direction_at_end : (..., 3)
        Unit direction of the path arriving at Q (dL/dQ = +this).
    """

    active: NDArray[np.bool_]
    length: FloatArray
    arc_length: FloatArray
    tangent_in: FloatArray
    tangent_out: FloatArray
    direction_at_start: FloatArray
    direction_at_end: FloatArray


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.sum(a * b, axis=-1)


def _unit(v: FloatArray) -> FloatArray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def wrap_cylinder(
    p: FloatArray,
    q: FloatArray,
    centre: FloatArray,
    axis: FloatArray,
    side: FloatArray,
    radius: FloatArray | float,
) -> WrapResult:
    """Wrap the segment ``p → q`` over an infinite cylinder.

    Parameters
    ----------
    p, q : (..., 3) m
        Path points before and after the cylinder (world frame).
    centre : (..., 3) m
        A point on the cylinder axis.
    axis : (..., 3)
        Unit axis direction.
    side : (..., 3)
        Direction of the side the path must pass on; not parallel to ``axis``.
    radius : (...) m

    Returns
    -------
    WrapResult
    """
    r = np.asarray(radius, dtype=np.float64)
    ez = axis
    ex = _unit(side - _dot(side, ez)[..., None] * ez)
    ey = cross(ez, ex)
    dp, dq = p - centre, q - centre
    px, py, pz = _dot(dp, ex), _dot(dp, ey), _dot(dp, ez)
    qx, qy, qz = _dot(dq, ex), _dot(dq, ey), _dot(dq, ez)
    phi_p, phi_q = np.arctan2(py, px), np.arctan2(qy, qx)
    # Counter-clockwise about +z puts the path on the +x (side) half of the circle
    # iff P → Q runs along +y.
    sense = np.where(qy - py >= 0.0, 1.0, -1.0)
    rho_p, rho_q = np.hypot(px, py), np.hypot(qx, qy)
    outside = (rho_p > r) & (rho_q > r)
    safe_rho_p = np.where(outside, rho_p, 2.0 * r + 1.0)
    safe_rho_q = np.where(outside, rho_q, 2.0 * r + 1.0)
    acos_p = np.arccos(np.clip(r / safe_rho_p, -1.0, 1.0))
    acos_q = np.arccos(np.clip(r / safe_rho_q, -1.0, 1.0))
    dphi = np.mod(sense * (phi_q - phi_p), TWO_PI)
    dpsi = dphi - acos_p - acos_q
    active = outside & (dpsi > 0.0)
    dpsi = np.where(active, dpsi, 0.0)
    alpha = sense * phi_p + acos_p
    beta = alpha + dpsi
    s_p = np.sqrt(np.maximum(safe_rho_p**2 - r**2, 0.0))
    s_q = np.sqrt(np.maximum(safe_rho_q**2 - r**2, 0.0))
    arc2d = r * dpsi
    l2 = s_p + arc2d + s_q
    dz = qz - pz
    length_w = np.hypot(l2, dz)
    z1 = pz + dz * s_p / l2
    z2 = pz + dz * (s_p + arc2d) / l2

    def surface_point(angle: FloatArray, z: FloatArray) -> FloatArray:
        x, y = r * np.cos(angle), sense * r * np.sin(angle)
        return centre + x[..., None] * ex + y[..., None] * ey + z[..., None] * ez

    def path_direction(angle: FloatArray) -> FloatArray:
        # Unit tangent of the unrolled straight line at the contact angle.
        tx, ty = -np.sin(angle), sense * np.cos(angle)
        circ = tx[..., None] * ex + ty[..., None] * ey
        return (circ * l2[..., None] + ez * dz[..., None]) / length_w[..., None]

    straight = q - p
    straight_len = np.linalg.norm(straight, axis=-1)
    u = _unit(straight)
    act = active[..., None]
    return WrapResult(
        active=active,
        length=np.where(active, length_w, straight_len),
        arc_length=np.where(active, arc2d * length_w / l2, 0.0),
        tangent_in=np.where(act, surface_point(alpha, z1), p),
        tangent_out=np.where(act, surface_point(beta, z2), p),
        direction_at_start=np.where(act, path_direction(alpha), u),
        direction_at_end=np.where(act, path_direction(beta), u),
    )

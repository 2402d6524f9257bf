"""Shortest path over a cylinder with a fixed side (vectorised, compiled).

The path from ``P`` to ``Q`` must pass the cylinder on the half named by a
``side`` direction. In the cross-section (axis ``e_z``, ``e_x`` = side projected
normal to the axis, ``e_y = e_z × e_x``) the path travels counter-clockwise iff
``P → Q`` runs along ``+e_y``, which keeps it on the ``+e_x`` half; the contact
points follow from the tangent lines through ``P`` and ``Q``. Unrolling the
cylinder turns the helical arc into a straight line, so the axial coordinate
varies linearly with the cross-sectional path length (Garner & Pandy 2000;
Charlton & Johnson 2001, the "shortest path method" cited by Goislard de
Monsabert et al. 2018).

The wrap is active when the arc angle ``Δψ = Δφ - acos(r/ρ_P) - acos(r/ρ_Q)`` is
positive (``Δφ`` is the angle from P to Q in the travel sense). This covers both
a straight line that cuts the circle and one that has crossed to the wrong side
("far-side" wrapping, as OpenSim's quadrant-constrained cylinders do). At
``Δψ = 0`` the wrapped and the straight path coincide, so the length and its
gradient are continuous when a wrap engages. No wrap is computed when an end
point lies inside the cylinder (as in OpenSim); the length can then step.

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

from carpus.geometry._kernels import N_WRAP_OUT, wrap_many
from carpus.status import StatusCode, StatusMixin, describe

__all__ = ["WrapResult", "wrap_cylinder", "unpack_wrap"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class WrapResult(StatusMixin):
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
    status : (...) int
        Per path (:mod:`carpus.status`): 0, or
        :attr:`~carpus.status.StatusCode.NOT_FINITE` where the length or a contact
        point is not finite (non-finite input). ``message``: one line per path (C
        order); ``ok``: all 0.
    """

    active: NDArray[np.bool_]
    length: FloatArray
    arc_length: FloatArray
    tangent_in: FloatArray
    tangent_out: FloatArray
    direction_at_start: FloatArray
    direction_at_end: FloatArray

    @property
    def status(self) -> NDArray[np.int64]:
        """(...) 0 where the path's length and contact points are finite."""
        bad = ~np.isfinite(self.length)
        for a in (self.tangent_in, self.tangent_out):
            bad = bad | ~np.all(np.isfinite(a), axis=-1)
        return np.where(bad, int(StatusCode.NOT_FINITE), 0).astype(np.int64)

    @property
    def message(self) -> str | tuple[str, ...]:
        """"ok" or what went wrong, per path."""
        return describe(self.status)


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
    arrays = np.broadcast_arrays(
        *(np.asarray(v, dtype=np.float64) for v in (p, q, centre, axis, side)),
        np.asarray(radius, dtype=np.float64)[..., None],
    )
    shape = arrays[0].shape[:-1]
    flat = [np.array(a.reshape(-1, 3), order="C") for a in arrays[:5]]
    radii = np.array(arrays[5][..., 0].reshape(-1), order="C")
    out = np.empty((radii.shape[0], N_WRAP_OUT))
    wrap_many(*flat, radii, out)
    return unpack_wrap(out.reshape(shape + (N_WRAP_OUT,)))


def unpack_wrap(out: FloatArray) -> WrapResult:
    """The :class:`WrapResult` view of kernel output ``(..., 15)``."""
    return WrapResult(
        active=out[..., 0] > 0.5,
        length=out[..., 1],
        arc_length=out[..., 2],
        tangent_in=out[..., 3:6],
        tangent_out=out[..., 6:9],
        direction_at_start=out[..., 9:12],
        direction_at_end=out[..., 12:15],
    )

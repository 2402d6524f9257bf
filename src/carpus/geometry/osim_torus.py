"""OpenSim's ``WrapTorus`` rules: one compiled scalar rule
(:func:`carpus.geometry._osim_wrap_kernels.torus`), the same in every backend of
:class:`~carpus.geometry.osim_wrap.OsimWrappedPathSet`."""

from __future__ import annotations

from carpus.geometry import _osim_wrap_kernels as _k

__all__ = ["wrap_torus"]


def wrap_torus(p1, p2, inner, outer, axis, sign, single):
    """OpenSim's ``WrapTorus`` rules for the segment p1 -> p2 (torus frame, m).

    The torus lies in its frame's xy plane: a tube of radius ``inner`` (m) around a
    circle of radius ``outer`` (m) centred on the z axis. As OpenSim 4.6
    (``WrapTorus::wrapLine`` and ``findClosestPoint``, WrapTorus.cpp): the line point
    nearest the circle is sought by MINPACK's ``lmdif`` from each end (OpenSim's
    tolerances 1e-4, so the point is OpenSim's approximate one, not the exact
    nearest), the quadrant picks one of the two (or none: no wrap), and a cylinder of
    radius ``inner`` tangent to the circle at the matching circle point, its +x side
    toward the torus axis, is wrapped with OpenSim's cylinder rules
    (:func:`~carpus.geometry.osim_cylinder.wrap_cylinder`'s, length 10 km). The result
    is always ``WRAPPED`` once a circle point is found, with NaN tangent points if the
    cylinder wraps nothing (OpenSim's unset result), which never wins the path's choice
    of segment.

    Returns (code, r1 (3,), r2 (3,), surface length m). This is the compiled scalar
    rule (:func:`carpus.geometry._osim_wrap_kernels.torus`), the same in both backends.

    Departures: OpenSim builds the cylinder frame's rotation through a quaternion
    (SimTK's ``Rotation(Mat33)``); here the orthonormal matrix is used as it is, a
    difference of about 1e-16 in the rotation.
    """
    code, r1, r2, wl = _k.torus(tuple(map(float, p1)), tuple(map(float, p2)), float(inner),
                                float(outer), int(axis), int(sign), bool(single))
    return int(code), r1, r2, float(wl)

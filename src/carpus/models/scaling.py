"""Subject scaling of a model spec by segment factors, as OpenSim's ScaleTool does.

``scale(spec, factors)`` follows ``Model::scale`` of OpenSim 4 with manual scale
factors (``ScaleTool`` / ``ModelScaler`` with ``measurement_and_manual`` or
``manual``): every length fixed on a segment is multiplied, axis by axis in that
segment's frame, by the segment's factors ``s = (s_x, s_y, s_z)``:

* joints: hinge points (in the parent frame) by the parent's factors; the part of
  a segment's ``offset`` from its joint point to its own origin, expressed in the
  segment's frame, by the segment's factors (OpenSim scales a joint's parent
  offset frame with the parent body and its child offset frame with the child);
  translation hinges by ``axis · s_parent`` (``SpatialTransform::scale``);
* path points, markers, named frames' origins and wrap-cylinder points elementwise
  (frame axes and posture directions keep their directions); a cylinder radius
  by the mean of ``|S e_x|`` and ``|S e_y|`` over the cylinder's cross-section
  axes (``e_x`` is the carpus ``side`` projected normal to the axis, as
  :func:`carpus.io.osim_write.write_osim` writes it; ``S = diag(s)``), as
  ``WrapCylinder::extendScale`` does; OpenSim wrap objects read from a file:
  their centre elementwise, a ``WrapCylinder``'s radius by that mean and its length
  by ``|S e_z|``, a ``WrapEllipsoid``'s semi-axes by ``|S e_i|``, a ``WrapSphere``'s
  radius by the mean factor;
* moving path points (``MovingPathPoint``): their frame's offset elementwise and each
  location function wrapped in a ``MultiplierFunction`` by the factor of its axis
  (``MovingPathPoint::scale``);
* mass properties as ``Body::scaleInertialProperties``: the mass centre
  elementwise; with ``preserve_mass_distribution=False`` the mass by
  ``|s_x s_y s_z|``; the inertia by ``s²`` (times the mass ratio) for uniform
  factors, and otherwise by OpenSim's cylinder approximation (axis along the
  smallest principal diagonal term); with ``total_mass`` every mass is then
  rescaled so that the masses sum to it;
* each muscle's ``l_opt`` and ``l_ts`` by ``L_scaled / L_unscaled`` of its MTU
  length at the default pose (``Muscle::extendPostScale``).

Departures from OpenSim
-----------------------
* A welded segment's whole ``offset`` is scaled by its parent's factors (its
  joint point is taken at its own origin, as in OpenSim models whose child
  offset frames sit at the body origin, e.g. ``wrist.osim``); for a hinged
  segment the joint point is its last hinge's point. carpus keeps only the
  composed offset, so a file whose child offset frames are off the body origin
  scales differently from OpenSim when the factors differ between the bodies.
* Hinge axes and cylinder axes keep their directions (OpenSim does the same:
  frame orientations are not scaled).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from carpus._types import FloatArray
from carpus.errors import SpecError
from carpus.geometry import functions as fn
from carpus.spec import (
    MarkerSpec,
    ModelSpec,
    MovingPathPointSpec,
    MuscleSpec,
    OsimWrapEllipsoidSpec,
    OsimWrapSphereSpec,
    PathPointSpec,
    PointPathSpec,
    SegmentSpec,
    WrapCylinderSpec,
)

__all__ = ["scale", "scale_factors", "scale_inertia"]

Factor = float | Sequence[float]


def scale_factors(spec: ModelSpec, factors: Mapping[str, Factor]) -> dict[str, FloatArray]:
    """Checked per-axis factors ``(3,)`` of every segment of ``spec`` (1 where not given).

    Raises
    ------
    SpecError
        For an unknown segment name (listing the valid ones), or a factor that is
        not a positive finite number or three of them.
    """
    names = [s.name for s in spec.segments]
    out = {n: np.ones(3) for n in names}
    for name, value in factors.items():
        if name not in out:
            raise SpecError(f"scale factor for unknown segment {name!r}; segments: {', '.join(names)}")
        try:
            v = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise SpecError(f"scale factor of segment {name!r} must be numeric; got {value!r}") from None
        if v.ndim == 0:
            v = np.full(3, float(v))
        if v.shape != (3,):
            raise SpecError(f"scale factor of segment {name!r} must be one number or three; got {value!r}")
        if not np.all(np.isfinite(v)) or np.any(v <= 0):
            raise SpecError(f"scale factor of segment {name!r} must be finite and > 0; got {value!r}")
        out[name] = v
    return out


def scale_inertia(
    mass: float, inertia: FloatArray, s: FloatArray, *, scale_mass: bool
) -> tuple[float, FloatArray]:
    """OpenSim's ``Body::scaleInertialProperties`` for factors ``s`` (3,).

    Parameters
    ----------
    mass : float
        kg, before scaling.
    inertia : (3, 3) kg m^2
        About the mass centre, in the segment frame.
    s : (3,)
        Per-axis factors.
    scale_mass : bool
        Multiply the mass by ``|s_x s_y s_z|`` (OpenSim's ``!preserveMassDist``).

    Returns
    -------
    mass : float
        kg.
    inertia : (3, 3) kg m^2
        Uniform factors: ``I s²`` (times the mass ratio). Otherwise the body is
        taken as a cylinder about the axis of the smallest diagonal term, its
        radius and length are recovered from the diagonal, scaled and the diagonal
        recomputed; off-diagonal terms ``I_pq`` are multiplied by ``s_p s_q``
        (and the mass ratio), as OpenSim 4.6 does. A zero mass gives a zero inertia.
    """
    m0 = float(mass)
    i = np.array(inertia, dtype=np.float64)
    a = np.abs(s)
    ratio = float(a[0] * a[1] * a[2])
    m = m0 * ratio if scale_mass else m0
    if m <= np.finfo(float).eps:
        return m, np.zeros((3, 3))
    if np.isclose(a[0], a[1], rtol=1e-12, atol=0) and np.isclose(a[0], a[2], rtol=1e-12, atol=0):
        if scale_mass:
            i *= ratio
        return m, i * s[0] * s[0]
    axis = int(np.argmin(np.abs(np.diag(i))))
    smallest = abs(i[axis, axis])
    radius = np.sqrt(2.0 * smallest / m0)
    oa = 1 if axis == 0 else 0
    length = np.sqrt(12.0 * (i[oa, oa] - 0.25 * m0 * radius * radius) / m0)
    length *= s[axis]
    others = [k for k in range(3) if k != axis]
    rad_sqr = radius * s[others[0]] * radius * s[others[1]]
    for k in range(3):
        i[k, k] = 0.5 * m * rad_sqr if k == axis else m * length * length / 12.0 + 0.25 * m * rad_sqr
    for p, q in ((0, 1), (0, 2), (1, 2)):
        f = s[p] * s[q] * (ratio if scale_mass else 1.0)
        i[p, q] *= f
        i[q, p] *= f
    return m, i


def _mul(a: Any, s: FloatArray) -> tuple[float, float, float]:
    return tuple(float(v) for v in np.asarray(a, dtype=np.float64) * s)  # type: ignore[return-value]


def _scale_segment(seg: SegmentSpec, s: FloatArray, s_parent: FloatArray, scale_mass: bool) -> SegmentSpec:
    r = np.asarray(seg.rotation, dtype=np.float64)
    o = np.asarray(seg.offset, dtype=np.float64)
    hinges = []
    for h in seg.hinges:
        new = dataclasses.replace(h, point=_mul(h.point, s_parent))
        if h.kind == "translation":
            axis = np.asarray(h.axis, dtype=np.float64)
            k = float(axis @ s_parent / np.linalg.norm(axis))
            if h.function is not None:
                new = dataclasses.replace(new, function=fn.Multiplier(function=h.function, scale=k))
            else:
                new = dataclasses.replace(new, ratio=h.ratio * k)
        hinges.append(new)
    anchor = np.asarray(seg.hinges[-1].point, dtype=np.float64) if seg.hinges else o
    child_part = r.T @ (anchor - o)  # the joint point in the segment frame (child offset frame)
    offset = anchor * s_parent - r @ (child_part * s)
    mass, inertia = scale_inertia(seg.mass, np.asarray(seg.inertia, float), s, scale_mass=scale_mass)
    return dataclasses.replace(
        seg,
        hinges=hinges,
        offset=tuple(float(v) for v in offset),
        mass=mass,
        com=_mul(seg.com, s),
        inertia=tuple(tuple(float(v) for v in row) for row in inertia),
    )


def _cylinder_radius_factor(c: WrapCylinderSpec, s: FloatArray) -> float:
    z = np.asarray(c.axis, dtype=np.float64)
    z = z / np.linalg.norm(z)
    side = np.asarray(c.side, dtype=np.float64)
    x = side - (side @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return 0.5 * (float(np.linalg.norm(s * x)) + float(np.linalg.norm(s * y)))


def scale(
    spec: ModelSpec,
    factors: Mapping[str, Factor],
    *,
    preserve_mass_distribution: bool = False,
    total_mass: float | None = None,
) -> ModelSpec:
    """A copy of ``spec`` scaled to a subject by per-segment factors.

    Parameters
    ----------
    spec : ModelSpec
        The generic model; it is not modified.
    factors : mapping of str to float or 3 floats
        Segment name → one factor or ``(s_x, s_y, s_z)`` along that segment's axes
        (dimensionless, > 0). Segments not named keep factor 1.
    preserve_mass_distribution : bool
        OpenSim's ScaleTool option: True keeps the masses (the inertias still
        scale with the geometry); False (default, as ``Model::scale``) multiplies
        each mass by ``|s_x s_y s_z|``.
    total_mass : float, optional
        kg; if given, every mass is then multiplied by one factor so that they sum
        to it (ScaleTool's subject mass).

    Returns
    -------
    ModelSpec
        Scaled geometry, mass properties, and ``l_opt``/``l_ts`` with their ratio
        to the MTU length at the default pose kept.

    Raises
    ------
    SpecError
        For an unknown segment, a non-positive factor or a non-positive total mass.
    """
    from carpus.compiler import compile
    from carpus.geometry.paths import length

    s = scale_factors(spec, factors)
    if total_mass is not None and not (np.isfinite(total_mass) and total_mass > 0):
        raise SpecError(f"total_mass must be finite and > 0; got {total_mass!r}")
    ones = np.ones(3)
    segments = [
        _scale_segment(seg, s[seg.name], s[seg.parent] if seg.parent is not None else ones,
                       not preserve_mass_distribution)
        for seg in spec.segments
    ]
    if total_mass is not None:
        now = sum(seg.mass for seg in segments)
        if now <= 0:
            raise SpecError("total_mass needs a model with a positive mass")
        k = total_mass / now
        segments = [
            dataclasses.replace(seg, mass=seg.mass * k,
                                inertia=tuple(tuple(float(v) * k for v in row) for row in seg.inertia))
            for seg in segments
        ]
    cylinders = [
        dataclasses.replace(c, point=_mul(c.point, s[c.segment]),
                            radius=c.radius * _cylinder_radius_factor(c, s[c.segment]))
        if c.segment in s else c
        for c in spec.wrap_cylinders
    ]
    markers = [MarkerSpec(k.name, k.segment, _mul(k.position, s[k.segment])) if k.segment in s else k
               for k in spec.markers]
    wrap_objects = [_scale_osim_wrap(w, s[w.segment]) if w.segment in s else w for w in spec.osim_wrap_objects]
    frames = [dataclasses.replace(f, origin=_mul(f.origin, s[f.segment])) if f.segment in s else f
              for f in spec.frames]
    geometry = dataclasses.replace(spec, segments=segments, wrap_cylinders=cylinders, markers=markers,
                                   osim_wrap_objects=wrap_objects, frames=frames,
                                   muscles=[_scale_path(m, s) for m in spec.muscles])
    if not spec.muscles:
        return geometry
    before = compile(spec)
    after = compile(geometry)
    ratio = length(after, after.coordinate_default) / length(before, before.coordinate_default)
    muscles = [
        dataclasses.replace(m, optimal_fiber_length=m.optimal_fiber_length * float(k),
                            tendon_slack_length=m.tendon_slack_length * float(k))
        for m, k in zip(geometry.muscles, ratio, strict=True)
    ]
    return dataclasses.replace(geometry, muscles=muscles)


def _scale_osim_wrap(w: Any, s: FloatArray) -> Any:
    """OpenSim's ``WrapObject`` scaling: the centre by the segment factors, the size by the
    factors seen along the object's own axes (``|axis * s|``)."""
    axes = np.asarray(w.rotation, dtype=np.float64)  # columns: the object's axes in the segment frame
    along = np.linalg.norm(axes * s[:, None], axis=0)
    translation = _mul(w.translation, s)
    if isinstance(w, WrapCylinderSpec):
        return dataclasses.replace(w, translation=translation, radius=w.radius * 0.5 * float(along[0] + along[1]),
                                   length=w.length * float(along[2]))
    if isinstance(w, OsimWrapSphereSpec):
        return dataclasses.replace(w, translation=translation, radius=w.radius * float(np.sum(s)) / 3.0)
    if isinstance(w, OsimWrapEllipsoidSpec):
        return dataclasses.replace(w, translation=translation, dimensions=_mul(w.dimensions, along))
    raise SpecError(f"wrap object {w.name!r}: cannot scale a {type(w).__name__}")


def _scale_moving(p: MovingPathPointSpec, s: FloatArray) -> MovingPathPointSpec:
    """OpenSim's ``MovingPathPoint`` scaling: its frame's offset by the segment factors, and each
    location function (constants too: OpenSim's points always name a coordinate) times the
    factor of its own axis (OpenSim applies the segment's x, y, z factors to the functions
    as they stand, unrotated)."""
    functions = tuple(
        None if f is None else fn.Multiplier(function=f.function, scale=f.scale * float(k))
        if isinstance(f, fn.Multiplier) else fn.Multiplier(function=f, scale=float(k))
        for f, k in zip(p.functions, s, strict=True)
    )
    return dataclasses.replace(p, position=_mul(p.position, s), functions=functions)  # type: ignore[arg-type]


def _scale_path(m: MuscleSpec, s: Mapping[str, FloatArray]) -> MuscleSpec:
    if not isinstance(m.path, PointPathSpec):
        return m
    points = [
        p if p.segment not in s
        else _scale_moving(p, s[p.segment]) if isinstance(p, MovingPathPointSpec)
        else PathPointSpec(p.segment, _mul(p.position, s[p.segment]), p.name, p.condition)
        for p in m.path.points
    ]
    return dataclasses.replace(m, path=dataclasses.replace(m.path, points=points))

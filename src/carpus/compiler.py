"""Spec to model: :func:`compile` validates a :class:`carpus.spec.ModelSpec` and builds
the frozen :class:`carpus.model.Model`.

This is the one place where names become indices and tuples become read-only arrays.
It sits above :mod:`carpus.geometry`, :mod:`carpus.muscles` and
:mod:`carpus.activation` in the layer order (it compiles the path sets and checks the
muscles' curve and activation objects) and below everything that loads a model
(:mod:`carpus.models`, :mod:`carpus.io`). The model itself (:mod:`carpus.model`)
re-checks shapes and ranges in ``Model.__post_init__``, so :func:`carpus.edit` and
``dataclasses.replace`` are held to the same rules.

Named frames (:class:`carpus.spec.FrameSpec`) and postures
(:class:`carpus.spec.PostureSpec`) are compiled here too: a posture's direction is
carried from its frame into the world frame at the reference pose (its frame must sit
on a segment welded to the ground) and normalised.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from carpus._readonly import frozen
from carpus.activation.dynamics import AbstractActivation
from carpus.errors import SpecError, unknown
from carpus.geometry.functions import AbstractMultiFunction
from carpus.geometry.paths import compile_paths
from carpus.model import (
    FloatArray,
    Model,
    _check_inertia,
    _check_muscle,
    _index,
    _nonnegative,
    _unique,
    _unit,
    _vec,
)
from carpus.muscles.curves import CurveSet
from carpus.physiology import MusclePhysiology
from carpus.spec import (
    ModelSpec,
    MovingPathPointSpec,
    MuscleSpec,
    PointPathSpec,
    PolynomialPathSpec,
)

__all__ = ["compile"]


def _non_finite(value: Any, where: str, seen: set[int]) -> str | None:
    """The first non-finite number inside ``value`` (spec dataclasses, carpus functions,
    sequences, arrays), as ``"where: value"``; None if all are finite."""
    if isinstance(value, bool | str | type(None)):
        return None
    if isinstance(value, int | float | np.integer | np.floating):
        return None if np.isfinite(value) else f"{where} = {value!r}"
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "fc" and not np.all(np.isfinite(value)):
            k = tuple(np.argwhere(~np.isfinite(value))[0])
            return f"{where}[{', '.join(map(str, k))}] = {value[k]!r}"
        return None
    if id(value) in seen:
        return None
    seen.add(id(value))
    if isinstance(value, list | tuple):
        for k, v in enumerate(value):
            label = getattr(v, "name", None) if dataclasses.is_dataclass(v) else None
            found = _non_finite(v, f"{where}[{label!r}]" if label else f"{where}[{k}]", seen)
            if found:
                return found
        return None
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        module = type(value).__module__
        if not module.startswith(("carpus.spec", "carpus.geometry")):
            return None  # muscle curves, activation, passive moments: checked by their own classes
        for f in dataclasses.fields(value):
            if f.name in ("osim_properties", "description", "citation"):
                continue
            found = _non_finite(getattr(value, f.name), f"{where}.{f.name}".lstrip("."), seen)
            if found:
                return found
    return None


def _zero_length_pieces(spec: ModelSpec) -> None:
    """Refuse a path of zero length whatever the pose: all its points fixed at one place
    on one segment (its length, and so its fibre and tendon lengths, would be 0).

    A zero-length piece inside a path (two neighbours at one place on one segment) is
    kept: OpenSim keeps it too, with no length and no force (it skips pieces whose two
    ends are on one body), and carpus gives the same lengths and moment arms.
    """
    for m in spec.muscles:
        if not isinstance(m.path, PointPathSpec) or len(m.path.points) < 2:
            continue
        pts = m.path.points
        if any(isinstance(p, MovingPathPointSpec) for p in pts) or m.path.wraps or m.path.osim_wraps:
            continue
        first = np.asarray(pts[0].position, float)
        if all(p.segment == pts[0].segment
               and float(np.linalg.norm(np.asarray(p.position, float) - first)) < 1e-12
               for p in pts):
            names = ", ".join(f"{k} ({p.name or '-'})" for k, p in enumerate(pts))
            raise SpecError(f"muscle {m.name!r}: the path has zero length at every pose: points "
                            f"{names} are all at {tuple(map(float, first))} on {pts[0].segment!r}")


def _all_unique(spec: ModelSpec) -> None:
    """Names unique within every kind the spec holds (beyond those compiled below)."""
    _unique([w.name for w in spec.osim_wrap_objects], "OpenSim wrap object")
    for m in spec.muscles:
        if isinstance(m.path, PointPathSpec):
            named = [p.name for p in m.path.points if p.name]
            seen: set[str] = set()
            for n in named:
                if n in seen:
                    raise SpecError(f"muscle {m.name!r}: duplicate path point name {n!r}")
                seen.add(n)


def _hinge_arguments(segment: str, h: Any, all_index: Mapping[str, int]) -> tuple[int, ...]:
    """The coordinate indices of a hinge driven by several coordinates (empty: one or none)."""
    names = tuple(getattr(h, "coordinates", ()) or ())
    if not names:
        if isinstance(h.function, AbstractMultiFunction):
            raise SpecError(f"segment {segment!r}: a hinge's function of several coordinates "
                            "needs its coordinates (HingeSpec.coordinates)")
        return ()
    if h.coordinate is not None:
        raise SpecError(f"segment {segment!r}: a hinge takes coordinate or coordinates, not both")
    for n in names:
        if n not in all_index:
            raise SpecError(f"segment {segment!r}: hinge uses unknown coordinate {n!r}")
    if not isinstance(h.function, AbstractMultiFunction):
        raise SpecError(f"segment {segment!r}: a hinge of coordinates {names} needs a function of "
                        f"several coordinates; got {type(h.function).__name__}")
    if h.function.n_arguments != len(names):
        raise SpecError(f"segment {segment!r}: the hinge function takes {h.function.n_arguments} "
                        f"arguments but the hinge names {len(names)} coordinates {names}")
    return tuple(all_index[n] for n in names)


def _segment_order(spec: ModelSpec) -> list[int]:
    """Indices of ``spec.segments`` with every parent before its children."""
    names = [s.name for s in spec.segments]
    by_name = {n: i for i, n in enumerate(names)}
    for s in spec.segments:
        if s.parent is not None and s.parent not in by_name:
            raise SpecError(f"segment {s.name!r}: unknown parent segment {s.parent!r}")
    order: list[int] = []
    placed: set[str] = set()
    pending = list(range(len(names)))
    while pending:
        progressed = False
        for i in list(pending):
            parent = spec.segments[i].parent
            if parent is None or parent in placed:
                order.append(i)
                placed.add(names[i])
                pending.remove(i)
                progressed = True
        if not progressed:
            loop = ", ".join(names[i] for i in pending)
            raise SpecError(f"segments form a loop: {loop}")
    return order


def _coupler_order(spec: ModelSpec, names: tuple[str, ...]) -> list[str]:
    """Dependent coordinates in an order where each one's independent is already known."""
    deps: dict[str, str] = {}
    for c in spec.couplers:
        for role, n in (("dependent", c.dependent), ("independent", c.independent)):
            if n not in names:
                raise SpecError(f"coupler of {c.dependent!r}: unknown {role} coordinate {n!r}")
        if c.dependent in deps:
            raise SpecError(f"coordinate {c.dependent!r} is coupled twice")
        if c.function is None:
            raise SpecError(f"coupler of {c.dependent!r}: a function is required")
        deps[c.dependent] = c.independent
    order: list[str] = []
    while len(order) < len(deps):
        ready = [d for d, i in deps.items() if d not in order and (i not in deps or i in order)]
        if not ready:
            raise SpecError(f"coordinate couplers form a loop: {', '.join(sorted(deps))}")
        order.extend(ready)
    return order


def _physiology(muscles: list[MuscleSpec], names: tuple[str, ...]) -> MusclePhysiology:
    """The compiled :class:`MusclePhysiology` of ``muscles``, their objects' types checked."""
    try:
        from carpus.muscles.fiber_dynamics import AbstractFiberVelocity
    except ImportError:  # the fibre-velocity rules are optional
        AbstractFiberVelocity = None  # type: ignore[assignment,misc]
    for m in muscles:
        if m.curves is not None and not isinstance(m.curves, CurveSet):
            raise SpecError(f"muscle {m.name!r}: curves must be a CurveSet or None; "
                            f"got {type(m.curves).__name__}")
        if m.activation is not None and not isinstance(m.activation, AbstractActivation):
            raise SpecError(f"muscle {m.name!r}: activation must be an AbstractActivation or "
                            f"None; got {type(m.activation).__name__}")
        if m.fiber_velocity is not None and (
                AbstractFiberVelocity is None or not isinstance(m.fiber_velocity,
                                                               AbstractFiberVelocity)):
            raise SpecError(f"muscle {m.name!r}: fiber_velocity must be an "
                            f"AbstractFiberVelocity or None; got {type(m.fiber_velocity).__name__}")
        if not isinstance(m.rigid_tendon, bool | np.bool_):
            raise SpecError(f"muscle {m.name!r}: rigid_tendon must be a bool; "
                            f"got {m.rigid_tendon!r}")
        if not isinstance(m.osim_class, str):
            raise SpecError(f"muscle {m.name!r}: osim_class must be a str; got {m.osim_class!r}")
        _nonnegative(m.fiber_damping, f"muscle {m.name!r} fiber_damping")
    phys = MusclePhysiology(
        names=names,
        osim_class=tuple(m.osim_class for m in muscles),
        curves=tuple(m.curves for m in muscles),
        fiber_velocity=tuple(m.fiber_velocity for m in muscles),
        activation=tuple(m.activation for m in muscles),
        rigid_tendon=np.array([bool(m.rigid_tendon) for m in muscles], bool),
        fiber_damping=np.array([float(m.fiber_damping) for m in muscles]),
    )
    return phys


def compile(spec: ModelSpec) -> Model:
    """Validate ``spec`` and build a frozen :class:`Model`.

    Parameters
    ----------
    spec : ModelSpec
        The name-based description (SI units, radians).

    Returns
    -------
    Model
        Arrays in SI units and radians, read-only, with name-to-index maps.

    Raises
    ------
    SpecError
        Naming the offending item: a non-finite number anywhere in the spec (with
        where it is); a duplicate name of any kind (coordinates, segments, muscles,
        markers, wrap cylinders and OpenSim wrap objects, a path's point names);
        unknown segment, coordinate, muscle or cylinder name; zero-length axis;
        negative length, mass or force; an inertia that is not symmetric or has a
        negative principal moment (OpenSim's triangle inequality is the ``.osim``
        reader's check: a carpus segment may be a one-axis rotor); a path piece of zero length (two fixed points at one place on one
        segment); a path with fewer than two points; a loop in the segment tree.
    """
    if not isinstance(spec, ModelSpec):
        raise SpecError(f"compile takes a ModelSpec; got {type(spec).__name__}")
    found = _non_finite(spec, "", set())
    if found:
        raise SpecError(f"model {spec.name!r}: a parameter is not finite: {found}")
    _all_unique(spec)
    all_names = _unique([c.name for c in spec.coordinates], "coordinate")
    dependents = _coupler_order(spec, all_names)
    coord_specs = [c for c in spec.coordinates if c.name not in dependents] + [
        next(c for c in spec.coordinates if c.name == d) for d in dependents
    ]
    all_names = tuple(c.name for c in coord_specs)
    all_index = _index(all_names)
    n_ind = len(all_names) - len(dependents)
    coord_names = all_names[:n_ind]
    coord_index = _index(coord_names)
    by_dep = {c.dependent: c for c in spec.couplers}
    ranges = []
    for c in coord_specs:
        if c.kind not in ("rotational", "translational"):
            raise SpecError(
                f"coordinate {c.name!r}: kind must be 'rotational' or 'translational'; got {c.kind!r}"
            )
    for c in coord_specs[:n_ind]:
        lo, hi = _vec(c.range, f"coordinate {c.name!r} range", (2,))
        if lo > hi:
            raise SpecError(f"coordinate {c.name!r}: range min {lo} > max {hi}")
        ranges.append((lo, hi))

    _unique([s.name for s in spec.segments], "segment")
    order = _segment_order(spec)
    segs = [spec.segments[i] for i in order]
    seg_names = tuple(s.name for s in segs)
    seg_index = _index(seg_names)

    hinge_rows: list[tuple[Any, ...]] = []
    for si, s in enumerate(segs):
        if s.mass < 0 or not np.isfinite(s.mass):
            raise SpecError(f"segment {s.name!r}: mass must be >= 0; got {s.mass!r}")
        _check_inertia(s.name, s.inertia)
        for h in s.hinges:
            arguments = _hinge_arguments(s.name, h, all_index)
            if h.coordinate is not None and h.coordinate not in all_index:
                raise SpecError(
                    f"segment {s.name!r}: hinge uses unknown coordinate {h.coordinate!r}"
                )
            if h.kind not in ("rotation", "translation"):
                raise SpecError(
                    f"segment {s.name!r}: hinge kind must be 'rotation' or 'translation'; "
                    f"got {h.kind!r}"
                )
            if h.coordinate is None and h.function is None:
                raise SpecError(f"segment {s.name!r}: a hinge without coordinate needs a function")
            hinge_rows.append(
                (
                    si,
                    arguments[0] if arguments else -1 if h.coordinate is None
                    else all_index[h.coordinate],
                    float(h.ratio),
                    _unit(h.axis, f"segment {s.name!r} hinge axis ({h.coordinate})"),
                    _vec(h.point, f"segment {s.name!r} hinge point ({h.coordinate})"),
                    h.function,
                    h.kind == "translation",
                    arguments,
                )
            )

    rotations = []
    for s in segs:
        r = _vec(s.rotation, f"segment {s.name!r} rotation", (3, 3))
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
            raise SpecError(f"segment {s.name!r}: rotation is not a proper rotation matrix")
        rotations.append(r)

    muscle_names = _unique([m.name for m in spec.muscles], "muscle")
    for m in spec.muscles:
        _check_muscle(m.name, m.max_isometric_force, m.optimal_fiber_length,
                      m.tendon_slack_length, m.max_contraction_velocity, m.pennation_angle,
                      m.pcsa, m.min_activation, m.max_activation)
        if not isinstance(m.path, PointPathSpec | PolynomialPathSpec):
            raise SpecError(f"muscle {m.name!r}: path must be a PointPathSpec or PolynomialPathSpec")

    _zero_length_pieces(spec)
    cyl_names = _unique([c.name for c in spec.wrap_cylinders], "wrap cylinder")
    for c in spec.wrap_cylinders:
        if c.rule != "carpus":
            raise SpecError(f"wrap cylinder {c.name!r}: wrap_cylinders holds rule 'carpus' "
                            f"cylinders; got rule {c.rule!r} (OpenSim's go in osim_wrap_objects)")
    marker_names = _unique([k.name for k in spec.markers], "marker")
    for k in spec.markers:
        if k.segment not in seg_index:
            raise SpecError(f"marker {k.name!r}: unknown segment {k.segment!r}")

    for p in spec.passive_moments:
        cname = getattr(p, "coordinate", None)
        if cname not in coord_index:
            raise SpecError(f"passive moment {type(p).__name__}: unknown coordinate {cname!r}")

    paths = compile_paths(spec, all_index, seg_index, coord_index)
    frames = _frames(spec, seg_index)
    postures = _postures(spec, seg_index, frames, [segs[i].hinges for i in range(len(segs))],
                         [s.parent for s in segs], rotations)

    h = hinge_rows
    return Model(
        name=spec.name,
        description=spec.description,
        citation=spec.citation,
        coordinate_names=coord_names,
        coordinate_index=coord_index,
        coordinate_range=frozen(ranges).reshape(len(coord_names), 2),
        coordinate_default=frozen([c.default for c in coord_specs[:n_ind]]),
        coordinate_locked=frozen([c.locked for c in coord_specs[:n_ind]], bool),
        coordinate_description=tuple(c.description for c in coord_specs[:n_ind]),
        coordinate_rotational=frozen([c.kind == "rotational" for c in coord_specs[:n_ind]], bool),
        all_coordinate_names=all_names,
        coupler_dependent=frozen([all_index[d] for d in dependents], np.int64),
        coupler_independent=frozen([all_index[by_dep[d].independent] for d in dependents], np.int64),
        coupler_functions=tuple(by_dep[d].function for d in dependents),
        segment_names=seg_names,
        segment_index=seg_index,
        segment_parent=frozen(
            [-1 if s.parent is None else seg_index[s.parent] for s in segs], np.int64
        ),
        segment_offset=frozen([_vec(s.offset, f"segment {s.name!r} offset") for s in segs]),
        segment_rotation=frozen(rotations).reshape(len(segs), 3, 3),
        segment_mass=frozen([s.mass for s in segs]),
        segment_com=frozen([_vec(s.com, f"segment {s.name!r} com") for s in segs]).reshape(
            len(segs), 3
        ),
        segment_inertia=frozen(
            [_vec(s.inertia, f"segment {s.name!r} inertia", (3, 3)) for s in segs]
        ).reshape(len(segs), 3, 3),
        hinge_segment=frozen([r[0] for r in h], np.int64),
        hinge_coordinate=frozen([r[1] for r in h], np.int64),
        hinge_ratio=frozen([r[2] for r in h]),
        hinge_function=tuple(r[5] for r in h),
        hinge_arguments=tuple(r[7] for r in h),
        hinge_translation=frozen([r[6] for r in h], bool),
        hinge_axis=frozen([r[3] for r in h]).reshape(len(h), 3),
        hinge_point=frozen([r[4] for r in h]).reshape(len(h), 3),
        muscle_names=muscle_names,
        muscle_index=_index(muscle_names),
        max_isometric_force=frozen([m.max_isometric_force for m in spec.muscles]),
        optimal_fiber_length=frozen([m.optimal_fiber_length for m in spec.muscles]),
        tendon_slack_length=frozen([m.tendon_slack_length for m in spec.muscles]),
        pennation_angle=frozen([m.pennation_angle for m in spec.muscles]),
        max_contraction_velocity=frozen([m.max_contraction_velocity for m in spec.muscles]),
        pcsa=frozen([np.nan if m.pcsa is None else m.pcsa for m in spec.muscles]),
        min_activation=frozen([m.min_activation for m in spec.muscles]),
        max_activation=frozen([m.max_activation for m in spec.muscles]),
        curve_family=tuple(m.curve_family for m in spec.muscles),
        wrap_cylinder_names=cyl_names,
        wrap_cylinder_index=_index(cyl_names),
        marker_names=marker_names,
        marker_index=_index(marker_names),
        marker_segment=frozen([seg_index[k.segment] for k in spec.markers], np.int64),
        marker_position=frozen(
            [_vec(k.position, f"marker {k.name!r} position") for k in spec.markers]
        ).reshape(len(marker_names), 3),
        paths=paths,
        passive_moments=tuple(spec.passive_moments),
        gravity=frozen(_vec(spec.gravity, "gravity")),
        physiology=_physiology(spec.muscles, muscle_names),
        frame_names=frames[0],
        frame_index=_index(frames[0]),
        frame_segment=frozen(frames[1], np.int64),
        frame_axes=frozen(frames[2]).reshape(len(frames[0]), 3, 3),
        frame_origin=frozen(frames[3]).reshape(len(frames[0]), 3),
        posture_names=postures[0],
        posture_index=_index(postures[0]),
        posture_direction=frozen(postures[1]).reshape(len(postures[0]), 3),
        gravity_posture=spec.gravity_posture,
    )


def _frames(spec: ModelSpec, seg_index: Mapping[str, int]
            ) -> tuple[tuple[str, ...], list[int], list[FloatArray], list[FloatArray]]:
    """Names, segment indices, axes (rows) and origins of the spec's named frames."""
    names = _unique([f.name for f in spec.frames], "frame")
    segments, axes, origins = [], [], []
    for f in spec.frames:
        if f.segment not in seg_index:
            raise unknown(f"segment of frame {f.name!r}", f.segment, seg_index)
        a = _vec(f.axes, f"frame {f.name!r} axes", (3, 3))
        if not np.allclose(a @ a.T, np.eye(3), atol=1e-9) or np.linalg.det(a) < 0:
            raise SpecError(f"frame {f.name!r}: axes must be the rows of a proper rotation "
                            f"(orthonormal, right-handed); got {a.tolist()}")
        segments.append(seg_index[f.segment])
        axes.append(a)
        origins.append(_vec(f.origin, f"frame {f.name!r} origin"))
    return names, segments, axes, origins


def _postures(spec: ModelSpec, seg_index: Mapping[str, int], frames: tuple[Any, ...],
              hinges: list[Any], parents: list[str | None], rotations: list[FloatArray]
              ) -> tuple[tuple[str, ...], list[FloatArray]]:
    """Names and world unit directions (reference pose) of the spec's named postures."""
    names = _unique([p.name for p in spec.postures], "posture")
    frame_index = _index(frames[0])
    directions = []
    for p in spec.postures:
        d = _vec(p.direction, f"posture {p.name!r} direction")
        if p.frame is not None:
            if p.frame not in frame_index:
                if not frames[0]:
                    raise SpecError(f"posture {p.name!r}: frame {p.frame!r} is unknown; the "
                                    "model has no named frames (ModelSpec.frames)")
                raise unknown(f"frame of posture {p.name!r}", p.frame, frames[0])
            k = frame_index[p.frame]
            d = frames[2][k].T @ d  # frame -> segment
            s: int | None = frames[1][k]
            while s is not None:  # segment -> world, through welded parents only
                if hinges[s]:
                    raise SpecError(f"posture {p.name!r}: frame {p.frame!r} moves with the "
                                    f"coordinates (segment {list(seg_index)[s]!r} or a parent has "
                                    "a joint); a posture's frame must be welded to the ground")
                d = rotations[s] @ d
                s = None if parents[s] is None else seg_index[parents[s]]  # type: ignore[index]
        n = float(np.linalg.norm(d))
        if n < 1e-12:
            raise SpecError(f"posture {p.name!r}: direction has zero length: {tuple(p.direction)}")
        # a direction already of unit length (to 1e-12) is kept bit for bit
        directions.append(d if abs(n - 1.0) <= 1e-12 else d / n)
    if spec.gravity_posture is not None and spec.gravity_posture not in names:
        if not names:
            raise SpecError(f"gravity_posture {spec.gravity_posture!r}: the model has no named "
                            "postures (ModelSpec.postures)")
        raise unknown("gravity_posture", spec.gravity_posture, names)
    return names, directions


"""Write carpus models as MuJoCo MJCF files (bodies, hinges, sites, spatial tendons).

``write_mjcf(spec, path)`` gives a model MuJoCo loads, with the same kinematics and the
same muscle-tendon paths, for comparing carpus with MuJoCo (``benchmarks/bench_mujoco.py``)
or for using a carpus model there:

* each segment becomes a ``body`` at its reference pose (``pos``, ``quat`` from the
  spec's ``offset`` and ``rotation``), with its mass properties (``inertial``; a
  massless segment gets a tiny mass, as MuJoCo requires one for a moving body);
* each hinge becomes a ``hinge`` (rotation) or ``slide`` (translation) ``joint`` named
  after its coordinate, its axis and point moved into the body frame (MuJoCo applies a
  body's joints in order about axes given at the reference pose, as carpus's product of
  exponentials does);
* each muscle becomes a spatial ``tendon`` over ``site``\\ s at its path points and,
  on a wrapped path piece, a ``cylinder`` geom with a ``sidesite`` on the carpus
  ``side`` (MuJoCo wraps an infinite cylinder by its geodesic on the site's side).

Kinematics and via-point paths are the same in both. Wrapping agrees where both wrap
the same way; the rules differ where carpus's fixed side sends a path that passes a
cylinder on its other side the long way round (MuJoCo leaves it straight, or takes the
other arc): on ``monsabert2018`` with one cylinder per muscle that happens only beyond
|FE| = 70 degrees.

Departures (each a :class:`~carpus.errors.SpecError` naming the item, nothing is
written): a hinge driven by a function other than ``LinearFunction(1, 0)`` or a ratio
other than 1 (an unused OpenSim transform axis, a coordinate-free constant 0, is skipped), a coordinate driving
several hinges, couplers, conditional or moving points, OpenSim wrap objects,
polynomial (surrogate) paths and path pieces with more than one candidate cylinder
(MuJoCo wraps one geom between two sites; Monsabert's "the more constraining of two
cylinders" has no MuJoCo counterpart).

Two documented choices lift two of these refusals (the CLI's ``carpus convert --mjcf``
uses both by default, and says so in one warning line each):

* ``cylinders="first"`` (or a name suffix such as ``"_flex"``): on a path piece with
  several candidate cylinders, only the first (or the one whose name ends in the suffix)
  is written. On ``monsabert2018`` the first is C_flex, so ``"first"`` and ``"_flex"``
  give the model of :func:`carpus.models.variants.with_cylinders` ``(spec, "_flex")``,
  whose tendon lengths MuJoCo reproduces to 1e-12 m (``tests/io/test_mjcf_write.py``).
* ``osim_wraps="approximate"``: OpenSim ``WrapCylinder`` and ``WrapSphere`` objects
  become MuJoCo ``cylinder`` / ``sphere`` geoms at the same place, with a ``sidesite``
  two radii out along the quadrant's axis (none for ``all``). MuJoCo wraps one geom on
  one path piece; of the pieces an OpenSim ``PathWrap`` range allows, the one whose
  chord comes nearest the object (over the default pose and 32 poses spread over the
  coordinate ranges) gets it. ``WrapEllipsoid`` and ``WrapTorus`` have no MuJoCo wrap:
  they are left out (the path is straight past them) and named in a
  :class:`MJCFWarning`. The result is an approximation of OpenSim's heuristic
  wrapping (``docs/osim_wraps.md``), not a copy: on ``arm26.osim`` BICshort (no wrap)
  agrees to 1e-12 m, and the muscles wrapping the TRI cylinder differ where OpenSim's
  finite cylinder, its contact-point rules or the left-out ellipsoids matter (figures in
  ``tests/io/test_mjcf_osim.py``).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any, Literal

import numpy as np
from lxml import etree

from carpus._types import StrPath
from carpus.errors import SpecError
from carpus.io.atomic import atomic_path
from carpus.spec import (
    ModelSpec,
    MovingPathPointSpec,
    OsimWrapSphereSpec,
    PointPathSpec,
    WrapCylinderSpec,
)

__all__ = ["write_mjcf", "mjcf_document", "mujoco_path_geometry", "one_cylinder_per_piece",
           "MJCFWarning", "SIDE_SITE_DISTANCE"]

OsimWrapChoice = Literal["error", "approximate"]


class MJCFWarning(UserWarning):
    """Something of the model was approximated or left out when writing MJCF."""


SIDE_SITE_DISTANCE = 2.0  # sidesite at this many radii from the axis, on the carpus side
_MIN_MASS = 1e-6  # kg; MuJoCo needs a positive mass on a body that moves
_CYLINDER_HALF_LENGTH = 0.5  # m; MuJoCo wraps the infinite cylinder, the length is display only


def _nums(values: Any) -> str:
    return " ".join(repr(float(v)) for v in np.asarray(values, dtype=np.float64).ravel())


def _quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of the rotation matrix ``r`` (half turns included)."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(r).as_quat()
    return np.array([w, x, y, z])


def _direct(h: Any) -> bool:
    """The hinge turns (or slides) by exactly its coordinate's value."""
    from carpus.geometry import functions as fn

    if h.function is None:
        return h.ratio == 1.0
    f = h.function
    return isinstance(f, fn.Linear) and f.slope * h.ratio == 1.0 and f.intercept == 0.0


def _moving_hinges(seg: Any) -> list[Any]:
    """The hinges that move: a coordinate-free constant 0 (an unused OpenSim transform axis)
    does nothing; a non-zero one is a fixed offset MJCF would need as a frame (refused)."""
    from carpus.geometry import functions as fn

    out = []
    for h in seg.hinges:
        if h.coordinate is None and isinstance(h.function, fn.Constant):
            if h.function.c != 0.0:
                raise SpecError(f"write_mjcf: segment {seg.name!r}: a constant {h.kind} of {h.function.c} "
                                "about a joint axis is not written")
            continue
        out.append(h)
    return out


def one_cylinder_per_piece(spec: ModelSpec, choice: str) -> ModelSpec:
    """``spec`` with one candidate cylinder on each path piece that has several.

    Parameters
    ----------
    spec : ModelSpec
    choice : str
        ``"first"``: the first listed candidate; otherwise a name suffix (e.g. ``"_flex"``):
        the one candidate whose name ends in it.

    Returns
    -------
    ModelSpec
        A new spec (``spec`` is not modified); pieces with one candidate are unchanged.

    Raises
    ------
    SpecError
        When ``choice`` is empty, or a suffix matches no candidate or several on a piece.
    """
    import dataclasses

    if not choice:
        raise SpecError("write_mjcf: cylinders must be 'first' or a name suffix such as '_flex'; got ''")
    muscles = []
    for m in spec.muscles:
        wraps = getattr(m.path, "wraps", None)
        if not wraps or all(len(w.cylinders) <= 1 for w in wraps):
            muscles.append(m)
            continue
        new = []
        for w in wraps:
            if len(w.cylinders) <= 1:
                new.append(w)
                continue
            if choice == "first":
                k = 0
            else:
                hits = [i for i, c in enumerate(w.cylinders) if c.endswith(choice)]
                if len(hits) != 1:
                    raise SpecError(f"write_mjcf: muscle {m.name!r}: cylinders={choice!r} matches "
                                    f"{len(hits)} of the candidates {w.cylinders} after point {w.after}")
                k = hits[0]
            cond = None if w.conditions is None else [w.conditions[k]]
            new.append(dataclasses.replace(w, cylinders=[w.cylinders[k]], conditions=cond))
        muscles.append(dataclasses.replace(m, path=dataclasses.replace(m.path, wraps=new)))
    return dataclasses.replace(spec, muscles=muscles)


def _segment_distance(a: np.ndarray, b: np.ndarray, centre: np.ndarray, axis: np.ndarray | None) -> np.ndarray:
    """Smallest distance (m) from the segments ``a``-``b`` (..., 3) to a point, or to a line
    through it along ``axis`` (..., 3), sampled at 33 points along each segment."""
    t = np.linspace(0.0, 1.0, 33)[:, None]
    pts = a[..., None, :] + t * (b - a)[..., None, :]
    d = pts - centre[..., None, :]
    if axis is not None:
        d = d - np.sum(d * axis[..., None, :], axis=-1, keepdims=True) * axis[..., None, :]
    return np.min(np.linalg.norm(d, axis=-1), axis=-1)


def _osim_wrap_plan(spec: ModelSpec) -> tuple[dict[str, dict[int, str]], list[str]]:
    """For ``osim_wraps="approximate"``: per muscle, the path piece (index of its first
    point) that gets each written object, and the messages for what is left out."""
    from carpus.compiler import compile
    from carpus.geometry.kinematics import kinematics

    objects = {o.name: o for o in spec.osim_wrap_objects}
    users = [m for m in spec.muscles if isinstance(m.path, PointPathSpec) and m.path.osim_wraps]
    if not users:
        return {}, []
    model = compile(spec)
    lo, hi = model.coordinate_range[:, 0], model.coordinate_range[:, 1]
    rng = np.random.default_rng(0)
    poses = np.vstack([np.asarray(model.coordinate_default, dtype=np.float64)[None],
                       lo + (hi - lo) * rng.random((32, model.n_dof))])
    kin = kinematics(model, poses)

    def world(segment: str, local: Any) -> np.ndarray:
        i = model.segment(segment)
        return np.einsum("nij,j->ni", kin.rotation[:, i], np.asarray(local, dtype=np.float64)) + kin.translation[:, i]

    plan: dict[str, dict[int, str]] = {}
    left_out: list[str] = []
    for m in users:
        if m.path.wraps:
            raise SpecError(f"write_mjcf: muscle {m.name!r} has both OpenSim and carpus wraps")
        pts = [world(p.segment, p.position) for p in m.path.points]
        pieces: dict[int, str] = {}
        for w in m.path.osim_wraps:
            o = objects.get(w.object)
            if o is None:
                raise SpecError(f"write_mjcf: muscle {m.name!r}: unknown wrap object {w.object!r}")
            if not isinstance(o, (WrapCylinderSpec, OsimWrapSphereSpec)):
                left_out.append(f"{m.name}: {type(o).__name__.removeprefix('Osim').removesuffix('Spec')} {o.name}")
                continue
            if not o.active:
                continue
            n = len(pts)
            first = w.range[0] - 1 if w.range[0] >= 1 else 0
            last = w.range[1] - 1 if w.range[1] >= 1 else n - 1
            first, last = max(0, min(first, n - 1)), max(0, min(last, n - 1))
            candidates = [k for k in range(first, last) if k not in pieces]
            if not candidates:
                left_out.append(f"{m.name}: {o.name} (no free path piece in range {w.range})")
                continue
            rot = np.asarray(o.rotation, dtype=np.float64)
            i = model.segment(o.segment)
            centre = world(o.segment, o.translation)
            axis = (np.einsum("nij,j->ni", kin.rotation[:, i], rot[:, 2])
                    if isinstance(o, WrapCylinderSpec) else None)
            gaps = [float(np.min(_segment_distance(pts[k], pts[k + 1], centre, axis))) for k in candidates]
            pieces[candidates[int(np.argmin(gaps))]] = o.name
        if pieces:
            plan[m.name] = pieces
    return plan, left_out


def _check(spec: ModelSpec, osim_wraps: OsimWrapChoice = "error") -> None:
    from carpus.compiler import compile

    compile(spec)  # names, parents, axes, masses: the spec's own validation first
    if any(seg.name == "world" for seg in spec.segments):
        raise SpecError("write_mjcf: a segment named 'world' clashes with MuJoCo's world body")
    for seg in spec.segments:
        moments = np.linalg.eigvalsh(np.asarray(seg.inertia, dtype=np.float64))
        if np.any(moments) and moments[0] + moments[1] < moments[2] * (1.0 - 1e-9):
            raise SpecError(f"write_mjcf: segment {seg.name!r}: principal moments {moments.tolist()} "
                            "break A + B >= C, which MuJoCo refuses")
    if spec.couplers:
        raise SpecError(f"write_mjcf: coordinate couplers ({', '.join(c.dependent for c in spec.couplers)}) "
                        "have no MJCF counterpart here")
    if osim_wraps not in ("error", "approximate"):
        raise SpecError(f"write_mjcf: osim_wraps must be 'error' or 'approximate'; got {osim_wraps!r}")
    if spec.osim_wrap_objects and osim_wraps == "error":
        used = sorted({m.name for m in spec.muscles if getattr(m.path, "osim_wraps", None)})
        raise SpecError(f"write_mjcf: OpenSim wrap objects ({', '.join(o.name for o in spec.osim_wrap_objects)}) "
                        f"on {', '.join(used) or 'no muscle'} have no exact MJCF counterpart "
                        "(osim_wraps='approximate', CLI --osim-wraps approximate, writes cylinders and spheres)")
    used: dict[str, str] = {}
    for seg in spec.segments:
        for h in _moving_hinges(seg):
            if h.coordinate is None or not _direct(h):
                raise SpecError(f"write_mjcf: segment {seg.name!r}: a hinge must follow its coordinate "
                                "directly (no function, ratio 1)")
            if h.coordinate in used:
                raise SpecError(f"write_mjcf: coordinate {h.coordinate!r} drives hinges of "
                                f"{used[h.coordinate]!r} and {seg.name!r}")
            used[h.coordinate] = seg.name
    for m in spec.muscles:
        if not isinstance(m.path, PointPathSpec):
            raise SpecError(f"write_mjcf: muscle {m.name!r} has a surrogate (polynomial) path")
        for k, p in enumerate(m.path.points):
            if isinstance(p, MovingPathPointSpec) or p.condition is not None:
                raise SpecError(f"write_mjcf: muscle {m.name!r} point {k}: conditional and moving "
                                "points have no MJCF counterpart")
        for w in m.path.wraps:
            if len(w.cylinders) != 1:
                raise SpecError(f"write_mjcf: muscle {m.name!r}: {len(w.cylinders)} candidate cylinders "
                                f"on the path piece after point {w.after}; MuJoCo wraps one")
            if w.conditions is not None and any(c is not None for c in w.conditions):
                raise SpecError(f"write_mjcf: muscle {m.name!r}: wrap conditions have no MJCF counterpart")


def mjcf_document(spec: ModelSpec, *, cylinders: str | None = None,
                  osim_wraps: OsimWrapChoice = "error") -> bytes:
    """The MJCF text of ``spec`` (see the module docstring); raises SpecError first.

    ``cylinders`` (None: refuse several candidates on a piece; ``"first"`` or a name
    suffix: :func:`one_cylinder_per_piece`) and ``osim_wraps`` (``"error"`` or
    ``"approximate"``) are the two documented choices of the module docstring; what
    ``"approximate"`` leaves out is named in one :class:`MJCFWarning`.
    """
    if cylinders is not None:
        spec = one_cylinder_per_piece(spec, cylinders)
    _check(spec, osim_wraps)
    plan, left_out = _osim_wrap_plan(spec) if osim_wraps == "approximate" else ({}, [])
    if left_out:
        warnings.warn(f"write_mjcf: left out (no MuJoCo wrap): {'; '.join(left_out)}", MJCFWarning,
                      stacklevel=2)
    coords = {c.name: c for c in spec.coordinates}
    root = etree.Element("mujoco", model=spec.name)
    etree.SubElement(root, "compiler", angle="radian", autolimits="true")
    etree.SubElement(root, "option", gravity=_nums(spec.gravity))
    world = etree.SubElement(root, "worldbody")
    bodies: dict[str, Any] = {}
    children: dict[str | None, list[Any]] = {}
    for seg in spec.segments:
        children.setdefault(seg.parent, []).append(seg)

    def add(seg: Any, parent_el: Any) -> None:
        r = np.asarray(seg.rotation, dtype=np.float64)
        o = np.asarray(seg.offset, dtype=np.float64)
        if seg.parent is None and not seg.hinges and np.allclose(r, np.eye(3)) and not np.any(o):
            el = parent_el  # the ground segment is the world frame
        else:
            el = etree.SubElement(parent_el, "body", name=seg.name, pos=_nums(o), quat=_nums(_quat(r)))
            mass = max(float(seg.mass), _MIN_MASS)
            inertia = np.asarray(seg.inertia, dtype=np.float64)
            if not np.any(inertia):
                inertia = np.eye(3) * _MIN_MASS * 1e-4
            etree.SubElement(el, "inertial", pos=_nums(seg.com), mass=repr(mass),
                             fullinertia=_nums([inertia[0, 0], inertia[1, 1], inertia[2, 2],
                                                inertia[0, 1], inertia[0, 2], inertia[1, 2]]))
            for h in _moving_hinges(seg):
                c = coords.get(h.coordinate)
                if c is None:
                    raise SpecError(f"write_mjcf: segment {seg.name!r}: unknown coordinate {h.coordinate!r}")
                axis = r.T @ (np.asarray(h.axis, dtype=np.float64) / np.linalg.norm(h.axis))
                point = r.T @ (np.asarray(h.point, dtype=np.float64) - o)
                etree.SubElement(el, "joint", name=h.coordinate,
                                 type="hinge" if h.kind == "rotation" else "slide",
                                 axis=_nums(axis), pos=_nums(point), range=_nums(c.range),
                                 limited="false")
        bodies[seg.name] = el
        for child in children.get(seg.name, []):
            add(child, el)

    for seg in children.get(None, []):
        add(seg, world)
    cylinders = {c.name: c for c in spec.wrap_cylinders}
    for c in spec.wrap_cylinders:
        if c.segment not in bodies:
            raise SpecError(f"write_mjcf: cylinder {c.name!r}: unknown segment {c.segment!r}")
        axis = np.asarray(c.axis, dtype=np.float64)
        axis /= np.linalg.norm(axis)
        side = np.asarray(c.side, dtype=np.float64)
        side = side - (side @ axis) * axis
        if np.linalg.norm(side) < 1e-12:
            raise SpecError(f"write_mjcf: cylinder {c.name!r}: side must not be parallel to the axis")
        side /= np.linalg.norm(side)
        el = bodies[c.segment]
        etree.SubElement(el, "geom", name=c.name, type="cylinder", pos=_nums(c.point),
                         zaxis=_nums(axis), size=_nums([c.radius, _CYLINDER_HALF_LENGTH]),
                         contype="0", conaffinity="0", group="3", mass="0")
        etree.SubElement(el, "site", name=f"{c.name}_side",
                         pos=_nums(np.asarray(c.point) + SIDE_SITE_DISTANCE * c.radius * side))
    written = {name for pieces in plan.values() for name in pieces.values()}
    for o in spec.osim_wrap_objects:
        if o.name not in written:
            continue
        if o.segment not in bodies:
            raise SpecError(f"write_mjcf: wrap object {o.name!r}: unknown segment {o.segment!r}")
        rot = np.asarray(o.rotation, dtype=np.float64)
        centre = np.asarray(o.translation, dtype=np.float64)
        el = bodies[o.segment]
        if isinstance(o, WrapCylinderSpec):
            etree.SubElement(el, "geom", name=o.name, type="cylinder", pos=_nums(centre), quat=_nums(_quat(rot)),
                             size=_nums([o.radius, 0.5 * o.length]), contype="0", conaffinity="0",
                             group="3", mass="0")
        else:
            etree.SubElement(el, "geom", name=o.name, type="sphere", pos=_nums(centre), size=_nums([o.radius]),
                             contype="0", conaffinity="0", group="3", mass="0")
        q = o.quadrant.strip().lower()
        if q != "all" and q.lstrip("+-") in ("x", "y", "z"):
            k = "xyz".index(q.lstrip("+-"))
            if not (isinstance(o, WrapCylinderSpec) and k == 2):  # along a cylinder's axis: no side
                sign = -1.0 if q.startswith("-") else 1.0
                etree.SubElement(el, "site", name=f"{o.name}_side",
                                 pos=_nums(centre + SIDE_SITE_DISTANCE * o.radius * sign * rot[:, k]))
    sides = {e.get("name") for e in root.iter("site")}
    tendons = etree.SubElement(root, "tendon")
    for m in spec.muscles:
        osim_pieces = plan.get(m.name, {})
        wraps = {w.after: w.cylinders[0] for w in m.path.wraps}
        names = []
        for k, p in enumerate(m.path.points):
            if p.segment not in bodies:
                raise SpecError(f"write_mjcf: muscle {m.name!r} point {k}: unknown segment {p.segment!r}")
            name = f"{m.name}_P{k + 1}"
            etree.SubElement(bodies[p.segment], "site", name=name, pos=_nums(p.position))
            names.append(name)
        t = etree.SubElement(tendons, "spatial", name=m.name)
        for k, name in enumerate(names):
            etree.SubElement(t, "site", site=name)
            if k in wraps and k + 1 < len(names):
                cyl = cylinders.get(wraps[k])
                if cyl is None:
                    raise SpecError(f"write_mjcf: muscle {m.name!r}: unknown cylinder {wraps[k]!r}")
                etree.SubElement(t, "geom", geom=cyl.name, sidesite=f"{cyl.name}_side")
            elif k in osim_pieces and k + 1 < len(names):
                g = osim_pieces[k]
                attrs = {"geom": g} | ({"sidesite": f"{g}_side"} if f"{g}_side" in sides else {})
                etree.SubElement(t, "geom", **attrs)
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def write_mjcf(spec: ModelSpec, path: StrPath, *, cylinders: str | None = None,
               osim_wraps: OsimWrapChoice = "error") -> Path:
    """Write ``spec`` as a MuJoCo MJCF file, atomically.

    Parameters
    ----------
    spec : ModelSpec
        Segments with hinges driven 1:1 by their coordinates, point paths with at most
        one cylinder per path piece (e.g. ``monsabert2018`` restricted to one cylinder
        per muscle).
    path : str or os.PathLike
        Destination ``.xml`` file; its folder must exist.
    cylinders : str, optional
        ``"first"`` or a name suffix: one candidate cylinder per path piece
        (:func:`one_cylinder_per_piece`); None refuses pieces with several.
    osim_wraps : {"error", "approximate"}
        OpenSim wrap objects: refused, or written as MuJoCo cylinders and spheres (module
        docstring; ellipsoids and tori left out with an :class:`MJCFWarning`).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    SpecError
        For what MJCF cannot express (see the module docstring).
    CarpusError
        When the file cannot be written.
    """
    target = Path(path)
    text = mjcf_document(spec, cylinders=cylinders, osim_wraps=osim_wraps)
    with atomic_path(target) as tmp:
        tmp.write_bytes(text)
    return target


def mujoco_path_geometry(xml: bytes | str, model: Any, q: Any) -> tuple[Any, Any]:
    """MuJoCo's tendon lengths and moment arms of an MJCF text from :func:`mjcf_document`.

    Needs the ``mujoco`` package (imported here, not by carpus). One
    ``mj_kinematics``, ``mj_comPos``, ``mj_tendon`` per pose.

    Parameters
    ----------
    xml : bytes or str
        The MJCF text.
    model : Model
        The compiled carpus model it was written from (names and order).
    q : (n, n_dof) rad or m
        Poses, carpus coordinate order.

    Returns
    -------
    lengths : (n, n_muscles) m
        ``ten_length``, carpus muscle order.
    moment_arms : (n, n_muscles, n_dof) m
        ``-ten_J`` (``r = -dL/dq``) about the carpus coordinates.
    """
    import mujoco

    mm = mujoco.MjModel.from_xml_string(xml.decode() if isinstance(xml, bytes) else xml)
    d = mujoco.MjData(mm)
    qadr = [mm.joint(n).qposadr[0] for n in model.coordinate_names]
    dadr = [mm.joint(n).dofadr[0] for n in model.coordinate_names]
    tid = [mm.tendon(n).id for n in model.muscle_names]
    poses = np.atleast_2d(np.asarray(q, dtype=np.float64))
    lengths = np.empty((len(poses), len(tid)))
    arms = np.empty((len(poses), len(tid), len(dadr)))
    for k, pose in enumerate(poses):
        d.qpos[qadr] = pose
        mujoco.mj_kinematics(mm, d)
        mujoco.mj_comPos(mm, d)
        mujoco.mj_tendon(mm, d)
        lengths[k] = d.ten_length[tid]
        arms[k] = -_tendon_jacobian(mujoco, mm, d)[tid][:, dadr]
    return lengths, arms


def _tendon_jacobian(mujoco: Any, mm: Any, d: Any) -> np.ndarray:
    """Dense ``(ntendon, nv)`` tendon Jacobian (MuJoCo 3.2+ stores it sparse)."""
    if hasattr(mm, "ten_J_rownnz"):
        dense = np.zeros((mm.ntendon, mm.nv))
        mujoco.mju_sparse2dense(dense, d.ten_J, mm.ten_J_rownnz, mm.ten_J_rowadr, mm.ten_J_colind)
        return dense
    return np.asarray(d.ten_J).reshape(mm.ntendon, mm.nv)

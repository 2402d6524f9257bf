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
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from lxml import etree

from carpus.errors import SpecError
from carpus.io.atomic import atomic_path
from carpus.spec import ModelSpec, MovingPathPointSpec, PointPathSpec

__all__ = ["write_mjcf", "mjcf_document", "mujoco_path_geometry", "SIDE_SITE_DISTANCE"]

StrPath = str | os.PathLike[str]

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


def _check(spec: ModelSpec) -> None:
    from carpus.model import compile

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
    if spec.osim_wrap_objects:
        raise SpecError("write_mjcf: OpenSim wrap objects cannot be written to MJCF")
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


def mjcf_document(spec: ModelSpec) -> bytes:
    """The MJCF text of ``spec`` (see the module docstring); raises SpecError first."""
    _check(spec)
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
    tendons = etree.SubElement(root, "tendon")
    for m in spec.muscles:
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
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def write_mjcf(spec: ModelSpec, path: StrPath) -> Path:
    """Write ``spec`` as a MuJoCo MJCF file, atomically.

    Parameters
    ----------
    spec : ModelSpec
        Segments with hinges driven 1:1 by their coordinates, point paths with at most
        one cylinder per path piece (e.g. ``monsabert2018`` restricted to one cylinder
        per muscle).
    path : str or os.PathLike
        Destination ``.xml`` file; its folder must exist.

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
    text = mjcf_document(spec)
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

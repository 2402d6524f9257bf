"""Write a :class:`~carpus.spec.ModelSpec` as an OpenSim 4 ``.osim`` model.

The file loads in OpenSim 4.6 and, for via-point paths without wraps, gives the
same muscle lengths and moment arms there as in carpus (to rounding, about 1e-12 m;
see ``docs/osim_export.md``).

Mapping
-------
* Segments become ``Body`` elements (mass, mass centre, inertia about the mass
  centre). A segment named ``ground`` without a parent is OpenSim's ``Ground``;
  any other root segment is a body welded (or jointed, if it has hinges) to it.
* A segment's hinge chain (product of exponentials, axes and points in the parent
  frame at the reference pose) is cut into runs that a ``CustomJoint`` can hold:
  up to three translations followed by up to three rotations whose axes pass
  through one point, each set linearly independent. Each run is one
  ``CustomJoint`` whose parent and child ``PhysicalOffsetFrame``\\ s sit at that
  point, oriented like the parent frame; runs after the first are joined by
  massless intermediate bodies named ``<segment>_<k>``. ``TransformAxis``
  functions are ``LinearFunction(ratio, 0)`` or the hinge's own function
  (``SimmSpline``, ``NaturalCubicSpline``, ``PiecewiseLinearFunction``,
  ``PolynomialFunction``, ``MultiplierFunction``, ``Constant``); unused axes are
  completed to an orthogonal basis with ``Constant 0``. A segment without hinges
  gets a ``WeldJoint``.
* A coordinate belongs to the first joint that uses it. Another joint driven by it
  gets a proxy coordinate ``<coordinate>_in_<joint>`` coupled to it by a
  ``CoordinateCouplerConstraint`` with ``LinearFunction(1, 0)``; a coordinate no
  hinge uses gets a massless holder body ``<coordinate>_holder`` so that OpenSim
  has a joint for it. Couplers become ``CoordinateCouplerConstraint``\\ s.
* Muscles become ``Thelen2003Muscle`` (or the OpenSim type named by their
  ``curve_family``) with ``PathPoint``/``ConditionalPathPoint``/``MovingPathPoint``
  (a moving point's offset frame becomes a ``PhysicalOffsetFrame`` of its body);
  markers become a ``MarkerSet``.
* OpenSim wrap objects (read from a file) are written back as they were, with their
  ``PathWrap``\\ s. carpus's own wrap cylinders go through
  :func:`carpus.models.opensim_rules.with_opensim_wraps`: ``WrapCylinder``\\ s whose
  X axis is the carpus ``side`` (``quadrant +x``), of length :data:`CYLINDER_LENGTH`,
  and each wrap a ``PathWrap`` over the path piece it belongs to.

Departures (each reported with an :class:`OsimExportWarning`)
-------------------------------------------------------------
* Wrapping differs: carpus wraps each candidate cylinder of a slot alone and keeps
  the longest path (Goislard de Monsabert 2018), and can restrict a cylinder to a
  coordinate range; OpenSim applies the ``PathWrap``\\ s one after the other and
  has no conditions. The measured difference is in ``docs/osim_export.md``.
* A polynomial (surrogate) path becomes OpenSim 4.5+'s ``FunctionBasedPath`` (its
  length a ``MultivariatePolynomialFunction`` of its coordinates; OpenSim 4.6 then
  gives the same lengths and moment arms, -dL/dq); a joint axis driven by several
  coordinates a ``TransformAxis`` naming them, with its ``MultivariatePolynomialFunction``.
* Passive joint moments are not written.
* A muscle read from a file is written back as the class it was read as, with every
  property the file gave (``MuscleSpec.osim_properties``; fibre damping from
  ``fiber_damping``). Where its own curves, fibre-velocity rule or activation
  differ from what those properties give (edited, or a muscle built in carpus with
  them), the properties derived from the objects
  (:func:`carpus.io.osim_muscles.opensim_properties`) replace the file's; what
  the class cannot hold is named in an :class:`OsimExportWarning`. Other muscles: curve parameters other than F_max, l_opt, l_ts,
  pennation, v_max, the control limits, the fibre damping and Schutte / rigid-tendon
  SimmSpline curves take OpenSim's defaults.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from lxml import etree

from carpus._types import FloatArray, StrPath
from carpus.errors import SpecError
from carpus.geometry import functions as fn
from carpus.io.atomic import atomic_path
from carpus.io.osim import MUSCLE_TYPES
from carpus.io.osim_muscles import (
    RIGID_TENDON_DEFAULT_CURVES,
    SCHUTTE_DEFAULT_CURVES,
    opensim_muscle,
    opensim_properties,
)
from carpus.models.opensim_rules import CYLINDER_LENGTH, with_opensim_wraps
from carpus.muscles.curves import SimmSplineCurve
from carpus.spec import (
    HingeSpec,
    ModelSpec,
    MovingPathPointSpec,
    OsimWrapEllipsoidSpec,
    OsimWrapSphereSpec,
    OsimWrapTorusSpec,
    PointPathSpec,
    PolynomialPathSpec,
    SegmentSpec,
    WrapCylinderSpec,
)

__all__ = ["CYLINDER_LENGTH", "DEFAULT_MUSCLE_TYPE", "OsimExportWarning", "write_osim"]


DEFAULT_MUSCLE_TYPE = "Thelen2003Muscle"
_MIN_ACTIVATION_TYPES = ("Thelen2003Muscle", "Millard2012EquilibriumMuscle")
_THELEN_MIN_ACTIVATION = 0.01  # OpenSim rejects a lower minimum_activation
_POINT_TOL = 1e-12  # m; hinge points closer than this share a CustomJoint


class OsimExportWarning(UserWarning):
    """Part of a carpus model that OpenSim cannot express exactly, or that is not written."""


_INVALID = "\\*+ \t\n/"  # characters OpenSim refuses in component names


def _label(name: str) -> str:
    """A path-point label with OpenSim's invalid characters replaced by ``_``."""
    return "".join("_" if ch in _INVALID else ch for ch in name)


def _check_names(spec: ModelSpec) -> None:
    groups = [("segment", [s.name for s in spec.segments]),
              ("coordinate", [c.name for c in spec.coordinates]),
              ("muscle", [m.name for m in spec.muscles]),
              ("wrap cylinder", [c.name for c in spec.wrap_cylinders]),
              ("marker", [k.name for k in spec.markers])]
    for kind, names in groups:
        for n in names:
            bad = sorted({ch for ch in n if ch in _INVALID})
            if not n or bad:
                raise SpecError(f"{kind} name {n!r} cannot be an OpenSim component name "
                                f"(characters {bad!r} are not allowed)")


def _num(v: float) -> str:
    return format(float(v), ".17g")


def _nums(values: Any) -> str:
    return " ".join(_num(v) for v in np.ravel(np.asarray(values, dtype=np.float64)))


def _sub(parent: Any, tag: str, text: str | None = None, **attrib: str) -> Any:
    el = etree.SubElement(parent, tag, **attrib)
    if text is not None:
        el.text = text
    return el


def xyz_angles(r: FloatArray) -> FloatArray:
    """Body-fixed X-Y-Z angles (rad) of rotation matrix ``r`` (3, 3): ``r = Rx(a) Ry(b) Rz(c)``."""
    b = float(np.arcsin(np.clip(r[0, 2], -1.0, 1.0)))
    if abs(np.cos(b)) > 1e-9:
        a = float(np.arctan2(-r[1, 2], r[2, 2]))
        c = float(np.arctan2(-r[0, 1], r[0, 0]))
    else:  # gimbal lock: put everything in a
        a = float(np.arctan2(r[2, 1], r[1, 1]))
        c = 0.0
    return np.array([a, b, c])


def _complete(axes: list[FloatArray]) -> list[FloatArray]:
    """Extend 0-3 independent unit axes to three independent axes (new ones orthogonal)."""
    out = [a / np.linalg.norm(a) for a in axes]
    if len(out) == 0:
        return [np.eye(3)[i] for i in range(3)]
    if len(out) == 1:
        a = out[0]
        e = np.eye(3)[int(np.argmin(np.abs(a)))]
        b = np.cross(a, e)
        b /= np.linalg.norm(b)
        out += [b, np.cross(a, b)]
    elif len(out) == 2:
        c = np.cross(out[0], out[1])
        out.append(c / np.linalg.norm(c))
    return out


def _independent(axes: list[FloatArray]) -> bool:
    return len(axes) == 0 or np.linalg.matrix_rank(np.array(axes), tol=1e-9) == len(axes)


@dataclass
class _Run:
    """Hinges of one CustomJoint: translations then rotations through ``point``."""

    translations: list[HingeSpec] = field(default_factory=list)
    rotations: list[HingeSpec] = field(default_factory=list)
    point: FloatArray = field(default_factory=lambda: np.zeros(3))

    def accepts(self, h: HingeSpec) -> bool:
        axis = np.asarray(h.axis, dtype=np.float64)
        if h.kind == "translation":
            axes = [np.asarray(t.axis, float) for t in self.translations]
            return not self.rotations and len(axes) < 3 and _independent([*axes, axis])
        axes = [np.asarray(t.axis, float) for t in self.rotations]
        if len(axes) >= 3 or not _independent([*axes, axis]):
            return False
        return not self.rotations or bool(
            np.all(np.abs(np.asarray(h.point, float) - self.point) <= _POINT_TOL))

    def add(self, h: HingeSpec) -> None:
        if h.kind == "translation":
            self.translations.append(h)
        else:
            if not self.rotations:
                self.point = np.asarray(h.point, dtype=np.float64)
            self.rotations.append(h)


def _runs(seg: SegmentSpec) -> list[_Run]:
    runs: list[_Run] = []
    for h in seg.hinges:
        if h.kind not in ("rotation", "translation"):
            raise SpecError(f"segment {seg.name!r}: hinge kind must be 'rotation' or 'translation'; "
                            f"got {h.kind!r}")
        if float(np.linalg.norm(np.asarray(h.axis, float))) < 1e-12:
            raise SpecError(f"segment {seg.name!r}: hinge axis ({h.coordinate}) has zero length")
        if not runs or not runs[-1].accepts(h):
            runs.append(_Run())
        runs[-1].add(h)
    return runs


def _function(parent: Any, f: fn.AbstractFunction, name: str | None = "function") -> Any:
    attrib = {"name": name} if name else {}
    if isinstance(f, fn.Constant):
        el = _sub(parent, "Constant", **attrib)
        _sub(el, "value", _num(f.c))
    elif isinstance(f, fn.Linear):
        el = _sub(parent, "LinearFunction", **attrib)
        _sub(el, "coefficients", _nums([f.slope, f.intercept]))
    elif isinstance(f, fn.SimmSpline | fn.NaturalCubicSpline | fn.PiecewiseLinear):
        tag = {fn.SimmSpline: "SimmSpline", fn.NaturalCubicSpline: "NaturalCubicSpline",
               fn.PiecewiseLinear: "PiecewiseLinearFunction"}[type(f)]
        el = _sub(parent, tag, **attrib)
        _sub(el, "x", _nums(f.x))
        _sub(el, "y", _nums(f.y))
    elif isinstance(f, fn.Polynomial):
        el = _sub(parent, "PolynomialFunction", **attrib)
        _sub(el, "coefficients", _nums(f.coefficients))
    elif isinstance(f, fn.MultivariatePolynomial):
        el = _sub(parent, "MultivariatePolynomialFunction", **attrib)
        _sub(el, "coefficients", _nums(f.coefficients))
        _sub(el, "dimension", str(int(f.dimension)))
        _sub(el, "order", str(int(f.order)))
    elif isinstance(f, fn.Multiplier):
        el = _sub(parent, "MultiplierFunction", **attrib)
        _function(_sub(el, "function"), f.function)
        _sub(el, "scale", _num(f.scale))
    else:
        raise SpecError(f"function {type(f).__name__} cannot be written to .osim")
    return el


class _Writer:
    def __init__(self, spec: ModelSpec) -> None:
        self.has_wraps = bool(spec.wrap_cylinders)
        spec, self.notes = with_opensim_wraps(spec)
        self.spec = spec
        self.coord_owner: dict[str, str] = {}  # coordinate -> joint name
        self.proxies: list[tuple[str, str]] = []  # (proxy, original)
        self.coord_by_name = {c.name: c for c in spec.coordinates}
        names = [s.name for s in spec.segments]
        self.taken_bodies = set(names)
        roots = [s for s in spec.segments if s.parent is None]
        self.ground_is_segment = any(s.name == "ground" for s in roots)

    def body_name(self, base: str) -> str:
        name, k = base, 1
        while name in self.taken_bodies:
            k += 1
            name = f"{base}{k}"
        self.taken_bodies.add(name)
        return name

    def frame_path(self, segment: str | None) -> str:
        if segment is None or (segment == "ground" and self.ground_is_segment):
            return "/ground"
        return f"/bodyset/{segment}"

    # -- top level ---------------------------------------------------------------------
    def build(self) -> Any:
        spec = self.spec
        doc = etree.Element("OpenSimDocument", Version="40000")
        model = _sub(doc, "Model", name=spec.name)
        ground = _sub(model, "Ground", name="ground")
        self.ground_wraps = _sub(_sub(ground, "WrapObjectSet", name="wrapobjectset"), "objects")
        _sub(model, "gravity", _nums(spec.gravity))
        _sub(model, "credits", "written by carpus")
        _sub(model, "publications", spec.citation or "")
        _sub(model, "length_units", "meters")
        _sub(model, "force_units", "N")
        self.bodies = _sub(_sub(model, "BodySet", name="bodyset"), "objects")
        self.joints = _sub(_sub(model, "JointSet", name="jointset"), "objects")
        constraints = _sub(_sub(model, "ConstraintSet", name="constraintset"), "objects")
        forces = _sub(_sub(model, "ForceSet", name="forceset"), "objects")
        markers = _sub(_sub(model, "MarkerSet", name="markerset"), "objects")

        self.wrap_sets: dict[str, Any] = {}
        for seg in spec.segments:
            if seg.parent is None and seg.name == "ground":
                self.wrap_sets[seg.name] = self.ground_wraps
                continue
            self.body(seg.name, seg.mass, seg.com, seg.inertia)
        self.owners = {name: objects.getparent().getparent() for name, objects in self.wrap_sets.items()}
        for seg in spec.segments:
            if not (seg.parent is None and seg.name == "ground"):
                self.segment_joints(seg)
        used = set(self.coord_owner) | {p for p, _ in self.proxies}
        for c in spec.coordinates:
            if c.name not in used:
                self.holder(c.name)

        for proxy, original in self.proxies:
            self.coupler(constraints, f"{proxy}_con", proxy, original, fn.Linear(slope=1.0))
        for c in spec.couplers:
            self.coupler(constraints, f"{c.dependent}_con", c.dependent, c.independent, c.function)

        for obj in spec.osim_wrap_objects:
            self.wrap_object(obj)
        skipped = []
        for m in spec.muscles:
            if isinstance(m.path, PointPathSpec | PolynomialPathSpec):
                self.muscle(forces, m)
            else:
                skipped.append(m.name)
        if skipped:
            self.notes.append(f"muscles with surrogate (polynomial) paths are not written: {', '.join(skipped)}")
        if spec.passive_moments:
            self.notes.append(f"{len(spec.passive_moments)} passive joint moment(s) are not written")
        for k in spec.markers:
            el = _sub(markers, "Marker", name=k.name)
            _sub(el, "socket_parent_frame", self.frame_path(k.segment))
            _sub(el, "location", _nums(k.position))
            _sub(el, "fixed", "false")
        return doc

    def body(self, name: str, mass: float, com: Any, inertia: Any) -> None:
        b = _sub(self.bodies, "Body", name=name)
        i = np.asarray(inertia, dtype=np.float64)
        _sub(b, "mass", _num(mass))
        _sub(b, "mass_center", _nums(com))
        _sub(b, "inertia", _nums([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]))
        self.wrap_sets[name] = _sub(_sub(b, "WrapObjectSet", name="wrapobjectset"), "objects")

    # -- joints ------------------------------------------------------------------------
    @staticmethod
    def offset_frame(parent: Any, name: str, socket: str, translation: Any, rotation: Any) -> None:
        f = _sub(parent, "PhysicalOffsetFrame", name=name)
        _sub(f, "socket_parent", socket)
        _sub(f, "translation", _nums(translation))
        _sub(f, "orientation", _nums(xyz_angles(np.asarray(rotation, dtype=np.float64))))

    def coordinate(self, parent: Any, name: str, like: str | None = None) -> None:
        c = self.coord_by_name.get(like or name)
        if c is None:
            raise SpecError(f"hinge uses unknown coordinate {like or name!r}")
        el = _sub(parent, "Coordinate", name=name)
        _sub(el, "default_value", _num(c.default))
        _sub(el, "default_speed_value", "0")
        _sub(el, "range", _nums(c.range))
        _sub(el, "clamped", "true" if c.description == "clamped" else "false")
        _sub(el, "locked", "true" if c.locked and like is None else "false")

    def segment_joints(self, seg: SegmentSpec) -> None:
        parent_path = self.frame_path(seg.parent)
        r_seg = np.asarray(seg.rotation, dtype=np.float64)
        o_seg = np.asarray(seg.offset, dtype=np.float64)
        runs = _runs(seg)
        if not runs:
            j = _sub(self.joints, "WeldJoint", name=self.joint_name(seg.name))
            _sub(j, "socket_parent_frame", f"{seg.name}_parent_offset")
            _sub(j, "socket_child_frame", self.frame_path(seg.name))
            frames = _sub(j, "frames")
            self.offset_frame(frames, f"{seg.name}_parent_offset", parent_path, o_seg, r_seg)
            return
        for k, run in enumerate(runs):
            last = k == len(runs) - 1
            if last:
                child_path = self.frame_path(seg.name)
            else:
                child = self.body_name(f"{seg.name}_{k + 1}")
                self.body(child, 0.0, (0, 0, 0), np.zeros((3, 3)))
                child_path = f"/bodyset/{child}"
            name = self.joint_name(seg.name if len(runs) == 1 else f"{seg.name}_joint{k + 1}")
            j = _sub(self.joints, "CustomJoint", name=name)
            _sub(j, "socket_parent_frame", f"{name}_parent")
            _sub(j, "socket_child_frame", f"{name}_child")
            coords = _sub(j, "coordinates")
            frames = _sub(j, "frames")
            p = run.point
            self.offset_frame(frames, f"{name}_parent", parent_path, p, np.eye(3))
            if last:
                self.offset_frame(frames, f"{name}_child", child_path, r_seg.T @ (p - o_seg), r_seg.T)
            else:
                self.offset_frame(frames, f"{name}_child", child_path, p, np.eye(3))
            st = _sub(j, "SpatialTransform")
            local: dict[str, str] = {}  # carpus coordinate -> name in this joint
            for kind, hinges in (("rotation", run.rotations), ("translation", run.translations)):
                axes = _complete([np.asarray(h.axis, dtype=np.float64) for h in hinges])
                for i in range(3):
                    ta = _sub(st, "TransformAxis", name=f"{kind}{i + 1}")
                    h = hinges[i] if i < len(hinges) else None
                    cname = ""
                    several = tuple(getattr(h, "coordinates", ()) or ()) if h is not None else ()
                    if several:  # a MultivariatePolynomialFunction of these, in this order
                        cname = " ".join(self.joint_coordinate(c, name, coords, local) for c in several)
                    elif h is not None and h.coordinate is not None:
                        cname = self.joint_coordinate(h.coordinate, name, coords, local)
                    _sub(ta, "coordinates", cname)
                    _sub(ta, "axis", _nums(axes[i]))
                    _function(ta, self.hinge_function(h, seg.name))
                    if h is not None and h.coordinate is None and not several:
                        ta.find("coordinates").text = ""
            rank = {c.name: i for i, c in enumerate(self.spec.coordinates)}
            ordered = sorted(coords, key=lambda c: rank.get(c.get("name"), len(rank)))
            for c in ordered:  # OpenSim lists coordinates in this order: keep the spec's
                coords.append(c)
            parent_path = child_path

    def joint_name(self, base: str) -> str:
        taken = {j.get("name") for j in self.joints}
        name, k = base, 1
        while name in taken:
            k += 1
            name = f"{base}{k}"
        return name

    def joint_coordinate(self, cname: str, joint: str, coords: Any, local: dict[str, str]) -> str:
        if cname in local:
            return local[cname]
        if cname not in self.coord_by_name:
            raise SpecError(f"hinge uses unknown coordinate {cname!r}")
        if cname not in self.coord_owner:
            self.coord_owner[cname] = joint
            self.coordinate(coords, cname)
            local[cname] = cname
        else:
            proxy = f"{cname}_in_{joint}"
            self.coordinate(coords, proxy, like=cname)
            self.proxies.append((proxy, cname))
            self.coord_by_name[proxy] = self.coord_by_name[cname]
            local[cname] = proxy
        return local[cname]

    @staticmethod
    def hinge_function(h: HingeSpec | None, segment: str = "") -> fn.AbstractFunction:
        if h is None:
            return fn.Constant(c=0.0)
        several = tuple(getattr(h, "coordinates", ()) or ())
        if several:
            f = h.function
            if not isinstance(f, fn.MultivariatePolynomial) or f.n_arguments != len(several):
                raise SpecError(f"segment {segment!r}: a joint axis driven by coordinates {several} "
                                "needs a MultivariatePolynomial of as many arguments to be written "
                                f"to .osim; got {type(f).__name__}")
            return f
        if h.coordinate is None:
            f = h.function if h.function is not None else fn.Constant(c=0.0)
            return fn.Constant(c=float(np.asarray(f.value(np.zeros(())))))
        if h.function is None:
            return fn.Linear(slope=float(h.ratio), intercept=0.0)
        return h.function

    def holder(self, cname: str) -> None:
        body = self.body_name(f"{cname}_holder")
        self.body(body, 0.0, (0, 0, 0), np.zeros((3, 3)))
        name = self.joint_name(f"{cname}_holder")
        j = _sub(self.joints, "CustomJoint", name=name)
        _sub(j, "socket_parent_frame", "/ground")
        _sub(j, "socket_child_frame", f"/bodyset/{body}")
        self.coordinate(_sub(j, "coordinates"), cname)
        self.coord_owner[cname] = name
        st = _sub(j, "SpatialTransform")
        for kind in ("rotation", "translation"):
            for i in range(3):
                ta = _sub(st, "TransformAxis", name=f"{kind}{i + 1}")
                _sub(ta, "coordinates", cname if (kind, i) == ("rotation", 0) else "")
                _sub(ta, "axis", _nums(np.eye(3)[i]))
                _function(ta, fn.Linear(slope=1.0) if (kind, i) == ("rotation", 0) else fn.Constant(c=0.0))
        self.notes.append(f"coordinate {cname!r} drives no hinge; it got the massless holder body {body!r}")

    def coordinate_path(self, cname: str) -> str:
        owner = self.coord_owner.get(cname)
        if owner is None:
            raise SpecError(f"path condition uses unknown coordinate {cname!r}")
        return f"/jointset/{owner}/{cname}"

    @staticmethod
    def coupler(parent: Any, name: str, dep: str, ind: str, f: fn.AbstractFunction) -> None:
        el = _sub(parent, "CoordinateCouplerConstraint", name=name)
        _sub(el, "isEnforced", "true")
        _function(_sub(el, "coupled_coordinates_function"), f, name=None)
        _sub(el, "independent_coordinate_names", ind)
        _sub(el, "dependent_coordinate_name", dep)
        _sub(el, "scale_factor", "1")

    # -- wrapping and muscles ----------------------------------------------------------
    def wrap_object(self, obj: Any) -> None:
        if obj.segment not in self.wrap_sets:
            raise SpecError(f"wrap object {obj.name!r}: unknown segment {obj.segment!r}")
        tag = {WrapCylinderSpec: "WrapCylinder", OsimWrapEllipsoidSpec: "WrapEllipsoid",
               OsimWrapSphereSpec: "WrapSphere", OsimWrapTorusSpec: "WrapTorus"}.get(type(obj))
        if tag is None:
            raise SpecError(f"wrap object {obj.name!r}: {type(obj).__name__} cannot be written to .osim")
        el = _sub(self.wrap_sets[obj.segment], tag, name=obj.name)
        _sub(el, "xyz_body_rotation", _nums(xyz_angles(np.asarray(obj.rotation, dtype=np.float64))))
        _sub(el, "translation", _nums(obj.translation))
        _sub(el, "active", "true" if obj.active else "false")
        _sub(el, "quadrant", obj.quadrant)
        if tag == "WrapEllipsoid":
            _sub(el, "dimensions", _nums(obj.dimensions))
        elif tag == "WrapTorus":
            _sub(el, "inner_radius", _num(obj.inner_radius))
            _sub(el, "outer_radius", _num(obj.outer_radius))
        else:
            _sub(el, "radius", _num(obj.radius))
        if tag == "WrapCylinder":
            _sub(el, "length", _num(obj.length))

    def point_frame(self, pt: MovingPathPointSpec, label: str) -> str:
        """The frame a moving point's functions are given in: its body, or an offset frame on it."""
        frame = self.frame_path(pt.segment)
        rotation = np.asarray(pt.rotation, dtype=np.float64)
        if not np.any(pt.position) and np.array_equal(rotation, np.eye(3)):
            return frame
        owner = self.owners[pt.segment]
        components = owner.find("components")
        if components is None:
            components = _sub(owner, "components")
        self.offset_frame(components, label, "..", pt.position, rotation)
        return f"{frame}/{label}"

    def moving_point(self, pts: Any, pt: MovingPathPointSpec, name: str, muscle: str) -> None:
        if pt.condition is not None:
            raise SpecError(f"muscle {muscle!r} point {name!r}: a moving point with a condition has "
                            "no OpenSim counterpart (MovingPathPoint has no range)")
        driving = [c for c in pt.coordinates if c is not None]
        if not driving and not self.spec.coordinates:
            raise SpecError(f"muscle {muscle!r} point {name!r}: OpenSim's MovingPathPoint needs a "
                            "coordinate, and the model has none")
        fallback = driving[0] if driving else self.spec.coordinates[0].name
        p = _sub(pts, "MovingPathPoint", name=name)
        _sub(p, "socket_parent_frame", self.point_frame(pt, f"{muscle}_{name}_frame"))
        for axis, f, c in zip("xyz", pt.functions, pt.coordinates, strict=True):
            if f is None:
                f = fn.Constant(0.0)
            elif c is None and not isinstance(f, fn.Constant):  # carpus evaluates it at 0
                f = fn.Constant(float(np.asarray(f.value(np.zeros(1)))[0]))
            _function(_sub(p, f"{axis}_location"), f, name=None)
            _sub(p, f"socket_{axis}_coordinate", self.coordinate_path(c or fallback))

    def muscle(self, forces: Any, m: Any) -> None:
        tag = (m.osim_class if m.osim_class in MUSCLE_TYPES else
               m.curve_family if m.curve_family in MUSCLE_TYPES else DEFAULT_MUSCLE_TYPE)
        el = _sub(forces, tag, name=m.name)
        _sub(el, "appliesForce", "true")
        a_min = m.min_activation
        if tag == "Thelen2003Muscle" and a_min < _THELEN_MIN_ACTIVATION:
            a_min = _THELEN_MIN_ACTIVATION
            self.notes.append(f"Thelen2003Muscle needs min_control >= {_THELEN_MIN_ACTIVATION}; "
                              "min_activation raised to it")
        _sub(el, "min_control", _num(a_min))
        _sub(el, "max_control", _num(m.max_activation))
        if isinstance(m.path, PolynomialPathSpec):
            self.function_based_path(el, m)
        else:
            self.geometry_path(el, m)
        _sub(el, "max_isometric_force", _num(m.max_isometric_force))
        _sub(el, "optimal_fiber_length", _num(m.optimal_fiber_length))
        _sub(el, "tendon_slack_length", _num(m.tendon_slack_length))
        _sub(el, "pennation_angle_at_optimal", _num(m.pennation_angle))
        _sub(el, "max_contraction_velocity", _num(m.max_contraction_velocity))
        kept = m.osim_properties if m.osim_class == tag else {}
        self.muscle_properties(el, m, tag, kept)
        if tag in _MIN_ACTIVATION_TYPES and "minimum_activation" not in kept:
            _sub(el, "minimum_activation", _num(a_min))  # their min_control may not go below it
        self.check_physiology(el, m)

    def function_based_path(self, el: Any, m: Any) -> None:
        """A polynomial path as OpenSim 4.5+'s ``FunctionBasedPath``: its length as a
        ``MultivariatePolynomialFunction`` of its coordinates (every term of the highest
        total degree present, OpenSim's coefficient order; the others 0); OpenSim then
        takes the moment arms as -dL/dq of it, as carpus does."""
        p = m.path
        n = len(p.coordinates)
        exps = np.asarray(p.exponents, dtype=np.int64).reshape(len(p.coefficients), n)
        if n == 0 or len(p.coefficients) == 0 or np.any(exps < 0):
            raise SpecError(f"muscle {m.name!r}: a polynomial path needs coordinates, terms and "
                            "exponents >= 0 to be written as a FunctionBasedPath")
        order = int(exps.sum(axis=1).max())
        index = {tuple(e): k for k, e in enumerate(fn.polynomial_exponents(n, order))}
        coefficients = np.zeros(len(index))
        for e, c in zip(exps, p.coefficients, strict=True):
            coefficients[index[tuple(int(x) for x in e)]] += float(c)
        fbp = _sub(el, "FunctionBasedPath", name="path")
        _sub(fbp, "coordinate_paths", " ".join(self.coordinate_path(c) for c in p.coordinates))
        _function(_sub(fbp, "length_function"),
                  fn.MultivariatePolynomial(dimension=n, order=order,
                                            coefficients=tuple(coefficients.tolist())), name=None)

    def geometry_path(self, el: Any, m: Any) -> None:
        gp = _sub(el, "GeometryPath", name="geometrypath")
        pts = _sub(_sub(gp, "PathPointSet"), "objects")
        names: set[str] = set()
        for k, pt in enumerate(m.path.points):
            name = _label(pt.name) if pt.name else f"{m.name}-P{k + 1}"
            while name in names:
                name = f"{name}_{k + 1}"
            names.add(name)
            if pt.segment not in self.wrap_sets:
                raise SpecError(f"muscle {m.name!r} point {k}: unknown segment {pt.segment!r}")
            if isinstance(pt, MovingPathPointSpec):
                self.moving_point(pts, pt, name, m.name)
                continue
            p = _sub(pts, "ConditionalPathPoint" if pt.condition else "PathPoint", name=name)
            _sub(p, "socket_parent_frame", self.frame_path(pt.segment))
            _sub(p, "location", _nums(pt.position))
            if pt.condition is not None:
                _sub(p, "socket_coordinate", self.coordinate_path(pt.condition.coordinate))
                _sub(p, "range", _nums(pt.condition.range))
        if m.path.osim_wraps:
            wraps = _sub(_sub(gp, "PathWrapSet"), "objects")
            for k, w in enumerate(m.path.osim_wraps):
                pw = _sub(wraps, "PathWrap", name=f"{m.name}-wrap{k + 1}")
                _sub(pw, "wrap_object", w.object)
                _sub(pw, "method", w.method)
                _sub(pw, "range", f"{int(w.range[0])} {int(w.range[1])}")

    def check_physiology(self, el: Any, m: Any) -> None:
        """Make the written element express the muscle's own objects, or report it.

        The written element is read back with :func:`carpus.io.osim_muscles.opensim_muscle`.
        Where the muscle's curves, fibre-velocity rule, activation or rigid-tendon
        flag differ from what that gives (edited objects, or a muscle built in
        carpus), the properties :func:`carpus.io.osim_muscles.opensim_properties`
        derives from the objects replace the file's; what still differs is reported.
        """
        own = {"curves": m.curves, "fiber_velocity": m.fiber_velocity,
               "activation": m.activation}
        if all(v is None for v in own.values()):
            return

        def lost() -> list[str]:
            try:
                back = opensim_muscle(el, lambda _e, msg: SpecError(msg))
            except SpecError as exc:
                return [f"all ({exc})"]
            out = [k for k, v in own.items() if v is not None and getattr(back, k) != v]
            if m.osim_class and bool(m.rigid_tendon) != back.rigid_tendon:
                out.append("rigid_tendon")
            return out

        if not lost():
            return
        for prop in opensim_properties(el.tag, curves=m.curves, fiber_velocity=m.fiber_velocity,
                                       activation=m.activation, rigid_tendon=m.rigid_tendon,
                                       fiber_damping=m.fiber_damping):
            old = [c for c in el if c.tag == prop.tag and c.get("name") == prop.get("name")]
            if old:
                el.replace(old[0], prop)
            else:
                el.append(prop)
        still = lost()
        if still:
            self.notes.append(f"muscle {m.name!r}: {', '.join(still)} cannot be written as "
                              f"{el.tag} properties; OpenSim uses the written ones")

    def muscle_properties(self, el: Any, m: Any, tag: str, kept: dict[str, str]) -> None:
        """The class's own properties: the file's, as read, with carpus's edits.

        Every property element the reader kept (``MuscleSpec.osim_properties``) is
        written back as it was, except the fibre damping, written from
        ``fiber_damping`` when that was edited. A ``SimmSpline`` curve
        (Schutte 1993, ``RigidTendonMuscle``) that the file did not hold is
        written from the muscle's own :class:`~carpus.muscles.curves.SimmSplineCurve`.
        """
        damping_tag = {"Schutte1993Muscle_Deprecated": "damping",
                       "Millard2012EquilibriumMuscle": "fiber_damping",
                       "DeGrooteFregly2016Muscle": "fiber_damping"}.get(tag)
        for xml in kept.values():
            prop = etree.fromstring(xml)
            if prop.tag == damping_tag:
                raw = float(prop.text or "nan")
                as_read = 0.0 if tag == "Millard2012EquilibriumMuscle" and raw < 0.001 else raw
                if as_read != m.fiber_damping:
                    prop.text = _num(m.fiber_damping)
            el.append(prop)
        default = {"damping": 0.1, "fiber_damping": 0.0 if tag == "DeGrooteFregly2016Muscle"
                   else 0.1}.get(damping_tag or "", 0.0)
        if (damping_tag is not None and m.osim_class == tag and m.fiber_damping != default
                and damping_tag not in {etree.fromstring(x).tag for x in kept.values()}):
            _sub(el, damping_tag, _num(m.fiber_damping))  # a read muscle's edited damping
        if m.curves is None or tag not in ("Schutte1993Muscle_Deprecated", "RigidTendonMuscle"):
            return
        roles = {"active_force_length_curve": m.curves.active_force_length,
                 "passive_force_length_curve": m.curves.passive_force_length}
        if tag == "Schutte1993Muscle_Deprecated":
            roles["tendon_force_length_curve"] = m.curves.tendon_force_strain
        else:
            roles["force_velocity_curve"] = m.curves.force_velocity
        defaults = (SCHUTTE_DEFAULT_CURVES if tag == "Schutte1993Muscle_Deprecated"
                    else RIGID_TENDON_DEFAULT_CURVES)
        for name, curve in roles.items():
            if (name not in kept and isinstance(curve, SimmSplineCurve)
                    and defaults.get(name) != (curve.x, curve.y)):  # OpenSim's default: omitted
                _function(el, fn.SimmSpline(x=curve.x, y=curve.y), name=name)


def osim_document(spec: ModelSpec) -> tuple[bytes, list[str]]:
    """The ``.osim`` text of ``spec`` and the list of departures to report."""
    _check_names(spec)
    w = _Writer(spec)
    doc = w.build()
    notes = list(dict.fromkeys(w.notes))
    if w.has_wraps:
        notes.insert(0, "wrap cylinders written as OpenSim WrapCylinders (quadrant +x on the carpus "
                        "side); OpenSim's wrapping differs from carpus's, see docs/osim_export.md")
    text = etree.tostring(doc, pretty_print=True, xml_declaration=True, encoding="UTF-8")
    return text, notes


def write_osim(spec: ModelSpec, path: StrPath) -> Path:
    """Write ``spec`` as an OpenSim 4 model file, atomically.

    Parameters
    ----------
    spec : ModelSpec
        The model (SI units, radians); it is not modified.
    path : str or os.PathLike
        Destination ``.osim`` file; its folder must exist.

    Returns
    -------
    pathlib.Path
        ``Path(path)``.

    Warns
    -----
    OsimExportWarning
        One warning listing what OpenSim cannot express exactly (wrap cylinders,
        wrap conditions) or what is not written (surrogate paths, passive moments).

    Raises
    ------
    SpecError
        For a hinge, point, marker or cylinder on an unknown name, a zero axis, or a
        function type that has no OpenSim counterpart.
    CarpusError
        When the file cannot be written.
    """
    target = Path(path)
    text, notes = osim_document(spec)
    with atomic_path(target) as tmp:
        tmp.write_bytes(text)
    if notes:
        warnings.warn(f"{target}: " + "; ".join(notes), OsimExportWarning, stacklevel=2)
    return target

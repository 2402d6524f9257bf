"""Read OpenSim ``.osim`` models into a :class:`~carpus.spec.ModelSpec`.

OpenSim 4 documents are read as they are; OpenSim 3.x documents (Version 30000 to
39999) are first rewritten into the 4.0 layout as OpenSim 4 does on load
(:mod:`carpus.io.osim_upgrade`, ``docs/osim_v3.md``). Supported (``docs/opensim.md``):

* bodies (mass, mass centre, inertia); ``CustomJoint`` (TransformAxis functions
  ``Constant``, ``LinearFunction``, ``SimmSpline``, ``NaturalCubicSpline``,
  ``PiecewiseLinearFunction``, ``PolynomialFunction``, ``MultiplierFunction``, and a
  ``MultivariatePolynomialFunction`` for an axis driven by several coordinates),
  ``PinJoint``, ``SliderJoint``, ``UniversalJoint``, ``GimbalJoint``, ``BallJoint``,
  ``PlanarJoint``, ``FreeJoint``, ``EllipsoidJoint``, ``ScapulothoracicJoint`` and
  ``WeldJoint``, with their ``PhysicalOffsetFrame``\\ s; coordinates (range, default,
  locked, clamped; rotational or translational as their axes make them);
  ``CoordinateCouplerConstraint``;
* socket paths as OpenSim's ``ComponentPath`` resolves them: absolute, or relative to
  the component that owns the socket (``../../../bodyset/pelvis``);
* ``PathPoint``, ``ConditionalPathPoint`` and ``MovingPathPoint`` (as
  :class:`~carpus.spec.MovingPathPointSpec`, its coordinates clamped into their ranges
  as OpenSim clamps them); ``FunctionBasedPath`` (OpenSim 4.5+) with a polynomial
  length function, as a :class:`~carpus.spec.PolynomialPathSpec`;
* muscles of the types in :data:`MUSCLE_TYPES`, under ``<ForceSet>`` or the model's
  ``<components>``, each with the properties that change its force and activation
  (:func:`carpus.io.osim_muscles.opensim_muscle`; another muscle class is an error
  naming it and its line);
* wrap objects ``WrapCylinder``, ``WrapEllipsoid``, ``WrapSphere`` and ``WrapTorus``
  and the ``PathWrap``\\ s that use them, computed with OpenSim's own wrapping rules
  (:mod:`carpus.geometry.osim_wrap`).

Nested-class tags (``<HuntCrossleyForce::ContactParametersSet>``) are parsed; the
non-muscle forces holding them are skipped and reported in one :class:`OsimWarning`.

Kinematics follow OpenSim: a joint places its child frame M in its parent frame F
by ``X_FM = [R1(θ1) R2(θ2) R3(θ3), Σ t_k]`` (rotations in sequence about axes
carried by the previous ones, translations along F's axes), and a body is at
``X_GP X_PF X_FM X_BM⁻¹``. Offset-frame orientations are body-fixed X-Y-Z angles.
Ball, Free, Ellipsoid and Scapulothoracic joints take body-fixed X-Y-Z angles as
OpenSim does (its Euler-angle mode); OpenSim's generalised speeds for those angles
are the angular velocity in F, so its ``computeMomentArm`` about them is ``E⁻ᵀ``
times carpus's ``-dL/dq`` (``E`` maps angle rates to angular velocity).

Not represented, each reported with an :class:`OsimWarning` naming the element and its
line (never dropped silently): non-muscle forces, constraints other than coordinate
couplers, other components, wrap types other than the four above (path wraps over them
are ignored). Errors naming the element and its line: malformed or non-finite numbers,
duplicate names (bodies, joints, coordinates, forces, wrap objects, path points), an
inertia SimTK refuses, a path of zero length, a socket path that resolves to nothing,
coupler loops, a path wrap over a wrap object the model does not have, other joint
types, a multi-coordinate axis whose function has the wrong number of arguments, a
``FunctionBasedPath`` likewise, and a ``MovingPathPoint`` that OpenSim 4.6 itself
rejects (a location function without its coordinate socket, or x, y and z driven by
different coordinates).
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from lxml import etree

from carpus._readers import ModelFileWarning
from carpus._types import FloatArray, StrPath
from carpus.errors import FileFormatError, SpecError
from carpus.geometry import functions as fn
from carpus.io.osim_muscles import SUPPORTED, opensim_muscle
from carpus.io.osim_names import DEFAULT_MIN_CONTROL, SIMPLE_JOINTS
from carpus.io.osim_upgrade import upgrade_to_4
from carpus.model import _check_inertia
from carpus.spec import (
    CoordinateSpec,
    CouplerSpec,
    HingeSpec,
    ModelSpec,
    MovingPathPointSpec,
    MuscleSpec,
    OsimPathWrapSpec,
    OsimWrapEllipsoidSpec,
    OsimWrapSphereSpec,
    OsimWrapTorusSpec,
    PathCondition,
    PathPointSpec,
    PointPathSpec,
    PolynomialPathSpec,
    SegmentSpec,
    WrapCylinderSpec,
)

__all__ = ["MUSCLE_TYPES", "OsimWarning", "read_osim"]


MUSCLE_TYPES = SUPPORTED  # the muscle classes read (carpus.io.osim_muscles)
#: Core properties every muscle class has; they are MuscleSpec fields, not kept as text.
_CORE_PROPERTIES = ("appliesForce", "min_control", "max_control", "GeometryPath",
                    "max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                    "pennation_angle_at_optimal", "max_contraction_velocity",
                    "FunctionBasedPath")
WRAP_TYPES = ("WrapCylinder", "WrapEllipsoid", "WrapSphere", "WrapTorus")

#: Stands for ``::`` in nested-class tags (``<HuntCrossleyForce::ContactParametersSet>``)
#: while lxml parses the document: ``::`` is not allowed in an XML name with namespaces.
NESTED = "__nested__"
_NESTED_TAG = re.compile(rb"(</?[A-Za-z_][\w.\-]*)::")
# Component path names of the model's sets, and the property elements that are not
# components themselves (their children are the owner's subcomponents).
_SET_NAMES = {"BodySet": "bodyset", "JointSet": "jointset", "ForceSet": "forceset",
              "ConstraintSet": "constraintset", "MarkerSet": "markerset",
              "ContactGeometrySet": "contactgeometryset", "ControllerSet": "controllerset",
              "ProbeSet": "probeset"}
_TRANSPARENT = {"objects", "groups", "frames", "components", "coordinates", "PathPointSet",
                "PathWrapSet", "WrapObjectSet"}


_QUADRANT_NAMES = {"all", "ALL", "All", "x", "+x", "X", "+X", "-x", "-X", "y", "+y", "Y", "+Y",
                   "-y", "-Y", "z", "+z", "Z", "+Z", "-z", "-Z"}


class OsimWarning(ModelFileWarning):
    """Part of an ``.osim`` file that carpus read but cannot represent yet."""


@dataclass(frozen=True, slots=True)
class _Frame:
    body: str
    rotation: FloatArray  # frame-to-body
    offset: FloatArray


class _Reader:
    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise FileFormatError(f"{path}: cannot read: {exc}") from None
        n = 1
        while n:  # nested-class tags: '::' -> NESTED, the lines unchanged
            raw, n = _NESTED_TAG.subn(rb"\1" + NESTED.encode(), raw)
        try:
            parser = etree.XMLParser(remove_comments=True, huge_tree=False)
            self.root = etree.fromstring(raw, parser)
        except etree.XMLSyntaxError as exc:
            raise FileFormatError(f"{path}: malformed XML at line {exc.lineno}: {exc.msg}") from None
        except ValueError as exc:
            raise FileFormatError(f"{path}: cannot read: {exc}") from None

    # -- helpers ---------------------------------------------------------------------
    def where(self, el: Any) -> str:
        name = el.get("name")
        label = f"<{str(el.tag).replace(NESTED, '::')}{' name=' + repr(name) if name else ''}>"
        return f"{self.path}: line {el.sourceline}: {label}"

    def fail(self, el: Any, message: str) -> FileFormatError:
        return FileFormatError(f"{self.where(el)}: {message}")

    def warn(self, el: Any, message: str) -> None:
        warnings.warn(f"{self.where(el)}: {message}", OsimWarning, stacklevel=4)

    def numbers(self, el: Any, tag: str, n: int | None = None, default: Any = None,
                infinite: bool = False) -> FloatArray:
        """The numbers of child ``<tag>``: never NaN, and finite unless ``infinite``."""
        child = el.find(tag)
        if child is None or child.text is None or not child.text.strip():
            if default is not None:
                return np.asarray(default, dtype=np.float64)
            raise self.fail(el, f"missing <{tag}>")
        try:
            values = np.array([float(v) for v in child.text.split()])
        except ValueError:
            raise self.fail(child, f"<{tag}> must hold numbers; got {child.text.strip()!r}") from None
        if n is not None and len(values) != n:
            raise self.fail(child, f"<{tag}> must hold {n} numbers; got {len(values)}")
        if np.any(np.isnan(values)) or not (infinite or np.all(np.isfinite(values))):
            raise self.fail(child, f"<{tag}> must hold finite numbers; got {child.text.strip()!r}")
        return values

    def number(self, el: Any, tag: str, default: float | None = None,
               infinite: bool = False) -> float:
        return float(self.numbers(el, tag, 1, None if default is None else [default], infinite)[0])

    def flag(self, el: Any, tag: str, default: bool = False) -> bool:
        text = el.findtext(tag)
        if text is None or not text.strip():
            return default
        t = text.strip().lower()
        if t not in ("true", "false"):
            raise self.fail(el.find(tag), f"<{tag}> must be true or false; got {text.strip()!r}")
        return t == "true"

    # -- functions -------------------------------------------------------------------
    def function(self, el: Any) -> fn.AbstractFunction:
        tag = el.tag
        try:
            if tag == "Constant":
                return fn.Constant(c=self.number(el, "value"))
            if tag == "LinearFunction":
                c = self.numbers(el, "coefficients", 2)
                return fn.Linear(slope=float(c[0]), intercept=float(c[1]))
            if tag in ("SimmSpline", "NaturalCubicSpline", "PiecewiseLinearFunction"):
                x, y = self.numbers(el, "x"), self.numbers(el, "y")
                cls = {"SimmSpline": fn.SimmSpline, "NaturalCubicSpline": fn.NaturalCubicSpline,
                       "PiecewiseLinearFunction": fn.PiecewiseLinear}[tag]
                return cls(x=tuple(x), y=tuple(y))
            if tag == "PolynomialFunction":
                return fn.Polynomial(coefficients=tuple(self.numbers(el, "coefficients")))
            if tag == "MultiplierFunction":
                inner = [c for c in el if c.tag != "scale"]
                inner = [c for c in inner if c.tag != "function"] + [
                    g for c in inner if c.tag == "function" for g in c
                ]
                if len(inner) != 1:
                    raise self.fail(el, "MultiplierFunction must wrap exactly one function")
                return fn.Multiplier(function=self.function(inner[0]), scale=self.number(el, "scale", 1.0))
        except FileFormatError:
            raise
        except Exception as exc:  # SpecError from the function's own checks
            raise self.fail(el, str(exc)) from None
        raise self.fail(el, f"unsupported function type {tag!r}")

    def multi_function(self, ta: Any, coords: list[str]) -> fn.AbstractMultiFunction:
        """The function of a TransformAxis driven by several coordinates: OpenSim's
        ``MultivariatePolynomialFunction`` of as many arguments."""
        inner = [c for c in ta if isinstance(c.tag, str) and c.tag not in ("coordinates", "axis")]
        inner = [g for c in inner for g in (list(c) if c.tag == "function" else [c])
                 if isinstance(g.tag, str)]
        if len(inner) != 1:
            raise self.fail(ta, "missing function")
        f = inner[0]
        if f.tag != "MultivariatePolynomialFunction":
            raise self.fail(f, f"TransformAxis driven by several coordinates {coords}: its "
                               f"function must be a MultivariatePolynomialFunction; got {f.tag}")
        dim, order = self.number(f, "dimension"), self.number(f, "order")
        if dim != round(dim) or order != round(order):
            raise self.fail(f, f"<dimension> and <order> must be integers; got {dim}, {order}")
        if int(dim) != len(coords):
            raise self.fail(f, f"the function takes {int(dim)} arguments but the TransformAxis "
                               f"names {len(coords)} coordinates {coords}")
        try:
            return fn.MultivariatePolynomial(dimension=int(dim), order=int(order),
                                             coefficients=tuple(self.numbers(f, "coefficients")))
        except FileFormatError:
            raise
        except Exception as exc:  # SpecError from the function's own checks
            raise self.fail(f, str(exc)) from None

    def child_function(self, el: Any) -> fn.AbstractFunction:
        """The function held by ``el``: a child named 'function' or in a <function> wrapper."""
        for c in el:
            if c.tag == "function":
                inner = list(c)
                if len(inner) != 1:
                    raise self.fail(c, "<function> must hold exactly one function")
                return self.function(inner[0])
            if c.get("name") == "function" or c.tag in (
                "Constant", "LinearFunction", "SimmSpline", "NaturalCubicSpline",
                "PiecewiseLinearFunction", "PolynomialFunction", "MultiplierFunction",
            ):
                return self.function(c)
        raise self.fail(el, "missing function")

    # -- frames ----------------------------------------------------------------------
    @staticmethod
    def rotation(angles: FloatArray) -> FloatArray:
        """Body-fixed X-Y-Z rotation matrix (OpenSim offset-frame orientation)."""
        out = np.eye(3)
        for axis, a in zip(np.eye(3), angles, strict=True):
            from carpus.geometry.kinematics import axis_rotation

            out = out @ axis_rotation(axis, np.float64(a))
        return out

    def unique(self, elements: Any, kind: str) -> None:
        """Refuse two elements of one kind with one name (OpenSim would rename the second)."""
        seen: dict[str, Any] = {}
        for el in elements:
            if not isinstance(el.tag, str):
                continue
            name = el.get("name")
            if name is None:
                continue
            if name in seen:
                raise self.fail(el, f"duplicate {kind} name {name!r} (first at line "
                                    f"{seen[name].sourceline})")
            seen[name] = el

    def component_path(self, el: Any) -> str:
        """OpenSim's absolute component path of element ``el`` (e.g. ``/forceset/m/path/p1``)."""
        parts = []
        node = el
        while node is not None and node.tag != "Model":
            tag = node.tag
            if tag in _SET_NAMES:
                parts.append(node.get("name") or _SET_NAMES[tag])
            elif tag == "Ground":
                parts.append("ground")
            elif tag in ("GeometryPath", "FunctionBasedPath"):
                parts.append(node.get("name") or "path")
            elif tag not in _TRANSPARENT and node.get("name") is not None:
                parts.append(node.get("name"))
            node = node.getparent()
        return "/" + "/".join(reversed(parts))

    def resolve(self, owner: Any, ref: str) -> str:
        """The absolute path of socket path ``ref`` of component ``owner``.

        As OpenSim's ``ComponentPath``: an absolute path starts at the model; a
        relative one at the component that owns the socket, ``..`` going to its
        owner (``../../../bodyset/pelvis`` from ``/jointset/hip/pelvis_offset``).
        """
        ref = ref.strip()
        parts = [] if ref.startswith("/") else [p for p in self.component_path(owner).split("/") if p]
        for p in ref.split("/"):
            if p in ("", "."):
                continue
            if p == "..":
                if not parts:
                    raise self.fail(owner, f"socket path {ref!r} goes above the model")
                parts.pop()
            else:
                parts.append(p)
        return "/" + "/".join(parts)

    def frame(self, owner: Any, ref: str, stack: tuple[str, ...] = ()) -> _Frame:
        """The frame named by socket path ``ref`` of ``owner``, in its body's coordinates."""
        if not ref.strip():
            raise self.fail(owner, "a frame socket is empty")
        where = self.resolve(owner, ref)
        if where in self.frame_at:
            return self.frame_at[where]
        el = self.frame_els.get(where)
        if el is None and "/" not in ref.strip():  # a bare name (OpenSim 4.0 files)
            name = ref.strip()
            if name == self.ground or name in self.bodies:
                return _Frame(name, np.eye(3), np.zeros(3))
            matches = [p for p in self.frame_els if p.rsplit("/", 1)[-1] == name]
            if len(matches) == 1:
                where, el = matches[0], self.frame_els[matches[0]]
        if el is None:
            raise self.fail(owner, f"unknown frame or body {ref.strip()!r}: the socket path "
                                   f"resolves to {where!r}, which names no frame")
        if where in stack:
            raise self.fail(el, f"offset frames form a loop: {' -> '.join((*stack, where))}")
        parent = self.frame(el, el.findtext("socket_parent") or "", (*stack, where))
        r = self.rotation(self.numbers(el, "orientation", 3, [0, 0, 0]))
        p = self.numbers(el, "translation", 3, [0, 0, 0])
        self.frame_at[where] = _Frame(parent.body, parent.rotation @ r,
                                      parent.rotation @ p + parent.offset)
        return self.frame_at[where]

    # -- model -----------------------------------------------------------------------
    def read(self) -> ModelSpec:
        root = self.root
        if root.tag != "OpenSimDocument":
            raise self.fail(root, "not an OpenSim document (root element must be <OpenSimDocument>)")
        try:
            version = int(root.get("Version", "0"))
        except ValueError:
            raise self.fail(root, f"Version must be an integer; got {root.get('Version')!r}") from None
        if version < 40000:
            upgrade_to_4(root, self.where)  # OpenSim 3.x layout -> 4.0, as OpenSim 4 does on load
        model = root.find("Model")
        if model is None:
            raise self.fail(root, "missing <Model>")
        ground = model.find("Ground")
        self.ground = ground.get("name", "ground") if ground is not None else "ground"
        self.bodies: dict[str, Any] = {}
        for body in model.iterfind("BodySet/objects/Body"):
            if body.get("name") in self.bodies:
                raise self.fail(body, f"duplicate body name {body.get('name')!r} (OpenSim 4.6 "
                                      "refuses it too)")
            self.bodies[body.get("name")] = body
        self.frame_at: dict[str, _Frame] = {"/ground": _Frame(self.ground, np.eye(3), np.zeros(3))}
        for name in self.bodies:
            self.frame_at[f"/bodyset/{name}"] = _Frame(name, np.eye(3), np.zeros(3))
        self.frame_els: dict[str, Any] = {}
        for el in model.iter("PhysicalOffsetFrame"):
            self.frame_els[self.component_path(el)] = el

        self.unique(model.iterfind("JointSet/objects/*"), "joint")
        self.unique(model.iter("Coordinate"), "coordinate")
        self.unique(model.iter(*WRAP_TYPES), "wrap object")
        self.unique(model.iterfind("ConstraintSet/objects/*"), "constraint")
        self.unique([*model.iterfind("ForceSet/objects/*"), *model.iterfind("components/*")],
                    "force or component")
        coordinates: list[CoordinateSpec] = []
        segments = {self.ground: SegmentSpec(self.ground, None)}
        for joint in model.iterfind("JointSet/objects/*"):
            segments_for_joint = self.joint(joint, coordinates)
            if segments_for_joint.name in segments:
                raise self.fail(joint, f"body {segments_for_joint.name!r} has two parent joints")
            segments[segments_for_joint.name] = segments_for_joint
        for name, body in self.bodies.items():
            if name not in segments:
                raise self.fail(body, "body is not connected to the model by any joint")
            seg = segments[name]
            seg.mass = self.number(body, "mass", 0.0)
            if seg.mass < 0:
                raise self.fail(body, f"<mass> must be >= 0; got {seg.mass}")
            seg.com = tuple(self.numbers(body, "mass_center", 3, [0, 0, 0]))
            i = self.numbers(body, "inertia", 6, [0] * 6)
            seg.inertia = ((i[0], i[3], i[4]), (i[3], i[1], i[5]), (i[4], i[5], i[2]))
            try:  # OpenSim's rule (SimTK's Inertia), triangle inequality included
                _check_inertia(name, seg.inertia, simtk=True)
            except SpecError as exc:
                raise self.fail(body.find("inertia") if body.find("inertia") is not None else body,
                                str(exc).split(": ", 1)[-1]) from None

        couplers = []
        coupler_els: list[Any] = []
        for con in model.iterfind("ConstraintSet/objects/*"):
            if con.tag != "CoordinateCouplerConstraint":
                self.warn(con, "constraint type not represented; ignored")
                continue
            if not self.flag(con, "isEnforced", True):
                continue
            ind = (con.findtext("independent_coordinate_names") or "").split()
            dep = (con.findtext("dependent_coordinate_name") or "").strip()
            if len(ind) != 1:
                raise self.fail(con, f"only one independent coordinate is supported; got {ind}")
            holder = con.find("coupled_coordinates_function")
            if holder is None or len(holder) != 1:
                raise self.fail(con, "missing <coupled_coordinates_function>")
            f = self.function(holder[0])
            scale = self.number(con, "scale_factor", 1.0)
            couplers.append(CouplerSpec(dep, ind[0], f if scale == 1.0 else fn.Multiplier(function=f, scale=scale)))
            coupler_els.append(con)
        self.check_couplers(couplers, coupler_els, {c.name for c in coordinates})

        self.coordinate_names = {c.name for c in coordinates}
        self.coordinate_ranges = {c.name: c.range for c in coordinates}
        muscles = []
        nested: list[Any] = []
        self.zero_pieces: list[str] = []
        forces = [*model.iterfind("ForceSet/objects/*"), *model.iterfind("components/*")]
        for force in forces:
            if not isinstance(force.tag, str):
                continue
            inner = next((e for e in force.iter() if isinstance(e.tag, str) and NESTED in e.tag), None)
            if force.tag in MUSCLE_TYPES:
                if inner is not None:
                    raise self.fail(inner, "a nested-class ('::') element inside a muscle is not "
                                           "supported")
                muscles.append(self.muscle(force))
            elif "Muscle" in force.tag:  # a muscle class carpus cannot compute: refused
                opensim_muscle(force, self.fail)
            elif inner is not None:
                nested.append(force)
            elif force.tag == "PhysicalOffsetFrame" and force.getparent().tag == "components":
                continue  # a frame: read where a socket names it
            elif force.getparent().getparent().tag == "ForceSet":
                self.warn(force, "force type not represented; ignored")
            else:
                self.warn(force, "component type not represented; ignored")
        if self.zero_pieces:  # reported once for the file
            warnings.warn(f"{self.path}: {len(self.zero_pieces)} zero-length path piece(s), two "
                          "neighbouring points at one place on one body, kept as OpenSim keeps "
                          "them (no length, no force): " + ", ".join(self.zero_pieces),
                          OsimWarning, stacklevel=3)
        if nested:  # one report for every force holding a nested-class element
            listed = ", ".join(f"<{str(f.tag).replace(NESTED, '::')} name={f.get('name')!r}> "
                               f"(line {f.sourceline})" for f in nested)
            warnings.warn(f"{self.path}: {len(nested)} force(s) with nested-class ('::') "
                          f"elements are not represented; ignored: {listed}", OsimWarning,
                          stacklevel=3)
        wrap_objects, unrepresented = self.wrap_objects(model)
        known = {w.name for w in wrap_objects}
        for m in muscles:
            if not isinstance(m.path, PointPathSpec):
                continue
            kept = []
            for w, el in m.path.osim_wraps:
                if w.object in known:
                    kept.append(w)
                elif w.object in unrepresented:
                    self.warn(el, f"path wrap over {w.object!r}: a {unrepresented[w.object]} is "
                                  "not represented; ignored")
                else:
                    raise self.fail(el, f"path wrap over {w.object!r}: the model has no wrap "
                                        "object of that name (OpenSim 4.6 cannot compute this "
                                        "path either)")
            m.path.osim_wraps = kept

        driven: dict[str, set[str]] = {}
        for seg in segments.values():
            for h in seg.hinges:
                for c in ((h.coordinate,) if h.coordinate is not None else h.coordinates):
                    driven.setdefault(c, set()).add(h.kind)
        for c in coordinates:
            if driven.get(c.name) == {"translation"}:
                c.kind = "translational"

        gravity = self.numbers(model, "gravity", 3, [0, -9.80665, 0])
        return ModelSpec(
            name=model.get("name", self.path.stem),
            coordinates=coordinates,
            segments=list(segments.values()),
            muscles=muscles,
            couplers=couplers,
            osim_wrap_objects=wrap_objects,
            gravity=tuple(gravity),
            description=f"read from {self.path.name}",
        )

    def check_couplers(self, couplers: list[CouplerSpec], els: list[Any], names: set[str]) -> None:
        """Each coupler names known coordinates, no coordinate is coupled twice, no loop."""
        deps: dict[str, tuple[str, Any]] = {}
        for c, el in zip(couplers, els, strict=True):
            for role, n in (("dependent", c.dependent), ("independent", c.independent)):
                if n not in names:
                    raise self.fail(el, f"unknown {role} coordinate {n!r}")
            if c.dependent in deps:
                raise self.fail(el, f"coordinate {c.dependent!r} is already coupled (line "
                                    f"{deps[c.dependent][1].sourceline})")
            deps[c.dependent] = (c.independent, el)
        for start, (_, el) in deps.items():
            chain, at = [start], deps[start][0]
            while at in deps:
                if at == start:
                    raise self.fail(el, "coordinate couplers form a loop: "
                                        + " <- ".join([*chain, start]))
                chain.append(at)
                if len(chain) > len(deps):
                    break  # a loop elsewhere, reported from its own start
                at = deps[at][0]

    def joint(self, joint: Any, coordinates: list[CoordinateSpec]) -> SegmentSpec:
        parent = self.frame(joint, joint.findtext("socket_parent_frame") or "")
        child = self.frame(joint, joint.findtext("socket_child_frame") or "")
        names = []
        for c in joint.iterfind("coordinates/Coordinate"):
            names.append(c.get("name"))
            rng = self.numbers(c, "range", 2, [-np.pi, np.pi])
            coordinates.append(CoordinateSpec(
                c.get("name"), (float(rng[0]), float(rng[1])), self.number(c, "default_value", 0.0),
                locked=self.flag(c, "locked"),
                description="clamped" if self.flag(c, "clamped") else "",
            ))
        axes: list[tuple[str, FloatArray, Any, Any]] = []
        # the F frame's extra rotation (in F) and the M frame's inverse, beyond X_PF X_BM^-1
        f_extra, m_inverse = np.eye(3), np.eye(3)
        pin: tuple[FloatArray, FloatArray, str] | None = None
        if joint.tag == "CustomJoint":
            st = joint.find("SpatialTransform")
            if st is None:
                raise self.fail(joint, "missing <SpatialTransform>")
            by_name = {ta.get("name"): ta for ta in st.iterfind("TransformAxis")}
            # OpenSim applies the translations (in F) after the rotations: X = [R1 R2 R3, t].
            for kind, keys in (("translation", ("translation1", "translation2", "translation3")),
                               ("rotation", ("rotation1", "rotation2", "rotation3"))):
                for key in keys:
                    ta = by_name.get(key)
                    if ta is None:
                        continue
                    coords = (ta.findtext("coordinates") or "").split()
                    if len(coords) > 1:
                        axes.append((kind, self.numbers(ta, "axis", 3), tuple(coords),
                                     self.multi_function(ta, coords)))
                        continue
                    f = self.child_function(ta)
                    if not coords and isinstance(f, fn.Constant) and f.c == 0.0:
                        continue
                    axes.append((kind, self.numbers(ta, "axis", 3), coords[0] if coords else None, f))
        elif joint.tag == "ScapulothoracicJoint":
            # OpenSim's ScapulothoracicJoint::extendAddToSystem: an ellipsoid mobilizer (F =
            # the parent frame turned by +90 deg about its z, radii (y, x, z)) to a massless
            # body whose M frame is turned +90 deg about z, then a pin (winging) about
            # (-sin w, cos w, 0) through (ox, oy, 0) of that body, welded to the child frame
            if len(names) != 4:
                raise self.fail(joint, f"ScapulothoracicJoint needs 4 coordinates; got {len(names)}")
            radii = self.numbers(joint, "thoracic_ellipsoid_radii_x_y_z", 3)
            if not np.all(radii >= 0):
                raise self.fail(joint.find("thoracic_ellipsoid_radii_x_y_z"),
                                f"<thoracic_ellipsoid_radii_x_y_z> must be >= 0; got {radii.tolist()}")
            origin = self.numbers(joint, "scapula_winging_axis_origin", 2, [0, 0])
            w = self.number(joint, "scapula_winging_axis_direction", 0.0)
            semi = (radii[1], radii[0], radii[2])
            axes = [("translation", np.eye(3)[k], (names[0], names[1]),
                     fn.EllipsoidTranslation(component=k, semi=float(semi[k]))) for k in range(3)]
            axes += [("rotation", np.eye(3)[k], names[k], None) for k in range(3)]
            quarter = self.rotation(np.array([0.0, 0.0, np.pi / 2]))
            f_extra, m_inverse = quarter, quarter.T
            direction = np.array([-np.sin(w), np.cos(w), 0.0])
            pin = (m_inverse @ direction, m_inverse @ np.array([origin[0], origin[1], 0.0]), names[3])
        elif joint.tag == "EllipsoidJoint":
            if len(names) != 3:
                raise self.fail(joint, f"EllipsoidJoint needs 3 coordinates; got {len(names)}")
            semi = self.numbers(joint, "radii_x_y_z", 3)
            if not np.all(semi >= 0):
                raise self.fail(joint.find("radii_x_y_z"), f"<radii_x_y_z> must be >= 0; got {semi.tolist()}")
            # SimTK's ellipsoid mobilizer: X_FM = [Rx Ry Rz, (a n_x, b n_y, c n_z)], n = M's z in F
            axes = [("translation", np.eye(3)[k], (names[0], names[1]),
                     fn.EllipsoidTranslation(component=k, semi=float(semi[k]))) for k in range(3)]
            axes += [("rotation", np.eye(3)[k], names[k], None) for k in range(3)]
        elif joint.tag in SIMPLE_JOINTS:
            spec_axes = SIMPLE_JOINTS[joint.tag]
            if len(names) != len(spec_axes):
                raise self.fail(joint, f"{joint.tag} needs {len(spec_axes)} coordinates; got {len(names)}")
            axes = [(k, np.asarray(a), n, None) for (k, a), n in zip(spec_axes, names, strict=True)]
            # translations (along F's axes, as SimTK's Free and Planar mobilizers) first
            axes = [a for a in axes if a[0] == "translation"] + [a for a in axes if a[0] == "rotation"]
        else:
            raise self.fail(joint, f"unsupported joint type {joint.tag!r}")
        r_pf, p_pf = parent.rotation @ f_extra, parent.offset
        hinges = [
            HingeSpec(coord, tuple(r_pf @ axis), tuple(p_pf), function=f, kind=kind)
            if not isinstance(coord, tuple) else
            HingeSpec(None, tuple(r_pf @ axis), tuple(p_pf), function=f, kind=kind, coordinates=coord)
            for kind, axis, coord, f in axes
        ]
        if pin is not None:  # a last rotation, about an axis through a point of M
            hinges.append(HingeSpec(pin[2], tuple(r_pf @ pin[0]), tuple(p_pf + r_pf @ pin[1])))
        # Child body frame at zero joint amounts: X_PF [X_M^-1] X_BM^-1 (parent body frame).
        r_post = r_pf @ m_inverse @ child.rotation.T
        p_post = p_pf - r_post @ child.offset
        return SegmentSpec(
            child.body,
            parent.body,
            hinges=hinges,
            offset=tuple(p_post),
            rotation=tuple(map(tuple, r_post)),
        )

    def muscle(self, el: Any) -> MuscleSpec:
        if not self.flag(el, "appliesForce", True):
            self.warn(el, "appliesForce is false: the muscle is kept (its path is OpenSim's) "
                          "but carpus models it as an active muscle; remove it to leave it out")
        path = el.find("GeometryPath")
        fbp = el.find("FunctionBasedPath")
        if path is None and fbp is None:
            raise self.fail(el, "missing <GeometryPath>")
        if path is None:
            return self._muscle(el, self.function_path(fbp))
        points = []
        self.unique(path.iterfind("PathPointSet/objects/*"), "path point")
        self.unique(path.iterfind("PathWrapSet/objects/*"), "path wrap")
        previous = None
        for pt in path.iterfind("PathPointSet/objects/*"):
            if pt.tag not in ("PathPoint", "ConditionalPathPoint", "MovingPathPoint"):
                raise self.fail(pt, f"{pt.tag} is not supported yet")
            frame = self.frame(pt, pt.findtext("socket_parent_frame") or "")
            if pt.tag == "MovingPathPoint":
                points.append(self.moving_point(pt, frame))
                previous = None
                continue
            loc = frame.rotation @ self.numbers(pt, "location", 3) + frame.offset
            cond = None
            if pt.tag == "ConditionalPathPoint":
                coord = (pt.findtext("socket_coordinate") or "").strip().rstrip("/").split("/")[-1]
                rng = self.numbers(pt, "range", 2)
                cond = PathCondition(coord, (float(rng[0]), float(rng[1])))
            if (previous is not None and previous[1].segment == frame.body
                    and float(np.linalg.norm(np.subtract(previous[1].position, loc))) < 1e-12):
                self.zero_pieces.append(f"{el.get('name')} {previous[0].get('name')!r}-"
                                        f"{pt.get('name')!r} (line {pt.sourceline})")
            points.append(PathPointSpec(frame.body, tuple(loc), pt.get("name", ""), cond))
            previous = (pt, points[-1])
        wraps = []
        for w in path.iterfind("PathWrapSet/objects/PathWrap"):
            obj = (w.findtext("wrap_object") or "").strip()
            rng = self.numbers(w, "range", 2, [-1, -1])
            if np.any(rng != np.round(rng)):
                raise self.fail(w.find("range"), f"<range> must hold two integers; got {rng.tolist()}")
            method = (w.findtext("method") or "hybrid").strip()
            if method not in ("hybrid", "midpoint", "axial"):
                raise self.fail(w, f"unknown wrap method {method!r} (hybrid, midpoint or axial)")
            wraps.append((OsimPathWrapSpec(obj, (int(rng[0]), int(rng[1])), method), w))
        if (len(points) >= 2 and not any(isinstance(p, MovingPathPointSpec) for p in points)
                and not wraps and all(p.segment == points[0].segment and float(np.linalg.norm(
                    np.subtract(p.position, points[0].position))) < 1e-12 for p in points)):
            raise self.fail(path, f"muscle {el.get('name')!r}: the path has zero length at every "
                                  f"pose (all {len(points)} points at one place on "
                                  f"{points[0].segment!r})")
        return self._muscle(el, PointPathSpec(points, osim_wraps=wraps))  # type: ignore[arg-type]

    def _muscle(self, el: Any, path: PointPathSpec | PolynomialPathSpec) -> MuscleSpec:
        phys = opensim_muscle(el, self.fail)
        kept = {}
        for child in el:
            if not isinstance(child.tag, str) or child.tag in _CORE_PROPERTIES:
                continue
            if child.tag == "optimal_force" and (child.text or "").strip() in ("1", "1.0"):
                continue  # OpenSim's default for every muscle: nothing to keep
            key = child.get("name") if child.tag in ("SimmSpline",) and child.get("name") \
                else child.tag
            kept[key] = etree.tostring(child, encoding="unicode", with_tail=False)
        return MuscleSpec(
            name=el.get("name"),
            path=path,
            max_isometric_force=self.number(el, "max_isometric_force"),
            optimal_fiber_length=self._checked(el, "optimal_fiber_length"),
            tendon_slack_length=self._checked(el, "tendon_slack_length"),
            pennation_angle=self.number(el, "pennation_angle_at_optimal", 0.0),
            max_contraction_velocity=self.number(el, "max_contraction_velocity", 10.0),
            curve_family=el.tag,
            min_activation=min(max(self.number(el, "min_control", DEFAULT_MIN_CONTROL.get(el.tag, 0.0),
                                               infinite=True), 0.0), 1.0),
            max_activation=min(max(self.number(el, "max_control", 1.0, infinite=True), 0.0), 1.0),
            **phys.spec_fields(),
            osim_class=el.tag,
            osim_properties=kept,
        )

    def function_path(self, el: Any) -> PolynomialPathSpec:
        """A ``FunctionBasedPath`` (OpenSim 4.5+) as a polynomial path.

        Its ``length_function`` (a ``MultivariatePolynomialFunction``, or a
        ``PolynomialFunction``, ``LinearFunction`` or ``Constant`` of one coordinate)
        becomes a :class:`~carpus.spec.PolynomialPathSpec` over ``coordinate_paths``;
        the moment arms are its exact ``-dL/dq``, as OpenSim computes them when the
        file gives no ``moment_arm_functions``. Given ones are reported and not used.
        """
        refs = (el.findtext("coordinate_paths") or "").split()
        if not refs:
            raise self.fail(el, "<coordinate_paths> names no coordinate")
        names = []
        for ref in refs:
            name = ref.rstrip("/").split("/")[-1]
            if name not in self.coordinate_names:
                raise self.fail(el, f"<coordinate_paths>: unknown coordinate {ref!r}")
            names.append(name)
        holder = el.find("length_function")
        funcs = [] if holder is None else [c for c in holder if isinstance(c.tag, str)]
        if len(funcs) != 1:
            raise self.fail(el if holder is None else holder,
                            "<length_function> must hold exactly one function")
        f = funcs[0]
        n = len(names)
        if f.tag == "MultivariatePolynomialFunction":
            dim, order = self.number(f, "dimension"), self.number(f, "order")
            if dim != round(dim) or order != round(order) or order < 0:
                raise self.fail(f, f"<dimension> and <order> must be integers >= 0; got {dim}, {order}")
            if int(dim) != n:
                raise self.fail(f, f"the length function takes {int(dim)} arguments but "
                                   f"<coordinate_paths> lists {n} coordinates")
            exponents: list[list[int]] = []

            def terms(prefix: list[int], left: int, k: int) -> None:
                if k == n - 1:
                    exponents.extend(prefix + [e] for e in range(left + 1))
                    return
                for e in range(left + 1):
                    terms(prefix + [e], left - e, k + 1)

            terms([], int(order), 0)
            coefficients = self.numbers(f, "coefficients")
            if len(coefficients) != len(exponents):
                raise self.fail(f, f"a polynomial of {n} arguments and order {int(order)} has "
                                   f"{len(exponents)} coefficients; got {len(coefficients)}")
        elif f.tag in ("PolynomialFunction", "LinearFunction", "Constant"):
            if n != 1:
                raise self.fail(f, f"the length function {f.tag} takes 1 argument but "
                                   f"<coordinate_paths> lists {n} coordinates")
            if f.tag == "Constant":
                coefficients = np.array([self.number(f, "value")])
            elif f.tag == "LinearFunction":
                coefficients = self.numbers(f, "coefficients", 2)
            else:
                coefficients = self.numbers(f, "coefficients")
            exponents = [[len(coefficients) - 1 - k] for k in range(len(coefficients))]
        else:
            raise self.fail(f, f"length function {f.tag} is not supported (carpus reads "
                               "polynomial length functions)")
        if not np.all(np.isfinite(coefficients)):
            raise self.fail(f, "the length function's coefficients must be finite")
        for extra in ("moment_arm_functions", "lengthening_speed_function"):
            given = el.find(extra)
            if given is not None and any(isinstance(c.tag, str) for c in given):
                self.warn(given, f"<{extra}> is not used: carpus takes the moment arms and "
                                 "lengthening speed from the length function (-dL/dq)")
        return PolynomialPathSpec(coordinates=names, exponents=exponents,
                                  coefficients=[float(c) for c in coefficients])

    def moving_point(self, pt: Any, frame: _Frame) -> MovingPathPointSpec:
        """A ``MovingPathPoint``: location functions of one coordinate, in its parent frame.

        As OpenSim 4.6: a missing ``<x_location>`` (y, z) is the constant 0, and the
        three functions must follow the same coordinate. A constant may do without
        a coordinate socket (OpenSim needs one, but the value cannot depend on it).
        """
        funcs: list[fn.AbstractFunction | None] = []
        coords: list[str | None] = []
        for axis in "xyz":
            holder = pt.find(f"{axis}_location")
            if holder is None or len(holder) == 0:
                f = None
            elif len(holder) == 1:
                f = self.function(holder[0])
            else:
                raise self.fail(holder, f"<{axis}_location> must hold exactly one function")
            ref = (pt.findtext(f"socket_{axis}_coordinate") or "").strip()
            name = ref.rstrip("/").split("/")[-1] if ref else None
            if name is None and f is not None and not isinstance(f, fn.Constant):
                raise self.fail(pt, f"<{axis}_location> is a function but "
                                    f"<socket_{axis}_coordinate> names no coordinate (OpenSim 4.6 rejects this too)")
            if name is not None and name not in self.coordinate_names:
                raise self.fail(pt, f"<socket_{axis}_coordinate>: unknown coordinate {ref!r}")
            if isinstance(f, fn.Constant):
                f = None if f.c == 0.0 else f
                name = None  # a constant does not depend on its coordinate
            funcs.append(f)
            coords.append(name)
        driving = {c for c in coords if c is not None}
        if len(driving) > 1:
            raise self.fail(pt, "x, y and z locations follow different coordinates "
                                f"{sorted(driving)}; OpenSim 4.6 requires one coordinate")
        return MovingPathPointSpec(
            frame.body, tuple(frame.offset), pt.get("name", ""),
            functions=(funcs[0], funcs[1], funcs[2]), coordinates=(coords[0], coords[1], coords[2]),
            rotation=tuple(map(tuple, frame.rotation)),
        )

    def wrap_objects(self, model: Any) -> tuple[list[Any], dict[str, str]]:
        """OpenSim wrap objects of every frame, in the frames' segment coordinates.

        Also returns the wrap objects of types carpus does not represent (name -> type),
        each reported with a warning.
        """
        out: list[Any] = []
        unrepresented: dict[str, str] = {}
        for el in model.iter("WrapObjectSet"):
            for other in el.iterfind("objects/*"):
                if isinstance(other.tag, str) and other.tag not in WRAP_TYPES:
                    self.warn(other, f"wrap type {other.tag} is not represented; path wraps "
                                     "over it are ignored")
                    unrepresented[other.get("name", "")] = other.tag
        for el in model.iter(*WRAP_TYPES):
            owner = el.getparent().getparent().getparent()
            name = owner.get("name", self.ground if owner.tag == "Ground" else "")
            if owner.tag in ("Body", "Ground"):
                frame = _Frame(name, np.eye(3), np.zeros(3))
            elif owner.tag == "PhysicalOffsetFrame":
                frame = self.frame(owner, self.component_path(owner))
            else:
                self.warn(el, f"wrap object on an unknown frame {name!r}; ignored")
                unrepresented[el.get("name", "")] = f"{el.tag} on a {owner.tag}"
                continue
            r = frame.rotation @ self.rotation(self.numbers(el, "xyz_body_rotation", 3, [0, 0, 0]))
            t = frame.rotation @ self.numbers(el, "translation", 3, [0, 0, 0]) + frame.offset
            quadrant = (el.findtext("quadrant") or "all").strip()
            if quadrant == "Unassigned":
                quadrant = "all"
            if quadrant not in _QUADRANT_NAMES:
                raise self.fail(el, f"unknown quadrant {quadrant!r}")
            common = dict(rotation=tuple(map(tuple, r)), translation=tuple(t), quadrant=quadrant,
                          active=self.flag(el, "active", True))
            if el.tag == "WrapCylinder":
                radius, length = self.number(el, "radius", 1.0), self.number(el, "length", 1.0)
                if not (radius > 0 and length >= 0):
                    raise self.fail(el, f"radius must be > 0 and length >= 0; got {radius}, {length}")
                out.append(WrapCylinderSpec(el.get("name"), frame.body, radius=radius, length=length,
                                             rule="opensim", **common))
            elif el.tag == "WrapTorus":
                inner = self.number(el, "inner_radius", 0.01)  # OpenSim's defaults
                outer = self.number(el, "outer_radius", 0.05)
                if not (np.isfinite(inner) and np.isfinite(outer) and 0 < inner < outer):
                    raise self.fail(el, "a WrapTorus needs 0 < inner_radius < outer_radius "
                                        f"(as OpenSim 4.6); got {inner}, {outer}")
                out.append(OsimWrapTorusSpec(el.get("name"), frame.body, inner, outer, **common))
            elif el.tag == "WrapSphere":
                radius = self.number(el, "radius", 1.0)
                if not radius > 0:
                    raise self.fail(el, f"radius must be > 0; got {radius}")
                out.append(OsimWrapSphereSpec(el.get("name"), frame.body, radius, **common))
            else:
                dims = self.numbers(el, "dimensions", 3, [1, 1, 1])
                if not np.all(dims > 0):
                    raise self.fail(el, f"dimensions must be > 0; got {dims.tolist()}")
                out.append(OsimWrapEllipsoidSpec(el.get("name"), frame.body, tuple(dims), **common))
        return out, unrepresented

    def _checked(self, el: Any, tag: str) -> float:
        v = self.number(el, tag)
        if not v >= 0:
            raise self.fail(el.find(tag), f"<{tag}> must be >= 0; got {v}")
        return v


def read_osim(path: StrPath) -> ModelSpec:
    """Read an OpenSim 4 (or 3.x, upgraded on the fly) model file.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.osim`` file.

    Returns
    -------
    ModelSpec
        Ground and bodies as segments (SI units, radians); coupled coordinates as
        couplers, so the compiled model exposes the independent coordinates.

    Raises
    ------
    FileFormatError
        Naming the file, the line and the element, for malformed XML, an
        unsupported element or an invalid value.
    """
    p = Path(path)
    if p.suffix.lower() != ".osim":
        raise FileFormatError(f"{p}: expected an .osim file")
    return _Reader(p).read()

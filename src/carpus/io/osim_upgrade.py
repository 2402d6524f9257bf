"""Upgrade an OpenSim 3.x model document (``Version`` 30000–39999) to the 4.0 layout.

OpenSim 4 rewrites the XML of an older file while it loads it; :func:`upgrade_to_4`
does the same rewriting for the parts :mod:`carpus.io.osim` reads, in place, so that
the 4.0 reader needs no knowledge of 3.x. Moved and renamed elements keep their
``sourceline``; new elements get the line of the 3.x element they come from, so
errors still name the line in the original file.

What changes (OpenSim 4's own rules, see ``docs/osim_v3.md``):

* Each body's ``<Joint>`` moves to ``Model/JointSet/objects``. ``parent_body`` and
  the body holding the joint become ``socket_parent_frame`` / ``socket_child_frame``;
  a non-zero ``location_in_parent`` / ``orientation_in_parent`` (``location`` /
  ``orientation`` on the child side) becomes a ``PhysicalOffsetFrame``
  ``<body>_offset`` under the joint's ``<frames>``. ``CoordinateSet/objects`` becomes
  ``<coordinates>``. Separate ``inertia_xx`` … ``inertia_yz`` become ``<inertia>``.
* The body named ``ground`` becomes ``<Ground name="ground">`` with its wrap objects.
* A joint with ``<reverse>true</reverse>``: OpenSim 4 swaps its parent and child
  frames, so its transform runs from the 3.x child to the 3.x parent. Here the
  joint is rewritten as the equivalent forward ``CustomJoint`` (the inverse
  transform): possible when its rotations or its translations are constant, which
  covers every ``PinJoint``, ``SliderJoint``, ``UniversalJoint``, ``GimbalJoint`` and
  ``WeldJoint``. A reversed ``CustomJoint`` whose rotations and translations both
  vary is refused.
* Path points: ``<body>`` becomes ``socket_parent_frame``; a ``ConditionalPathPoint``'s
  ``<coordinate>`` and a ``MovingPathPoint``'s ``<x_coordinate>`` … become
  ``socket_coordinate`` / ``socket_x_coordinate`` … paths to the coordinate.
* ``isDisabled`` becomes ``isEnforced`` on constraints and ``appliesForce`` on forces,
  inverted. Before Version 30513 a muscle's ``min_control`` of exactly 0 gives way to
  the muscle type's default (0.01 for ``Thelen2003Muscle`` and
  ``Millard2012EquilibriumMuscle``). ``Schutte1993Muscle`` and ``Delp1990Muscle`` get
  their ``_Deprecated`` names.

Refused, naming the element and its line: ``Version`` below 30000, a non-empty
``<defaults>`` for a type the reader uses (OpenSim 3 used it to change property
defaults), the 4.0 pre-release layouts (``connectors``, ``Connector_*``,
``FrameSet``, a ``JointSet`` already in the model), a ``<Joint>`` holding several
joints or one on the ground body, a ``parent_body`` or a coordinate name that names
nothing, and the reversed joints above.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import numpy as np
from lxml import etree

from carpus.errors import FileFormatError
from carpus.io.osim_names import DEFAULT_MIN_CONTROL, SIMPLE_JOINTS

__all__ = ["upgrade_to_4"]

_FUNCTION_TAGS = ("Constant", "LinearFunction", "SimmSpline", "NaturalCubicSpline",
                 "PiecewiseLinearFunction", "PolynomialFunction", "MultiplierFunction",
                 "PiecewiseConstantFunction", "StepFunction", "Sine", "GCVSpline")

# Force types OpenSim 4 still reads under their 3.x names.
_RENAMED_FORCES = {"Schutte1993Muscle": "Schutte1993Muscle_Deprecated",
                   "Delp1990Muscle": "Delp1990Muscle_Deprecated"}

# Types whose property defaults a 3.x <defaults> block could change for carpus.
_READ_TYPES = {
    "Body", "Coordinate", "CustomJoint", "TransformAxis", "SpatialTransform",
    "PathPoint", "ConditionalPathPoint", "MovingPathPoint", "GeometryPath", "PathWrap",
    "WrapCylinder", "WrapEllipsoid", "WrapSphere", "WrapTorus",
    "CoordinateCouplerConstraint", *SIMPLE_JOINTS,
    "Schutte1993Muscle_Deprecated", "Schutte1993Muscle", "Delp1990Muscle", "Marker",
    "Thelen2003Muscle", "Millard2012EquilibriumMuscle",
    "Millard2012AccelerationMuscle", "DeGrooteFregly2016Muscle", "RigidTendonMuscle",
    *_FUNCTION_TAGS,
}

_BOOLS = {"true": True, "false": False}


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the unit vector ``axis`` (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def _body_fixed_xyz(angles: np.ndarray) -> np.ndarray:
    out = np.eye(3)
    for axis, a in zip(np.eye(3), angles, strict=True):
        out = out @ _rotation(axis, float(a))
    return out


def _text(values: Any) -> str:
    return " ".join(repr(float(v)) for v in values)


def _value(el: Any) -> str:
    return (el.text or "").strip()


class _Upgrade:
    def __init__(self, root: Any, where: Callable[[Any], str]) -> None:
        self.root = root
        self.where = where

    # -- helpers ---------------------------------------------------------------------
    def fail(self, el: Any, message: str) -> FileFormatError:
        return FileFormatError(f"{self.where(el)}: {message}")

    def new(self, parent: Any, tag: str, line_of: Any, text: str | None = None,
            name: str | None = None) -> Any:
        """A new child element that reports the line of the 3.x element ``line_of``."""
        el = etree.SubElement(parent, tag)
        if name is not None:
            el.set("name", name)
        if text is not None:
            el.text = text
        if line_of is not None and line_of.sourceline:
            el.sourceline = line_of.sourceline
        return el

    def vec3(self, owner: Any, *tags: str) -> tuple[np.ndarray, Any]:
        """The first of ``tags`` under ``owner`` as 3 numbers (zeros if absent), and its element."""
        for tag in tags:
            el = owner.find(tag)
            if el is None:
                continue
            try:
                values = np.array([float(v) for v in (el.text or "").split()])
            except ValueError:
                raise self.fail(el, f"<{tag}> must hold numbers; got {_value(el)!r}") from None
            if len(values) != 3:
                raise self.fail(el, f"<{tag}> must hold 3 numbers; got {len(values)}")
            return values, el
        return np.zeros(3), None

    def flag(self, el: Any) -> bool:
        value = _BOOLS.get((el.text or "").strip().lower())
        if value is None:
            raise self.fail(el, f"<{el.tag}> must be true or false; got {_value(el)!r}")
        return value

    def invert_flag(self, owner: Any, old: str, new: str) -> None:
        el = owner.find(old)
        if el is None:
            return
        if owner.find(new) is not None:
            raise self.fail(el, f"both <{old}> and <{new}> given")
        value = self.flag(el)
        el.tag = new
        el.text = "false" if value else "true"

    # -- document --------------------------------------------------------------------
    def run(self) -> None:
        root = self.root
        self.version = version = int(root.get("Version", "0"))
        if version < 30000:
            raise self.fail(root, f"document Version={version}: files older than OpenSim 3.0 "
                                  "(Version 30000) are not supported; open and save the model "
                                  "in OpenSim 4 to upgrade it")
        self.refuse_prerelease_layout(root, version)
        for defaults in list(root.iter("defaults")):
            self.defaults(defaults)
        model = root.find("Model")
        if model is not None:
            self.model(model)
        root.set("Version", "40000")

    def refuse_prerelease_layout(self, root: Any, version: int) -> None:
        for el in root.iter(etree.Element):
            tag = el.tag
            if tag in ("connectors", "FrameSet") or tag.startswith("Connector_"):
                raise self.fail(el, f"<{tag}> belongs to a pre-release OpenSim 4.0 layout "
                                    f"(Version={version}), which is not supported; open and "
                                    "save the model in OpenSim 4 to upgrade it")

    def defaults(self, el: Any) -> None:
        used = [c for c in el.iter(etree.Element) if c is not el and c.tag in _READ_TYPES]
        if used:
            raise self.fail(used[0], "OpenSim 3 <defaults> change the default properties of "
                                     f"<{used[0].tag}> objects; carpus does not apply them. "
                                     "Remove the <defaults> block or open and save the model "
                                     "in OpenSim 4")
        el.getparent().remove(el)

    def model(self, model: Any) -> None:
        if model.find("JointSet") is not None:
            raise self.fail(model.find("JointSet"), "a Model-level <JointSet> is not part of the "
                                                    "OpenSim 3 layout (joints belong to their bodies)")
        bodyset = model.find("BodySet")
        bodies = [] if bodyset is None else list(bodyset.iterfind("objects/Body"))
        ground = next((b for b in bodies if b.get("name") == "ground"), None)
        self.body_names = {b.get("name") for b in bodies if b is not ground}
        for body in bodies:
            self.inertia(body)

        joints: list[tuple[Any, str]] = []
        for body in bodies:
            holder = body.find("Joint")
            if holder is None:
                continue
            inner = list(holder.iterchildren(etree.Element))
            if len(inner) > 1:
                raise self.fail(holder, f"<Joint> must hold one joint; got {len(inner)}")
            if inner and body is ground:
                raise self.fail(inner[0], "the ground body cannot have a parent joint")
            if inner:
                joints.append((inner[0], body.get("name")))
            body.remove(holder)

        # coordinate name -> path, needed by the path points
        self.coordinates: dict[str, str] = {}
        for joint, _ in joints:
            for c in joint.xpath("CoordinateSet/objects/Coordinate | coordinates/Coordinate"):
                self.coordinates[c.get("name")] = f"/jointset/{joint.get('name')}/{c.get('name')}"

        if ground is not None:
            new_ground = etree.Element("Ground", name="ground")
            new_ground.sourceline = ground.sourceline
            wraps = ground.find("WrapObjectSet")
            if wraps is not None:
                new_ground.append(wraps)
            ground.getparent().remove(ground)
            bodyset.addprevious(new_ground)

        if joints:
            jointset = etree.Element("JointSet", name="jointset")
            jointset.sourceline = joints[0][0].sourceline
            objects = etree.SubElement(jointset, "objects")
            for joint, child in joints:
                self.joint(joint, child)
                objects.append(joint)
            bodyset.addnext(jointset)

        for point in model.iter("PathPoint", "ConditionalPathPoint", "MovingPathPoint", "Marker"):
            self.point(point)
        for con in model.iterfind("ConstraintSet/objects/*"):
            self.invert_flag(con, "isDisabled", "isEnforced")
        for force in model.iterfind("ForceSet/objects/*"):
            self.invert_flag(force, "isDisabled", "appliesForce")
            force.tag = _RENAMED_FORCES.get(force.tag, force.tag)
            if self.version < 30513 and force.tag in DEFAULT_MIN_CONTROL:
                self.min_control(force)

    def min_control(self, muscle: Any) -> None:
        """OpenSim 4's rule: a 3.x muscle's ``min_control`` of 0 gives way to the type's default."""
        el = muscle.find("min_control")
        if el is None:
            return
        try:
            value = float((el.text or "").strip())
        except ValueError:
            raise self.fail(el, f"<min_control> must be a number; got {_value(el)!r}") from None
        if abs(value) <= 1e-14:
            el.text = repr(DEFAULT_MIN_CONTROL[muscle.tag])

    def inertia(self, body: Any) -> None:
        """OpenSim 4's rule: six ``inertia_*`` values (1 1 1 0 0 0 where missing) → ``<inertia>``."""
        names = ("inertia_xx", "inertia_yy", "inertia_zz", "inertia_xy", "inertia_xz", "inertia_yz")
        parts = [body.find(n) for n in names]
        if all(p is None for p in parts):
            if body.find("inertia") is None and self.version < 30500:
                self.new(body, "inertia", body, "1.0 1.0 1.0 0.0 0.0 0.0")
            return
        values = [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]
        for i, p in enumerate(parts):
            if p is None:
                continue
            try:
                values[i] = float((p.text or "").strip())
            except ValueError:
                raise self.fail(p, f"<{p.tag}> must be a number; got {_value(p)!r}") from None
        old = body.find("inertia")
        if old is not None:
            raise self.fail(old, "both <inertia> and <inertia_xx> ... given")
        first = next(p for p in parts if p is not None)
        self.new(body, "inertia", first, _text(values))
        for p in parts:
            if p is not None:
                body.remove(p)

    def frame_path(self, el: Any, body: str) -> str:
        if body == "ground":
            return "/ground"
        if body not in self.body_names:
            raise self.fail(el, f"unknown body {body!r}")
        return f"/bodyset/{body}"

    # -- joints ----------------------------------------------------------------------
    def joint(self, joint: Any, child: str) -> None:
        parent_el = joint.find("parent_body")
        if parent_el is None or not (parent_el.text or "").strip():
            raise self.fail(joint, "missing <parent_body>")
        parent = parent_el.text.strip()
        parent_path = self.frame_path(parent_el, parent)
        p_loc, p_loc_el = self.vec3(joint, "location_in_parent")
        p_ori, p_ori_el = self.vec3(joint, "orientation_in_parent")
        c_loc, c_loc_el = self.vec3(joint, "location", "location_in_child")
        c_ori, c_ori_el = self.vec3(joint, "orientation", "orientation_in_child")
        for el in (p_loc_el, p_ori_el, c_loc_el, c_ori_el):
            if el is not None:
                joint.remove(el)

        coord_set = joint.find("CoordinateSet")
        if coord_set is not None:
            coords = etree.Element("coordinates")
            coords.sourceline = coord_set.sourceline
            for c in coord_set.iterfind("objects/Coordinate"):
                coords.append(c)
            coord_set.addprevious(coords)
            joint.remove(coord_set)

        reverse = joint.find("reverse")
        if reverse is not None:
            reversed_ = self.flag(reverse)
            joint.remove(reverse)
            if reversed_:
                # OpenSim 4 swaps the frames; carpus keeps the 3.x parent as parent and
                # rewrites the joint's transform as its inverse.
                c_loc = c_loc + _body_fixed_xyz(c_ori) @ self.reverse(joint, reverse)

        frames = []
        for side, body, loc, ori, line in (("parent", parent, p_loc, p_ori, p_loc_el),
                                           ("child", child, c_loc, c_ori, c_loc_el)):
            path = parent_path if side == "parent" else self.frame_path(joint, child)
            if not (np.any(loc != 0.0) or np.any(ori != 0.0)):
                frames.append((path, None))
                continue
            frames.append((f"{body}_offset", (body, path, loc, ori, line)))

        parent_el.tag = "socket_parent_frame"
        parent_el.text = frames[0][0]
        socket_child = etree.Element("socket_child_frame")
        socket_child.text = frames[1][0]
        socket_child.sourceline = joint.sourceline
        parent_el.addnext(socket_child)
        made = [f for _, f in frames if f is not None]
        if made:
            holder = self.new(joint, "frames", joint)
            for body, path, loc, ori, line in made:
                pof = self.new(holder, "PhysicalOffsetFrame", line if line is not None else joint,
                               name=f"{body}_offset")
                self.new(pof, "socket_parent", pof, path)
                self.new(pof, "translation", pof, _text(loc))
                self.new(pof, "orientation", pof, _text(ori))

    def transform_axes(self, joint: Any) -> list[tuple[str, np.ndarray, str, Any]]:
        """The joint's six transform axes as (kind, axis, coordinates, function element)."""
        tag = joint.tag
        if tag == "CustomJoint":
            st = joint.find("SpatialTransform")
            if st is None:
                raise self.fail(joint, "missing <SpatialTransform>")
            by_name = {ta.get("name"): ta for ta in st.iterfind("TransformAxis")}
            out = []
            for kind in ("rotation", "translation"):
                for i in (1, 2, 3):
                    ta = by_name.get(f"{kind}{i}")
                    if ta is None:
                        out.append((kind, np.eye(3)[i - 1], "", None))
                        continue
                    axis, _ = self.vec3(ta, "axis")
                    if ta.find("axis") is None:
                        axis = np.array([1.0, 0.0, 0.0])
                    out.append((kind, axis, (ta.findtext("coordinates") or "").strip(),
                                self.axis_function(ta)))
            return out
        names = [c.get("name") for c in joint.iterfind("coordinates/Coordinate")]
        spec = SIMPLE_JOINTS[tag]
        if len(names) != len(spec):
            raise self.fail(joint, f"{tag} needs {len(spec)} coordinates; got {len(names)}")
        rot = [(np.asarray(a), n) for (k, a), n in zip(spec, names, strict=True) if k == "rotation"]
        tra = [(np.asarray(a), n) for (k, a), n in zip(spec, names, strict=True) if k == "translation"]
        out = []
        for kind, driven in (("rotation", rot), ("translation", tra)):
            for axis, name in driven:
                f = etree.Element("LinearFunction", name="function")
                etree.SubElement(f, "coefficients").text = "1 0"
                out.append((kind, axis, name, f))
            # the unused axes: zero, along the coordinate axes not taken (kept independent)
            spare = [a for a in np.eye(3) if not any(np.array_equal(a, d) for d, _ in driven)]
            out.extend((kind, a, "", None) for a in spare[: 3 - len(driven)])
        return out

    def axis_function(self, ta: Any) -> Any:
        for c in ta.iterchildren(etree.Element):
            if c.tag == "function":
                inner = list(c.iterchildren(etree.Element))
                if len(inner) != 1:
                    raise self.fail(c, "<function> must hold exactly one function")
                return inner[0]
            if c.get("name") == "function" or c.tag in _FUNCTION_TAGS:
                return c
        return None  # OpenSim's default: Constant 0

    def constant(self, f: Any) -> float | None:
        """The value of a constant function (None: not a Constant)."""
        if f is None:
            return 0.0
        if f.tag != "Constant":
            return None
        try:
            return float((f.findtext("value") or "0").strip())
        except ValueError:
            raise self.fail(f, f"<value> must be a number; got {f.findtext('value')!r}") from None

    def negated(self, f: Any, line: Any) -> Any:
        value = self.constant(f)
        if value is not None:
            out = etree.Element("Constant", name="function")
            etree.SubElement(out, "value").text = repr(-value) if value else "0"
        elif f.tag == "LinearFunction":
            out = copy.deepcopy(f)
            out.set("name", "function")
            c = out.find("coefficients")
            try:
                c.text = _text(-float(v) for v in (c.text or "").split())
            except (ValueError, AttributeError):
                raise self.fail(f, "LinearFunction needs two <coefficients>") from None
        else:
            out = etree.Element("MultiplierFunction", name="function")
            holder = etree.SubElement(out, "function")
            inner = copy.deepcopy(f)
            inner.attrib.pop("name", None)
            holder.append(inner)
            etree.SubElement(out, "scale").text = "-1"
        for el in out.iter(etree.Element):
            if el.sourceline is None:
                el.sourceline = line.sourceline
        return out

    def reverse(self, joint: Any, reverse_el: Any) -> np.ndarray:
        """Rewrite a reversed joint as the forward CustomJoint of the inverse transform.

        With ``X(q) = [R1 R2 R3, t]`` the 3.x transform (OpenSim 4 applies it from the
        3.x child's frame to the 3.x parent's), the forward joint is
        ``X⁻¹ = [R3ᵀ R2ᵀ R1ᵀ, -Rᵀ t]``. If ``t`` is constant, ``X = [I, t] [R, 0]`` and
        ``t`` goes into the child frame (returned, in that frame's axes); if ``R`` is
        constant, ``-Rᵀ t`` is a translation along the fixed axes ``Rᵀ a_k``.
        """
        if joint.tag == "WeldJoint":
            return np.zeros(3)
        if joint.tag not in ("CustomJoint", *SIMPLE_JOINTS):
            raise self.fail(reverse_el, f"<reverse>true</reverse> on a {joint.tag} is not supported")
        axes = self.transform_axes(joint)
        for kind, axis, _, _ in axes:
            if not np.linalg.norm(axis) > 0:
                raise self.fail(joint, f"a {kind} axis is zero")
        rot, tra = axes[:3], axes[3:]
        rot_const = [self.constant(f) for _, _, _, f in rot]
        tra_const = [self.constant(f) for _, _, _, f in tra]
        shift = np.zeros(3)
        if all(v is not None for v in tra_const):
            for (_, axis, _, _), v in zip(tra, tra_const, strict=True):
                shift += v * axis / np.linalg.norm(axis)
            new_tra = [(np.eye(3)[i], "", None) for i in range(3)]
        elif all(v is not None for v in rot_const):
            r = np.eye(3)
            for (_, axis, _, _), v in zip(rot, rot_const, strict=True):
                r = r @ _rotation(axis / np.linalg.norm(axis), v)
            new_tra = [(r.T @ axis, coords, self.negated(f, joint)) for _, axis, coords, f in tra]
        else:
            raise self.fail(reverse_el, "<reverse>true</reverse> on a joint whose rotations and "
                                        "translations both vary is not supported (its inverse is "
                                        "not a CustomJoint); open and save the model in OpenSim 4")
        new_rot = [(axis, coords, self.negated(f, joint)) for _, axis, coords, f in reversed(rot)]

        old = joint.find("SpatialTransform")
        st = etree.Element("SpatialTransform")
        st.sourceline = (old if old is not None else joint).sourceline
        for kind, entries in (("rotation", new_rot), ("translation", new_tra)):
            for i, (axis, coords, f) in enumerate(entries, start=1):
                ta = self.new(st, "TransformAxis", st, name=f"{kind}{i}")
                self.new(ta, "coordinates", st, coords)
                self.new(ta, "axis", st, _text(axis))
                ta.append(f if f is not None else self.negated(None, st))
        if old is not None:
            old.addprevious(st)
            joint.remove(old)
        else:
            joint.append(st)
        joint.tag = "CustomJoint"
        return shift

    # -- path points and markers -----------------------------------------------------
    def point(self, point: Any) -> None:
        body = point.find("body")
        if body is not None:
            if point.find("socket_parent_frame") is not None:
                raise self.fail(body, "both <body> and <socket_parent_frame> given")
            body.text = self.frame_path(body, (body.text or "").strip())
            body.tag = "socket_parent_frame"
        if point.tag == "ConditionalPathPoint":
            coord = point.find("coordinate")
            if coord is not None:
                name = (coord.text or "").strip()
                if not name:
                    raise self.fail(coord, "<coordinate> names no coordinate")
                coord.text = self.coordinate_path(coord, name)
                coord.tag = "socket_coordinate"
        elif point.tag == "MovingPathPoint":
            for axis in "xyz":
                coord = point.find(f"{axis}_coordinate")
                if coord is None:
                    continue
                name = (coord.text or "").strip()
                if not name:
                    point.remove(coord)
                    continue
                coord.text = self.coordinate_path(coord, name)
                coord.tag = f"socket_{axis}_coordinate"

    def coordinate_path(self, el: Any, name: str) -> str:
        if name not in self.coordinates:
            raise self.fail(el, f"unknown coordinate {name!r}")
        return self.coordinates[name]


def upgrade_to_4(root: etree._Element, where: Callable[[Any], str]) -> None:
    """Rewrite a 3.x ``<OpenSimDocument>`` tree, in place, into the OpenSim 4.0 layout.

    Parameters
    ----------
    root : lxml.etree._Element
        The ``<OpenSimDocument>`` element, ``Version`` 30000–39999. On return its
        ``Version`` is ``"40000"``.
    where : callable
        ``where(element)`` gives the ``"{path}: line N: <Tag name='x'>"`` prefix of an
        error message.

    Raises
    ------
    FileFormatError
        For a part of the document that cannot be upgraded, naming the element and
        its line.
    """
    _Upgrade(root, where).run()

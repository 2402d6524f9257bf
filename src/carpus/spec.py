"""Editable, name-based model specifications.

A spec is what the file readers and the built-in datasets produce. It refers to
segments, coordinates and wrap surfaces by name and can be edited freely; it is
validated and turned into arrays by :func:`carpus.compile`. All quantities are SI
(m, kg, N, s) and angles are radians; degrees exist only in files and on the CLI.

Kinematic convention
--------------------
Each segment frame sits, at the reference pose (all coordinates zero), at
``offset`` / ``rotation`` in its parent's frame. A joint is an ordered list of
hinges (product of exponentials): the hinge axes and points are given in the
parent frame at the reference pose, the first hinge is nearest the parent, and
each later hinge's axis is carried along by the earlier ones. Axes need not be
orthogonal.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from carpus.errors import SpecError

__all__ = [
    "CYLINDER_RULES",
    "CoordinateSpec",
    "CouplerSpec",
    "FrameSpec",
    "HingeSpec",
    "MarkerSpec",
    "ModelSpec",
    "MovingPathPointSpec",
    "MuscleSpec",
    "OsimPathWrapSpec",
    "OsimWrapEllipsoidSpec",
    "OsimWrapSphereSpec",
    "OsimWrapTorusSpec",
    "PathCondition",
    "PathPointSpec",
    "PointPathSpec",
    "PolynomialPathSpec",
    "PostureSpec",
    "SegmentSpec",
    "Vec3",
    "WrapCylinderSpec",
    "WrapSpec",
]

Vec3 = tuple[float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)


def _identity() -> tuple[Vec3, Vec3, Vec3]:
    return ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def _zero33() -> tuple[Vec3, Vec3, Vec3]:
    return (ZERO3, ZERO3, ZERO3)


@dataclass
class CoordinateSpec:
    """A generalised coordinate.

    Attributes
    ----------
    name : str
        Unique name, e.g. ``"flexion"``.
    range : tuple of float
        ``(min, max)`` in rad.
    default : float
        Default value in rad.
    locked : bool
        Whether the coordinate is held at its default (kept for OpenSim parity).
    description : str
        Sign convention in words, e.g. ``"+ = palmar flexion"``.
    kind : "rotational" or "translational"
        Rotational coordinates are in rad (degrees in files and on the CLI);
        translational ones are in m everywhere.
    """

    name: str
    range: tuple[float, float] = (-np.pi, np.pi)
    default: float = 0.0
    locked: bool = False
    description: str = ""
    kind: str = "rotational"


@dataclass
class HingeSpec:
    """One joint axis: a rotation about ``axis`` through ``point``, or a translation along it.

    The amount is ``ratio * q[coordinate]``, or ``function(q[coordinate])`` when a
    function (:mod:`carpus.geometry.functions`) is given; with ``coordinate=None``
    the function is evaluated at 0 (a fixed offset). ``axis`` (normalised at
    compile time) and ``point`` (m) are in the parent segment's frame at the
    reference pose; ``kind`` is ``"rotation"`` (rad) or ``"translation"`` (m).

    With ``coordinates`` (two or more names, ``coordinate`` None), the amount is
    ``function(q[coordinates])``, a :class:`~carpus.geometry.functions.AbstractMultiFunction`
    of them in this order: OpenSim's ``TransformAxis`` driven by several coordinates.
    """

    coordinate: str | None
    axis: Vec3
    point: Vec3 = ZERO3
    ratio: float = 1.0
    function: Any = None
    kind: str = "rotation"
    coordinates: tuple[str, ...] = ()


@dataclass
class CouplerSpec:
    """A dependent coordinate that follows an independent one: ``q_dep = function(q_ind)``.

    As OpenSim's ``CoordinateCouplerConstraint``: the compiled model exposes only the
    independent coordinates, and its moment arms include the coupled motion.
    """

    dependent: str
    independent: str
    function: Any


@dataclass
class SegmentSpec:
    """A rigid body.

    Attributes
    ----------
    name : str
        Unique name.
    parent : str or None
        Parent segment; ``None`` means fixed to the ground (the world frame).
    hinges : list of HingeSpec
        Joint to the parent, nearest-parent hinge first. Empty means welded.
    offset : Vec3
        Origin of this frame in the parent frame at the reference pose (m).
    rotation : 3x3 tuple
        Rows of the rotation matrix from this frame to the parent frame.
    mass : float
        kg.
    com : Vec3
        Centre of mass in this frame (m).
    inertia : 3x3 tuple
        Inertia tensor about the centre of mass, in this frame (kg m^2).
    """

    name: str
    parent: str | None = None
    hinges: list[HingeSpec] = field(default_factory=list)
    offset: Vec3 = ZERO3
    rotation: tuple[Vec3, Vec3, Vec3] = field(default_factory=_identity)
    mass: float = 0.0
    com: Vec3 = ZERO3
    inertia: tuple[Vec3, Vec3, Vec3] = field(default_factory=_zero33)


@dataclass
class MarkerSpec:
    """A named point fixed on a segment (landmark, joint centre), in m."""

    name: str
    segment: str
    position: Vec3


@dataclass
class PathCondition:
    """A via point is active iff ``range[0] - 1e-5 <= q[coordinate] <= range[1] + 1e-5`` (rad).

    The 1e-5 rad inclusive tolerance is OpenSim's ``ConditionalPathPoint`` rule.
    """

    coordinate: str
    range: tuple[float, float]


@dataclass
class PathPointSpec:
    """A path point fixed on a segment (m, segment frame), optionally conditional."""

    segment: str
    position: Vec3
    name: str = ""
    condition: PathCondition | None = None


@dataclass
class MovingPathPointSpec(PathPointSpec):
    """A path point that slides on its segment as coordinates change (OpenSim ``MovingPathPoint``).

    Its location in the segment frame is ``position + rotation @ (f_x(q[c_x]),
    f_y(q[c_y]), f_z(q[c_z]))`` (m): ``functions`` holds f_x, f_y, f_z
    (:mod:`carpus.geometry.functions`; ``None`` contributes 0) and ``coordinates``
    their coordinate names (``None``: the function is evaluated at 0; coupled
    coordinates are allowed). ``position`` and ``rotation`` (rows, from the frame
    the functions are given in to the segment frame) place that frame, e.g. an
    OpenSim offset frame; the default is the segment frame itself. Paths with a
    moving point are computed by the (compiled) path set of
    :mod:`carpus.geometry.osim_wrap`, with exact moment arms ``-dL/dq``.

    With ``clamped`` (the default, OpenSim 4.6's ``MovingPathPoint`` rule) each
    coordinate is clamped into its range before its function is evaluated, so the
    point stops at the range's ends and contributes nothing to the moment arm beyond
    them; ``clamped=False`` evaluates the functions at the coordinate itself.
    """

    functions: tuple[Any, Any, Any] = (None, None, None)
    coordinates: tuple[str | None, str | None, str | None] = (None, None, None)
    rotation: tuple[Vec3, Vec3, Vec3] = field(default_factory=_identity)
    clamped: bool = True


@dataclass
class _OsimPlacement:
    """The fields every OpenSim wrap object has, keyword-only: ``rotation`` (rows of the
    rotation from the wrap frame to the segment frame), ``translation`` (the wrap frame's
    origin in the segment frame, m), ``quadrant`` and ``active`` (see
    :class:`WrapCylinderSpec`)."""

    rotation: tuple[Vec3, Vec3, Vec3] = field(default_factory=_identity, kw_only=True)
    translation: Vec3 = field(default=ZERO3, kw_only=True)
    quadrant: str = field(default="all", kw_only=True)
    active: bool = field(default=True, kw_only=True)


#: The two ways a path wraps over a :class:`WrapCylinderSpec`.
CYLINDER_RULES = ("carpus", "opensim")

_CARPUS_CYLINDER_FIELDS = ("point", "axis", "radius", "side")
_OPENSIM_CYLINDER_FIELDS = ("radius", "length")


@dataclass
class WrapCylinderSpec(_OsimPlacement):
    """A wrapping cylinder fixed on a segment, wrapped by one of two rules.

    ``rule="carpus"`` (the default): carpus's exact wrap over an infinite cylinder, given
    by ``point``, ``axis``, ``radius`` and ``side``. Such cylinders are listed in
    :attr:`ModelSpec.wrap_cylinders` and used by a path's :class:`WrapSpec`.

    ``rule="opensim"``: an OpenSim ``WrapCylinder``, wrapped with OpenSim's own
    (heuristic) rules so that lengths and moment arms agree with OpenSim's (see
    ``docs/osim_wraps.md``), given by ``rotation``, ``translation``, ``radius``,
    ``length``, ``quadrant`` and ``active``. Such cylinders are listed, with the other
    OpenSim wrap objects, in :attr:`ModelSpec.osim_wrap_objects` and used by a path's
    :class:`OsimPathWrapSpec`. :func:`carpus.models.opensim_rules.opensim_cylinder`
    restates a carpus cylinder by this rule.

    Attributes
    ----------
    name : str
        Unique name (among the carpus cylinders, or among the OpenSim wrap objects).
    segment : str
        Segment the cylinder is fixed to.
    point : Vec3
        ``rule="carpus"``: a point on the axis (m, segment frame).
    axis : Vec3
        ``rule="carpus"``: axis direction (segment frame); normalised at compile time.
    radius : float
        m, > 0 (both rules).
    side : Vec3
        ``rule="carpus"``: a direction (segment frame) naming the side of the cylinder
        the path must pass on. The wrapped arc is the one, of the two around the cylinder,
        that crosses this side. The component along the axis is ignored.
    rule : str
        ``"carpus"`` or ``"opensim"``.
    length : float
        ``rule="opensim"``: m; wrapping is dropped when both tangent points lie beyond
        ``±length/2``.
    rotation : 3x3 tuple
        ``rule="opensim"``: rows of the rotation from the wrap frame to the segment
        frame; the cylinder axis is the wrap frame's z.
    translation : Vec3
        ``rule="opensim"``: wrap-frame origin (the cylinder's centre) in the segment
        frame (m).
    quadrant : str
        ``rule="opensim"``: ``"all"`` or one of ``"x" "+x" "-x" "y" "+y" "-y" "z" "+z"
        "-z"`` (wrap frame).
    active : bool
        ``rule="opensim"``: OpenSim's ``active``; an inactive object never wraps.

    Raises
    ------
    SpecError
        At construction, for an unknown ``rule``, or a field of the other rule given
        (``side`` with ``rule="opensim"``, ``length`` with ``rule="carpus"``), or a field
        of this rule missing. Values (radius > 0, finite numbers) are checked by
        :func:`carpus.compile`.
    """

    name: str
    segment: str
    point: Vec3 | None = None
    axis: Vec3 | None = None
    radius: float | None = None
    side: Vec3 | None = None
    rule: Literal["carpus", "opensim"] = "carpus"
    length: float | None = None

    def __post_init__(self) -> None:
        where = f"wrap cylinder {self.name!r}"
        if self.rule not in CYLINDER_RULES:
            raise SpecError(f"{where}: rule must be one of {', '.join(CYLINDER_RULES)}; got "
                            f"{self.rule!r}")
        needed, other = ((_CARPUS_CYLINDER_FIELDS, ("length",)) if self.rule == "carpus"
                         else (_OPENSIM_CYLINDER_FIELDS, ("point", "axis", "side")))
        missing = [f for f in needed if getattr(self, f) is None]
        if missing:
            raise SpecError(f"{where}: rule {self.rule!r} needs {', '.join(missing)}")
        given = [f for f in other if getattr(self, f) is not None]
        if given:
            verb = "does" if len(given) == 1 else "do"
            raise SpecError(f"{where}: {', '.join(given)} {verb} not apply to rule {self.rule!r}")


@dataclass
class WrapSpec:
    """Wrapping of the path segment that starts at point ``after`` (0-based).

    With several ``cylinders``, each is wrapped alone and the most constraining one
    (the longest path) is used; Monsabert et al. 2018 pair a carpal and a
    retinaculum cylinder this way. ``conditions`` (one per cylinder, or None)
    restricts a cylinder to a coordinate range, e.g. "C_flex only in flexion".
    """

    after: int
    cylinders: list[str]
    conditions: list[PathCondition | None] | None = None


@dataclass
class OsimWrapEllipsoidSpec(_OsimPlacement):
    """An OpenSim ``WrapEllipsoid`` (semi-axes ``dimensions`` along the wrap frame's x, y, z, m).

    Other attributes as :class:`WrapCylinderSpec` with ``rule="opensim"``.
    """

    name: str
    segment: str
    dimensions: Vec3


@dataclass
class OsimWrapSphereSpec(_OsimPlacement):
    """An OpenSim ``WrapSphere`` of ``radius`` (m).

    Other attributes as :class:`WrapCylinderSpec` with ``rule="opensim"``.
    """

    name: str
    segment: str
    radius: float


@dataclass
class OsimWrapTorusSpec(_OsimPlacement):
    """An OpenSim ``WrapTorus``: a tube of radius ``inner_radius`` around a circle of radius
    ``outer_radius`` (m, 0 < inner < outer) in the wrap frame's xy plane, centred on its z
    axis. Paths wrap the inside of the ring, as OpenSim's ``WrapTorus`` does
    (:func:`carpus.geometry.osim_torus.wrap_torus`). Other attributes as
    :class:`WrapCylinderSpec` with ``rule="opensim"``.
    """

    name: str
    segment: str
    inner_radius: float
    outer_radius: float


@dataclass
class OsimPathWrapSpec:
    """An OpenSim ``PathWrap``: the path wraps over OpenSim wrap object ``object``.

    ``range`` holds OpenSim's 1-based first and last path points to consider
    (values below 1 mean the first / last point); ``method`` is OpenSim's
    ``hybrid``, ``midpoint`` or ``axial`` (used by ellipsoids only).
    """

    object: str
    range: tuple[int, int] = (-1, -1)
    method: str = "hybrid"


@dataclass
class PointPathSpec:
    """A muscle path made of via points and wraps.

    ``osim_wraps`` (OpenSim path wraps, applied in order with OpenSim's rules) and
    ``wraps`` (carpus's exact cylinders) cannot be combined in one path.
    """

    points: list[PathPointSpec]
    wraps: list[WrapSpec] = field(default_factory=list)
    osim_wraps: list[OsimPathWrapSpec] = field(default_factory=list)


@dataclass
class PolynomialPathSpec:
    """A surrogate path: the MTU length is a polynomial in the coordinates.

    ``length(q) = sum_k coefficients[k] * prod_j q_j ** exponents[k][j]`` (m, rad),
    and the moment arms are its exact negative gradient. ``exponents`` has one row
    per term and one column per coordinate listed in ``coordinates``.
    """

    coordinates: list[str]
    exponents: list[list[int]]
    coefficients: list[float]


@dataclass
class MuscleSpec:
    """A muscle-tendon unit.

    Attributes
    ----------
    name : str
        Unique name.
    path : PointPathSpec or PolynomialPathSpec
        Its geometry.
    max_isometric_force : float
        F_max (N).
    optimal_fiber_length : float
        l_opt (m).
    tendon_slack_length : float
        l_ts (m).
    pennation_angle : float
        Pennation at optimal fibre length (rad).
    max_contraction_velocity : float
        In optimal fibre lengths per second.
    pcsa : float or None
        Physiological cross-sectional area (m^2) where known.
    curve_family : str
        Tag of the force-length-velocity curves this muscle was published with.
    min_activation, max_activation : float
        Activation (control) limits, OpenSim's ``min_control``/``max_control``.
    curves : CurveSet or None
        The muscle's own force-length-velocity and tendon curves
        (:class:`carpus.muscles.curves.CurveSet`), e.g. as an ``.osim`` file defines
        them; None (built-in models): the set of the ``curve_family`` tag.
    fiber_velocity : AbstractFiberVelocity or None
        The rule giving the fibre velocity of the elastic-tendon state equation
        (:mod:`carpus.muscles.fiber_dynamics`); None: not specified.
    activation : AbstractActivation or None
        The muscle's activation dynamics (:mod:`carpus.activation`); None: not specified.
    rigid_tendon : bool
        True for a tendon of constant length (OpenSim ``RigidTendonMuscle`` or
        ``ignore_tendon_compliance``).
    fiber_damping : float
        Normalised fibre damping (1, >= 0): force ``F_max d v~`` along the fibre
        (OpenSim ``fiber_damping``; Schutte 1993's ``damping``).
    osim_class : str
        The OpenSim class the muscle was read as ("" if not read from a file).
    osim_properties : dict of str to str
        What :func:`carpus.io.osim_write.write_osim` needs to write the muscle
        back exactly: the file's property elements as XML text, by tag.
    """

    name: str
    path: PointPathSpec | PolynomialPathSpec
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_angle: float = 0.0
    max_contraction_velocity: float = 10.0
    pcsa: float | None = None
    curve_family: str = "generic"
    min_activation: float = 0.0
    max_activation: float = 1.0
    curves: Any = None
    fiber_velocity: Any = None
    activation: Any = None
    rigid_tendon: bool = False
    fiber_damping: float = 0.0
    osim_class: str = ""
    osim_properties: dict[str, str] = field(default_factory=dict)


@dataclass
class FrameSpec:
    """A named reference frame fixed on a segment (e.g. the ISB radius frame).

    Workflows refer to frames by name: the joint-reaction-force limits of static
    optimisation (:class:`carpus.optimization.JointReactionLimits` with ``frame``) and
    the gravity directions of :class:`PostureSpec`.

    Attributes
    ----------
    name : str
        Unique name among the frames, e.g. ``"radius"``.
    segment : str
        Segment the frame is fixed to.
    axes : 3x3 tuple
        Rows: the frame's unit x, y, z axes in the segment's frame (a proper rotation,
        checked by :func:`carpus.compile` to 1e-9).
    origin : Vec3
        The frame's origin in the segment's frame (m).
    description : str
        What the axes are, in words (e.g. ``"x palmar, y proximal, z ulnar"``).
    """

    name: str
    segment: str
    axes: tuple[Vec3, Vec3, Vec3] = field(default_factory=_identity)
    origin: Vec3 = ZERO3
    description: str = ""


@dataclass
class PostureSpec:
    """A named posture: the direction of gravity for one orientation of the limb.

    ``direction`` is given in frame ``frame`` (a :class:`FrameSpec` name; ``None``: the
    world frame) and normalised at compile time; the frame must sit on a segment welded
    to the ground (no hinge between it and the world), so the direction is constant.
    The magnitude is the model's (``|ModelSpec.gravity|``). For example the Monsabert
    2018 wrist has ``palm-down`` (+x of the radius frame, palmar) and ``thumb-up``
    (+z, ulnar).
    """

    name: str
    direction: Vec3
    frame: str | None = None
    description: str = ""


@dataclass
class ModelSpec:
    """A whole model: coordinates, segments, muscles, wrap surfaces, markers.

    ``wrap_cylinders`` holds carpus's exact cylinders (:class:`WrapCylinderSpec` with
    ``rule="carpus"``) used by paths' ``wraps``; ``osim_wrap_objects`` holds OpenSim
    wrap objects (:class:`WrapCylinderSpec` with ``rule="opensim"``,
    :class:`OsimWrapEllipsoidSpec`, :class:`OsimWrapSphereSpec`,
    :class:`OsimWrapTorusSpec`) used by paths' ``osim_wraps``.

    ``passive_moments`` holds joint passive-moment objects (see
    :mod:`carpus.dynamics.passive`), each naming its coordinate. ``gravity`` is the
    world gravity vector (m/s^2); built-in models give it for their reference
    posture and let the workflows override it.

    ``frames`` are named reference frames (:class:`FrameSpec`) and ``postures`` named
    gravity directions (:class:`PostureSpec`); ``gravity_posture`` names the posture
    that ``gravity`` stands for (None: none of them), and must point along ``gravity``.
    """

    name: str
    coordinates: list[CoordinateSpec]
    segments: list[SegmentSpec]
    muscles: list[MuscleSpec] = field(default_factory=list)
    wrap_cylinders: list[WrapCylinderSpec] = field(default_factory=list)
    markers: list[MarkerSpec] = field(default_factory=list)
    passive_moments: list[Any] = field(default_factory=list)
    couplers: list[CouplerSpec] = field(default_factory=list)
    osim_wrap_objects: list[Any] = field(default_factory=list)
    gravity: Vec3 = (0.0, -9.81, 0.0)
    frames: list[FrameSpec] = field(default_factory=list)
    postures: list[PostureSpec] = field(default_factory=list)
    gravity_posture: str | None = None
    description: str = ""
    citation: str = ""

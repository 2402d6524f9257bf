"""The compiled, frozen model and :func:`compile`.

A :class:`Model` is a struct of read-only arrays in SI units and radians with a
name-to-index map for every kind of object. It never changes; edit a model with
``dataclasses.replace`` or by editing its spec and compiling again.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from carpus._readonly import frozen
from carpus.errors import SpecError, unknown
from carpus.physiology import MusclePhysiology
from carpus.spec import ModelSpec, MuscleSpec, PointPathSpec, PolynomialPathSpec

if TYPE_CHECKING:
    from carpus.geometry.paths import AbstractPathSet

__all__ = ["Model", "compile"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _index(names: tuple[str, ...]) -> Mapping[str, int]:
    return MappingProxyType({n: i for i, n in enumerate(names)})


@dataclass(frozen=True, slots=True, kw_only=True)
class Model:
    """A compiled musculoskeletal model (SI units, radians, read-only arrays).

    Shapes use ``n_dof`` coordinates, ``n_seg`` segments, ``n_hinge`` hinges,
    ``n_mus`` muscles and ``n_mark`` markers.

    Attributes
    ----------
    coordinate_range : (n_dof, 2) rad (m for translational coordinates)
    coordinate_rotational : (n_dof,) bool, False for sliding (metre) coordinates.
    coordinate_default : (n_dof,) rad
    segment_parent : (n_seg,) int, -1 for the ground; parents precede children.
    segment_offset : (n_seg, 3) m, frame origin in the parent frame at q = 0.
    segment_rotation : (n_seg, 3, 3), frame-to-parent rotation at q = 0.
    segment_mass : (n_seg,) kg
    segment_com : (n_seg, 3) m, segment frame.
    segment_inertia : (n_seg, 3, 3) kg m^2 about the centre of mass, segment frame.
    all_coordinate_names : the independent coordinates followed by the coupled
        (dependent) ones; ``n_all`` of them.
    coupler_dependent, coupler_independent : (n_coupler,) int, indices into the
        all-coordinates list, in evaluation order; coupler_functions their functions.
    hinge_segment : (n_hinge,) int; hinges of one segment are contiguous,
        nearest-parent first.
    hinge_coordinate : (n_hinge,) int into the all-coordinates list, -1 for none.
    hinge_ratio : (n_hinge,) hinge amount per unit coordinate (without a function).
    hinge_function : (n_hinge,) functions of the coordinate, or None (linear).
    hinge_arguments : (n_hinge,) tuples of indices into the all-coordinates list: for a
        hinge driven by several coordinates (its function an
        :class:`~carpus.geometry.functions.AbstractMultiFunction` of them; its
        ``hinge_coordinate`` is the first of them), empty otherwise.
    hinge_translation : (n_hinge,) bool, True for a sliding axis (m).
    hinge_axis : (n_hinge, 3) unit, parent frame at q = 0.
    hinge_point : (n_hinge, 3) m, parent frame at q = 0.
    max_isometric_force : (n_mus,) N
    optimal_fiber_length, tendon_slack_length : (n_mus,) m
    pennation_angle : (n_mus,) rad
    max_contraction_velocity : (n_mus,) optimal lengths per second
    pcsa : (n_mus,) m^2, NaN where unknown
    min_activation, max_activation : (n_mus,) activation (control) limits.
    marker_segment : (n_mark,) int; marker_position : (n_mark, 3) m.
    paths : tuple of path sets, each answering for some of the muscles.
    gravity : (3,) m/s^2, world frame.
    physiology : the muscles' OpenSim class, own curves, fibre-velocity rule,
        activation dynamics, rigid-tendon flags and fibre damping
        (:class:`carpus.physiology.MusclePhysiology`).
    """

    name: str
    description: str
    citation: str
    coordinate_names: tuple[str, ...]
    coordinate_index: Mapping[str, int]
    coordinate_range: FloatArray
    coordinate_default: FloatArray
    coordinate_locked: NDArray[np.bool_]
    coordinate_description: tuple[str, ...]
    coordinate_rotational: NDArray[np.bool_]
    segment_names: tuple[str, ...]
    segment_index: Mapping[str, int]
    segment_parent: IntArray
    segment_offset: FloatArray
    segment_rotation: FloatArray
    segment_mass: FloatArray
    segment_com: FloatArray
    segment_inertia: FloatArray
    all_coordinate_names: tuple[str, ...]
    coupler_dependent: IntArray
    coupler_independent: IntArray
    coupler_functions: tuple[Any, ...]
    hinge_segment: IntArray
    hinge_coordinate: IntArray
    hinge_ratio: FloatArray
    hinge_function: tuple[Any, ...]
    hinge_arguments: tuple[tuple[int, ...], ...] = ()
    hinge_translation: NDArray[np.bool_]
    hinge_axis: FloatArray
    hinge_point: FloatArray
    muscle_names: tuple[str, ...]
    muscle_index: Mapping[str, int]
    max_isometric_force: FloatArray
    optimal_fiber_length: FloatArray
    tendon_slack_length: FloatArray
    pennation_angle: FloatArray
    max_contraction_velocity: FloatArray
    pcsa: FloatArray
    min_activation: FloatArray
    max_activation: FloatArray
    curve_family: tuple[str, ...]
    wrap_cylinder_names: tuple[str, ...]
    wrap_cylinder_index: Mapping[str, int]
    marker_names: tuple[str, ...]
    marker_index: Mapping[str, int]
    marker_segment: IntArray
    marker_position: FloatArray
    paths: tuple[AbstractPathSet, ...]
    passive_moments: tuple[Any, ...]
    gravity: FloatArray
    physiology: MusclePhysiology

    @property
    def n_dof(self) -> int:
        """Number of coordinates."""
        return len(self.coordinate_names)

    @property
    def n_muscles(self) -> int:
        """Number of muscles."""
        return len(self.muscle_names)

    @property
    def n_segments(self) -> int:
        """Number of segments."""
        return len(self.segment_names)

    def coordinate(self, name: str) -> int:
        """Index of coordinate ``name``; the error lists the valid names."""
        try:
            return self.coordinate_index[name]
        except KeyError:
            raise unknown("coordinate", name, self.coordinate_names) from None

    def muscle(self, name: str) -> int:
        """Index of muscle ``name``; the error lists the valid names."""
        try:
            return self.muscle_index[name]
        except KeyError:
            raise unknown("muscle", name, self.muscle_names) from None

    def segment(self, name: str) -> int:
        """Index of segment ``name``; the error lists the valid names."""
        try:
            return self.segment_index[name]
        except KeyError:
            raise unknown("segment", name, self.segment_names) from None

    def marker(self, name: str) -> int:
        """Index of marker ``name``; the error lists the valid names."""
        try:
            return self.marker_index[name]
        except KeyError:
            raise unknown("marker", name, self.marker_names) from None

    def subtree(self, name: str) -> NDArray[np.bool_]:
        """(n_seg,) True for segment ``name`` and every segment attached distal to it."""
        root = self.segment(name)
        inside = np.zeros(self.n_segments, bool)
        for s in range(self.n_segments):  # parents precede children
            p = int(self.segment_parent[s])
            inside[s] = s == root or (p >= 0 and inside[p])
        return inside

    def to_display(self, q: Any) -> FloatArray:
        """Coordinates ``(..., n_dof)`` in file/CLI units: degrees, metres for sliders."""
        return np.where(self.coordinate_rotational, np.rad2deg(np.asarray(q, dtype=np.float64)), q)

    def from_display(self, values: Any, index: int | None = None) -> FloatArray:
        """Inverse of :meth:`to_display`; with ``index``, ``values`` belong to that coordinate."""
        v = np.asarray(values, dtype=np.float64)
        rot = self.coordinate_rotational if index is None else self.coordinate_rotational[index]
        return np.where(rot, np.deg2rad(v), v)

    def display_unit(self, index: int) -> str:
        """``"deg"`` or ``"m"`` for coordinate ``index``."""
        return "deg" if self.coordinate_rotational[index] else "m"

    def check_q(self, q: Any, what: str = "q") -> FloatArray:
        """Return ``q`` as a finite float array of shape ``(..., n_dof)`` or raise a clear error."""
        try:
            arr = np.asarray(q, dtype=np.float64)
        except (TypeError, ValueError):
            raise SpecError(f"{what} must be numeric; got {type(q).__name__} {q!r:.80}") from None
        if arr.ndim == 0 or arr.shape[-1] != self.n_dof:
            raise SpecError(
                f"{what} must have shape (..., {self.n_dof}) for model {self.name!r} "
                f"(coordinates {', '.join(self.coordinate_names)}); got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            bad = np.argwhere(~np.isfinite(arr))[0]
            raise SpecError(
                f"{what}[{', '.join(map(str, bad))}] ({self.coordinate_names[bad[-1]]}) is not "
                f"finite: {float(arr[tuple(bad)])!r}"
            )
        return arr


def _vec(value: Any, what: str, shape: tuple[int, ...] = (3,)) -> FloatArray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SpecError(f"{what} must be numeric; got {value!r}") from None
    if arr.shape != shape:
        raise SpecError(f"{what} must have shape {shape}; got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise SpecError(f"{what} must be finite; got {value!r}")
    return arr


def _unit(value: Any, what: str) -> FloatArray:
    v = _vec(value, what)
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise SpecError(f"{what} has zero length: {tuple(v.tolist())}")
    return v / n


def _unique(names: list[str], kind: str) -> tuple[str, ...]:
    seen: set[str] = set()
    for n in names:
        if not n:
            raise SpecError(f"a {kind} has an empty name")
        if n in seen:
            raise SpecError(f"duplicate {kind} name {n!r}")
        seen.add(n)
    return tuple(names)


#: SimTK's "significant" tolerance (eps^(7/8), ``NTraits<double>::getSignificant``), the
#: slop of its inertia check.
_INERTIA_SLOP = float(np.finfo(float).eps) ** 0.875


def _check_inertia(name: str, inertia: Any, simtk: bool = False) -> None:
    """Refuse an inertia that is not symmetric or has a negative principal moment.

    With ``simtk``, also SimTK's own test (``Inertia::isValidInertiaMatrix``, which
    OpenSim applies to every body): diagonal moments >= 0 and each at most the sum of
    the other two, to an absolute slop of eps^(7/8). That test reads the diagonal, not
    the principal moments: MoBL-ARMS's clavicle passes it although its principal
    moments break the triangle inequality, so the principal moments are held to
    ``>= 0`` only. :func:`compile` leaves the diagonal test out too: a carpus segment
    may stand for a rotor with inertia about one axis only (``yao2012``'s decoupled
    skeleton), which no rigid body has; the ``.osim`` reader applies it to a file's bodies.
    """
    i = _vec(inertia, f"segment {name!r} inertia", (3, 3))
    slop = max(float(np.max(np.abs(i))), 1.0) * _INERTIA_SLOP
    if np.max(np.abs(i - i.T)) > slop:
        raise SpecError(f"segment {name!r}: inertia must be symmetric; got {i.tolist()}")
    if simtk:
        d = np.diag(i)
        if np.any(d < 0):
            raise SpecError(f"segment {name!r}: inertia has a negative moment: diagonal "
                            f"{d.tolist()} kg m^2")
        for k in range(3):
            if d[(k + 1) % 3] + d[(k + 2) % 3] + _INERTIA_SLOP < d[k]:
                raise SpecError(f"segment {name!r}: inertia breaks the triangle inequality: "
                                f"diagonal {d.tolist()} kg m^2 (OpenSim refuses it)")
    moments = np.linalg.eigvalsh(0.5 * (i + i.T))
    if moments[0] < -slop:
        raise SpecError(f"segment {name!r}: inertia has a negative principal moment "
                        f"{float(moments[0])!r} kg m^2 (principal moments "
                        f"{[float(x) for x in moments]})")


def _non_finite(value: Any, where: str, seen: set[int]) -> str | None:
    """The first non-finite number inside ``value`` (spec dataclasses, carpus functions,
    sequences, arrays), as ``"where: value"``; None if all are finite."""
    import dataclasses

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
    from carpus.spec import MovingPathPointSpec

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
    from carpus.geometry.functions import AbstractMultiFunction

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


def _nonnegative(value: float, what: str) -> float:
    v = float(value)
    if not np.isfinite(v) or v < 0:
        raise SpecError(f"{what} must be finite and >= 0; got {value!r}")
    return v


def _positive(value: float, what: str) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise SpecError(f"{what} must be finite and > 0; got {value!r}")
    return v


def _physiology(muscles: list[MuscleSpec], names: tuple[str, ...]) -> MusclePhysiology:
    """The compiled :class:`MusclePhysiology` of ``muscles``, their objects' types checked."""
    from carpus.activation.dynamics import AbstractActivation
    from carpus.muscles.curves import CurveSet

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
    from carpus.geometry.paths import compile_paths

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
        _positive(m.max_isometric_force, f"muscle {m.name!r} max_isometric_force")
        _positive(m.optimal_fiber_length, f"muscle {m.name!r} optimal_fiber_length")
        _nonnegative(m.tendon_slack_length, f"muscle {m.name!r} tendon_slack_length")
        _positive(m.max_contraction_velocity, f"muscle {m.name!r} max_contraction_velocity")
        if not 0 <= m.pennation_angle < np.pi / 2:
            raise SpecError(
                f"muscle {m.name!r}: pennation_angle must be in [0, pi/2) rad; "
                f"got {m.pennation_angle!r}"
            )
        if m.pcsa is not None:
            _positive(m.pcsa, f"muscle {m.name!r} pcsa")
        if not 0.0 <= m.min_activation <= m.max_activation <= 1.0:
            raise SpecError(
                f"muscle {m.name!r}: need 0 <= min_activation <= max_activation <= 1; "
                f"got {m.min_activation!r}, {m.max_activation!r}"
            )
        if not isinstance(m.path, PointPathSpec | PolynomialPathSpec):
            raise SpecError(f"muscle {m.name!r}: path must be a PointPathSpec or PolynomialPathSpec")

    _zero_length_pieces(spec)
    cyl_names = _unique([c.name for c in spec.wrap_cylinders], "wrap cylinder")
    marker_names = _unique([k.name for k in spec.markers], "marker")
    for k in spec.markers:
        if k.segment not in seg_index:
            raise SpecError(f"marker {k.name!r}: unknown segment {k.segment!r}")

    for p in spec.passive_moments:
        cname = getattr(p, "coordinate", None)
        if cname not in coord_index:
            raise SpecError(f"passive moment {type(p).__name__}: unknown coordinate {cname!r}")

    paths = compile_paths(spec, all_index, seg_index, coord_index)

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
    )

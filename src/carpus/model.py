"""The compiled, frozen model.

A :class:`Model` is a struct of read-only arrays in SI units and radians with a
name-to-index map for every kind of object. It never changes. It is built by
:func:`carpus.compile` (:mod:`carpus.compiler`) from a spec; edit it with
:func:`carpus.edit` (:mod:`carpus.edit`) or by editing the spec and compiling again.
``dataclasses.replace(model, ...)`` is validated too: :meth:`Model.__post_init__`
checks every array's shape against the name tuples, the value ranges that
:func:`carpus.compile` checks (with the same messages), the index maps, and re-freezes
any writable array (a read-only copy), so an edited model is as safe as a compiled one.

Layer rule: this module imports only :mod:`carpus.spec`'s layer (errors, read-only
arrays, :mod:`carpus.physiology`) at run time. :func:`carpus.compile` lives in
:mod:`carpus.compiler`, a layer above (it compiles the geometry).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from carpus._readonly import frozen
from carpus._types import FloatArray, IntArray
from carpus.errors import SpecError, unknown
from carpus.physiology import MusclePhysiology

if TYPE_CHECKING:
    from carpus.geometry.paths import AbstractPathSet

__all__ = ["Model"]


def _index(names: tuple[str, ...]) -> Mapping[str, int]:
    return MappingProxyType({n: i for i, n in enumerate(names)})


def _lookup(index: Mapping[str, int], kind: str, name: str, names: tuple[str, ...]) -> int:
    """``index[name]``, or the :class:`~carpus.errors.UnknownNameError` listing ``names``."""
    try:
        return index[name]
    except KeyError:
        raise unknown(kind, name, names) from None


_EMPTY: Mapping[str, int] = MappingProxyType({})
_EMPTY_INT = frozen(np.zeros(0, np.int64), np.int64)
_EMPTY_AXES = frozen(np.zeros((0, 3, 3)))
_EMPTY_POINTS = frozen(np.zeros((0, 3)))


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
    frame_names : ``n_frame`` named reference frames (:class:`carpus.spec.FrameSpec`);
        frame_index their map; frame_segment (n_frame,) int; frame_axes
        (n_frame, 3, 3), rows the unit x, y, z axes in the segment frame;
        frame_origin (n_frame, 3) m, segment frame.
    posture_names : ``n_posture`` named postures (:class:`carpus.spec.PostureSpec`);
        posture_index their map; posture_direction (n_posture, 3) unit gravity
        directions in the world frame; gravity_posture the name of the posture that
        ``gravity`` stands for, or None.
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
    frame_names: tuple[str, ...] = ()
    frame_index: Mapping[str, int] = field(default_factory=lambda: _EMPTY)
    frame_segment: IntArray = field(default_factory=lambda: _EMPTY_INT)
    frame_axes: FloatArray = field(default_factory=lambda: _EMPTY_AXES)
    frame_origin: FloatArray = field(default_factory=lambda: _EMPTY_POINTS)
    posture_names: tuple[str, ...] = ()
    posture_index: Mapping[str, int] = field(default_factory=lambda: _EMPTY)
    posture_direction: FloatArray = field(default_factory=lambda: _EMPTY_POINTS)
    gravity_posture: str | None = None

    def __post_init__(self) -> None:
        _validate(self)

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
        return _lookup(self.coordinate_index, "coordinate", name, self.coordinate_names)

    def muscle(self, name: str) -> int:
        """Index of muscle ``name``; the error lists the valid names."""
        return _lookup(self.muscle_index, "muscle", name, self.muscle_names)

    def segment(self, name: str) -> int:
        """Index of segment ``name``; the error lists the valid names."""
        return _lookup(self.segment_index, "segment", name, self.segment_names)

    def marker(self, name: str) -> int:
        """Index of marker ``name``; the error lists the valid names."""
        return _lookup(self.marker_index, "marker", name, self.marker_names)

    def frame(self, name: str) -> int:
        """Index of named frame ``name``; the error lists the model's frames (or says it has none)."""
        try:
            return self.frame_index[name]
        except KeyError:
            if not self.frame_names:
                raise SpecError(f"model {self.name!r} has no named frames (ModelSpec.frames); "
                                f"frame {name!r} is unknown") from None
            raise unknown(f"frame of model {self.name!r}", name, self.frame_names) from None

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


def _check_muscle(name: str, max_isometric_force: float, optimal_fiber_length: float,
                  tendon_slack_length: float, max_contraction_velocity: float,
                  pennation_angle: float, pcsa: float | None, min_activation: float,
                  max_activation: float) -> None:
    """The value checks of one muscle's parameters, shared by :func:`carpus.compile` and
    :class:`Model` (so a spec and an edited model are refused with the same messages)."""
    _positive(max_isometric_force, f"muscle {name!r} max_isometric_force")
    _positive(optimal_fiber_length, f"muscle {name!r} optimal_fiber_length")
    _nonnegative(tendon_slack_length, f"muscle {name!r} tendon_slack_length")
    _positive(max_contraction_velocity, f"muscle {name!r} max_contraction_velocity")
    if not 0 <= pennation_angle < np.pi / 2:
        raise SpecError(
            f"muscle {name!r}: pennation_angle must be in [0, pi/2) rad; got {pennation_angle!r}"
        )
    if pcsa is not None:
        _positive(pcsa, f"muscle {name!r} pcsa")
    if not 0.0 <= min_activation <= max_activation <= 1.0:
        raise SpecError(
            f"muscle {name!r}: need 0 <= min_activation <= max_activation <= 1; "
            f"got {min_activation!r}, {max_activation!r}"
        )


#: Array fields of :class:`Model`: (dtype, shape in terms of the counts) for the checks of
#: :func:`_validate`. Counts: d = n_dof, s = n_seg, h = n_hinge, m = n_mus, k = n_mark,
#: c = n_coupler, f = n_frame, p = n_posture.
_ARRAYS: dict[str, tuple[Any, tuple[str | int, ...]]] = {
    "coordinate_range": (np.float64, ("d", 2)),
    "coordinate_default": (np.float64, ("d",)),
    "coordinate_locked": (np.bool_, ("d",)),
    "coordinate_rotational": (np.bool_, ("d",)),
    "segment_parent": (np.int64, ("s",)),
    "segment_offset": (np.float64, ("s", 3)),
    "segment_rotation": (np.float64, ("s", 3, 3)),
    "segment_mass": (np.float64, ("s",)),
    "segment_com": (np.float64, ("s", 3)),
    "segment_inertia": (np.float64, ("s", 3, 3)),
    "coupler_dependent": (np.int64, ("c",)),
    "coupler_independent": (np.int64, ("c",)),
    "hinge_segment": (np.int64, ("h",)),
    "hinge_coordinate": (np.int64, ("h",)),
    "hinge_ratio": (np.float64, ("h",)),
    "hinge_translation": (np.bool_, ("h",)),
    "hinge_axis": (np.float64, ("h", 3)),
    "hinge_point": (np.float64, ("h", 3)),
    "max_isometric_force": (np.float64, ("m",)),
    "optimal_fiber_length": (np.float64, ("m",)),
    "tendon_slack_length": (np.float64, ("m",)),
    "pennation_angle": (np.float64, ("m",)),
    "max_contraction_velocity": (np.float64, ("m",)),
    "pcsa": (np.float64, ("m",)),
    "min_activation": (np.float64, ("m",)),
    "max_activation": (np.float64, ("m",)),
    "marker_segment": (np.int64, ("k",)),
    "marker_position": (np.float64, ("k", 3)),
    "gravity": (np.float64, (3,)),
    "frame_segment": (np.int64, ("f",)),
    "frame_axes": (np.float64, ("f", 3, 3)),
    "frame_origin": (np.float64, ("f", 3)),
    "posture_direction": (np.float64, ("p", 3)),
}

#: What each count is, for the messages.
_COUNT_OF = {"d": "coordinate", "s": "segment", "h": "hinge", "m": "muscle", "k": "marker",
             "c": "coupler", "f": "frame", "p": "posture"}

#: Name tuples and the index maps built from them.
_INDEXED = (("coordinate_names", "coordinate_index"), ("segment_names", "segment_index"),
            ("muscle_names", "muscle_index"), ("wrap_cylinder_names", "wrap_cylinder_index"),
            ("marker_names", "marker_index"), ("frame_names", "frame_index"),
            ("posture_names", "posture_index"))


def _set(model: Model, field: str, value: Any) -> None:
    object.__setattr__(model, field, value)


#: Leading dimension -> (the spec's list, the prefix its model fields add), so that a
#: non-finite entry is named as :func:`carpus.compile` names it in the spec.
_SPEC_PATH = {"d": ("coordinates", "coordinate_"), "s": ("segments", "segment_"),
              "m": ("muscles", ""), "k": ("markers", "marker_"), "f": ("frames", "frame_")}


def _where(model: Model, field: str, k: tuple[int, ...]) -> str:
    """``field`` entry ``k`` as the spec path :func:`carpus.compile` would print, e.g.
    ``muscles['PL'].max_contraction_velocity`` or ``segments['hand'].com[1]``."""
    dim = _ARRAYS[field][1][0]
    if dim in _SPEC_PATH and field != "marker_segment":
        where, prefix = _SPEC_PATH[dim]  # type: ignore[index]
        names = getattr(model, {"d": "coordinate_names", "s": "segment_names", "m": "muscle_names",
                                "k": "marker_names", "f": "frame_names"}[dim])  # type: ignore[index]
        attr = field.removeprefix(prefix)
        return f"{where}[{names[k[0]]!r}].{attr}" + "".join(f"[{i}]" for i in k[1:])
    return field + "".join(f"[{i}]" for i in k)


def _array(model: Model, field: str, dtype: Any, shape: tuple[int, ...], count: str) -> NDArray[Any]:
    """``model.field`` as a read-only array of ``dtype`` and ``shape`` (a read-only copy when
    the given one is writable or of another type), or a named :class:`SpecError`."""
    value = getattr(model, field)
    try:
        arr = np.asarray(value)
        if arr.dtype != dtype:
            if dtype is np.bool_ and arr.dtype.kind != "b" and arr.size:
                raise TypeError
            if dtype is np.int64 and arr.dtype.kind not in "iu" and arr.size:
                raise TypeError
            arr = np.asarray(arr, dtype=dtype)
    except (TypeError, ValueError):
        kind = {np.float64: "numbers", np.int64: "integers", np.bool_: "booleans"}[dtype]
        raise SpecError(f"Model {model.name!r}: {field} must be {kind}; got "
                        f"{type(value).__name__} {value!r:.80}") from None
    if arr.shape != shape:
        raise SpecError(f"Model {model.name!r}: {field} must have shape {shape} ({count}); "
                        f"got {arr.shape}")
    bad = (np.isinf(arr) if field == "pcsa" else ~np.isfinite(arr)) if arr.dtype.kind == "f" else None
    if bad is not None and np.any(bad):
        raise SpecError(f"model {model.name!r}: a parameter is not finite: "
                        f"{_where(model, field, tuple(int(i) for i in np.argwhere(bad)[0]))} = "
                        f"{float(arr[tuple(np.argwhere(bad)[0])])!r}")
    if arr is not value or arr.flags.writeable or not arr.flags.c_contiguous:
        arr = frozen(arr, dtype)
    return arr


def _validate(model: Model) -> None:
    """The checks of :meth:`Model.__post_init__` (see the module docstring)."""
    for name_ in ("name", "description", "citation"):
        if not isinstance(getattr(model, name_), str):
            raise SpecError(f"Model: {name_} must be a str; got {getattr(model, name_)!r}")
    for names_field, index_field in _INDEXED:
        names = getattr(model, names_field)
        if isinstance(names, str) or not all(isinstance(n, str) for n in names):
            raise SpecError(f"Model {model.name!r}: {names_field} must be a tuple of str; "
                            f"got {names!r:.80}")
        names = _unique(list(names), names_field.removesuffix("_names").replace("_", " "))
        _set(model, names_field, names)
        if dict(getattr(model, index_field)) != {n: i for i, n in enumerate(names)}:
            raise SpecError(f"Model {model.name!r}: {index_field} does not match {names_field} "
                            f"(carpus.edit rebuilds it when the names change)")
        if not isinstance(getattr(model, index_field), MappingProxyType):
            _set(model, index_field, _index(names))
    all_names = tuple(model.all_coordinate_names)
    if all_names[: model.n_dof] != model.coordinate_names:
        raise SpecError(f"Model {model.name!r}: all_coordinate_names must start with "
                        f"coordinate_names {model.coordinate_names}; got {all_names}")
    _set(model, "all_coordinate_names", all_names)
    n_hinge = len(np.asarray(model.hinge_segment).reshape(-1))
    counts = {"d": model.n_dof, "s": model.n_segments, "h": n_hinge, "m": model.n_muscles,
              "k": len(model.marker_names), "c": len(all_names) - model.n_dof,
              "f": len(model.frame_names), "p": len(model.posture_names)}
    for name_, (dtype, dims) in _ARRAYS.items():
        shape = tuple(counts[d] if isinstance(d, str) else d for d in dims)
        what = next((f"one per {_COUNT_OF[d]}" for d in dims if isinstance(d, str)), "a vector")
        _set(model, name_, _array(model, name_, dtype, shape, what))
    for name_, n in (("coordinate_description", counts["d"]), ("coupler_functions", counts["c"]),
                     ("hinge_function", n_hinge), ("curve_family", counts["m"])):
        value = tuple(getattr(model, name_))
        if len(value) != n:
            raise SpecError(f"Model {model.name!r}: {name_} must hold {n} entries; got {len(value)}")
        _set(model, name_, value)
    args = tuple(tuple(a) for a in model.hinge_arguments)
    if args and len(args) != n_hinge:
        raise SpecError(f"Model {model.name!r}: hinge_arguments must hold {n_hinge} entries; "
                        f"got {len(args)}")
    _set(model, "hinge_arguments", args)
    _validate_values(model, counts)


def _indices(model: Model, field: str, low: int, high: int) -> None:
    a = getattr(model, field)
    bad = (a < low) | (a >= high)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise SpecError(f"Model {model.name!r}: {field}[{k}] = {int(a[k])} is not an index in "
                        f"[{low}, {high})")


def _segments_pass(model: Model) -> bool:
    """Whether every segment passes the per-segment checks of :func:`_validate_values`
    (vectorised; the per-segment loop then only runs to name a failure)."""
    n = len(model.segment_names)
    i, r = model.segment_inertia, model.segment_rotation
    if n == 0:
        return True
    slop = np.maximum(np.abs(i).max(axis=(1, 2)), 1.0) * _INERTIA_SLOP
    if np.any(np.abs(i - np.swapaxes(i, 1, 2)).max(axis=(1, 2)) > slop):
        return False
    if np.any(np.linalg.eigvalsh(0.5 * (i + np.swapaxes(i, 1, 2)))[:, 0] < -slop):
        return False
    rrt = np.einsum("sij,skj->sik", r, r)
    return bool(np.all((model.segment_parent >= -1) & (model.segment_parent < np.arange(n)))
                and np.all(model.segment_mass >= 0)
                and np.all(np.abs(rrt - np.eye(3)) <= 1e-9 + 1e-5 * np.eye(3))
                and np.all(np.linalg.det(r) >= 0))


def _muscles_pass(model: Model) -> bool:
    """Whether every muscle passes :func:`_check_muscle` (vectorised, as :func:`_segments_pass`)."""
    m = model
    pcsa = m.pcsa
    return bool(np.all(np.isfinite(m.max_isometric_force) & (m.max_isometric_force > 0))
                and np.all(m.optimal_fiber_length > 0) and np.all(m.tendon_slack_length >= 0)
                and np.all(m.max_contraction_velocity > 0)
                and np.all((m.pennation_angle >= 0) & (m.pennation_angle < np.pi / 2))
                and np.all(np.isnan(pcsa) | (pcsa > 0))
                and np.all((m.min_activation >= 0) & (m.min_activation <= m.max_activation)
                           & (m.max_activation <= 1)))


def _validate_values(model: Model, counts: dict[str, int]) -> None:
    """Ranges, index bounds and the cross-record checks of :func:`_validate`."""
    lo, hi = model.coordinate_range.T
    for j in np.flatnonzero(lo > hi):
        raise SpecError(f"coordinate {model.coordinate_names[j]!r}: range min {lo[j]} > max {hi[j]}")
    parent = model.segment_parent
    for s in ([] if _segments_pass(model) else range(counts["s"])):  # the loop names the first bad one
        if not -1 <= parent[s] < s:
            raise SpecError(f"Model {model.name!r}: segment_parent[{s}] = {int(parent[s])} must "
                            f"be -1 (ground) or an earlier segment")
        name = model.segment_names[s]
        if model.segment_mass[s] < 0:
            raise SpecError(f"segment {name!r}: mass must be >= 0; got {float(model.segment_mass[s])!r}")
        _check_inertia(name, model.segment_inertia[s])
        r = model.segment_rotation[s]
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
            raise SpecError(f"segment {name!r}: rotation is not a proper rotation matrix")
    n_all = len(model.all_coordinate_names)
    _indices(model, "hinge_segment", 0, counts["s"])
    _indices(model, "hinge_coordinate", -1, n_all)
    _indices(model, "coupler_dependent", counts["d"], n_all)
    _indices(model, "coupler_independent", 0, n_all)
    _indices(model, "marker_segment", 0, counts["s"])
    _indices(model, "frame_segment", 0, counts["s"])
    norms = np.linalg.norm(model.hinge_axis, axis=-1)
    if np.any(np.abs(norms - 1.0) > 1e-9):
        k = int(np.flatnonzero(np.abs(norms - 1.0) > 1e-9)[0])
        raise SpecError(f"Model {model.name!r}: hinge_axis[{k}] must be a unit vector; "
                        f"got length {float(norms[k])!r}")
    for i, name in enumerate([] if _muscles_pass(model) else model.muscle_names):
        pcsa = float(model.pcsa[i])
        _check_muscle(name, *(float(getattr(model, f)[i]) for f in (
            "max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
            "max_contraction_velocity", "pennation_angle")), None if np.isnan(pcsa) else pcsa,
            float(model.min_activation[i]), float(model.max_activation[i]))
    if not isinstance(model.physiology, MusclePhysiology):
        raise SpecError(f"Model {model.name!r}: physiology must be a MusclePhysiology; "
                        f"got {type(model.physiology).__name__}")
    if model.physiology.names != model.muscle_names:
        raise SpecError(f"Model {model.name!r}: physiology is of muscles {model.physiology.names}, "
                        f"not of muscle_names {model.muscle_names}")
    _set(model, "paths", tuple(model.paths))
    _set(model, "passive_moments", tuple(model.passive_moments))
    answered = np.concatenate([np.asarray(p.muscles, np.int64).reshape(-1) for p in model.paths]
                              + [np.zeros(0, np.int64)])
    if sorted(answered.tolist()) != list(range(counts["m"])):
        raise SpecError(f"Model {model.name!r}: the path sets must answer for each of the "
                        f"{counts['m']} muscles once; they answer for {sorted(answered.tolist())}")
    for p in model.passive_moments:
        cname = getattr(p, "coordinate", None)
        if cname not in model.coordinate_index:
            raise SpecError(f"passive moment {type(p).__name__}: unknown coordinate {cname!r}")
    for k, (axes, name) in enumerate(zip(model.frame_axes, model.frame_names, strict=True)):
        if not np.allclose(axes @ axes.T, np.eye(3), atol=1e-9) or np.linalg.det(axes) < 0:
            raise SpecError(f"frame {name!r}: axes must be the rows of a proper rotation "
                            f"(orthonormal, right-handed); got {axes.tolist()}")
    norms = np.linalg.norm(model.posture_direction, axis=-1)
    for k in np.flatnonzero(np.abs(norms - 1.0) > 1e-9):
        raise SpecError(f"posture {model.posture_names[k]!r}: direction must be a unit vector; "
                        f"got length {float(norms[k])!r}")
    ref = model.gravity_posture
    if ref is not None:
        if ref not in model.posture_index:
            raise unknown(f"gravity_posture of model {model.name!r}", ref, model.posture_names)
        g = model.gravity
        d = model.posture_direction[model.posture_index[ref]]
        if float(d @ g) < (1 - 1e-9) * float(np.linalg.norm(g)):  # (zero gravity passes)
            raise SpecError(f"gravity {tuple(g.tolist())} m/s^2 does not point along posture "
                            f"{ref!r} (direction {tuple(d.tolist())}), which gravity_posture "
                            f"says it stands for")


"""Muscle paths behind one narrow interface: length, lengthening speed, moment arms.

A path set answers for a group of muscles. :class:`PointPathSet` holds via-point
paths with conditional points and cylinder wraps; :class:`PolynomialPathSet` holds
surrogate paths whose length is a polynomial in ``q``; paths with OpenSim path
wraps or moving points (:class:`~carpus.spec.MovingPathPointSpec`) go to
:class:`carpus.geometry.osim_wrap.OsimWrappedPathSet`. The model-level functions
:func:`length`, :func:`moment_arms` and :func:`lengthening_speed` gather all sets.

Moment arms follow OpenSim's sign, ``r = -dL/dq``, and are exact: for a point path
they come from the unit directions of the path segments and the point
velocities, ``dL/dq_j = sum_i u_i · (dp_{i+1}/dq_j - dp_i/dq_j)``. Over a wrap the
contact points slide on the surface, but since the wrapped path is a geodesic
(envelope theorem) only its end directions enter.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from carpus._types import FloatArray, IntArray
from carpus.errors import CarpusError, SpecError
from carpus.geometry._kernels import N_WRAP_OUT, point_paths
from carpus.geometry.kinematics import (
    Kinematics,
    expand_coordinates,
    kinematics,
    point_positions,
)
from carpus.geometry.wrapping import WrapResult, unpack_wrap
from carpus.spec import ModelSpec, MovingPathPointSpec, PointPathSpec, PolynomialPathSpec

if TYPE_CHECKING:
    from carpus.model import Model

__all__ = [
    "AbstractPathSet",
    "PointPathSet",
    "PolynomialPathSet",
    "PathGeometry",
    "WrapState",
    "compile_paths",
    "path_geometry",
    "length",
    "moment_arms",
    "lengthening_speed",
    "wrap_states",
    "path_points",
    "muscle_forces_on",
    "muscle_wrenches_on",
    "CONDITION_TOLERANCE",
]

CONDITION_TOLERANCE = 1e-5  # rad, OpenSim's inclusive ConditionalPathPoint margin


def _ro(a: NDArray[np.generic]) -> NDArray[np.generic]:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, slots=True)
class PathGeometry:
    """Lengths ``(..., n_mus)`` (m) and moment arms ``(..., n_mus, n_dof)`` (m/rad)."""

    length: FloatArray
    moment_arms: FloatArray


class AbstractPathSet(abc.ABC):
    """Paths of the muscles ``muscles`` (model indices)."""

    muscles: IntArray
    needs_kinematics: bool

    @abc.abstractmethod
    def evaluate(self, model: Model, q: FloatArray, kin: Kinematics | None) -> PathGeometry:
        """Lengths ``(..., len(muscles))`` and moment arms ``(..., len(muscles), n_dof)``."""


@dataclass(frozen=True, slots=True, kw_only=True)
class WrapState:
    """Where each wrap slot of a :class:`PointPathSet` touches its surface.

    ``result`` arrays have shape ``(..., n_slot)``; ``cylinder`` gives, per slot
    and pose, the model cylinder in contact (-1 when the path is straight).
    """

    muscle: IntArray
    after: IntArray
    cylinder: IntArray
    result: WrapResult
    centre: FloatArray
    axis: FloatArray
    radius: FloatArray


@dataclass(frozen=True, slots=True, kw_only=True)
class PointPathSet(AbstractPathSet):
    """Via-point paths with conditional points and cylinder wraps, as padded arrays.

    Shapes use ``n_m`` muscles, ``n_p`` points (padded), ``n_s`` wrap slots,
    ``n_c`` candidate cylinders per slot and ``n_cyl`` cylinders.

    Attributes
    ----------
    muscles : (n_m,) model muscle indices.
    point_segment : (n_m, n_p) int.
    point_local : (n_m, n_p, 3) m, segment frame.
    point_valid : (n_m, n_p) bool, False on padding.
    condition_coordinate : (n_m, n_p) int, -1 for unconditional points.
    condition_range : (n_m, n_p, 2) rad.
    slot_row, slot_after : (n_s,) int; the wrap replaces segment
        ``after → after + 1`` of path row ``slot_row``.
    slot_cylinders : (n_s, n_c) int, indices into the cylinder arrays, -1 padding.
    slot_condition_coordinate : (n_s, n_c) int, -1 when the candidate always applies.
    slot_condition_range : (n_s, n_c, 2) rad.
    cylinder_model_index : (n_cyl,) int, model wrap-cylinder index.
    cylinder_segment : (n_cyl,) int; cylinder_point, cylinder_axis, cylinder_side :
        (n_cyl, 3) segment frame; cylinder_radius : (n_cyl,) m.
    """

    muscles: IntArray
    point_segment: IntArray
    point_local: FloatArray
    point_valid: NDArray[np.bool_]
    condition_coordinate: IntArray
    condition_range: FloatArray
    slot_row: IntArray
    slot_after: IntArray
    slot_cylinders: IntArray
    slot_condition_coordinate: IntArray
    slot_condition_range: FloatArray
    cylinder_model_index: IntArray
    cylinder_segment: IntArray
    cylinder_point: FloatArray
    cylinder_axis: FloatArray
    cylinder_side: FloatArray
    cylinder_radius: FloatArray
    needs_kinematics: bool = True

    def _active(self, q_all: FloatArray) -> NDArray[np.bool_]:
        """(..., n_m, n_p) whether each point is part of the path at ``q_all``."""
        cc = self.condition_coordinate
        qc = np.take(q_all, np.maximum(cc, 0), axis=-1)
        lo = self.condition_range[..., 0] - CONDITION_TOLERANCE
        hi = self.condition_range[..., 1] + CONDITION_TOLERANCE
        return self.point_valid & ((cc < 0) | ((qc >= lo) & (qc <= hi)))

    def _points(self, q_all: FloatArray, kin: Kinematics) -> FloatArray:
        """World positions ``(..., n_m, n_p, 3)``; an inactive point sits on the one before."""
        x = point_positions(kin, self.point_segment, self.point_local)
        if np.any(self.condition_coordinate >= 0):
            active = self._active(q_all)
            idx = np.maximum.accumulate(np.where(active, np.arange(active.shape[-1]), 0), axis=-1)
            x = np.take_along_axis(x, idx[..., None], axis=-2)
        return x

    def _run(self, q_all: FloatArray, kin: Kinematics,
             seg_on: NDArray[np.bool_] | None = None) -> tuple[FloatArray, ...]:
        """Call the compiled kernel on flattened poses; outputs keep the leading shape.

        ``q_all`` (..., n_all) holds every coordinate (conditions may use coupled ones);
        with ``seg_on`` (n_seg,) the last output is each muscle's wrench on those segments.
        """
        batch = q_all.shape[:-1]
        n = int(np.prod(batch, dtype=np.int64))
        n_m, n_s, n_dof = len(self.muscles), len(self.slot_row), kin.angular_jacobian.shape[-1]

        def flat(a: FloatArray, tail: int) -> FloatArray:
            return np.ascontiguousarray(np.broadcast_to(a, batch + a.shape[a.ndim - tail:])
                                        .reshape((n,) + a.shape[a.ndim - tail:]))

        out_len = np.empty((n, n_m))
        out_arm = np.empty((n, n_m, n_dof))
        out_cyl = np.empty((n, n_s), np.int64)
        out_slot = np.zeros((n, n_s, N_WRAP_OUT))
        n_seg = kin.rotation.shape[-3]
        on = np.zeros(n_seg, np.bool_) if seg_on is None else np.ascontiguousarray(seg_on, np.bool_)
        out_wrench = np.zeros((n if seg_on is not None else 1, n_m, 6))
        tol = CONDITION_TOLERANCE
        point_paths(
            flat(kin.rotation, 3), flat(kin.translation, 2), flat(kin.angular_jacobian, 3),
            flat(kin.linear_jacobian, 3), flat(q_all, 1), self.point_segment, self.point_local,
            self.n_points, self.condition_coordinate, self.condition_range[..., 0] - tol,
            self.condition_range[..., 1] + tol, self.slot_row, self.slot_after,
            self.slot_cylinders, self.slot_condition_coordinate,
            self.slot_condition_range[..., 0] - tol, self.slot_condition_range[..., 1] + tol,
            self.cylinder_segment, self.cylinder_point, self.cylinder_axis, self.cylinder_side,
            self.cylinder_radius, on, out_len, out_arm, out_cyl, out_slot, out_wrench,
        )
        wrench = out_wrench.reshape(batch + (n_m, 6)) if seg_on is not None else out_wrench
        return (out_len.reshape(batch + (n_m,)), out_arm.reshape(batch + (n_m, n_dof)),
                out_cyl.reshape(batch + (n_s,)), out_slot.reshape(batch + (n_s, N_WRAP_OUT)),
                wrench)

    @property
    def n_points(self) -> IntArray:
        """Number of real (unpadded) points per path row, (n_m,)."""
        return self.point_valid.sum(axis=-1).astype(np.int64)

    def wrap_state(self, model: Model, q: FloatArray) -> WrapState:
        """Contact state of every wrap slot at poses ``q`` (..., n_dof)."""
        q = model.check_q(q)
        kin = kinematics(model, q)
        _, _, cyl, slot, _ = self._run(expand_coordinates(model, q)[0], kin)
        idx = np.maximum(cyl, 0)
        seg = self.cylinder_segment[idx]
        rot = np.take_along_axis(kin.rotation, seg[..., None, None], axis=-3)
        origin = np.take_along_axis(kin.translation, seg[..., None], axis=-2)
        centre = (rot @ self.cylinder_point[idx][..., None])[..., 0] + origin
        axis = (rot @ self.cylinder_axis[idx][..., None])[..., 0]
        return WrapState(
            muscle=self.muscles[self.slot_row],
            after=self.slot_after,
            cylinder=np.where(cyl >= 0, self.cylinder_model_index[idx], -1),
            result=unpack_wrap(slot),
            centre=centre,
            axis=axis,
            radius=self.cylinder_radius[idx],
        )

    def polylines(self, model: Model, q: FloatArray) -> list[FloatArray]:
        """Path points, tangent points included, of each muscle at one pose ``q`` (n_dof,)."""
        q = model.check_q(q)
        if q.ndim != 1:
            raise SpecError("polylines takes a single pose of shape (n_dof,)")
        q_all = expand_coordinates(model, q)[0]
        x = self._points(q_all, kinematics(model, q))
        active = self._active(q_all)
        res = self.wrap_state(model, q).result
        out = []
        for row in range(len(self.muscles)):
            pts: list[FloatArray] = []
            for i in range(int(self.n_points[row])):
                if active[row, i]:
                    pts.append(x[row, i])
                # A wrap after an inactive point starts from the last active one.
                for s in np.flatnonzero((self.slot_row == row) & (self.slot_after == i)):
                    if res.active[s]:
                        pts.extend([res.tangent_in[s], res.tangent_out[s]])
            out.append(np.array(pts))
        return out

    def forces_on(self, model: Model, q: FloatArray, on: NDArray[np.bool_]) -> FloatArray:
        """Net force and moment (about the world origin) per unit tension, (..., n_m, 6).

        On the segments where ``on`` is True: a path piece with exactly one end on
        them pulls that end toward the other end; pieces with both ends there (or
        neither) add nothing. A wrap's contact points belong to the cylinder's segment.
        """
        q = model.check_q(q)
        return self._run(expand_coordinates(model, q)[0], kinematics(model, q), on)[4]

    def evaluate(self, model: Model, q: FloatArray, kin: Kinematics | None) -> PathGeometry:
        """Exact lengths and moment arms of every path of the set."""
        assert kin is not None
        lengths, arms, _, _, _ = self._run(expand_coordinates(model, q)[0], kin)
        return PathGeometry(lengths, arms)


@dataclass(frozen=True, slots=True, kw_only=True)
class PolynomialPathSet(AbstractPathSet):
    """Surrogate paths: ``L = coefficients @ prod(q ** exponents)``.

    Attributes
    ----------
    muscles : (n_m,) model muscle indices.
    exponents : (n_terms, n_dof) int, over all model coordinates.
    coefficients : (n_m, n_terms) m / rad^k.
    """

    muscles: IntArray
    exponents: IntArray
    coefficients: FloatArray
    needs_kinematics: bool = False

    def evaluate(self, model: Model, q: FloatArray, kin: Kinematics | None) -> PathGeometry:
        """Polynomial lengths and their exact negative gradients."""
        e = self.exponents
        qe = q[..., None, :]
        mono = np.prod(qe**e, axis=-1)
        grads = []
        for j in range(e.shape[1]):
            lowered = e.copy()
            lowered[:, j] = np.maximum(lowered[:, j] - 1, 0)
            grads.append(e[:, j] * np.prod(qe**lowered, axis=-1))
        dmono = np.stack(grads, axis=-1)  # (..., n_terms, n_dof)
        lengths = mono @ self.coefficients.T
        arms = -np.einsum("mt,...tj->...mj", self.coefficients, dmono)
        return PathGeometry(lengths, arms)


def compile_paths(
    spec: ModelSpec,
    coord_index: Mapping[str, int],
    seg_index: Mapping[str, int],
    independent_index: Mapping[str, int] | None = None,
) -> tuple[AbstractPathSet, ...]:
    """Group the muscles of ``spec`` into vectorised path sets (validated).

    ``coord_index`` maps every coordinate, coupled ones included (conditions may
    use them); polynomial paths use ``independent_index``.
    """
    def osim_rules(m) -> bool:  # OpenSim path wraps or moving points: osim_wrap's path set
        return bool(m.path.osim_wraps) or any(isinstance(p, MovingPathPointSpec)
                                              for p in m.path.points)

    point_rows = [(i, m) for i, m in enumerate(spec.muscles)
                  if isinstance(m.path, PointPathSpec) and not osim_rules(m)]
    osim_rows = [(i, m) for i, m in enumerate(spec.muscles)
                 if isinstance(m.path, PointPathSpec) and osim_rules(m)]
    poly_rows = [
        (i, m) for i, m in enumerate(spec.muscles) if isinstance(m.path, PolynomialPathSpec)
    ]
    sets: list[AbstractPathSet] = []
    if point_rows:
        sets.append(_compile_point_paths(spec, point_rows, coord_index, seg_index))
    if osim_rows:
        from carpus.geometry.osim_wrap import compile_osim_wrapped_paths

        sets.append(compile_osim_wrapped_paths(spec, osim_rows, coord_index, seg_index))
    if poly_rows:
        sets.append(_compile_polynomial_paths(poly_rows, independent_index or coord_index))
    return tuple(sets)


def _compile_point_paths(
    spec: ModelSpec,
    rows: list,
    coord_index: Mapping[str, int],
    seg_index: Mapping[str, int],
) -> PointPathSet:
    from carpus.model import _unit, _vec

    cyl_by_name = {c.name: c for c in spec.wrap_cylinders}
    model_cyl_index = {c.name: k for k, c in enumerate(spec.wrap_cylinders)}
    n_p = max(len(m.path.points) for _, m in rows)
    n_m = len(rows)
    seg = np.zeros((n_m, n_p), np.int64)
    local = np.zeros((n_m, n_p, 3))
    valid = np.zeros((n_m, n_p), bool)
    ccoord = np.full((n_m, n_p), -1, np.int64)
    crange = np.zeros((n_m, n_p, 2))
    slot_row, slot_after, slot_cyls, slot_conds = [], [], [], []
    used_cyl: list[str] = []
    for r, (_, m) in enumerate(rows):
        pts = m.path.points
        if len(pts) < 2:
            raise SpecError(f"muscle {m.name!r}: a path needs at least 2 points; got {len(pts)}")
        for k, pt in enumerate(pts):
            label = f"muscle {m.name!r} point {k}" + (f" ({pt.name})" if pt.name else "")
            if pt.segment not in seg_index:
                raise SpecError(f"{label}: unknown segment {pt.segment!r}")
            seg[r, k] = seg_index[pt.segment]
            local[r, k] = _vec(pt.position, f"{label} position")
            valid[r, k] = True
            if pt.condition is not None:
                if k in (0, len(pts) - 1):
                    raise SpecError(f"{label}: the first and last points cannot be conditional")
                if pt.condition.coordinate not in coord_index:
                    raise SpecError(
                        f"{label}: condition uses unknown coordinate {pt.condition.coordinate!r}"
                    )
                ccoord[r, k] = coord_index[pt.condition.coordinate]
                crange[r, k] = _vec(pt.condition.range, f"{label} condition range", (2,))
        for k in range(len(pts), n_p):
            seg[r, k], local[r, k] = seg[r, len(pts) - 1], local[r, len(pts) - 1]
        for w in m.path.wraps:
            if not 0 <= w.after < len(pts) - 1:
                raise SpecError(
                    f"muscle {m.name!r}: wrap after point {w.after} is outside the path "
                    f"(points 0..{len(pts) - 1})"
                )
            if not w.cylinders:
                raise SpecError(f"muscle {m.name!r}: wrap after point {w.after} has no cylinder")
            for c in w.cylinders:
                if c not in cyl_by_name:
                    raise SpecError(f"muscle {m.name!r}: unknown wrap cylinder {c!r}")
                if c not in used_cyl:
                    used_cyl.append(c)
            slot_row.append(r)
            slot_after.append(w.after)
            slot_cyls.append([used_cyl.index(c) for c in w.cylinders])
            conds = w.conditions if w.conditions is not None else [None] * len(w.cylinders)
            if len(conds) != len(w.cylinders):
                raise SpecError(
                    f"muscle {m.name!r}: wrap after point {w.after} has {len(w.cylinders)} "
                    f"cylinders but {len(conds)} conditions"
                )
            for cond in conds:
                if cond is not None and cond.coordinate not in coord_index:
                    raise SpecError(
                        f"muscle {m.name!r}: wrap condition uses unknown coordinate "
                        f"{cond.coordinate!r}"
                    )
            slot_conds.append(conds)
    n_c = max((len(c) for c in slot_cyls), default=1)
    cyl_arr = np.full((len(slot_cyls), n_c), -1, np.int64)
    cond_coord = np.full((len(slot_cyls), n_c), -1, np.int64)
    cond_range = np.zeros((len(slot_cyls), n_c, 2))
    for s, cs in enumerate(slot_cyls):
        cyl_arr[s, : len(cs)] = cs
        for k, cond in enumerate(slot_conds[s]):
            if cond is not None:
                cond_coord[s, k] = coord_index[cond.coordinate]
                cond_range[s, k] = _vec(cond.range, "wrap condition range", (2,))
    cyls = [cyl_by_name[c] for c in used_cyl]
    for c in cyls:
        if c.segment not in seg_index:
            raise SpecError(f"wrap cylinder {c.name!r}: unknown segment {c.segment!r}")
        if not (np.isfinite(c.radius) and c.radius > 0):
            raise SpecError(f"wrap cylinder {c.name!r}: radius must be > 0; got {c.radius!r}")
        a = _unit(c.axis, f"wrap cylinder {c.name!r} axis")
        sd = _vec(c.side, f"wrap cylinder {c.name!r} side")
        if np.linalg.norm(sd - (sd @ a) * a) < 1e-9:
            raise SpecError(f"wrap cylinder {c.name!r}: side must not be parallel to the axis")
    return PointPathSet(
        muscles=_ro(np.array([i for i, _ in rows], np.int64)),
        point_segment=_ro(seg),
        point_local=_ro(local),
        point_valid=_ro(valid),
        condition_coordinate=_ro(ccoord),
        condition_range=_ro(crange),
        slot_row=_ro(np.array(slot_row, np.int64)),
        slot_after=_ro(np.array(slot_after, np.int64)),
        slot_cylinders=_ro(cyl_arr),
        slot_condition_coordinate=_ro(cond_coord),
        slot_condition_range=_ro(cond_range),
        cylinder_model_index=_ro(np.array([model_cyl_index[c.name] for c in cyls], np.int64)),
        cylinder_segment=_ro(np.array([seg_index[c.segment] for c in cyls], np.int64)),
        cylinder_point=_ro(np.array([c.point for c in cyls], float).reshape(-1, 3)),
        cylinder_axis=_ro(
            np.array([_unit(c.axis, c.name) for c in cyls], float).reshape(-1, 3)
        ),
        cylinder_side=_ro(np.array([c.side for c in cyls], float).reshape(-1, 3)),
        cylinder_radius=_ro(np.array([c.radius for c in cyls], float)),
    )


def _compile_polynomial_paths(rows: list, coord_index: Mapping[str, int]) -> PolynomialPathSet:
    n_dof = len(coord_index)
    terms: dict[tuple[int, ...], int] = {}
    entries: list[dict[int, float]] = []
    for _, m in rows:
        p: PolynomialPathSpec = m.path
        for c in p.coordinates:
            if c not in coord_index:
                raise SpecError(f"muscle {m.name!r}: polynomial path uses unknown coordinate {c!r}")
        if len(p.exponents) != len(p.coefficients):
            raise SpecError(
                f"muscle {m.name!r}: polynomial path has {len(p.exponents)} exponent rows "
                f"but {len(p.coefficients)} coefficients"
            )
        row: dict[int, float] = {}
        for ex, coef in zip(p.exponents, p.coefficients, strict=True):
            if len(ex) != len(p.coordinates) or any(int(e) != e or e < 0 for e in ex):
                raise SpecError(
                    f"muscle {m.name!r}: polynomial exponents {ex!r} must be "
                    f"{len(p.coordinates)} non-negative integers"
                )
            full = [0] * n_dof
            for c, e in zip(p.coordinates, ex, strict=True):
                full[coord_index[c]] += int(e)
            key = tuple(full)
            k = terms.setdefault(key, len(terms))
            row[k] = row.get(k, 0.0) + float(coef)
        entries.append(row)
    coef = np.zeros((len(rows), len(terms)))
    for r, row in enumerate(entries):
        for k, v in row.items():
            coef[r, k] = v
    exps = np.array(list(terms.keys()), np.int64).reshape(len(terms), n_dof)
    return PolynomialPathSet(
        muscles=_ro(np.array([i for i, _ in rows], np.int64)),
        exponents=_ro(exps),
        coefficients=_ro(coef),
    )


def path_geometry(model: Model, q: FloatArray) -> PathGeometry:
    """Lengths ``(..., n_mus)`` (m) and moment arms ``(..., n_mus, n_dof)`` (m/rad) at ``q``."""
    q = model.check_q(q)
    kin = kinematics(model, q) if any(s.needs_kinematics for s in model.paths) else None
    batch = q.shape[:-1]
    lengths = np.zeros(batch + (model.n_muscles,))
    arms = np.zeros(batch + (model.n_muscles, model.n_dof))
    for s in model.paths:
        g = s.evaluate(model, q, kin)
        lengths[..., s.muscles] = g.length
        arms[..., s.muscles, :] = g.moment_arms
    return PathGeometry(lengths, arms)


def length(model: Model, q: FloatArray) -> FloatArray:
    """Muscle-tendon lengths ``(..., n_mus)`` (m) at ``q`` ``(..., n_dof)`` (rad)."""
    q = model.check_q(q)
    kin = kinematics(model, q) if any(s.needs_kinematics for s in model.paths) else None
    out = np.zeros(q.shape[:-1] + (model.n_muscles,))
    for s in model.paths:
        only = getattr(s, "lengths", None)  # a set that computes lengths alone, faster
        out[..., s.muscles] = only(model, q, kin) if only is not None else s.evaluate(model, q, kin).length
    return out


def moment_arms(model: Model, q: FloatArray) -> FloatArray:
    """Moment arms ``r = -dL/dq``, shape ``(..., n_mus, n_dof)`` (m/rad)."""
    return path_geometry(model, q).moment_arms


def lengthening_speed(model: Model, q: FloatArray, qdot: FloatArray) -> FloatArray:
    """Muscle-tendon lengthening speeds ``(..., n_mus)`` (m/s); ``qdot`` (..., n_dof) rad/s."""
    qdot = model.check_q(qdot, "qdot")
    return -np.einsum("...mj,...j->...m", moment_arms(model, q), qdot)


def muscle_wrenches_on(model: Model, q: FloatArray, segment: str) -> tuple[FloatArray, FloatArray]:
    """Force and moment (about the world origin) on ``segment`` and its descendants.

    Per newton of tension, shapes (..., n_mus, 3) each, world frame: each muscle's
    line of action on that part of the body (Monsabert 2018 eq. 7: ``u_m`` from the
    insertion toward its proximal neighbour, a via point or a wrap's last contact
    point) and its moment ``Σ p × u`` at the points ``p`` where it pulls. The moment
    about a point ``O`` is ``moment − O × force``. Surrogate (polynomial) paths
    have no line of action and give zeros. Muscles over OpenSim wrap objects or with
    moving points use OpenSim's path (``OsimWrappedPathSet.forces_on``).
    """
    q = model.check_q(q)
    on = model.subtree(segment)
    out = np.zeros(q.shape[:-1] + (model.n_muscles, 6))
    for s in model.paths:
        forces_on = getattr(s, "forces_on", None)
        if forces_on is not None:
            out[..., s.muscles, :] = forces_on(model, q, on)
        elif not isinstance(s, PolynomialPathSet):
            names = ", ".join(model.muscle_names[i] for i in s.muscles)
            raise CarpusError(f"lines of action are not available for muscles {names} of model {model.name!r}")
    return out[..., :3], out[..., 3:]


def muscle_forces_on(model: Model, q: FloatArray, segment: str) -> FloatArray:
    """Lines of action (..., n_mus, 3) on ``segment``'s subtree; see :func:`muscle_wrenches_on`."""
    return muscle_wrenches_on(model, q, segment)[0]


def wrap_states(model: Model, q: FloatArray) -> list[WrapState]:
    """Contact state of every wrap slot, one record per point-path set."""
    return [s.wrap_state(model, q) for s in model.paths if isinstance(s, PointPathSet)]


def path_points(model: Model, q: FloatArray) -> dict[str, FloatArray]:
    """Polyline ``(n_points, 3)`` (m, world) of each point-path muscle at one pose."""
    out: dict[str, FloatArray] = {}
    for s in model.paths:
        if hasattr(s, "polylines"):  # point paths, and paths over OpenSim wrap objects
            for i, line in zip(s.muscles, s.polylines(model, q), strict=True):
                out[model.muscle_names[i]] = line
    return out

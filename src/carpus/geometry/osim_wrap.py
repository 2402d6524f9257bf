"""Muscle paths over OpenSim wrap objects, computed by OpenSim's own rules.

OpenSim's ``WrapCylinder``, ``WrapEllipsoid`` and ``WrapSphere`` are not exact
geodesic wraps: each decides whether and where a path segment touches it by a
set of heuristics (quadrant sign tests, tangent candidates slid to a plane
through an "apex", a tangency iteration to 0.1 degree, a finite display length,
...), and a path with several wraps re-applies them in turn until its length
settles to 0.5 mm. To give the lengths and moment arms OpenSim gives, this
module re-implements those rules (from their published description and
behaviour, not their code) and applies them exactly as OpenSim's
``GeometryPath`` does. ``docs/osim_wraps.md`` lists the rules.

Moment arms are OpenSim's: ``computeMomentArm`` turns a unit tension into
generalised forces, treating the two contact points of each wrap as points
fixed on the wrap object's body. The same sum is formed here from the segment
Jacobians, so the moment arms match OpenSim's, not ``-dL/dq`` (the two differ
where OpenSim's wrap is not a geodesic). :meth:`OsimWrappedPathSet.length_gradient`
gives ``-dL/dq`` by central differences for comparison.

Paths with moving points (OpenSim ``MovingPathPoint``,
:class:`~carpus.spec.MovingPathPointSpec`) are computed here too, with or without
wraps. The moment arm is the bodies' part by OpenSim's formula above plus the exact
``-dL/dq`` of the moving points' sliding relative to their segments:

* otherwise (no wrap sees the pieces next to a moving point), the sliding
  ``R d(local)/dq`` (chain rule through couplers) along each piece next to a moving
  point, also between two points on one body;
* on a path with a moving point inside a path wrap's range of points ("sliders",
  ``slider_rows``), the wraps' contact points follow a sliding point, which OpenSim's heuristic wraps do not do stationarily: the sliding's
  part is the central difference (step :data:`SLIDE_STEP`) of the length with the
  segments held and only the moving points' coordinates moved, once per dof that drives
  them, over the rows whose points follow those coordinates.

OpenSim's ``computeMomentArm`` (``GeometryPath::produceForces``) keeps the sliding only on
pieces between two bodies, as ``dP/dq . u`` with the contact points held, and skips the
pieces whose two ends are on one body: it differs from carpus about a moving point's
coordinate only (``docs/opensim.md``). A piece with both ends on one segment changes
length by the sliding alone; the segment's own motion is not counted on it (OpenSim's
cached direction and the current contact point would not cancel it exactly).

Evaluation is compiled: :mod:`carpus.geometry._osim_wrap_kernels` ports these rules to
numba and runs all poses of a batch at once, in threads from 64 poses (about 470,000
muscle-poses per second on arm26 on 2 cores, lengths and moment arms; OpenSim 4.6
does about 15,000). The plain Python surface rules, one module per surface
(:mod:`~carpus.geometry.osim_cylinder`, :mod:`~carpus.geometry.osim_sphere`,
:mod:`~carpus.geometry.osim_ellipsoid`, :mod:`~carpus.geometry.osim_torus`; their vector
helpers in :mod:`~carpus.geometry._osim_vec`), and ``OsimWrappedPathSet._path`` below are
kept as the test oracle of the kernels, one pose and one muscle at a time
(``backend="python"``, about 700 muscle-poses per second); their 3x3 products are written
out as the kernels sum them, so that the two agree to the last bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from carpus.errors import CarpusError
from carpus.geometry import _osim_wrap_kernels as _k
from carpus.geometry._osim_vec import _acos, _add, _apply, _apply_t, _matmul, _norm, _sub

# The rules' constants (object kinds, result codes, tolerances) are defined once, with
# the compiled kernels: numba bakes them in when it compiles that file.
from carpus.geometry._osim_wrap_kernels import (
    CYLINDER,
    ELLIPSOID,
    INSIDE_RADIUS,
    MANDATORY_WRAP,
    MAX_PATH_ITERATIONS,
    NO_WRAP,
    PATH_TOLERANCE,
    SLIDE_STEP,
    SPHERE,
    TANGENCY,
    TORUS,
    WRAPPED,
)
from carpus.geometry.kinematics import Kinematics, expand_coordinates, kinematics
from carpus.geometry.osim_cylinder import wrap_cylinder
from carpus.geometry.osim_ellipsoid import wrap_ellipsoid
from carpus.geometry.osim_sphere import wrap_sphere
from carpus.geometry.osim_torus import wrap_torus
from carpus.geometry.paths import CONDITION_TOLERANCE, AbstractPathSet, PathGeometry

if TYPE_CHECKING:
    from carpus.model import Model

__all__ = ["OsimWrappedPathSet", "OsimWrapArrays", "CYLINDER", "SPHERE", "ELLIPSOID", "TORUS",
           "QUADRANTS", "wrap_cylinder", "wrap_sphere", "wrap_ellipsoid", "wrap_torus",
           "BACKENDS"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Re-exported for the kernels' tests: the reference's tangency threshold and arccos.
_REFERENCE_HELPERS = (TANGENCY, _acos)

QUADRANTS = {
    "all": (0, 0), "ALL": (0, 0), "All": (0, 0),
    "x": (0, 1), "+x": (0, 1), "X": (0, 1), "+X": (0, 1), "-x": (0, -1), "-X": (0, -1),
    "y": (1, 1), "+y": (1, 1), "Y": (1, 1), "+Y": (1, 1), "-y": (1, -1), "-Y": (1, -1),
    "z": (2, 1), "+z": (2, 1), "Z": (2, 1), "+Z": (2, 1), "-z": (2, -1), "-Z": (2, -1),
}
MOMENT_ARM_STEP = 1e-6  # rad, central-difference step of length_gradient
# wrap answers remembered per path wrap, per piece of the longest path (_wrap_memo)
MEMO_CAPACITY = 4


# --- path --------------------------------------------------------------------------------
BACKENDS = ("compiled", "serial", "parallel", "python")


def _ro_view(a, dtype=np.float64):
    """A C-contiguous, read-only view of ``a`` (the caller's array keeps its flags).

    The compiled kernels always get read-only inputs, so that numba compiles one
    signature whatever the caller passes.
    """
    v = np.ascontiguousarray(a, dtype=dtype).view()
    v.setflags(write=False)
    return v


@dataclass(frozen=True, slots=True)
class OsimWrapArrays:
    """An :class:`OsimWrappedPathSet` flattened for the compiled kernels (read-only arrays).

    Muscle ``m`` owns points ``point_start[m]:point_start[m + 1]`` and path wraps
    ``wrap_start[m]:wrap_start[m + 1]``. Point arrays: segment, local position (3,),
    condition coordinate (-1: none) and its range with OpenSim's tolerance applied
    (``point_lo``, ``point_hi``), moving-point index (-1: fixed). Wrap arrays: object,
    first and last point (0-based within the muscle), method (:data:`~._osim_wrap_kernels.METHODS`).
    ``objects``: the set's object arrays (its ``object_*`` fields, kind to active, in the
    kernels' order: :data:`OBJECT_FIELDS`), C-contiguous and read-only. Moving point ``k`` is flat point ``moving_point[k]``:
    location ``moving_position[k] + moving_rotation[k] @ f(q)``, its functions and
    coordinate indices in ``moving_functions[k]`` / ``moving_coordinates[k]``, each
    coordinate clamped into ``moving_lo[k]``..``moving_hi[k]`` (OpenSim's rule; +-inf:
    not clamped) before its function is evaluated; those are evaluated in numpy before
    the kernel runs.
    """

    point_start: IntArray
    point_segment: IntArray
    point_local: FloatArray
    point_condition: IntArray
    point_lo: FloatArray
    point_hi: FloatArray
    point_moving: IntArray
    wrap_start: IntArray
    wrap_object: IntArray
    wrap_lo: IntArray
    wrap_hi: IntArray
    wrap_method: IntArray
    objects: tuple
    moving_point: IntArray
    moving_position: FloatArray
    moving_rotation: FloatArray
    moving_coordinates: IntArray
    moving_functions: tuple
    moving_lo: FloatArray
    moving_hi: FloatArray

    def kernel_args(self) -> tuple:
        """The set's arrays in the order :func:`~._osim_wrap_kernels.osim_paths` takes them."""
        return (self.point_start, self.point_segment, self.point_local, self.point_condition,
                self.point_lo, self.point_hi, self.point_moving, self.wrap_start,
                self.wrap_object, self.wrap_lo, self.wrap_hi, self.wrap_method) + self.objects


#: The wrap objects' arrays as the kernels take them: (name after ``object_``, dtype, shape).
OBJECT_FIELDS = (("kind", np.int64, (-1,)), ("segment", np.int64, (-1,)),
                 ("rotation", np.float64, (-1, 3, 3)), ("translation", np.float64, (-1, 3)),
                 ("size", np.float64, (-1, 3)), ("axis", np.int64, (-1,)),
                 ("sign", np.int64, (-1,)), ("active", np.bool_, (-1,)))


def _pack(paths: OsimWrappedPathSet) -> OsimWrapArrays:
    i64 = np.int64
    pt_start, wr_start = [0], [0]
    seg, local, cc, lo, hi, mv = [], [], [], [], [], []
    w_obj, w_lo, w_hi, w_method = [], [], [], []
    mv_point, mv_pos, mv_rot, mv_coords, mv_funcs, mv_lo, mv_hi = [], [], [], [], [], [], []
    for row, pts in enumerate(paths.points):
        for s, loc, c, rng, motion in pts:
            seg.append(s)
            local.append(np.asarray(loc, np.float64))
            cc.append(c)
            lo.append(rng[0] - CONDITION_TOLERANCE)
            hi.append(rng[1] + CONDITION_TOLERANCE)
            if motion is None:
                mv.append(-1)
            else:
                mv.append(len(mv_point))
                mv_point.append(len(seg) - 1)
                mv_pos.append(np.asarray(loc, np.float64))
                mv_rot.append(np.asarray(motion[0], np.float64))
                mv_funcs.append(tuple(motion[1]))
                mv_coords.append(tuple(motion[2]))
                mv_lo.append(tuple(motion[3]))
                mv_hi.append(tuple(motion[4]))
        pt_start.append(len(seg))
        for (o, first, last), method in zip(paths.wraps[row], paths.methods[row], strict=True):
            w_obj.append(o)
            w_lo.append(first)
            w_hi.append(last)
            w_method.append(_k.METHODS[method])
        wr_start.append(len(w_obj))
    return OsimWrapArrays(
        point_start=_ro_view(pt_start, i64),
        point_segment=_ro_view(seg, i64),
        point_local=_ro_view(np.reshape(local, (-1, 3))),
        point_condition=_ro_view(cc, i64),
        point_lo=_ro_view(lo),
        point_hi=_ro_view(hi),
        point_moving=_ro_view(mv, i64),
        wrap_start=_ro_view(wr_start, i64),
        wrap_object=_ro_view(w_obj, i64),
        wrap_lo=_ro_view(w_lo, i64),
        wrap_hi=_ro_view(w_hi, i64),
        wrap_method=_ro_view(w_method, i64),
        objects=tuple(_ro_view(np.reshape(getattr(paths, f"object_{name}"), shape), dtype)
                      for name, dtype, shape in OBJECT_FIELDS),
        moving_point=_ro_view(mv_point, i64),
        moving_position=_ro_view(np.reshape(mv_pos, (-1, 3))),
        moving_rotation=_ro_view(np.reshape(mv_rot, (-1, 3, 3))),
        moving_coordinates=_ro_view(np.reshape(mv_coords, (-1, 3)), i64),
        moving_functions=tuple(mv_funcs),
        moving_lo=_ro_view(np.reshape(mv_lo, (-1, 3))),
        moving_hi=_ro_view(np.reshape(mv_hi, (-1, 3))),
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class OsimWrappedPathSet(AbstractPathSet):
    """Via-point paths with OpenSim path wraps, evaluated with OpenSim's rules.

    Attributes
    ----------
    muscles : (n_m,) model muscle indices.
    points : per muscle, a tuple of (segment, local position (3,), condition
        coordinate or -1, condition range (lo, hi) rad, motion). ``motion`` is None
        for a fixed point; for a moving one it is (rotation (3, 3), three functions
        or None, three coordinate indices (-1: the function at 0), three lower and
        three upper clamps of the coordinates (rad or m; +-inf: none)), and the local
        position is ``position + rotation @ (f_x(clamp(q_x)), ...)``.
    wraps : per muscle, a tuple of (object index, first point, last point), the
        points 0-based indices into the muscle's points (OpenSim's range resolved).
    object_kind : (n_o,) int, :data:`CYLINDER`, :data:`SPHERE` or :data:`ELLIPSOID`.
    object_segment : (n_o,) int.
    object_rotation : (n_o, 3, 3) wrap frame to segment frame.
    object_translation : (n_o, 3) m, wrap-frame origin in the segment frame.
    object_size : (n_o, 3) m: cylinder (radius, length, 0), sphere (radius, 0, 0),
        ellipsoid (semi-axes).
    object_axis, object_sign : (n_o,) int, the quadrant (sign 0: all quadrants).
    object_active : (n_o,) bool.
    methods : per muscle, each path wrap's method (``hybrid``, ``midpoint``, ``axial``).
    arrays : the same, flattened for the compiled kernels (:class:`OsimWrapArrays`),
        derived from the fields above when the set is created.

    ``evaluate``, ``forces_on`` and ``length_gradient`` take ``backend``: ``compiled``
    (default: the numba kernels, threads from a few dozen poses), ``serial`` or
    ``parallel`` (the kernels, forced) or ``python`` (the plain-Python reference, one
    pose and one muscle at a time, kept to check the kernels against).
    """

    muscles: IntArray
    points: tuple
    wraps: tuple
    methods: tuple
    object_kind: IntArray
    object_segment: IntArray
    object_rotation: FloatArray
    object_translation: FloatArray
    object_size: FloatArray
    object_axis: IntArray
    object_sign: IntArray
    object_active: NDArray[np.bool_]
    needs_kinematics: bool = True
    arrays: OsimWrapArrays = field(init=False, repr=False, compare=False)
    slider_rows: IntArray = field(init=False, repr=False, compare=False)
    slider_moving: NDArray[np.bool_] = field(init=False, repr=False, compare=False)
    slider_groups: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "arrays", _pack(self))
        # Rows with a moving point inside a path wrap's range ("sliders"): a moving point's
        # sliding is differentiated through the wrap rules (``_run_compiled``), by groups
        # of rows whose moving points follow the same coordinates.
        ar = self.arrays
        groups: dict[tuple, list[int]] = {}
        for r in range(len(self.muscles)):
            # moving points inside a path wrap's range of points: the wrap sees the pieces
            # next to them (outside every range those pieces stay straight, and the
            # analytic sliding is exact)
            inside = [k for k, pt in enumerate(self.points[r]) if pt[4] is not None
                      and any(lo <= k <= hi for _, lo, hi in self.wraps[r])]
            used = sorted({int(c) for k in inside
                           for g, c in zip(self.points[r][k][4][1], self.points[r][k][4][2], strict=True)
                           if g is not None and c >= 0})
            if used:
                groups.setdefault(tuple(used), []).append(r)
        rows = sorted(r for g in groups.values() for r in g)
        object.__setattr__(self, "slider_rows", _ro_view(rows, np.int64))
        owner = np.repeat(np.arange(len(self.muscles)), np.diff(ar.point_start))
        object.__setattr__(self, "slider_moving", _ro_view(
            np.isin(owner[ar.moving_point], rows) if len(ar.moving_point) else np.zeros(0, bool),
            np.bool_))
        out = []
        for coords, g in groups.items():
            sub = None  # None: this set itself
            if len(g) < len(self.muscles):
                sub = OsimWrappedPathSet(
                    muscles=self.muscles[g], points=tuple(self.points[r] for r in g),
                    wraps=tuple(self.wraps[r] for r in g),
                    methods=tuple(self.methods[r] for r in g),
                    **{f"object_{name}": getattr(self, f"object_{name}")
                       for name, _, _ in OBJECT_FIELDS})
            out.append((_ro_view(g, np.int64), coords, sub))
        object.__setattr__(self, "slider_groups", tuple(out))

    # one muscle at one pose -------------------------------------------------------------
    @staticmethod
    def _local(pt, q_all, shift=None):
        """Segment-frame location of point ``pt`` at ``q_all`` (3,) m; ``shift`` (n_all,)
        is added to a coordinate after its clamp, where it lies inside its range."""
        loc, motion = pt[1], pt[4]
        if motion is None:
            return loc
        r, funcs, coords, lo, hi = motion
        f = []
        for g, c, a, b in zip(funcs, coords, lo, hi, strict=True):
            if g is None:
                f.append(0.0)
                continue
            x = min(max(q_all[c], a), b) if c >= 0 else 0.0
            if shift is not None and c >= 0 and a <= q_all[c] <= b:
                x += shift[c]
            f.append(float(g.value(x)))
        return np.add(loc, _apply(r, f))

    @staticmethod
    def _local_jacobian(pt, q_all, dq_all):
        """d(segment-frame location)/dq (3, n_dof) of a moving point (coupled motion included)."""
        r, funcs, coords, lo, hi = pt[4]
        jac = np.zeros((3, dq_all.shape[-1]))
        for k, (g, c, a, b) in enumerate(zip(funcs, coords, lo, hi, strict=True)):
            if g is not None and c >= 0 and a <= q_all[c] <= b:  # clamped: no motion past the range
                jac[k] = float(g.derivative(q_all[c])) * dq_all[c]
        return r[:, 0, None] * jac[0] + r[:, 1, None] * jac[1] + r[:, 2, None] * jac[2]

    def _wrap_frame(self, o, rot, trans):
        seg = int(self.object_segment[o])
        r = _matmul(rot[seg], self.object_rotation[o])
        c = _add(_apply(rot[seg], self.object_translation[o]), trans[seg])
        return r, c

    def _path(self, row, q_all, rot, trans, shift=None):
        """Current path: list of (world point, segment, object or -1, wrap length).

        ``shift`` (n_all,): moves the moving points' coordinates (see :meth:`_local`), the
        segments staying where ``rot``, ``trans`` put them.
        """
        pts = self.points[row]
        world = [_add(_apply(rot[p[0]], self._local(p, q_all, shift)), trans[p[0]]) for p in pts]
        active = [cc < 0 or (rng[0] - CONDITION_TOLERANCE <= q_all[cc] <= rng[1] + CONDITION_TOLERANCE)
                  for _, _, cc, rng, _ in pts]
        # path entries: ("p", index) or ("w", wrap slot, 0|1)
        path: list = [("p", i) for i in range(len(pts)) if active[i]]
        wraps = self.wraps[row]
        contact: dict[int, tuple] = {}  # slot -> (r1 world, r2 world, length)
        frames = [self._wrap_frame(o, rot, trans) for o, _, _ in wraps]

        def where(e):
            if e[0] == "p":
                return tuple(world[e[1]])
            return contact[e[1]][e[2]]

        # OpenSim caches each point's ground location at its first query in a pose and
        # does not refresh it when a later pass moves a contact point: lengths and
        # force directions use these first locations, the wrap rules the current ones.
        first_seen: dict[tuple, tuple] = {}

        def ground(e):
            if e[0] == "p":
                return tuple(world[e[1]])
            key = (e[1], e[2])
            if key not in first_seen:
                first_seen[key] = contact[e[1]][e[2]]
            return first_seen[key]

        def obj(e):
            return -1 if e[0] == "p" else wraps[e[1]][0]

        def total():
            at = [ground(e) for e in path]
            length = 0.0
            for k in range(len(path) - 1):
                a, b = path[k], path[k + 1]
                if a[0] == "w" and b[0] == "w" and obj(a) == obj(b):
                    length += contact[b[1]][2]
                else:
                    length += _norm(_sub(at[k], at[k + 1]))
            return length

        n_w = len(wraps)
        order = list(range(n_w))
        last = math.inf
        for kk in range(1 if n_w < 2 else MAX_PATH_ITERATIONS):
            result = [NO_WRAP] * n_w
            for i in range(n_w):
                slot = order[i]
                o, lo, hi = wraps[slot]
                path[:] = [e for e in path if not (e[0] == "w" and e[1] == slot)]
                contact.pop(slot, None)
                if not self.object_active[o]:
                    continue
                fwd = [j for j in range(lo, hi + 1) if active[j]]
                if not fwd:
                    return path, where, total, ground
                start = path.index(("p", fwd[0]))
                end = path.index(("p", fwd[-1]))
                r, c = frames[slot]
                best = None
                best_change = math.inf
                for k in range(start, end):
                    a, b = path[k], path[k + 1]
                    if a[0] == "w" and b[0] == "w" and obj(a) == obj(b):
                        continue
                    xa, xb = where(a), where(b)
                    pa = _apply_t(r, _sub(xa, c))
                    pb = _apply_t(r, _sub(xb, c))
                    code, r1, r2, wl = self._wrap_line(o, pa, pb, n_w == 1, self.methods[row][slot])
                    result[i] = code
                    if code == MANDATORY_WRAP or code == WRAPPED:
                        w1 = _add(_apply(r, r1), c)
                        w2 = _add(_apply(r, r2), c)
                        if code == MANDATORY_WRAP:
                            best = (k, w1, w2, wl)
                            break
                        ga, gb = ground(a), ground(b)
                        change = (_norm(_sub(ga, w1)) + wl + _norm(_sub(gb, w2))
                                  - _norm(_sub(ga, gb)))
                        if change < best_change:
                            best, best_change = (k, w1, w2, wl), change
                if best is not None:
                    k, w1, w2, wl = best
                    contact[slot] = (w1, w2, wl)
                    path[k + 1:k + 1] = [("w", slot, 0), ("w", slot, 1)]
            length = total()
            if abs(length - last) < PATH_TOLERANCE:
                break
            last = length
            if kk == 0 and n_w > 1 and result[0] == NO_WRAP and result[1] == INSIDE_RADIUS:
                order[0], order[1] = 1, 0
                path[:] = [e for e in path if not (e[0] == "w" and e[1] == 0)]
                contact.pop(0, None)
        return path, where, total, ground

    def _wrap_line(self, o, p1, p2, single, method):
        kind = self.object_kind[o]
        size = self.object_size[o]
        axis, sign = int(self.object_axis[o]), int(self.object_sign[o])
        if kind == CYLINDER:
            return wrap_cylinder(p1, p2, float(size[0]), float(size[1]), axis, sign, single)
        if kind == TORUS:
            return wrap_torus(p1, p2, float(size[0]), float(size[1]), axis, sign, single)
        if kind == ELLIPSOID:
            return wrap_ellipsoid(p1, p2, (float(size[0]), float(size[1]), float(size[2])),
                                  axis, sign, method)
        return wrap_sphere(p1, p2, float(size[0]), axis, sign)

    def _one(self, row, q_all, dq_all, rot, trans, wj, vj, with_arms):
        path, where, total, ground = self._path(row, q_all, rot, trans)
        length = total()
        if not with_arms:
            return length, None
        n_dof = wj.shape[-1]
        arm = np.zeros(n_dof)
        pts = self.points[row]
        wraps = self.wraps[row]
        slider = bool(np.any(self.slider_rows == row))

        def seg(e):
            return pts[e[1]][0] if e[0] == "p" else int(self.object_segment[wraps[e[1]][0]])

        def moving(e):
            return e[0] == "p" and pts[e[1]][4] is not None

        def sliding(e, s):  # a moving point's velocity relative to its segment, per qdot
            if slider or not moving(e):
                return 0.0  # a slider's sliding is differentiated below, through the wraps
            lj, r = self._local_jacobian(pts[e[1]], q_all, dq_all), rot[s]
            return r[:, 0, None] * lj[0] + r[:, 1, None] * lj[1] + r[:, 2, None] * lj[2]

        for a, b in zip(path[:-1], path[1:], strict=True):
            sa, sb = seg(a), seg(b)
            if sa == sb and not (moving(a) or moving(b)):
                continue  # rigid: no length change (OpenSim skips these pieces too)
            xa, xb = np.asarray(where(a)), np.asarray(where(b))
            d = np.asarray(ground(b)) - np.asarray(ground(a))  # OpenSim's (cached) direction
            n = _norm(d)
            if n < 1e-300:
                arm[:] = np.nan
                continue
            u = d / n
            if sa == sb:  # one segment: only a moving point's sliding changes the length
                dj = sliding(b, sb) - sliding(a, sa) + np.zeros((3, n_dof))
            else:
                ja = np.cross(wj[sa].T, xa).T + vj[sa] + sliding(a, sa)
                jb = np.cross(wj[sb].T, xb).T + vj[sb] + sliding(b, sb)
                dj = jb - ja
            arm -= u[0] * dj[0] + u[1] * dj[1] + u[2] * dj[2]
        if slider:
            coords = next(c for g, c, _ in self.slider_groups if np.any(g == row))
            for j in _slide_dofs(coords, dq_all[None]):
                step = SLIDE_STEP * dq_all[:, j]
                lp = self._path(row, q_all, rot, trans, step)[2]()
                lm = self._path(row, q_all, rot, trans, -step)[2]()
                arm[j] -= (lp - lm) / (2 * SLIDE_STEP)
        return length, arm

    def _run_python(self, model: Model, q: FloatArray, kin: Kinematics, with_arms: bool):
        q_all, dq_all = expand_coordinates(model, q)
        batch = q.shape[:-1]
        n = int(np.prod(batch, dtype=np.int64))
        n_dof = kin.angular_jacobian.shape[-1]
        n_seg = kin.rotation.shape[-3]
        rot = np.broadcast_to(kin.rotation, batch + (n_seg, 3, 3)).reshape(n, n_seg, 3, 3)
        tr = np.broadcast_to(kin.translation, batch + (n_seg, 3)).reshape(n, n_seg, 3)
        wj = np.broadcast_to(kin.angular_jacobian, batch + (n_seg, 3, n_dof)).reshape(n, n_seg, 3, n_dof)
        vj = np.broadcast_to(kin.linear_jacobian, batch + (n_seg, 3, n_dof)).reshape(n, n_seg, 3, n_dof)
        qa = np.broadcast_to(q_all, batch + q_all.shape[-1:]).reshape(n, -1)
        dqa = np.broadcast_to(dq_all, batch + dq_all.shape[-2:]).reshape((n,) + dq_all.shape[-2:])
        lengths = np.empty((n, len(self.muscles)))
        arms = np.zeros((n, len(self.muscles), n_dof))
        for k in range(n):
            for row in range(len(self.muscles)):
                ln, ar = self._one(row, qa[k], dqa[k], rot[k], tr[k], wj[k], vj[k], with_arms)
                lengths[k, row] = ln
                if with_arms:
                    arms[k, row] = ar
        return lengths.reshape(batch + (len(self.muscles),)), arms.reshape(
            batch + (len(self.muscles), n_dof))

    def _pulls(self, row, q_all, rot, trans, on):
        """Net force and moment (world origin) of a unit tension on the segments ``on``, (6,)."""
        path, where, total, ground = self._path(row, q_all, rot, trans)
        total()
        pts, wraps = self.points[row], self.wraps[row]

        def seg(e):
            return pts[e[1]][0] if e[0] == "p" else int(self.object_segment[wraps[e[1]][0]])

        out = np.zeros(6)
        for a, b in zip(path[:-1], path[1:], strict=True):
            if a[0] == "w" and b[0] == "w" and a[1] == b[1]:
                continue  # the surface piece: its ends pull through the straight pieces
            in_a, in_b = bool(on[seg(a)]), bool(on[seg(b)])
            if in_a == in_b:
                continue
            d = np.asarray(ground(b)) - np.asarray(ground(a))
            n = _norm(d)
            u = d / n if n > 0 else np.full(3, np.nan)
            at, pull = (np.asarray(where(a)), u) if in_a else (np.asarray(where(b)), -u)
            out[:3] += pull
            out[3:] += np.cross(at, pull)
        return out

    # the compiled kernels, all poses at once -----------------------------------------------
    def _moving(self, q_all: FloatArray, dq_all: FloatArray, with_jacobian: bool,
                shift: FloatArray | None = None, base: FloatArray | None = None,
                only: list[int] | None = None):
        """Moving points' segment-frame locations (n, n_mv, 3) and d/dq (n, n_mv, 3, n_dof).

        Their functions are evaluated here, vectorised over the poses; ``q_all`` (n, n_all)
        and ``dq_all`` (n, n_all, n_dof). Without ``with_jacobian`` the second is a dummy.
        ``shift`` (n, n_all) is added to each coordinate after its clamp where it lies
        inside its (closed) range: the sliding's difference quotients then differentiate as
        the analytic rule does (full derivative on the range, none past it). With ``base``
        (n, n_mv, 3), only the moving points ``only`` are evaluated, the others copied.
        """
        ar = self.arrays
        n, n_dof = q_all.shape[0], dq_all.shape[-1]
        n_mv = len(ar.moving_point)
        pick = list(range(n_mv)) if only is None else list(only)
        # the function values (n, n_mv, 3) and their derivatives where the coordinate is
        # inside its range (0 past it, or without a function or coordinate), evaluated in
        # numpy; the compiled :func:`~._osim_wrap_kernels.moving_points` assembles them
        f = np.zeros((n, n_mv, 3))
        d = np.zeros((n, n_mv, 3))
        has = np.zeros((n_mv, 3), np.bool_)  # d is a derivative (else the motion is 0)
        for k in pick:
            for i, (g, c) in enumerate(zip(ar.moving_functions[k], ar.moving_coordinates[k],
                                           strict=True)):
                if g is None:
                    continue
                if c >= 0:
                    raw = q_all[:, c]
                    lo, hi = ar.moving_lo[k, i], ar.moving_hi[k, i]
                    x = np.clip(raw, lo, hi)
                    inside = (raw >= lo) & (raw <= hi)
                    if shift is not None:
                        x = x + np.where(inside, shift[:, c], 0.0)
                else:
                    x = np.zeros(n)
                f[:, k, i] = g.value(x)
                if with_jacobian and c >= 0:  # clamped: no motion past the range
                    d[:, k, i] = np.where(inside, g.derivative(x), 0.0)
                    has[k, i] = True
        chosen = np.zeros(n_mv, np.bool_)
        chosen[pick] = True
        loc = np.empty((n, n_mv, 3)) if base is None else np.array(base)
        jac = np.zeros((n if with_jacobian else 1, n_mv, 3, n_dof))
        _k.moving_points(ar.moving_position, ar.moving_rotation, ar.moving_coordinates,
                         has, chosen, f, d, _ro_view(dq_all), with_jacobian,
                         loc, jac)
        return _ro_view(loc), _ro_view(jac)

    def _run_compiled(self, model: Model, q: FloatArray, kin: Kinematics, mode: int,
                      on: NDArray[np.bool_] | None = None, parallel: bool | None = None):
        """Lengths (..., n_m) and moment arms (..., n_m, n_dof) or wrenches (..., n_m, 6)."""
        q_all, dq_all = expand_coordinates(model, q)
        batch = q.shape[:-1]
        n = int(np.prod(batch, dtype=np.int64))
        n_m = len(self.muscles)
        n_dof = kin.angular_jacobian.shape[-1]

        def flat(a: FloatArray, tail: int) -> FloatArray:
            tail_shape = a.shape[a.ndim - tail:]
            return _ro_view(np.broadcast_to(a, batch + tail_shape).reshape((n,) + tail_shape))

        qa = flat(q_all, 1)
        dqa = flat(dq_all, 2)
        mv_loc, mv_jac = self._moving(qa, dqa, mode == _k.ARMS)
        sliders = mode == _k.ARMS and len(self.slider_rows) > 0
        if sliders:  # their sliding is differentiated through the wraps, below
            mv_jac = np.array(mv_jac)
            mv_jac[:, self.slider_moving] = 0.0
            mv_jac = _ro_view(mv_jac)
        out_len = np.empty((n, n_m))
        out_arm = np.empty((n if mode == _k.ARMS else 1, n_m, n_dof))
        out_pull = np.empty((n if mode == _k.PULLS else 1, n_m, 6))
        n_seg = kin.rotation.shape[-3]
        seg_on = _ro_view(np.zeros(n_seg, np.bool_) if on is None else on, np.bool_)
        frames = (flat(kin.rotation, 3), flat(kin.translation, 2), flat(kin.angular_jacobian, 3),
                  flat(kin.linear_jacobian, 3))
        sl_dof, sl_mask, mv_loc_sl = self._slide_shifts(qa, dqa, mv_loc, sliders)
        _k.osim_paths(mode, *frames, qa, mv_loc, mv_jac, seg_on, *self.arrays.kernel_args(),
                      out_len, out_arm, out_pull, sl_dof, sl_mask, mv_loc_sl, MEMO_CAPACITY,
                      parallel=parallel)
        lengths = out_len.reshape(batch + (n_m,))
        if mode == _k.ARMS:
            return lengths, out_arm.reshape(batch + (n_m, n_dof))
        if mode == _k.PULLS:
            return lengths, out_pull.reshape(batch + (n_m, 6))
        return lengths, None

    def _slide_shifts(self, qa: FloatArray, dqa: FloatArray, mv_loc: FloatArray,
                      sliders: bool) -> tuple:
        """The sliding's differences for the kernels: dofs (n_sl,), which rows take each
        (n_m, n_sl) and the moving points moved by +-SLIDE_STEP along it (2 n_sl, n, n_mv, 3).

        A slider row (``slider_groups``) takes the dofs that move its moving points'
        coordinates at any of the poses (-dL/dq of the sliding alone, the segments held).
        """
        n, n_m, n_mv = qa.shape[0], len(self.muscles), len(self.arrays.moving_point)
        dofs: dict[int, list[NDArray[np.int64]]] = {}
        if sliders:
            for rows, coords, _ in self.slider_groups:
                for j in _slide_dofs(coords, dqa):
                    dofs.setdefault(j, []).append(rows)
        sl_dof = np.array(sorted(dofs), np.int64)
        sl_mask = np.zeros((n_m, len(sl_dof)), np.bool_)
        mv_loc_sl = np.empty((2 * len(sl_dof), n, n_mv, 3))
        ar = self.arrays
        for s, j in enumerate(sl_dof):
            sl_mask[np.concatenate(dofs[int(j)]), s] = True
            step = SLIDE_STEP * dqa[:, :, j]
            # the moving points whose coordinates this dof moves; the others stay put
            moved = np.any(step != 0.0, axis=0)
            only = [k for k in range(n_mv)
                    if any(c >= 0 and moved[c] for c in ar.moving_coordinates[k])]
            for i, sign in enumerate((1.0, -1.0)):
                mv_loc_sl[2 * s + i] = self._moving(qa, dqa[:1, :0], False, sign * step,
                                                    mv_loc, only)[0]
        return _ro_view(sl_dof, np.int64), _ro_view(sl_mask, np.bool_), _ro_view(mv_loc_sl)

    @staticmethod
    def _parallel(backend: str) -> bool | None:
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(BACKENDS)}; got {backend!r}")
        return {"serial": False, "parallel": True}.get(backend)

    def forces_on(self, model: Model, q: FloatArray, on: NDArray[np.bool_],
                  backend: str = "compiled") -> FloatArray:
        """Net force and moment (about the world origin) per unit tension, (..., n_m, 6).

        On the segments where ``on`` is True: a straight path piece with exactly one
        end on them pulls that end toward the other end. Contact points belong to
        their wrap object's segment, so a wrap on the subtree takes the pull of the
        pieces that leave it. Directions are OpenSim's (the first-queried contact
        points, as in the moment arms).
        """
        parallel = self._parallel(backend)
        q = model.check_q(q)
        on = np.asarray(on, dtype=bool)
        if on.shape != (len(model.segment_names),):  # the kernels index it unchecked
            raise CarpusError(f"forces_on: the segment mask must have shape ({len(model.segment_names)},) "
                              f"for model {model.name!r}; got {on.shape}")
        kin = kinematics(model, q)
        if backend != "python":
            return self._run_compiled(model, q, kin, _k.PULLS, on, parallel)[1]
        q_all = expand_coordinates(model, q)[0]
        batch = q.shape[:-1]
        n = int(np.prod(batch, dtype=np.int64))
        n_seg = kin.rotation.shape[-3]
        rot = np.broadcast_to(kin.rotation, batch + (n_seg, 3, 3)).reshape(n, n_seg, 3, 3)
        tr = np.broadcast_to(kin.translation, batch + (n_seg, 3)).reshape(n, n_seg, 3)
        qa = np.broadcast_to(q_all, batch + q_all.shape[-1:]).reshape(n, -1)
        out = np.empty((n, len(self.muscles), 6))
        for k in range(n):
            for row in range(len(self.muscles)):
                out[k, row] = self._pulls(row, qa[k], rot[k], tr[k], on)
        return out.reshape(batch + (len(self.muscles), 6))

    def evaluate(self, model: Model, q: FloatArray, kin: Kinematics | None,
                 backend: str = "compiled") -> PathGeometry:
        """OpenSim's lengths and moment arms (``computeMomentArm``) of every path of the set."""
        parallel = self._parallel(backend)
        if kin is None:
            kin = kinematics(model, q)
        n_seg = len(model.segment_names)
        if kin.rotation.shape[-3:] != (n_seg, 3, 3) or kin.angular_jacobian.shape[-1] != model.n_dof:
            raise CarpusError(f"evaluate: kinematics of another model (segments {kin.rotation.shape[-3]}, "
                              f"model {model.name!r} has {n_seg})")  # the kernels index them unchecked
        if backend == "python":
            lengths, arms = self._run_python(model, q, kin, True)
        else:
            lengths, arms = self._run_compiled(model, q, kin, _k.ARMS, None, parallel)
        return PathGeometry(lengths, arms)

    def lengths(self, model: Model, q: FloatArray, kin: Kinematics | None,
                backend: str = "compiled") -> FloatArray:
        """The lengths of :meth:`evaluate` alone, (..., n_m) m: the moment arms' work skipped."""
        parallel = self._parallel(backend)
        if kin is None:
            kin = kinematics(model, q)
        if backend == "python":
            return self._run_python(model, q, kin, False)[0]
        return self._run_compiled(model, q, kin, _k.LENGTHS, None, parallel)[0]

    def _lengths(self, model: Model, q: FloatArray, backend: str) -> FloatArray:
        kin = kinematics(model, q)
        if backend == "python":
            return self._run_python(model, q, kin, False)[0]
        return self._run_compiled(model, q, kin, _k.LENGTHS, None, self._parallel(backend))[0]

    def length_gradient(self, model: Model, q: FloatArray, step: float = MOMENT_ARM_STEP,
                        backend: str = "compiled") -> FloatArray:
        """``-dL/dq`` by central differences of the lengths, (..., n_m, n_dof) m/rad.

        OpenSim's wrap rules make the length only piecewise smooth; where a rule
        switches inside ``±step`` this is not a derivative.
        """
        self._parallel(backend)
        q = model.check_q(q)
        out = []
        for j in range(q.shape[-1]):
            dq = np.zeros(q.shape[-1])
            dq[j] = step
            lp = self._lengths(model, q + dq, backend)
            lm = self._lengths(model, q - dq, backend)
            out.append(-(lp - lm) / (2 * step))
        return np.stack(out, axis=-1)

    def polylines(self, model: Model, q: FloatArray) -> list[FloatArray]:
        """Path points, contact points included, of each muscle at one pose ``q`` (n_dof,)."""
        q = model.check_q(q)
        kin = kinematics(model, q)
        q_all = expand_coordinates(model, q)[0]
        out = []
        for row in range(len(self.muscles)):
            path, _, total, ground = self._path(row, q_all, kin.rotation, kin.translation)
            total()
            out.append(np.array([ground(e) for e in path]))
        return out


def _slide_dofs(coords: tuple, dq_all: FloatArray) -> list[int]:
    """The dofs that move any of the coordinates ``coords`` (indices into all
    coordinates) at any pose of ``dq_all`` (n, n_all, n_dof)."""
    used = np.any(dq_all[:, list(coords), :] != 0.0, axis=(0, 1))
    return [int(j) for j in np.flatnonzero(used)]


def compile_osim_wrapped_paths(spec, rows, coord_index, seg_index) -> OsimWrappedPathSet:
    """Validate and pack the muscles ``rows`` [(model index, MuscleSpec)] with OpenSim path wraps."""
    from carpus.errors import SpecError
    from carpus.model import _vec
    from carpus.geometry.functions import AbstractFunction
    from carpus.spec import (
        MovingPathPointSpec,
        OsimWrapEllipsoidSpec,
        OsimWrapSphereSpec,
        OsimWrapTorusSpec,
        WrapCylinderSpec,
    )

    ranges = {c.name: c.range for c in spec.coordinates}
    objects = {}
    for w in spec.osim_wrap_objects:
        if w.name in objects:
            raise SpecError(f"OpenSim wrap object {w.name!r} is defined twice")
        objects[w.name] = w
    used: list[str] = []
    points, wraps = [], []
    for _, m in rows:
        p = m.path
        if p.wraps:
            other = "OpenSim path wraps" if p.osim_wraps else "moving points"
            raise SpecError(f"muscle {m.name!r}: carpus wraps and {other} cannot be mixed")
        if len(p.points) < 2:
            raise SpecError(f"muscle {m.name!r}: a path needs at least 2 points; got {len(p.points)}")
        row = []
        for k, pt in enumerate(p.points):
            label = f"muscle {m.name!r} point {k}" + (f" ({pt.name})" if pt.name else "")
            if pt.segment not in seg_index:
                raise SpecError(f"{label}: unknown segment {pt.segment!r}")
            cc, rng = -1, (0.0, 0.0)
            if pt.condition is not None:
                if pt.condition.coordinate not in coord_index:
                    raise SpecError(f"{label}: condition uses unknown coordinate "
                                    f"{pt.condition.coordinate!r}")
                cc = coord_index[pt.condition.coordinate]
                rng = tuple(map(float, _vec(pt.condition.range, f"{label} condition range", (2,))))
            motion = None
            if isinstance(pt, MovingPathPointSpec):
                if len(pt.functions) != 3 or len(pt.coordinates) != 3:
                    raise SpecError(f"{label}: a moving point needs 3 functions and 3 coordinates")
                idx, lo_c, hi_c = [], [], []
                for f, c in zip(pt.functions, pt.coordinates, strict=True):
                    if f is not None and not isinstance(f, AbstractFunction):
                        raise SpecError(f"{label}: moving-point functions must be carpus "
                                        f"functions or None; got {type(f).__name__}")
                    if c is not None and c not in coord_index:
                        raise SpecError(f"{label}: moving point uses unknown coordinate {c!r}")
                    idx.append(-1 if c is None else coord_index[c])
                    if c is not None and pt.clamped:
                        lo_, hi_ = _vec(ranges[c], f"coordinate {c!r} range", (2,))
                    else:
                        lo_, hi_ = -np.inf, np.inf
                    lo_c.append(float(lo_))
                    hi_c.append(float(hi_))
                motion = (_vec(pt.rotation, f"{label} rotation", (3, 3)), tuple(pt.functions),
                          tuple(idx), tuple(lo_c), tuple(hi_c))
            row.append((seg_index[pt.segment], _vec(pt.position, f"{label} position"), cc, rng,
                        motion))
        points.append(tuple(row))
        wrow = []
        n = len(p.points)
        for w in p.osim_wraps:
            if w.object not in objects:
                raise SpecError(f"muscle {m.name!r}: unknown OpenSim wrap object {w.object!r}")
            if w.method not in ("hybrid", "midpoint", "axial"):
                raise SpecError(f"muscle {m.name!r}: wrap method must be hybrid, midpoint or axial; "
                                f"got {w.method!r}")
            lo = 0 if w.range[0] < 1 else int(w.range[0]) - 1
            hi = n - 1 if w.range[1] < 1 else int(w.range[1]) - 1
            if not 0 <= lo <= hi < n:
                raise SpecError(f"muscle {m.name!r}: path wrap range {tuple(w.range)} is outside "
                                f"points 1..{n}")
            if w.object not in used:
                used.append(w.object)
            wrow.append((used.index(w.object), lo, hi))
        wraps.append(tuple(wrow))
    kinds, segs, rots, trans, sizes, axes, signs, act = [], [], [], [], [], [], [], []
    for name in used:
        w = objects[name]
        if w.segment not in seg_index:
            raise SpecError(f"OpenSim wrap object {name!r}: unknown segment {w.segment!r}")
        if w.quadrant not in QUADRANTS:
            raise SpecError(f"OpenSim wrap object {name!r}: unknown quadrant {w.quadrant!r}")
        if isinstance(w, WrapCylinderSpec):
            if w.rule != "opensim":
                raise SpecError(f"OpenSim wrap object {name!r}: a cylinder here must have "
                                f"rule 'opensim'; got {w.rule!r} (carpus's exact cylinders go "
                                "in wrap_cylinders)")
            kinds.append(CYLINDER)
            size = (w.radius, w.length, 0.0)
        elif isinstance(w, OsimWrapSphereSpec):
            kinds.append(SPHERE)
            size = (w.radius, 0.0, 0.0)
        elif isinstance(w, OsimWrapTorusSpec):
            kinds.append(TORUS)
            size = (float(w.inner_radius), float(w.outer_radius), 0.0)
            if not (np.isfinite(size[0]) and np.isfinite(size[1]) and 0 < size[0] < size[1]):
                raise SpecError(f"OpenSim wrap object {name!r}: a torus needs 0 < inner_radius < "
                                f"outer_radius (finite, m); got {size[0]!r}, {size[1]!r}")
        elif isinstance(w, OsimWrapEllipsoidSpec):
            kinds.append(ELLIPSOID)
            size = tuple(float(x) for x in _vec(w.dimensions, f"OpenSim wrap object {name!r} dimensions"))
        else:
            raise SpecError(f"OpenSim wrap object {name!r}: unsupported type {type(w).__name__}")
        if (not all(np.isfinite(v) and v >= 0 for v in size) or size[0] <= 0
                or (kinds[-1] == ELLIPSOID and min(size) <= 0)):
            raise SpecError(f"OpenSim wrap object {name!r}: dimensions must be > 0; got {size}")
        segs.append(seg_index[w.segment])
        rots.append(_vec(w.rotation, f"OpenSim wrap object {name!r} rotation", (3, 3)))
        trans.append(_vec(w.translation, f"OpenSim wrap object {name!r} translation"))
        sizes.append(size)
        axes.append(QUADRANTS[w.quadrant][0])
        signs.append(QUADRANTS[w.quadrant][1])
        act.append(bool(w.active))
    # the ellipsoid needs each path wrap's method: keep it per wrap slot
    methods = tuple(tuple(w.method for w in m.path.osim_wraps) for _, m in rows)
    return OsimWrappedPathSet(
        muscles=np.array([i for i, _ in rows], np.int64),
        points=tuple(points),
        wraps=tuple(wraps),
        methods=methods,
        object_kind=np.array(kinds, np.int64),
        object_segment=np.array(segs, np.int64),
        object_rotation=np.array(rots, float).reshape(-1, 3, 3),
        object_translation=np.array(trans, float).reshape(-1, 3),
        object_size=np.array(sizes, float).reshape(-1, 3),
        object_axis=np.array(axes, np.int64),
        object_sign=np.array(signs, np.int64),
        object_active=np.array(act, bool),
    )

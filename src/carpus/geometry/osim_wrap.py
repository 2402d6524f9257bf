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
does about 15,000). The plain Python below (``wrap_cylinder``, ``wrap_sphere``,
``wrap_ellipsoid``, ``OsimWrappedPathSet._path``, ...) is kept as the reference, one
pose and one muscle at a time (``backend="python"``, about 700 muscle-poses per
second); its 3x3 products are written out as the kernels sum them, so that the two
agree to the last bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from carpus.errors import CarpusError
from carpus.geometry import _osim_wrap_kernels as _k

# The rules' constants (object kinds, result codes, tolerances) are defined once, with
# the compiled kernels: numba bakes them in when it compiles that file.
from carpus.geometry._osim_wrap_kernels import (
    AXIAL_EDGE_BLEND,
    BLEND_HIGH,
    BLEND_LOW,
    CYLINDER,
    ELLIPSOID,
    ELLIPSOID_COLLINEAR,
    ELLIPSOID_INSIDE,
    ELLIPSOID_MAX_LINE_STEPS,
    ELLIPSOID_MAX_PIECES,
    ELLIPSOID_MAX_STEPS,
    ELLIPSOID_PIECE,
    ELLIPSOID_TANGENCY_SSQ,
    FAN_SAMPLES,
    INSIDE_RADIUS,
    MANDATORY_WRAP,
    MAX_PATH_ITERATIONS,
    MAX_TANGENCY_ITERATIONS,
    NEAR_ZERO,
    NO_WRAP,
    PATH_TOLERANCE,
    SLIDE_STEP,
    SPHERE,
    SURFACE_STEP,
    TANGENCY,
    TORUS,
    WRAPPED,
)
from carpus.geometry.kinematics import Kinematics, expand_coordinates, kinematics
from carpus.geometry.paths import CONDITION_TOLERANCE, AbstractPathSet, PathGeometry

if TYPE_CHECKING:
    from carpus.model import Model

__all__ = ["OsimWrappedPathSet", "OsimWrapArrays", "CYLINDER", "SPHERE", "ELLIPSOID", "TORUS",
           "QUADRANTS", "wrap_torus",
           "BACKENDS"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

QUADRANTS = {
    "all": (0, 0), "ALL": (0, 0), "All": (0, 0),
    "x": (0, 1), "+x": (0, 1), "X": (0, 1), "+X": (0, 1), "-x": (0, -1), "-X": (0, -1),
    "y": (1, 1), "+y": (1, 1), "Y": (1, 1), "+Y": (1, 1), "-y": (1, -1), "-Y": (1, -1),
    "z": (2, 1), "+z": (2, 1), "Z": (2, 1), "+Z": (2, 1), "-z": (2, -1), "-Z": (2, -1),
}
MOMENT_ARM_STEP = 1e-6  # rad, central-difference step of length_gradient
# wrap answers remembered per path wrap, per piece of the longest path (_wrap_memo)
MEMO_CAPACITY = 4


# --- small vector helpers (plain floats are much faster than tiny numpy arrays) ----------
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _mul(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


def _axpy(a, s, b):
    """a + s * b."""
    return (a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def _unit(a):
    n = _norm(a)
    return (a[0] / n, a[1] / n, a[2] / n) if n > 0.0 else (0.0, 0.0, 0.0)


def _dist2(a, b):
    d = _sub(a, b)
    return _dot(d, d)


def _acos(c):
    return math.acos(max(-1.0, min(1.0, c)))


def _sign(x):
    return 1 if x >= 0.0 else -1


def _closest_on_z(p):
    return (0.0, 0.0, p[2])


# 3x3 products summed left to right, as the compiled kernels sum them (numpy's matmul goes
# through BLAS, whose fused multiply-adds round differently): the reference and the
# kernels then agree to the last bit.
def _apply(r, x):
    """r @ x."""
    return (r[0][0] * x[0] + r[0][1] * x[1] + r[0][2] * x[2],
            r[1][0] * x[0] + r[1][1] * x[1] + r[1][2] * x[2],
            r[2][0] * x[0] + r[2][1] * x[1] + r[2][2] * x[2])


def _apply_t(r, x):
    """r.T @ x."""
    return (r[0][0] * x[0] + r[1][0] * x[1] + r[2][0] * x[2],
            r[0][1] * x[0] + r[1][1] * x[1] + r[2][1] * x[2],
            r[0][2] * x[0] + r[1][2] * x[1] + r[2][2] * x[2])


def _matmul(a, b):
    """a @ b (3, 3), columns as :func:`_apply`."""
    cols = [_apply(a, (b[0][j], b[1][j], b[2][j])) for j in range(3)]
    return tuple(tuple(cols[j][i] for j in range(3)) for i in range(3))


def _line_line(p1, p2, p3, p4):
    """Closest points of lines p1p2 and p3p4: (point on 1, s along p1p2 in [0,1] units, point on 2).

    None when the lines are parallel.
    """
    d1 = _sub(p2, p1)
    m1 = _norm(d1)
    d2 = _sub(p4, p3)
    m2 = _norm(d2)
    if m1 == 0.0 or m2 == 0.0:
        return None
    d1 = _mul(d1, 1.0 / m1)
    d2 = _mul(d2, 1.0 / m2)
    c = _cross(d1, d2)
    den = _dot(c, c)
    if abs(den) <= 1e-13:
        return None
    w = _sub(p3, p1)
    t = _dot(_cross(w, d1), c) / den  # along d2 from p3
    s = _dot(_cross(w, d2), c) / den  # along d1 from p1
    return _axpy(p1, s, d1), s / m1, _axpy(p3, t, d2)


# --- cylinder ----------------------------------------------------------------------------
def _spiral_angle(r1, r2, long_wrap):
    """Signed angle about the axis from r1 to r2 and the signed axial rise (OpenSim 4.6).

    A long wrap takes ``2 pi - angle`` of the *signed* angle, as OpenSim 4.6 does (for a
    negative angle that is more than a full turn).
    """
    cross_z = r1[0] * r2[1] - r1[1] * r2[0]
    theta = math.atan2(cross_z, r1[0] * r2[0] + r1[1] * r2[1])
    if long_wrap:
        theta = 2.0 * math.pi - theta
    return theta, r2[2] - r1[2]


def _spiral_point(r, theta, rise, sense, t):
    """``r`` turned about the axis by ``sense t theta`` and raised by ``t rise``."""
    ang = sense * t * theta
    c, s = math.cos(ang), math.sin(ang)
    return (c * r[0] - s * r[1], s * r[0] + c * r[1], r[2] + t * rise)


def _slide_to_tangency(p, r, w):
    """Slide contact point r along the axis (z) so that p→r meets the helix r→w tangentially.

    Returns the new r, or None when p→r and r→w already make the same angle with the
    axis to within :data:`TANGENCY`.
    """
    zhat = (0.0, 0.0, 1.0)
    alpha = _acos(_dot(_unit(_sub(r, p)), zhat))
    omega = _acos(_dot(_unit(_sub(w, r)), zhat))
    if abs(alpha - omega) <= TANGENCY:
        return None
    pa = (r[0], r[1], p[2])
    wa = (r[0], r[1], w[2])
    hit = _line_line(p, w, pa, wa)
    if hit is None:
        return None
    q = hit[2]
    return (r[0] + 1.5 * (q[0] - r[0]), r[1] + 1.5 * (q[1] - r[1]), r[2] + 1.5 * (q[2] - r[2]))


def _plane_hit_z(r, n, d):
    """Intersection of the axis-parallel segment r ± 10 z with plane n·x + d = 0, or None."""
    a = (r[0], r[1], r[2] - 10.0)
    dot = 20.0 * n[2]
    if abs(dot) < 1e-5:
        return None
    t = (-d - _dot(n, a)) / dot
    if t < -1e-5 or t > 1.0 + 1e-5:
        return None
    return (a[0], a[1], a[2] + 20.0 * t)


def wrap_cylinder(p1, p2, radius, length, axis, sign, single):
    """OpenSim-rule wrap of segment p1→p2 (cylinder frame: axis z, centre 0).

    Returns (code, r1, r2, surface length); r1, r2 are None without a wrap.
    """
    r2sq = radius * radius
    if p1[0] ** 2 + p1[1] ** 2 < r2sq or p2[0] ** 2 + p2[1] ** 2 < r2sq:
        return INSIDE_RADIUS, None, None, 0.0
    hit = _line_line(p1, p2, (0.0, 0.0, -0.5 * length), (0.0, 0.0, 0.5 * length))
    if hit is None:
        return NO_WRAP, None, None, 0.0
    near12, t12, near00 = hit
    crosses = _dist2(near12, near00) < r2sq and 0.0 < t12 < 1.0
    code = WRAPPED
    if sign == 0:
        if not crosses:
            return NO_WRAP, None, None, 0.0
        code = MANDATORY_WRAP
    p11, p22 = _closest_on_z(p1), _closest_on_z(p2)
    cands = []
    dists = []
    for p, pa in ((p1, p11), (p2, p22)):
        v = _sub(p, pa)
        dist = _norm(v)
        v = _mul(v, 1.0 / dist) if dist > 0 else (0.0, 0.0, 0.0)
        h = radius * (radius / dist)
        base = _axpy(pa, h, v)
        side = math.sqrt(max(r2sq - h * h, 0.0))
        u = (-v[1], v[0], 0.0)  # z × v
        cands.append((_axpy(base, side, u), _axpy(base, -side, u)))
        dists.append(dist)
    (r1a, r1b), (r2a, r2b) = cands
    far_side = long_wrap = False
    if sign != 0:
        s1, s2 = _sign(p1[axis]), _sign(p2[axis])
        if s1 == sign or s2 == sign:
            if crosses:
                code = MANDATORY_WRAP
            elif s1 != s2 and _sign(near12[axis]) != sign:
                code = WRAPPED
            else:
                return NO_WRAP, None, None, 0.0
        r1am, r1bm, r2am, r2bm = (_sub(r1a, p11), _sub(r1b, p11), _sub(r2a, p22), _sub(r2b, p22))
        alpha = _acos(_dot(r1am, r2bm) / (_norm(r1am) * _norm(r2bm)))
        beta = _acos(_dot(r1bm, r2am) / (_norm(r1bm) * _norm(r2am)))
        on1a, on1b = _sign(r1a[axis]) == sign, _sign(r1b[axis]) == sign
        on2a, on2b = _sign(r2a[axis]) == sign, _sign(r2b[axis]) == sign
        if (on1a and on1b and on2a) or (not on1a and on1b) or (not on1a and not on1b and on2a):
            r1, r2, far_side = r1b, r2a, alpha <= beta
        elif (on1a and on1b) or (on1a and not on1b) or on2b:
            r1, r2, far_side = r1a, r2b, alpha > beta
        elif alpha > beta:
            r1, r2, far_side = r1a, r2b, True
        else:
            r1, r2, far_side = r1b, r2a, True
        sum_musc = _add(_sub(r1, p1), _sub(r2, p2))
        sum_r = _add(_sub(r1, p11), _sub(r2, p22))
        long_wrap = _dot(sum_r, sum_musc) < 0.0
    else:
        u1a, u1b = _unit(_sub(r1a, p11)), _unit(_sub(r1b, p11))
        u2a, u2b = _unit(_sub(r2a, p22)), _unit(_sub(r2b, p22))
        d1, d2, d3, d4 = _dot(u1a, u2a), _dot(u1a, u2b), _dot(u1b, u2a), _dot(u1b, u2b)
        if d1 > d2 and d1 > d3 and d1 > d4:
            r1, r2 = r1a, r2a
        elif d2 > d3 and d2 > d4:
            r1, r2 = r1a, r2b
        elif d3 > d4:
            r1, r2 = r1b, r2a
        else:
            r1, r2 = r1b, r2b
    # apex: on the cylinder, in the plane of the axis through a point of p1p2
    t = dists[0] / (dists[0] + dists[1])
    mpt = _axpy(p1, t, _sub(p2, p1))
    axispt = _closest_on_z(mpt)
    n = _unit(_cross(_unit(_sub(p1, axispt)), _unit(_sub(p2, axispt))))
    vert = _unit((-n[1], n[0], 0.0))  # z × n
    apex1 = _axpy(axispt, radius, vert)
    apex2 = _axpy(axispt, -radius, vert)
    near_first = _dist2(mpt, apex1) < _dist2(mpt, apex2)
    apex = (apex2 if near_first else apex1) if far_side else (apex1 if near_first else apex2)
    # slide r1, r2 along the axis onto the plane through p1, p2 and the apex
    n = _unit(_cross(_unit(_sub(p1, apex)), _unit(_sub(p2, apex))))
    d = -_dot(p1, n)
    r1p = _plane_hit_z(r1, n, d)
    if r1p is not None and (r1p[2] - p22[2]) ** 2 < (p11[2] - p22[2]) ** 2:
        r1 = r1p
    r2p = _plane_hit_z(r2, n, d)
    if r2p is not None and (r2p[2] - p11[2]) ** 2 < (p22[2] - p11[2]) ** 2:
        r2 = r2p
    half = 0.5 * length
    if (r1[2] < -half or r1[2] > half) and (r2[2] < -half or r2[2] > half):
        return NO_WRAP, None, None, 0.0
    sense = -1.0 if long_wrap else 1.0
    for iteration in range(MAX_TANGENCY_ITERATIONS + 1):
        theta, rise = _spiral_angle(r1, r2, long_wrap)
        wl = math.hypot(radius * theta, rise)
        if single or iteration == MAX_TANGENCY_ITERATIONS:
            break
        n_seg = max(int(wl / SURFACE_STEP), 1)
        if n_seg < 2:
            break
        tt = 1.0 / n_seg
        new1 = _slide_to_tangency(p1, r1, _spiral_point(r1, theta, rise, sense, tt))
        r1_now = new1 if new1 is not None else r1
        # OpenSim 4.6 builds the probe for r2 from the r1 it has just moved
        new2 = _slide_to_tangency(p2, r2, _spiral_point(r1_now, theta, rise, sense, 1.0 - tt))
        if new1 is None and new2 is None:
            break
        r1 = r1_now
        r2 = new2 if new2 is not None else r2
    return code, r1, r2, wl


# --- sphere ------------------------------------------------------------------------------
def wrap_sphere(p1, p2, radius, axis, sign):
    """OpenSim-rule wrap of segment p1→p2 over a sphere of ``radius`` at the origin."""
    m1, m2 = _norm(p1), _norm(p2)
    if m1 < radius or m2 < radius:
        return INSIDE_RADIUS, None, None, 0.0
    ri = _sub(p1, p2)
    mp = _mul(p2, -1.0)
    a = _dot(ri, ri)
    b = -2.0 * _dot(mp, ri)
    c = _dot(mp, mp) - radius * radius
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return NO_WRAP, None, None, 0.0
    l1 = (-b + math.sqrt(disc)) / (2.0 * a)
    l2 = (-b - math.sqrt(disc)) / (2.0 * a)
    if not (0.0 < l1 < 1.0) or not (0.0 < l2 < 1.0) or l1 < l2:
        return NO_WRAP, None, None, 0.0
    u12 = _unit(ri)
    hp2 = _cross(u12, _unit(p2))
    if _norm(hp2) < 1e-5:
        # OpenSim reuses the previous pose's contact points here; carpus has no history.
        return NO_WRAP, None, None, 0.0
    n = _unit(hp2)
    cands = []
    for p, mag in ((p1, m1), (p2, m2)):
        y = _unit(_mul(p, -1.0))
        z = _cross(n, y)
        ang = math.asin(radius / mag)
        reach = mag * math.cos(ang)
        ca, sa = math.cos(ang), math.sin(ang)
        cands.append((_axpy(p, reach, _axpy(_mul(y, ca), -sa, z)),
                      _axpy(p, reach, _axpy(_mul(y, ca), sa, z))))
    (r1a, r1b), (r2a, r2b) = cands
    u1a, u1b, u2a, u2b = _unit(r1a), _unit(r1b), _unit(r2a), _unit(r2b)
    j1, j2, j3, j4 = _dot(u1a, u2a), _dot(u1a, u2b), _dot(u1b, u2a), _dot(u1b, u2b)
    if j1 > j2 and j1 > j3 and j1 > j4:
        r1, r2, o1, o2 = r1a, r2a, r1b, r2b
    elif j2 > j3 and j2 > j4:
        r1, r2, o1, o2 = r1a, r2b, r1b, r2a
    elif j3 > j4:
        r1, r2, o1, o2 = r1b, r2a, r1a, r2b
    else:
        r1, r2, o1, o2 = r1b, r2b, r1a, r2a
    code = WRAPPED
    far_side = False
    if sign != 0:
        s1, s2 = _sign(p1[axis]), _sign(p2[axis])
        if s1 == sign or s2 == sign:
            # closest point of line p1p2 to the centre
            d = u12
            tproj = _dot(_mul(p1, -1.0), d)  # along p2→p1 direction from p1
            mm = _axpy(p1, tproj, d)
            tt = -tproj  # sic: OpenSim compares this distance (m), not a fraction, with (0, 1)
            if _dot(mm, mm) < radius * radius and 0.0 < tt < 1.0:
                code = MANDATORY_WRAP
            elif s1 != s2 and _sign(mm[axis]) != sign:
                code = WRAPPED
            else:
                return NO_WRAP, None, None, 0.0
        if s1 != sign or s2 != sign:
            wax = tuple(float(sign) if i == axis else 0.0 for i in range(3))
            sm = _unit(_add(_mul(p1, -1.0), _mul(p2, -1.0)))
            if _dot(u1a, sm) > _dot(u1b, sm):
                r1, o1 = r1a, r1b
            else:
                r1, o1 = r1b, r1a
            if _dot(u2a, sm) > _dot(u2b, sm):
                r2, o2 = r2a, r2b
            else:
                r2, o2 = r2b, r2a
            sm = _unit(_add(_sub(r1, p1), _sub(r2, p2)))
            if _dot(sm, wax) < 0.0:
                r1, r2 = o1, o2
            sm = _add(_sub(r1, p1), _sub(r2, p2))
            sr = _add(r1, r2)
            far_side = _dot(sr, sm) < 0.0
    angle = _acos(_dot(_unit(r1), _unit(r2)))
    if far_side:
        angle = -(2.0 * math.pi - angle)  # sic: OpenSim's far-side sphere length is negative
    return code, r1, r2, radius * angle


# --- ellipsoid ---------------------------------------------------------------------------
# OpenSim's WrapEllipsoid works in coordinates scaled by 3 / (sum of the semi-axes), finds
# a "wrapping plane" through both ends and a surface point c1, moves each contact point
# within that plane to tangency with a damped Gauss-Newton search, and measures the wrap
# as a polyline of about 1 mm pieces traced on the ellipsoid in that plane.


def _normalized(v):
    """v / |v| as OpenSim forms it (multiplying by the reciprocal); zero stays zero."""
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if n == 0.0:
        return (0.0, 0.0, 0.0)
    k = 1.0 / n
    return (k * v[0], k * v[1], k * v[2])


def _ellipse_nearest(a, b, u, v):
    """Nearest point (x, y) of the ellipse (x/a)^2 + (y/b)^2 = 1 to (u, v) (Eberly's root)."""
    on_x0 = abs(u) <= NEAR_ZERO
    on_y0 = abs(v) <= NEAR_ZERO
    if on_x0 and on_y0:
        if a < b:
            return (-a if u < 0.0 else a), v
        return u, (-b if v < 0.0 else b)
    a2, b2 = a * a, b * b
    if on_x0:
        if a >= b or abs(v) >= b - a2 / b:
            return u, (b if v >= 0 else -b)
        y = b2 * v / (b2 - a2)
        k = y / b
        return a * math.sqrt(abs(1.0 - k * k)), y
    if on_y0:
        if b >= a or abs(u) >= a - b2 / a:
            return (a if u >= 0 else -a), v
        x = a2 * u / (a2 - b2)
        k = x / a
        return x, b * math.sqrt(abs(1.0 - k * k))
    au2, bv2 = a2 * (u * u), b2 * (v * v)
    if (u / a) * (u / a) + (v / b) * (v / b) < 1.0:
        t = 0.0
    else:
        t = max(a, b) * math.sqrt(u * u + v * v)
    for _ in range(64):
        pp, qq = t + a2, t + b2
        pp2, qq2 = pp * pp, qq * qq
        f = pp2 * qq2 - au2 * qq2 - bv2 * pp2
        if abs(f) < 1e-9:
            break
        t -= f / (2.0 * (pp * qq * (pp + qq) - au2 * qq - bv2 * pp))
    return a2 * u / pp, b2 * v / qq


def _ellipsoid_nearest(dims, p, plane=-1, fallback=None):
    """Nearest point of the ellipsoid with semi-axes ``dims`` to ``p``.

    ``plane`` (0, 1, 2) solves the 2-D problem in the section through p normal to that
    axis; -1 does so only when p lies on a coordinate plane (the one whose section has
    the smallest semi-axes sum, as OpenSim picks it with ``sizes``). Where the 3-D root
    search does not converge, OpenSim leaves its output untouched: ``fallback`` is returned.
    """
    a, b, c = dims
    if plane < 0:
        best = math.inf
        for i in range(3):
            if abs(p[i]) <= NEAR_ZERO:
                s = 0.0
                for j in range(3):
                    if j != i:
                        s += dims[j]
                if best > s:
                    plane, best = i, s
    if plane == 0:
        y, z = _ellipse_nearest(b, c, p[1], p[2])
        return (p[0], y, z)
    if plane == 1:
        z, x = _ellipse_nearest(c, a, p[2], p[0])
        return (x, p[1], z)
    if plane == 2:
        x, y = _ellipse_nearest(a, b, p[0], p[1])
        return (x, y, p[2])
    u, v, w = p
    a2, b2, c2 = a * a, b * b, c * c
    au2, bv2, cw2 = a2 * (u * u), b2 * (v * v), c2 * (w * w)
    if (u / a) * (u / a) + (v / b) * (v / b) + (w / c) * (w / c) < 1.0:
        t = 0.0
    else:
        t = max(a, b, c) * math.sqrt(u * u + v * v + w * w)
    for _ in range(64):
        pp, qq, rr = t + a2, t + b2, t + c2
        pp2, qq2, rr2 = pp * pp, qq * qq, rr * rr
        f = pp2 * qq2 * rr2 - au2 * qq2 * rr2 - bv2 * pp2 * rr2 - cw2 * pp2 * qq2
        if abs(f) < 1e-9:
            return (a2 * u / pp, b2 * v / qq, c2 * w / rr)
        pq, pr, qr = pp * qq, pp * rr, qq * rr
        fp = 2.0 * (pp * qq * rr * (qr + pr + pq) - au2 * qr * (qq + rr) - bv2 * pr * (pp + rr)
                    - cw2 * pq * (pp + qq))
        t -= f / fp
    return fallback


def _solve4(m, scale, v):
    """``scale * inv(m) @ v / 16`` with ``inv`` by Gauss-Jordan elimination in row order.

    Rows are swapped only for a zero pivot (OpenSim's ``Mtx::Invert`` does the same, so
    the rounding follows it). None when ``m`` is singular.
    """
    n = 4
    a = [row[:] for row in m]
    inv = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    for r in range(n - 1):
        if a[r][r] == 0.0:
            swap = next((i for i in range(r + 1, n) if a[i][r] != 0.0), None)
            if swap is None:
                return None
            a[r], a[swap] = a[swap], a[r]
            inv[r], inv[swap] = inv[swap], inv[r]
        for i in range(r + 1, n):
            if a[i][r] == 0.0:
                continue
            k = a[i][r] / a[r][r]
            a[i][r] = 0.0
            for j in range(r + 1, n):
                a[i][j] -= a[r][j] * k
            for j in range(n):
                inv[i][j] -= inv[r][j] * k
    for r in range(n - 1, -1, -1):
        if a[r][r] == 0.0:
            return None
        k = 1.0 / a[r][r]
        inv[r] = [x * k for x in inv[r]]
        for i in range(r - 1, -1, -1):
            k2 = a[i][r]
            if k2 != 0.0:
                inv[i] = [x - y * k2 for x, y in zip(inv[i], inv[r], strict=True)]
    out = []
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += scale * inv[i][j] * v[j] / 16.0
        out.append(acc)
    return out


def _tangency_residual(r, d, p, a, a2, vs, vs4):
    """Residuals of: r in the plane, r on the ellipsoid, tangent plane at r through p."""
    n = (2.0 * r[0] / a2[0], 2.0 * r[1] / a2[1], 2.0 * r[2] / a2[2])
    x, y, z = r[0] / a[0], r[1] / a[1], r[2] / a[2]
    e = (vs[0] * r[0] + vs[1] * r[1] + vs[2] * r[2] + vs4,
         -1.0 + x * x + y * y + z * z,
         n[0] * r[0] + n[1] * r[1] + n[2] * r[2] + d,
         n[0] * p[0] + n[1] * p[1] + n[2] * p[2] + d)
    return e, e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + e[3] * e[3]


def _ellipsoid_tangent(pe, r, p, a, vs, vs4):
    """Move r (on the ellipsoid, in plane vs·x + vs4 = 0) until p→r is tangent there.

    OpenSim's search: unknowns r and the tangent plane's offset d; Levenberg-style
    damping (alpha x4 while the residual does not drop, /8 after), then a step-doubling
    line search; each step damped by 1 - cos^100 of the angle between p→r and p→centre.
    """
    if abs(pe) < ELLIPSOID_INSIDE:
        return p
    a2 = (a[0] * a[0], a[1] * a[1], a[2] * a[2])
    r = list(r)
    d = -(2.0 * r[0] / a2[0] * r[0] + 2.0 * r[1] / a2[1] * r[1] + 2.0 * r[2] / a2[2] * r[2])
    e, ssq = _tangency_residual(r, d, p, a, a2, vs, vs4)
    ssq_old = ssq
    alpha = 0.01
    pc = _normalized(p)
    jp = (2.0 * p[0] / a2[0], 2.0 * p[1] / a2[1], 2.0 * p[2] / a2[2])
    for _ in range(ELLIPSOID_MAX_STEPS):
        if not ssq > ELLIPSOID_TANGENCY_SSQ:
            break
        # rows: unknowns (r0, r1, r2, d); columns: residuals
        jac = [[vs[i], 2.0 * r[i] / a2[i], 2.0 * (2.0 * r[i]) / a2[i], jp[i]] for i in range(3)]
        jac.append([0.0, 0.0, 1.0, 1.0])
        pr = _normalized((p[0] - r[0], p[1] - r[1], p[2] - r[2]))
        cos_pc = pr[0] * pc[0] + pr[1] * pc[1] + pr[2] * pc[2]
        damp = 1.0 - cos_pc ** 100 if cos_pc > 0.1 else 1.0
        g = [-(jac[i][0] * e[0]) - jac[i][1] * e[1] - jac[i][2] * e[2] - jac[i][3] * e[3]
             for i in range(4)]
        h = [[jac[i][0] * jac[j][0] + jac[i][1] * jac[j][1] + jac[i][2] * jac[j][2]
              + jac[i][3] * jac[j][3] for j in range(4)] for i in range(4)]
        diag = [h[i][i] for i in range(4)]
        step = [0.0, 0.0, 0.0, 0.0]
        k = 0
        while ssq >= ssq_old and k < ELLIPSOID_MAX_LINE_STEPS:
            for i in range(4):
                h[i][i] = diag[i] * (1.0 + alpha)
            sol = _solve4(h, damp, g)
            if sol is not None:
                step = sol
            r = [r[0] + step[0], r[1] + step[1], r[2] + step[2]]
            d += step[3]
            ssq_old = ssq
            e, ssq = _tangency_residual(r, d, p, a, a2, vs, vs4)
            alpha *= 4.0
            k += 1
        alpha /= 8.0
        scale = 0.5
        k = 0
        while ssq <= ssq_old and k < ELLIPSOID_MAX_LINE_STEPS:
            scale *= 2.0
            r = [r[0] + step[0] * scale, r[1] + step[1] * scale, r[2] + step[2] * scale]
            d += step[3] * scale
            ssq_old = ssq
            e, ssq = _tangency_residual(r, d, p, a, a2, vs, vs4)
            k += 1
        r = [r[0] - step[0] * scale, r[1] - step[1] * scale, r[2] - step[2] * scale]
        d -= step[3] * scale
        e, ssq = _tangency_residual(r, d, p, a, a2, vs, vs4)
        ssq_old = ssq
    return tuple(r)


def _ellipsoid_surface(r1, r2, a, vs, vs4, far_side, factor):
    """Polyline from r1 to r2 over the ellipsoid in the plane vs·x + vs4 = 0, and its length.

    Points are rays from a0 (where the plane meets the axis most normal to it) at even
    angle steps, each pushed out to the surface.
    """
    chord = _norm(_sub(r1, r2)) / factor  # m
    if chord < ELLIPSOID_PIECE:
        return [r1, r2], chord * factor
    n_pieces = min(int(chord / ELLIPSOID_PIECE), ELLIPSOID_MAX_PIECES)
    k = 0
    for i in (1, 2):
        if abs(vs[i]) > abs(vs[k]):
            k = i
    a0 = [0.0, 0.0, 0.0]
    a0[k] = -vs4 / vs[k]
    u1 = _normalized(_sub(r1, a0))
    u2 = _normalized(_sub(r2, a0))
    cos0 = _dot(u1, u2)
    if not -1.0 <= cos0 <= 1.0:
        return [r1, r2], math.nan  # OpenSim's acos gives NaN here, and so its length
    phi0 = math.acos(cos0)
    dphi = -(2.0 * math.pi - phi0) / n_pieces if far_side else phi0 / n_pieces
    ez = _normalized(_cross(u1, u2))
    ey = _cross(ez, u1)
    f2 = (a0[0] / a[0], a0[1] / a[1], a0[2] / a[2])
    cc = _dot(f2, f2) - 1.0
    pts = [r1]
    for i in range(n_pieces - 1):
        phi = (i + 1) * dphi
        c, s = math.cos(phi), math.sin(phi)
        ray = (u1[0] * c + ey[0] * s, u1[1] * c + ey[1] * s, u1[2] * c + ey[2] * s)
        f1 = (ray[0] / a[0], ray[1] / a[1], ray[2] / a[2])
        aa = _dot(f1, f1)
        bb = 2.0 * _dot(f1, f2)
        disc = bb * bb - 4.0 * aa * cc
        if disc < 0.0:
            return [r1, r2], math.nan  # as OpenSim's sqrt: the length is NaN
        reach = (-bb + math.sqrt(disc)) / (2.0 * aa)
        pts.append((a0[0] + reach * ray[0], a0[1] + reach * ray[1], a0[2] + reach * ray[2]))
    pts.append(r2)
    length = 0.0
    for p, q in zip(pts[:-1], pts[1:], strict=True):
        length += _norm(_sub(q, p))
    return pts, length


def wrap_ellipsoid(p1, p2, dims, axis, sign, method="hybrid"):
    """OpenSim-rule wrap of segment p1→p2 over the ellipsoid of semi-axes ``dims`` at the origin.

    ``method`` is the path wrap's ``hybrid``, ``midpoint`` or ``axial``. Returns
    (code, r1, r2, surface length); an ellipsoid wrap is always *mandatory*.
    """
    factor = 3.0 / (dims[0] + dims[1] + dims[2])
    a = (dims[0] * factor, dims[1] * factor, dims[2] * factor)
    p1 = (p1[0] * factor, p1[1] * factor, p1[2] * factor)
    p2 = (p2[0] * factor, p2[1] * factor, p2[2] * factor)
    p1e, p2e = -1.0, -1.0
    for i in range(3):
        p1e += (p1[i] / a[i]) * (p1[i] / a[i])
        p2e += (p2[i] / a[i]) * (p2[i] / a[i])
    if p1e < -ELLIPSOID_INSIDE or p2e < -ELLIPSOID_INSIDE:
        return INSIDE_RADIUS, None, None, 0.0
    d12 = _sub(p1, p2)
    if abs(_dot(_normalized(p1), _normalized(p2)) - 1.0) < ELLIPSOID_COLLINEAR:
        return NO_WRAP, None, None, 0.0
    f1 = (d12[0] / a[0], d12[1] / a[1], d12[2] / a[2])
    f2 = (p2[0] / a[0], p2[1] / a[1], p2[2] / a[2])
    qa, qb, qc = _dot(f1, f1), 2.0 * _dot(f1, f2), _dot(f2, f2) - 1.0
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0.0:
        return NO_WRAP, None, None, 0.0
    l1 = (-qb + math.sqrt(disc)) / (2.0 * qa)
    l2 = (-qb - math.sqrt(disc)) / (2.0 * qa)
    if not (0.0 < l1 < 1.0) or not (0.0 < l2 < 1.0):
        return NO_WRAP, None, None, 0.0
    # entry and exit of the chord
    r1 = _axpy(p2, l1, d12)
    r2 = _axpy(p2, l2, d12)
    chord = _sub(r2, r1)
    # c1, the surface point that fixes the wrapping plane
    mu = [abs(x) for x in _normalized(d12)]
    t = [0.0, 0.0, 0.0]
    sv_axis = [None, None, None]
    c1_axis = [None, None, None]
    for i in range(3):
        if chord[i] == 0.0:
            t[i] = math.nan  # the chord is parallel to this axis' zero plane: never chosen
            continue
        t[i] = -r1[i] / chord[i]
        sv_axis[i] = _axpy(r1, t[i], chord)
        c1_axis[i] = _ellipsoid_nearest(a, sv_axis[i], i)
    best = 0
    for i in (1, 2):
        if mu[i] > mu[best]:
            best = i
    fan_weight = -math.inf
    c1 = sv = None
    if method in ("hybrid", "axial"):
        if method == "hybrid" and mu[best] > BLEND_LOW:
            tb = t[best]
            s = 1.0
            if tb < 0.0 or tb > 1.0:
                s = 0.0
            elif tb < AXIAL_EDGE_BLEND:
                s = tb / AXIAL_EDGE_BLEND
            elif tb > 1.0 - AXIAL_EDGE_BLEND:
                s = (1.0 - tb) / AXIAL_EDGE_BLEND
            if s < 1.0:
                mu[best] = BLEND_LOW + s * (mu[best] - BLEND_LOW)
        if method == "axial" or mu[best] > BLEND_LOW:
            c1, sv = c1_axis[best], sv_axis[best]
        if method == "hybrid" and mu[best] < BLEND_HIGH:
            # the "fan": mean direction from chord points to their nearest surface points
            mid = _axpy(r1, 0.5, chord)
            acc = [0.0, 0.0, 0.0]
            near = c1_axis[0] or (0.0, 0.0, 0.0)
            for i in range(1, FAN_SAMPLES - 1):
                x = _axpy(r1, i / FAN_SAMPLES, chord)
                near = _ellipsoid_nearest(a, x, -1, near)
                blade = _normalized(_sub(near, x))
                acc[0] += blade[0]
                acc[1] += blade[1]
                acc[2] += blade[2]
            fan_pt = _add(mid, _normalized(acc))
            if mu[best] <= BLEND_LOW:
                c1 = _ellipsoid_nearest(a, fan_pt, -1, c1)
                sv = mid
                fan_weight = 1.0
            else:
                w = (mu[best] - BLEND_LOW) / (BLEND_HIGH - BLEND_LOW)
                fan_c1 = _ellipsoid_nearest(a, fan_pt, -1, c1_axis[1] or near)
                mixed = tuple(w * c1[i] + (1.0 - w) * fan_c1[i] for i in range(3))
                sv = tuple(w * sv[i] + (1.0 - w) * mid[i] for i in range(3))
                c1 = _ellipsoid_nearest(a, mixed, -1, c1)
                fan_weight = 1.0 - w
    else:  # midpoint
        sv = _axpy(r1, 0.5, _sub(r2, r1))
        c1 = _ellipsoid_nearest(a, sv, -1, (0.0, 0.0, 0.0))
    if c1 is None:
        return NO_WRAP, None, None, 0.0
    if method != "axial" or 0.0 < t[best] < 1.0:
        r1 = r2 = c1
    if sign != 0 and _sign(c1[axis]) != sign:
        flipped = list(c1)
        flipped[axis] = -c1[axis]
        r1 = r2 = tuple(flipped)
        c1 = r1
        # OpenSim's "no fan used" test compares -inf with -inf and never fires, so a
        # flip without the fan keeps the mirrored point
        if fan_weight > 0.0:
            fan_weight = min(fan_weight, 1.0)
            mid_axis = (-flipped[axis] + flipped[axis]) / 2.0
            flipped[axis] = flipped[axis] + fan_weight * (mid_axis - flipped[axis])
            c1 = _ellipsoid_nearest(a, tuple(flipped), -1, tuple(flipped))
    vs = _normalized(_cross(d12, _sub(p1, c1)))
    vs4 = -_dot(vs, c1)
    r1 = _ellipsoid_tangent(p1e, r1, p1, a, vs, vs4)
    r2 = _ellipsoid_tangent(p2e, r2, p2, a, vs, vs4)
    pts, length = _ellipsoid_surface(r1, r2, a, vs, vs4, False, factor)
    if sign != 0 and len(pts) > 2:
        out1 = _dot(_normalized(_sub(p1, r1)), _normalized(_sub(pts[1], r1)))
        out2 = _dot(_normalized(_sub(p2, r2)), _normalized(_sub(pts[-2], r2)))
        if out1 > 0.0 or out2 > 0.0:  # wrapped the wrong way: go round the far side
            pts, length = _ellipsoid_surface(r1, r2, a, vs, vs4, True, factor)
    return (MANDATORY_WRAP, (r1[0] / factor, r1[1] / factor, r1[2] / factor),
            (r2[0] / factor, r2[1] / factor, r2[2] / factor), length / factor)


def wrap_torus(p1, p2, inner, outer, axis, sign, single):
    """OpenSim's ``WrapTorus`` rules for the segment p1 -> p2 (torus frame, m).

    The torus lies in its frame's xy plane: a tube of radius ``inner`` (m) around a
    circle of radius ``outer`` (m) centred on the z axis. As OpenSim 4.6
    (``WrapTorus::wrapLine`` and ``findClosestPoint``, WrapTorus.cpp): the line point
    nearest the circle is sought by MINPACK's ``lmdif`` from each end (OpenSim's
    tolerances 1e-4, so the point is OpenSim's approximate one, not the exact
    nearest), the quadrant picks one of the two (or none: no wrap), and a cylinder of
    radius ``inner`` tangent to the circle at the matching circle point, its +x side
    toward the torus axis, is wrapped with OpenSim's cylinder rules
    (:func:`wrap_cylinder`'s, length 10 km). The result is always ``WRAPPED`` once
    a circle point is found, with NaN tangent points if the cylinder wraps nothing
    (OpenSim's unset result), which never wins the path's choice of segment.

    Returns (code, r1 (3,), r2 (3,), surface length m). This is the compiled scalar
    rule (:func:`carpus.geometry._osim_wrap_kernels.torus`), the same in both backends.

    Departures: OpenSim builds the cylinder frame's rotation through a quaternion
    (SimTK's ``Rotation(Mat33)``); here the orthonormal matrix is used as it is, a
    difference of about 1e-16 in the rotation.
    """
    code, r1, r2, wl = _k.torus(tuple(map(float, p1)), tuple(map(float, p2)), float(inner),
                                float(outer), int(axis), int(sign), bool(single))
    return int(code), r1, r2, float(wl)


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
    Object arrays repeat the set's. Moving point ``k`` is flat point ``moving_point[k]``:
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
    object_kind: IntArray
    object_segment: IntArray
    object_rotation: FloatArray
    object_translation: FloatArray
    object_size: FloatArray
    object_axis: IntArray
    object_sign: IntArray
    object_active: NDArray[np.bool_]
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
                self.wrap_object, self.wrap_lo, self.wrap_hi, self.wrap_method, self.object_kind,
                self.object_segment, self.object_rotation, self.object_translation,
                self.object_size, self.object_axis, self.object_sign, self.object_active)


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
        object_kind=_ro_view(paths.object_kind, i64),
        object_segment=_ro_view(paths.object_segment, i64),
        object_rotation=_ro_view(np.reshape(paths.object_rotation, (-1, 3, 3))),
        object_translation=_ro_view(np.reshape(paths.object_translation, (-1, 3))),
        object_size=_ro_view(np.reshape(paths.object_size, (-1, 3))),
        object_axis=_ro_view(paths.object_axis, i64),
        object_sign=_ro_view(paths.object_sign, i64),
        object_active=_ro_view(paths.object_active, np.bool_),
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
                    methods=tuple(self.methods[r] for r in g), object_kind=self.object_kind,
                    object_segment=self.object_segment, object_rotation=self.object_rotation,
                    object_translation=self.object_translation, object_size=self.object_size,
                    object_axis=self.object_axis, object_sign=self.object_sign,
                    object_active=self.object_active)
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
        loc = np.empty((n, n_mv, 3)) if base is None else np.array(base)
        jac = np.zeros((n if with_jacobian else 1, n_mv, 3, n_dof))
        for k in (range(n_mv) if only is None else only):
            f = np.zeros((n, 3))
            df = np.zeros((n, 3, n_dof))
            for i, (g, c) in enumerate(zip(ar.moving_functions[k], ar.moving_coordinates[k],
                                           strict=True)):
                if g is None:
                    continue
                if c >= 0:
                    raw = q_all[:, c]
                    x = np.clip(raw, ar.moving_lo[k, i], ar.moving_hi[k, i])
                    if shift is not None:
                        x = x + np.where((raw >= ar.moving_lo[k, i]) & (raw <= ar.moving_hi[k, i]),
                                         shift[:, c], 0.0)
                else:
                    x = np.zeros(n)
                f[:, i] = g.value(x)
                if with_jacobian and c >= 0:  # clamped: no motion past the range
                    inside = (raw >= ar.moving_lo[k, i]) & (raw <= ar.moving_hi[k, i])
                    df[:, i] = np.where(inside, g.derivative(x), 0.0)[:, None] * dq_all[:, c]
            r = ar.moving_rotation[k]
            for i in range(3):
                loc[:, k, i] = ar.moving_position[k, i] + (r[i, 0] * f[:, 0] + r[i, 1] * f[:, 1]
                                                          + r[i, 2] * f[:, 2])
                if with_jacobian:
                    jac[:, k, i] = r[i, 0] * df[:, 0] + r[i, 1] * df[:, 1] + r[i, 2] * df[:, 2]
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
        OsimWrapCylinderSpec,
        OsimWrapEllipsoidSpec,
        OsimWrapSphereSpec,
        OsimWrapTorusSpec,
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
        if isinstance(w, OsimWrapCylinderSpec):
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

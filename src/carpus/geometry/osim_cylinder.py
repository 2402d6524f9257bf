"""OpenSim's ``WrapCylinder`` rules, in plain Python: the reference of the compiled
``cylinder`` kernel (:mod:`carpus.geometry._osim_wrap_kernels`), one path segment at a
time (``backend="python"`` of :class:`~carpus.geometry.osim_wrap.OsimWrappedPathSet`).
The rules are listed in ``docs/osim_wraps.md``."""

from __future__ import annotations

import math

from carpus.geometry._osim_vec import (
    _acos,
    _add,
    _axpy,
    _closest_on_z,
    _cross,
    _dist2,
    _dot,
    _line_line,
    _mul,
    _norm,
    _sign,
    _sub,
    _unit,
)
from carpus.geometry._osim_wrap_kernels import (
    INSIDE_RADIUS,
    MANDATORY_WRAP,
    MAX_TANGENCY_ITERATIONS,
    NO_WRAP,
    SURFACE_STEP,
    TANGENCY,
    WRAPPED,
)

__all__ = ["wrap_cylinder"]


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

"""OpenSim's ``WrapSphere`` rules, in plain Python: the reference of the compiled
``sphere`` kernel (:mod:`carpus.geometry._osim_wrap_kernels`), one path segment at a time
(``backend="python"`` of :class:`~carpus.geometry.osim_wrap.OsimWrappedPathSet`)."""

from __future__ import annotations

import math

from carpus.geometry._osim_vec import (
    _acos,
    _add,
    _axpy,
    _cross,
    _dot,
    _mul,
    _norm,
    _sign,
    _sub,
    _unit,
)
from carpus.geometry._osim_wrap_kernels import INSIDE_RADIUS, MANDATORY_WRAP, NO_WRAP, WRAPPED

__all__ = ["wrap_sphere"]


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

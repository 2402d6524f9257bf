"""OpenSim's ``WrapEllipsoid`` rules, in plain Python: the reference of the compiled
``ellipsoid`` kernel (:mod:`carpus.geometry._osim_wrap_kernels`), one path segment at a
time (``backend="python"`` of :class:`~carpus.geometry.osim_wrap.OsimWrappedPathSet`)."""

from __future__ import annotations

import math

from carpus.geometry._osim_vec import _add, _axpy, _cross, _dot, _norm, _sign, _sub
from carpus.geometry._osim_wrap_kernels import (
    AXIAL_EDGE_BLEND,
    BLEND_HIGH,
    BLEND_LOW,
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
    NEAR_ZERO,
    NO_WRAP,
)

__all__ = ["wrap_ellipsoid"]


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

"""OpenSim's ``WrapTorus`` rules, in plain Python: the reference of the compiled ``torus``
kernel (:mod:`carpus.geometry._osim_wrap_kernels`), one path segment at a time
(``backend="python"`` of :class:`~carpus.geometry.osim_wrap.OsimWrappedPathSet`).

Written from OpenSim 4.6's ``WrapTorus::wrapLine`` / ``findClosestPoint`` /
``calcCircleResids`` (WrapTorus.cpp) and the MINPACK port they call (``lmdif_C``,
``lmpar``, ``qrfac``, ``qrsolv``, ``enorm`` and ``fdjac2`` of Lmdif.cpp, with its fixed
forward-difference step), for OpenSim's one residual in one unknown. The tangent
cylinder is wrapped by the plain-Python cylinder rules
(:func:`~carpus.geometry.osim_cylinder.wrap_cylinder`).
"""

from __future__ import annotations

import math

from carpus.geometry._osim_vec import _cross, _dot
from carpus.geometry._osim_wrap_kernels import (
    LM_DWARF,
    LM_FTOL,
    LM_JACOBIAN_STEP,
    LM_MACHEP,
    LM_MAX_EVALUATIONS,
    LM_STEP_FACTOR,
    LM_XTOL,
    MANDATORY_WRAP,
    NO_WRAP,
    TORUS_CYLINDER_LENGTH,
    WRAPPED,
)
from carpus.geometry.osim_cylinder import wrap_cylinder

__all__ = ["wrap_torus"]

Vec3 = tuple[float, float, float]
_NAN3 = (math.nan, math.nan, math.nan)


def _enorm(x: list[float]) -> float:
    """MINPACK's ``enorm``: the Euclidean norm of ``x`` in three magnitude ranges."""
    rdwarf, rgiant = 3.834e-20, 1.304e19
    s1 = s2 = s3 = x1max = x3max = 0.0
    agiant = rgiant / len(x)
    for v in x:
        xabs = abs(v)
        if rdwarf < xabs < agiant:
            s2 += xabs * xabs
        elif xabs > rdwarf:
            if xabs > x1max:
                temp = x1max / xabs
                s1 = 1.0 + s1 * temp * temp
                x1max = xabs
            else:
                temp = xabs / x1max
                s1 += temp * temp
        elif xabs > x3max:
            temp = x3max / xabs
            s3 = 1.0 + s3 * temp * temp
            x3max = xabs
        elif xabs != 0.0:
            temp = xabs / x3max
            s3 += temp * temp
    if s1 != 0.0:
        return x1max * math.sqrt(s1 + (s2 / x1max) / x1max)
    if s2 != 0.0:
        if s2 >= x3max:
            return math.sqrt(s2 * (1.0 + (x3max / s2) * (x3max * s3)))
        return math.sqrt(x3max * ((s2 / x3max) + (x3max * s3)))
    return x3max * math.sqrt(s3)


def _dmax(a: float, b: float) -> float:
    return a if a >= b else b


def _dmin(a: float, b: float) -> float:
    return a if a <= b else b


def _circle_resid(u: float, p1: Vec3, p2: Vec3, r: float) -> float:
    """``calcCircleResids``: half the derivative in ``u`` of the squared distance from the
    line point ``p1 + u (p2 - p1)/|p2 - p1|`` to the circle of radius ``r`` (z = 0)."""
    mag = math.sqrt((p2[0] - p1[0]) * (p2[0] - p1[0]) + (p2[1] - p1[1]) * (p2[1] - p1[1])
                    + (p2[2] - p1[2]) * (p2[2] - p1[2]))
    nx = (p2[0] - p1[0]) / mag
    ny = (p2[1] - p1[1]) / mag
    nz = (p2[2] - p1[2]) / mag
    c2 = 2.0 * (p1[0] * nx + p1[1] * ny + p1[2] * nz)
    c3 = p1[0] * nx + p1[1] * ny
    c4 = nx * nx + ny * ny
    c5 = p1[0] * p1[0] + p1[1] * p1[1]
    return c2 + 2.0 * u - 2.0 * r * (2.0 * c4 * u + 2.0 * c3) / math.sqrt(u * u * c4 + 2.0 * c3 * u + c5)


def _qrsolv(r: float, diag: float, qtb: float) -> tuple[float, float]:
    """``qrsolv`` for n = 1: (x, sdiag) of ``r x = qtb``, ``diag x = 0`` in least squares."""
    wa, sdiag = qtb, r
    if diag != 0.0:
        s = diag
        qtbpj = 0.0
        rkk = r
        if abs(rkk) < abs(s):
            cotan = rkk / s
            sin = 0.5 / math.sqrt(0.25 + 0.25 * cotan * cotan)
            cos = sin * cotan
        else:
            tan = s / rkk
            cos = 0.5 / math.sqrt(0.25 + 0.25 * tan * tan)
            sin = cos * tan
        rkk = cos * rkk + sin * s
        temp = cos * wa + sin * qtbpj
        wa = temp
        sdiag = rkk
    if sdiag == 0.0:  # nsing = 0
        wa = 0.0
    else:
        wa = (wa - 0.0) / sdiag
    return wa, sdiag


def _lmpar(r: float, diag: float, qtb: float, delta: float, par: float) -> tuple[float, float]:
    """``lmpar`` for n = 1: (x, par), the Levenberg-Marquardt step and parameter."""
    nsing = 0 if r == 0.0 else 1
    x = qtb / r if nsing == 1 else 0.0
    wa2 = diag * x
    dxnorm = _enorm([wa2])
    fp = dxnorm - delta
    if fp <= 0.1 * delta:
        return x, 0.0  # iter 0: par set to zero
    parl = 0.0
    if nsing >= 1:
        wa1 = diag * (wa2 / dxnorm)
        wa1 = (wa1 - 0.0) / r
        temp = _enorm([wa1])
        parl = ((fp / delta) / temp) / temp
    wa1 = (0.0 + r * qtb) / diag
    gnorm = _enorm([wa1])
    paru = gnorm / delta
    if paru == 0.0:
        paru = LM_DWARF / _dmin(delta, 0.1)
    par = _dmax(par, parl)
    par = _dmin(par, paru)
    if par == 0.0:
        par = gnorm / dxnorm
    iteration = 0
    while True:
        iteration += 1
        if par == 0.0:
            par = _dmax(LM_DWARF, 0.001 * paru)
        x, sdiag = _qrsolv(r, math.sqrt(par) * diag, qtb)
        wa2 = diag * x
        dxnorm = _enorm([wa2])
        temp = fp
        fp = dxnorm - delta
        if abs(fp) <= 0.1 * delta or (parl == 0.0 and fp <= temp < 0.0) or iteration == 10:
            return x, par
        wa1 = diag * (wa2 / dxnorm)
        wa1 = wa1 / sdiag
        temp = _enorm([wa1])
        parc = ((fp / delta) / temp) / temp
        if fp > 0.0:
            parl = _dmax(parl, par)
        if fp < 0.0:
            paru = _dmin(paru, par)
        par = _dmax(parl, par + parc)


def _lmdif(p1: Vec3, p2: Vec3, radius: float) -> float:
    """``lmdif_C`` as ``findClosestPoint`` calls it: the root u of :func:`_circle_resid`
    from u = 0 (ftol = xtol = 1e-4, gtol 0, 500 evaluations, mode 1, factor 0.2)."""
    x = 0.0
    fvec = _circle_resid(x, p1, p2, radius)
    nfev = 1
    fnorm = _enorm([fvec])
    par = 0.0
    iteration = 1
    diag = delta = xnorm = 0.0
    while True:  # outer loop: a new Jacobian (fdjac2, fixed step)
        fjac = (_circle_resid(x + LM_JACOBIAN_STEP, p1, p2, radius) - fvec) / LM_JACOBIAN_STEP
        # qrfac of the 1 x 1 Jacobian (Householder, pivoting trivial)
        acnorm = _enorm([fjac])
        ajnorm = _enorm([fjac])
        if ajnorm != 0.0:
            if fjac < 0.0:
                ajnorm = -ajnorm
            fjac = fjac / ajnorm
            fjac = fjac + 1.0
        rdiag = -ajnorm
        if iteration == 1:
            diag = acnorm if acnorm != 0.0 else 1.0
            xnorm = _enorm([diag * x])
            delta = LM_STEP_FACTOR * xnorm
            if abs(delta) <= 1e-4:
                delta = LM_STEP_FACTOR
        wa4 = fvec
        if fjac != 0.0:
            total = 0.0 + fjac * wa4
            wa4 = wa4 + fjac * (-total / fjac)
        r = rdiag
        qtf = wa4
        gnorm = 0.0
        if fnorm != 0.0 and acnorm != 0.0:
            gnorm = _dmax(gnorm, abs((0.0 + r * (qtf / fnorm)) / acnorm))
        if gnorm <= 0.0:
            return x  # info 4
        diag = _dmax(diag, acnorm)
        while True:  # inner loop: steps until one succeeds
            step, par = _lmpar(r, diag, qtf, delta, par)
            wa1 = -step
            wa2 = x + wa1
            pnorm = _enorm([diag * wa1])
            if iteration == 1:
                delta = _dmin(delta, pnorm)
            f1 = _circle_resid(wa2, p1, p2, radius)
            nfev += 1
            fnorm1 = _enorm([f1])
            actred = -1.0
            if 0.1 * fnorm1 < fnorm:
                temp = fnorm1 / fnorm
                actred = 1.0 - temp * temp
            temp1 = _enorm([0.0 + r * wa1]) / fnorm
            temp2 = (math.sqrt(par) * pnorm) / fnorm
            prered = temp1 * temp1 + (temp2 * temp2) / 0.5
            dirder = -(temp1 * temp1 + temp2 * temp2)
            ratio = actred / prered if prered != 0.0 else 0.0
            if ratio <= 0.25:
                temp = 0.5 if actred >= 0.0 else 0.5 * dirder / (dirder + 0.5 * actred)
                if 0.1 * fnorm1 >= fnorm or temp < 0.1:
                    temp = 0.1
                delta = temp * _dmin(delta, pnorm / 0.1)
                par = par / temp
            elif par == 0.0 or ratio >= 0.75:
                delta = pnorm / 0.5
                par = 0.5 * par
            if ratio >= 1e-4:
                x = wa2
                fvec = f1
                xnorm = _enorm([diag * x])
                fnorm = fnorm1
                iteration += 1
            if ((abs(actred) <= LM_FTOL and prered <= LM_FTOL and 0.5 * ratio <= 1.0)
                    or delta <= LM_XTOL * xnorm):
                return x  # info 1, 2 or 3
            if (nfev >= LM_MAX_EVALUATIONS
                    or (abs(actred) <= LM_MACHEP and prered <= LM_MACHEP and 0.5 * ratio <= 1.0)
                    or delta <= LM_MACHEP * xnorm or gnorm <= LM_MACHEP):
                return x  # info 5 to 8
            if ratio >= 1e-4:
                break


def _closest_circle_point(radius: float, p1: Vec3, p2: Vec3, axis: int,
                          sign: int) -> Vec3 | None:
    """``findClosestPoint``: the point of the circle (radius ``radius``, z = 0) nearest the
    line p1 p2 as lmdif finds it from either end; None where the quadrant rules it out."""
    mag = math.sqrt((p2[0] - p1[0]) * (p2[0] - p1[0]) + (p2[1] - p1[1]) * (p2[1] - p1[1])
                    + (p2[2] - p1[2]) * (p2[2] - p1[2]))
    ends = []
    for a, b in ((p1, p2), (p2, p1)):
        u = _lmdif(a, b, radius)
        pt = (a[0] + u * ((b[0] - a[0]) / mag), a[1] + u * ((b[1] - a[1]) / mag),
              a[2] + u * ((b[2] - a[2]) / mag))
        x, y, z = pt
        dist = math.sqrt(x * x + y * y + z * z + radius * radius
                         - 2.0 * radius * math.sqrt(x * x + y * y))
        ends.append((pt, dist))
    (a1, d1), (a2, d2) = ends
    if sign != 0:
        ok1 = (1 if a1[axis] >= 0.0 else -1) == sign
        ok2 = (1 if a2[axis] >= 0.0 else -1) == sign
        if ok1 and ok2:
            better = a1 if d1 < d2 else a2
        elif ok1 or ok2:
            better = a1 if ok1 else a2
        else:
            return None
    else:
        better = a1 if d1 < d2 else a2
    m = math.sqrt(better[0] * better[0] + better[1] * better[1])
    return (better[0] * radius / m, better[1] * radius / m, 0.0)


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
    (:func:`~carpus.geometry.osim_cylinder.wrap_cylinder`'s, length 10 km, quadrant
    +x). The result is always ``WRAPPED`` once a circle point is found, with NaN
    tangent points if the cylinder wraps nothing (OpenSim's unset result), which never
    wins the path's choice of segment.

    Parameters
    ----------
    p1, p2 : (3,) m, the segment's ends in the torus frame.
    inner, outer : m, the tube's and the centre circle's radii.
    axis, sign : the quadrant (sign 0: all), as :data:`~carpus.geometry.osim_wrap.QUADRANTS`.
    single : the path has this wrap alone (the cylinder's tangency slide is skipped).

    Returns
    -------
    (code, r1 (3,), r2 (3,), surface length m); r1, r2 zeros with ``NO_WRAP``.

    Departures: OpenSim builds the cylinder frame's rotation through a quaternion
    (SimTK's ``Rotation(Mat33)``); here the orthonormal matrix is used as it is, a
    difference of about 1e-16 in the rotation. The frame's x axis is the unit vector
    scaled by the reciprocal of its norm.
    """
    p1 = tuple(map(float, p1))
    p2 = tuple(map(float, p2))
    c = _closest_circle_point(float(outer), p1, p2, int(axis), int(sign))
    if c is None:
        return NO_WRAP, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0
    # the cylinder frame, rows of its rotation: x from the circle point toward the torus
    # axis, y = -z of the torus, z = x cross y (tangent to the circle); origin at c
    nc = (-c[0], -c[1], -c[2])
    n = math.sqrt(nc[0] * nc[0] + nc[1] * nc[1] + nc[2] * nc[2])
    k = 1.0 / n if n != 0.0 else 0.0
    ex = (k * nc[0], k * nc[1], k * nc[2]) if n != 0.0 else (0.0, 0.0, 0.0)
    ey = (0.0, 0.0, -1.0)
    ez = _cross(ex, ey)
    rows = (ex, ey, ez)
    o = tuple(_dot(e, nc) for e in rows)  # shiftFrameStationToBase(-c): the origin

    def to_cyl(p):
        return tuple(_dot(e, p) + oi for e, oi in zip(rows, o, strict=True))

    def to_torus(q):
        b = (q[0] - o[0], q[1] - o[1], q[2] - o[2])
        return tuple(ex[i] * b[0] + ey[i] * b[1] + ez[i] * b[2] for i in range(3))

    code, r1, r2, wl = wrap_cylinder(to_cyl(p1), to_cyl(p2), float(inner),
                                     TORUS_CYLINDER_LENGTH, 0, 1, single)
    if code not in (WRAPPED, MANDATORY_WRAP):
        return WRAPPED, _NAN3, _NAN3, 0.0
    return WRAPPED, to_torus(r1), to_torus(r2), float(wl)

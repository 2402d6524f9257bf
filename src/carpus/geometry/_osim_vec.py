"""Small 3-vector and 3x3 helpers of the plain-Python OpenSim wrap rules, on tuples of
floats (much faster than tiny numpy arrays for one pose at a time). The 3x3 products are
written out as :mod:`carpus.geometry._osim_wrap_kernels` sums them, so that the
reference and the kernels agree to the last bit."""

from __future__ import annotations

import math

__all__ = ["_acos", "_add", "_apply", "_apply_t", "_axpy", "_closest_on_z", "_cross", "_dist2",
           "_dot", "_line_line", "_matmul", "_mul", "_norm", "_sign", "_sub", "_unit"]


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

"""Compiled real roots of cubic pieces on their intervals (numba).

Used to clip SimmSpline muscle curves at a level (:func:`carpus.muscles.curves._clip_pieces`).
Each piece ``f(t) = y + b t + c t^2 + d t^3`` on ``(0, h)`` is split at the real zeros of
``f'`` (closed form) into monotone intervals; a sign change in one of them brackets
exactly one root, found by Newton steps kept inside the bracket (bisection when a
step leaves it) until the bracket is two floats wide. A zero of ``f`` exactly at an
interior critical point (a touching root) is reported once.
"""

from __future__ import annotations

import math

from numba import njit

MAX_ROOTS = 3


@njit(cache=True, inline="always")
def _cubic(y, b, c, d, t):  # pragma: no cover
    return y + t * (b + t * (c + t * d))


@njit(cache=True)
def _bracketed(y, b, c, d, lo, hi, f_lo):  # pragma: no cover
    """The root of the monotone cubic in (lo, hi), where f(lo) and f(hi) differ in sign."""
    t = 0.5 * (lo + hi)
    for _ in range(200):
        f = _cubic(y, b, c, d, t)
        if f == 0.0:
            return t
        if (f < 0.0) == (f_lo < 0.0):
            lo, f_lo = t, f
        else:
            hi = t
        df = b + t * (2.0 * c + 3.0 * t * d)
        step = t - f / df if df != 0.0 else 0.5 * (lo + hi)
        if not (lo < step < hi):
            step = 0.5 * (lo + hi)
        if step == t or hi - lo <= 4.5e-16 * max(abs(lo), abs(hi)):
            # converged: the endpoint (or iterate) with the smallest residual
            best, fb = t, abs(f)
            for cand in (lo, hi, step):
                fc = abs(_cubic(y, b, c, d, cand))
                if fc < fb:
                    best, fb = cand, fc
            return best
        t = step
    return t


@njit(cache=True)
def cubic_roots_into(pieces, roots, count):  # pragma: no cover
    """Real roots in (0, h) of each row ``(y, b, c, d, h)`` of ``pieces`` (n, 5).

    ``roots`` (n, 3) receives them in increasing order, ``count`` (n,) how many.
    A piece whose coefficients all vanish has none.
    """
    crit = [0.0, 0.0, 0.0, 0.0]
    for r in range(pieces.shape[0]):
        y, b, c, d, h = pieces[r, 0], pieces[r, 1], pieces[r, 2], pieces[r, 3], pieces[r, 4]
        count[r] = 0
        if not (h > 0.0) or (y == 0.0 and b == 0.0 and c == 0.0 and d == 0.0):
            continue
        # breakpoints: 0, the zeros of f' = b + 2c t + 3d t^2 inside (0, h), h
        n_b = 0
        crit[n_b] = 0.0
        n_b += 1
        qa, qb, qc = 3.0 * d, 2.0 * c, b
        z0, z1, n_z = 0.0, 0.0, 0
        if qa != 0.0:
            disc = qb * qb - 4.0 * qa * qc
            if disc > 0.0:
                q = -0.5 * (qb + math.copysign(math.sqrt(disc), qb))
                z0 = q / qa
                z1 = qc / q if q != 0.0 else z0
                n_z = 2
                if z1 < z0:
                    z0, z1 = z1, z0
            elif disc == 0.0:
                z0, n_z = -qb / (2.0 * qa), 1
        elif qb != 0.0:
            z0, n_z = -qc / qb, 1
        for k in range(n_z):
            z = z0 if k == 0 else z1
            if 0.0 < z < h and z > crit[n_b - 1]:
                crit[n_b] = z
                n_b += 1
        crit[n_b] = h
        n_b += 1
        f_a = _cubic(y, b, c, d, crit[0])
        for k in range(n_b - 1):
            ta, tb = crit[k], crit[k + 1]
            f_b = _cubic(y, b, c, d, tb)
            if k > 0 and f_a == 0.0:
                roots[r, count[r]] = ta
                count[r] += 1
            elif (f_a < 0.0 < f_b) or (f_b < 0.0 < f_a):
                roots[r, count[r]] = _bracketed(y, b, c, d, ta, tb, f_a)
                count[r] += 1
            f_a = f_b

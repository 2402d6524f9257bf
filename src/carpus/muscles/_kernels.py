"""Compiled (numba) kernels: curve evaluation and muscle-tendon equilibrium.

These loops are the single implementation of the curve and muscle-tendon
arithmetic. :mod:`carpus.muscles.curves` and :mod:`carpus.muscles.hill` reshape
arrays, pack parameters and call them; the mathematics is documented there.

A curve is packed as an integer ``kind`` and a float parameter vector ``p``
(padded with zeros to a common length when several curves are stacked).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

GAUSSIAN = 0  # p = [centre, width]
ARCTAN = 1  # p = [gain, slope, offset, shift]
EXP_PASSIVE = 2  # p = [k, e0, offset, zero_below]
THELEN_TENDON = 3  # p = [eps_toe, k_lin, f_toe, k_toe]
THELEN_FV = 4  # p = [af, flen]
DEGROOTE_ACTIVE = 5  # p = [b11, b21, b31, b41, b12, ..., b43]
DEGROOTE_TENDON = 6  # p = [c1, c2, c3, kT]
DEGROOTE_FV = 7  # p = [d1, d2, d3, d4]
SPLINE = 8  # p = [n, zero_below, x_0 .. x_{n-1}, c (n-1 intervals x 4 powers, highest first)]
CONSTANT = 9  # p = [c]
BEZIER = 10  # p = [n, x_lo, x_hi, y_lo, y_hi, dydx_lo, dydx_hi, n segments x BEZIER_STRIDE]
# one segment: [x_start, x_end, ax0 .. ax5, ay0 .. ay5], power-basis coefficients in u
BEZIER_HEAD = 7
BEZIER_STRIDE = 14

EXP_CLIP = 700.0  # largest exponent evaluated; keeps exp() finite

# indices of the four curves of a muscle
ACTIVE, PASSIVE, VELOCITY, TENDON = 0, 1, 2, 3


@njit(cache=True)
def _poly5(p, j, u):
    """Value and derivative in u of the quintic with power coefficients p[j:j+6]."""
    v = ((((p[j + 5] * u + p[j + 4]) * u + p[j + 3]) * u + p[j + 2]) * u + p[j + 1]) * u + p[j]
    d = (((5.0 * p[j + 5] * u + 4.0 * p[j + 4]) * u + 3.0 * p[j + 3]) * u
         + 2.0 * p[j + 2]) * u + p[j + 1]
    return v, d


@njit(cache=True)
def bezier_eval(p, x):
    """Segmented quintic Bezier curve (Millard 2012) at scalar ``x``: value, dy/dx.

    Linear outside ``[x_lo, x_hi]``; inside, the segment holding ``x`` is found,
    ``x(u) = x`` is solved for the Bezier parameter ``u`` in [0, 1] by Newton's
    method safeguarded by bisection (``x(u)`` is increasing), and
    ``dy/dx = (dy/du) / (dx/du)``.
    """
    n = int(p[0])
    if x <= p[1]:
        return p[3] + p[5] * (x - p[1]), p[5]
    if x >= p[2]:
        return p[4] + p[6] * (x - p[2]), p[6]
    j = BEZIER_HEAD
    for _ in range(n - 1):
        if x <= p[j + 1]:
            break
        j += BEZIER_STRIDE
    xs = p[j]
    xe = p[j + 1]
    u = min(max((x - xs) / (xe - xs), 0.0), 1.0)
    lo = 0.0
    hi = 1.0
    for _ in range(100):
        xu, dxu = _poly5(p, j + 2, u)
        r = xu - x
        if r == 0.0:
            break
        if r > 0.0:
            hi = u
        else:
            lo = u
        un = u - r / dxu if dxu > 0.0 else math.nan
        if not (un > lo and un < hi):
            un = 0.5 * (lo + hi)
        if abs(un - u) <= 2.220446049250313e-16:
            u = un
            break
        u = un
    _, dxu = _poly5(p, j + 2, u)
    yu, dyu = _poly5(p, j + 8, u)
    return yu, dyu / dxu


@njit(cache=True)
def curve_eval(kind, p, x):  # noqa: C901 - one dispatch table
    """Value and derivative of the packed curve at scalar ``x``."""
    if kind == GAUSSIAN:
        z = (x - p[0]) / p[1]
        e = math.exp(-z * z)
        return e, -2.0 * z * e / p[1]
    if kind == ARCTAN:
        u = p[1] * x + p[2]
        return p[0] * math.atan(u) + p[3], p[0] * p[1] / (1.0 + u * u)
    if kind == EXP_PASSIVE:
        if x < p[3]:
            return 0.0, 0.0
        k = p[0]
        e0 = p[1]
        t = min(k * (x - 1.0) / e0, EXP_CLIP)
        big = math.exp(t)
        den = math.exp(k) - p[2]
        return (big - p[2]) / den, k / e0 * big / den
    if kind == THELEN_TENDON:
        etoe = p[0]
        if x > etoe:
            return p[1] * (x - etoe) + p[2], p[1]
        if x > 0.0:
            c = p[2] / (math.exp(p[3]) - 1.0)
            e = math.exp(p[3] * x / etoe)
            return c * (e - 1.0), c * p[3] / etoe * e
        return 0.0, 0.0
    if kind == THELEN_FV:
        af = p[0]
        flen = p[1]
        if x <= -1.0:
            return 0.0, 0.0
        if x <= 0.0:
            d = af - x
            return af * (1.0 + x) / d, af * (1.0 + af) / (d * d)
        c = (2.0 + 2.0 / af) / (flen - 1.0)
        d = 1.0 + x * c
        return (1.0 + x * c * flen) / d, c * (flen - 1.0) / (d * d)
    if kind == DEGROOTE_ACTIVE:
        f = 0.0
        df = 0.0
        for i in range(3):
            b1 = p[4 * i]
            b2 = p[4 * i + 1]
            b3 = p[4 * i + 2]
            b4 = p[4 * i + 3]
            den = b3 + b4 * x
            if den == 0.0:
                continue
            z = (x - b2) / den
            e = b1 * math.exp(-0.5 * z * z)
            f += e
            df += -e * z * (b3 + b2 * b4) / (den * den)
        return f, df
    if kind == DEGROOTE_TENDON:
        t = min(p[3] * (1.0 + x - p[1]), EXP_CLIP)
        e = p[0] * math.exp(t)
        return e - p[2], p[3] * e
    if kind == DEGROOTE_FV:
        u = p[1] * x + p[2]
        return p[0] * math.asinh(u) + p[3], p[0] * p[1] / math.sqrt(u * u + 1.0)
    if kind == SPLINE:
        n = int(p[0])
        if x <= p[1]:
            return 0.0, 0.0
        x0 = p[2]
        xe = p[n + 1]
        base = 2 + n
        if x <= x0:
            return p[base + 3] + p[base + 2] * (x - x0), p[base + 2]
        if x >= xe:
            j = base + 4 * (n - 2)
            dx = xe - p[n]
            y = ((p[j] * dx + p[j + 1]) * dx + p[j + 2]) * dx + p[j + 3]
            s = (3.0 * p[j] * dx + 2.0 * p[j + 1]) * dx + p[j + 2]
            return y + s * (x - xe), s
        lo = 0
        hi = n - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if p[2 + mid] <= x:
                lo = mid
            else:
                hi = mid
        j = base + 4 * lo
        dx = x - p[2 + lo]
        y = ((p[j] * dx + p[j + 1]) * dx + p[j + 2]) * dx + p[j + 3]
        s = (3.0 * p[j] * dx + 2.0 * p[j + 1]) * dx + p[j + 2]
        return y, s
    if kind == CONSTANT:
        return p[0], 0.0
    if kind == BEZIER:
        return bezier_eval(p, x)
    return math.nan, math.nan


@njit(cache=True)
def curve_eval_array(kind, p, x, value, deriv):
    """Fill ``value`` and ``deriv`` (1-D) with the curve at the points ``x``."""
    for i in range(x.shape[0]):
        value[i], deriv[i] = curve_eval(kind, p, x[i])


# ----------------------------------------------------------------------------------------
# Muscle-tendon unit
# ----------------------------------------------------------------------------------------
# Columns of the per-muscle float table ``mp``:
F_MAX, L_OPT, L_TS, HEIGHT, V_MAX, STRENGTH, GAMMA, DAMPING = range(8)
N_PARAM = 8
# Columns of the output table:
O_LM, O_VM, O_PHI, O_FACT, O_FPAS, O_FT, O_EPS, O_RES, O_OK, O_ITER = range(10)
N_OUT = 10


@njit(cache=True, inline="always")
def _fiber_force(kinds, cp, mp, lm, vt, a):
    """Active force, passive force (N, along the fibre) and d(total)/d l_m (N/m).

    ``vt`` is the normalised fibre velocity (already clipped).
    """
    lopt = mp[L_OPT]
    sf = mp[STRENGTH] * mp[F_MAX]
    lopt_a = lopt * (mp[GAMMA] * (1.0 - a) + 1.0)
    fa, dfa = curve_eval(kinds[ACTIVE], cp[ACTIVE], lm / lopt_a)
    fp, dfp = curve_eval(kinds[PASSIVE], cp[PASSIVE], lm / lopt)
    fv, _ = curve_eval(kinds[VELOCITY], cp[VELOCITY], vt)
    active = sf * a * fa * fv
    passive = sf * (fp + mp[DAMPING] * vt)
    dtotal = sf * (a * fv * dfa / lopt_a + dfp / lopt)
    return active, passive, dtotal


@njit(cache=True, inline="always")
def _residual(kinds, cp, mp, lmt, vt, a, lm):
    """g = F_tendon - F_fibre cos(phi) and dg/dl_m at trial fibre length ``lm``."""
    h = mp[HEIGHT]
    lts = mp[L_TS]
    sf = mp[STRENGTH] * mp[F_MAX]
    along = math.sqrt(max(lm * lm - h * h, 0.0))
    cphi = along / lm
    eps = (lmt - along - lts) / lts
    ft, dft = curve_eval(kinds[TENDON], cp[TENDON], eps)
    act, pas, dfm = _fiber_force(kinds, cp, mp, lm, vt, a)
    fm = act + pas
    dcphi = h * h / (lm * lm * along) if along > 0.0 else 0.0
    g = sf * ft - fm * cphi
    dg = -sf * dft / (lts * cphi) - (dfm * cphi + fm * dcphi) if cphi > 0.0 else -math.inf
    return g, dg


@njit(cache=True, inline="always")
def _fill(kinds, cp, mp, lmt, vm, vt, a, lm, rigid, ok, res, it, out):
    h = mp[HEIGHT]
    lts = mp[L_TS]
    sf = mp[STRENGTH] * mp[F_MAX]
    along = math.sqrt(max(lm * lm - h * h, 0.0))
    act, pas, _ = _fiber_force(kinds, cp, mp, lm, vt, a)
    out[O_LM] = lm
    out[O_VM] = vm
    out[O_PHI] = math.asin(min(h / lm, 1.0))
    out[O_FACT] = act
    out[O_FPAS] = pas
    if rigid:
        out[O_FT] = (act + pas) * along / lm
        out[O_EPS] = 0.0
    else:
        eps = (lmt - along - lts) / lts
        ft, _ = curve_eval(kinds[TENDON], cp[TENDON], eps)
        out[O_FT] = sf * ft
        out[O_EPS] = eps
    out[O_RES] = res
    out[O_OK] = 1.0 if ok else 0.0
    out[O_ITER] = it


@njit(cache=True)
def _one(kinds, cp, mp, lmt, vmt, a, elastic, vel_rigid, lo_frac, hi_frac, ftol, maxit, out):
    h = mp[HEIGHT]
    lopt = mp[L_OPT]
    lts = mp[L_TS]
    vmax = mp[V_MAX]
    # rigid-tendon solution (spec 2.4.1) and its fibre velocity
    slack = lmt - lts
    lm_r = math.sqrt(slack * slack + h * h)
    if lm_r <= 0.0:
        lm_r = 1e-3 * lopt
    vm_r = vmt * slack / lm_r
    geometric = slack > 0.0
    if not elastic:
        vt = max(-1.0, min(1.0, vm_r / (lopt * vmax)))
        _fill(kinds, cp, mp, lmt, vm_r, vt, a, lm_r, True, geometric, 0.0, 0, out)
        return
    vm = vm_r if vel_rigid else 0.0
    vt = max(-1.0, min(1.0, vm / (lopt * vmax)))
    lo = max(lo_frac * lopt, h * (1.0 + 1e-9))
    hi = min(hi_frac * lopt, math.sqrt(lmt * lmt + h * h))
    if not (hi > lo):
        vt_r = max(-1.0, min(1.0, vm_r / (lopt * vmax)))
        _fill(kinds, cp, mp, lmt, vm_r, vt_r, a, lm_r, False, False, math.nan, 0, out)
        return
    glo, _ = _residual(kinds, cp, mp, lmt, vt, a, lo)
    ghi, _ = _residual(kinds, cp, mp, lmt, vt, a, hi)
    if glo == 0.0 or ghi == 0.0:
        lm = lo if glo == 0.0 else hi
        _fill(kinds, cp, mp, lmt, vm, vt, a, lm, False, True, 0.0, 0, out)
        return
    if (glo > 0.0) == (ghi > 0.0):
        # not bracketed: fall back to the rigid tendon, flagged (CEINMS does the same)
        vt_r = max(-1.0, min(1.0, vm_r / (lopt * vmax)))
        _fill(kinds, cp, mp, lmt, vm_r, vt_r, a, lm_r, False, False, min(abs(glo), abs(ghi)),
              0, out)
        return
    # orient so that g(a_) < 0 < g(b_)
    if glo < 0.0:
        xa, xb = lo, hi
    else:
        xa, xb = hi, lo
    x = min(max(lm_r, lo), hi)
    if not (x > lo and x < hi):
        x = 0.5 * (lo + hi)
    g, dg = _residual(kinds, cp, mp, lmt, vt, a, x)
    it = 0
    ok = False
    while it < maxit:
        it += 1
        if abs(g) <= ftol:
            ok = True
            break
        if g < 0.0:
            xa = x
        else:
            xb = x
        width = abs(xb - xa)
        if width <= 4.0 * 2.220446049250313e-16 * abs(x):
            ok = True
            break
        # Newton step, safeguarded by the bracket; bisection otherwise
        xn = x - g / dg if dg != 0.0 and math.isfinite(dg) else math.nan
        lo_b = min(xa, xb)
        hi_b = max(xa, xb)
        if not (xn > lo_b and xn < hi_b):
            xn = 0.5 * (xa + xb)
        x = xn
        g, dg = _residual(kinds, cp, mp, lmt, vt, a, x)
    if not ok and abs(g) <= ftol:
        ok = True
    if ok:
        _fill(kinds, cp, mp, lmt, vm, vt, a, x, False, True, g, it, out)
    else:
        vt_r = max(-1.0, min(1.0, vm_r / (lopt * vmax)))
        _fill(kinds, cp, mp, lmt, vm_r, vt_r, a, lm_r, False, False, g, it, out)


@njit(cache=True, parallel=True)
def solve_many(kinds, cp, mp, lmt, vmt, act, elastic, vel_rigid, lo_frac, hi_frac, ftol, maxit,
               out):
    """Muscle-tendon states for ``lmt, vmt, act`` of shape (n_rows, n_mus).

    ``kinds`` (n_mus, 4) int, ``cp`` (n_mus, 4, n_p) curve parameters, ``mp``
    (n_mus, N_PARAM); ``out`` (n_rows, n_mus, N_OUT) is filled.
    """
    n_rows, n_mus = lmt.shape
    for k in prange(n_rows * n_mus):
        r = k // n_mus
        m = k - r * n_mus
        _one(kinds[m], cp[m], mp[m], lmt[r, m], vmt[r, m], act[r, m], elastic, vel_rigid,
             lo_frac, hi_frac, ftol, maxit, out[r, m])


@njit(cache=True)
def _fv_invert(kinds, cp, a_fa, target, damp, maxit):
    """Normalised velocity v in [-1, 1] with a_fa f_V(v) + damp v = target (saturating)."""
    lo = -1.0
    hi = 1.0
    fl, _ = curve_eval(kinds[VELOCITY], cp[VELOCITY], lo)
    fh, _ = curve_eval(kinds[VELOCITY], cp[VELOCITY], hi)
    hl = a_fa * fl + damp * lo - target
    hh = a_fa * fh + damp * hi - target
    if hl >= 0.0:
        return lo
    if hh <= 0.0:
        return hi
    v = 0.0
    for _ in range(maxit):
        f, df = curve_eval(kinds[VELOCITY], cp[VELOCITY], v)
        hv = a_fa * f + damp * v - target
        if abs(hv) <= 1e-13:
            return v
        if hv < 0.0:
            lo = v
        else:
            hi = v
        if hi - lo <= 1e-15:
            return v
        dh = a_fa * df + damp
        vn = v - hv / dh if dh > 0.0 else math.nan
        if not (vn > lo and vn < hi):
            vn = 0.5 * (lo + hi)
        v = vn
    return v


@njit(cache=True)
def fiber_velocity_many(kinds, cp, mp, lm, lmt, act, out):
    """Fibre velocity (m/s) of the elastic-tendon ODE for arrays (n_rows, n_mus)."""
    n_rows, n_mus = lm.shape
    for r in range(n_rows):
        for m in range(n_mus):
            p = mp[m]
            h = p[HEIGHT]
            lopt = p[L_OPT]
            lts = p[L_TS]
            x = lm[r, m]
            a = act[r, m]
            along = math.sqrt(max(x * x - h * h, 0.0))
            cphi = along / x
            eps = (lmt[r, m] - along - lts) / lts
            ft, _ = curve_eval(kinds[m, TENDON], cp[m, TENDON], eps)
            lopt_a = lopt * (p[GAMMA] * (1.0 - a) + 1.0)
            fa, _ = curve_eval(kinds[m, ACTIVE], cp[m, ACTIVE], x / lopt_a)
            fp, _ = curve_eval(kinds[m, PASSIVE], cp[m, PASSIVE], x / lopt)
            target = (ft / cphi - fp) if cphi > 1e-12 else math.inf
            # normalised by s F_max: a f_A f_V(v) + d v = f_T / cos(phi) - f_P
            v = _fv_invert(kinds[m], cp[m], a * fa, target, p[DAMPING], 200)
            out[r, m] = v * lopt * p[V_MAX]


def pack(curves_per_muscle):
    """Stack curves (a list of 4-tuples of (kind, params)) into (kinds, cp) arrays."""
    n = len(curves_per_muscle)
    width = max(len(p) for row in curves_per_muscle for _, p in row)
    kinds = np.zeros((n, 4), dtype=np.int64)
    cp = np.zeros((n, 4, width))
    for i, row in enumerate(curves_per_muscle):
        for j, (k, p) in enumerate(row):
            kinds[i, j] = k
            cp[i, j, : len(p)] = p
    return kinds, cp

"""Compiled (numba) kernels of :mod:`carpus.geometry.osim_wrap`: OpenSim's wrap rules, batched.

A port of the plain-Python reference in ``osim_wrap`` (``wrap_cylinder``, ``wrap_sphere``,
``wrap_ellipsoid``, ``wrap_torus`` with their helpers, and ``OsimWrappedPathSet._path`` / ``_one`` /
``_pulls``: the passes, the first-seen contact cache, the order swap, PathWrap ranges,
conditional points, inactive objects), over flat float64 arrays and 3-tuples, pose after
pose. It keeps the reference's operations and their order, so that both give the same
bits (the tests check it). To that end:

- ``x ** 2`` and ``x ** 100`` call libm's ``pow`` as CPython does (:func:`_pow`: the
  exponent goes through an empty inline-asm barrier, so LLVM cannot turn ``pow(x, 2)``
  into ``x * x``, which differs from glibc's ``pow`` in the last bit now and then);
- ``math.hypot`` is CPython's own algorithm (:func:`_py_hypot`), not libm's;
- ``min``/``max`` keep Python's argument order (NaN handling), see :func:`_pymin`;
- no fastmath anywhere (no reassociation, no fused multiply-adds).

Where the reference's arithmetic would be slow here, the kernels get the same result
another way: the ellipsoid's 298-point "fan" runs its Newton searches side by side in
vectorised loops (:func:`_fan`); the cylinder's tangency slide skips to its 100th step
once its state repeats exactly, and calls ``atan2``, ``cos`` and ``sin`` only when their
arguments' bits change (:func:`_cylinder_slide`); comparisons of ``x ** 2`` and of two
``acos`` call libm only when a cheaper bound cannot decide them (:func:`_squares_below`,
:func:`_within_tangency`).

The batch loop over poses is compiled twice (:func:`carpus._compiled.serial_and_parallel`);
:func:`osim_paths` picks one.
"""

from __future__ import annotations

import math
import platform

import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.extending import intrinsic

from carpus._compiled import serial_and_parallel

__all__ = ["osim_paths", "moving_points", "cylinder", "sphere", "ellipsoid", "torus", "PARALLEL_MIN_POSES",
           "LENGTHS", "ARMS", "PULLS", "HYBRID", "MIDPOINT", "AXIAL", "METHODS"]

# The rules' constants, here for both implementations (``osim_wrap`` imports them).
CYLINDER, SPHERE, ELLIPSOID, TORUS = 0, 1, 2, 3
# result codes, in OpenSim's order
NO_WRAP, INSIDE_RADIUS, WRAPPED, MANDATORY_WRAP = 0, 1, 2, 3
HYBRID, MIDPOINT, AXIAL = 0, 1, 2  # ellipsoid methods
METHODS = {"hybrid": HYBRID, "midpoint": MIDPOINT, "axial": AXIAL}
TANGENCY = 0.1 * math.pi / 180.0  # rad, cylinder tangency tolerance when iterating
MAX_TANGENCY_ITERATIONS = 100
SURFACE_STEP = 0.002  # m, length of the wrap polyline pieces (sets the tangency probe)
PATH_TOLERANCE = 0.0005  # m, multi-wrap paths are re-wrapped until the length settles
MAX_PATH_ITERATIONS = 8
SLIDE_STEP = 1e-6  # rad or m, central-difference step of a moving point's sliding beside a wrap
ELLIPSOID_INSIDE = 1e-4  # ends with (x/a)^2 + ... - 1 below -this are inside
ELLIPSOID_COLLINEAR = 1e-4
ELLIPSOID_TANGENCY_SSQ = 1e-8  # squared residual at which the tangency search stops
ELLIPSOID_MAX_STEPS = 50
ELLIPSOID_MAX_LINE_STEPS = 1000
BLEND_LOW, BLEND_HIGH = 0.7073, 0.9  # |cos| of the chord with its nearest axis: fan / axial
FAN_SAMPLES = 300
AXIAL_EDGE_BLEND = 0.3
ELLIPSOID_PIECE = 0.001  # m, target length of the surface polyline pieces
ELLIPSOID_MAX_PIECES = 499
NEAR_ZERO = 2e-13  # OpenSim's ROUNDOFF_ERROR, used to detect points on a coordinate plane

LENGTHS, ARMS, PULLS = 0, 1, 2  # what the batch kernel computes
PARALLEL_MIN_POSES = 64  # a pose costs 1-20 us here: threads pay off early

Z3 = (0.0, 0.0, 0.0)

# Everything below the batch loop runs without numba's reference counting: the arrays
# all belong to the batch loop, which holds them for its whole call, and nothing below
# allocates. With counting, every call of a helper that takes arrays increments and
# decrements each array's count (atomically), which cost more than the wrap rules.
# Division by zero gives inf/nan (numpy's error model) instead of raising: the reference
# never divides by zero (it would raise there), and the check on every division would
# keep LLVM from vectorising the fan's loops.
_jit = njit(cache=True, _nrt=False, error_model="numpy")


# --- scalar helpers that round as CPython does ------------------------------------------
# the register class of a double in inline asm: SSE on x86-64, FP/SIMD on arm64
_FLOAT_REGISTER = {"x86_64": "x", "amd64": "x", "aarch64": "w", "arm64": "w"}.get(
    platform.machine().lower())


@intrinsic
def _opaque(typingctx, x):
    """``x``, hidden from LLVM's constant folding (an empty inline-asm barrier).

    Elsewhere than x86-64 and arm64 it is plain ``x`` (LLVM may then fold ``pow(x, 2)``).
    """
    sig = types.float64(types.float64)

    def codegen(context, builder, signature, args):
        if _FLOAT_REGISTER is None:
            return args[0]
        fnty = ir.FunctionType(ir.DoubleType(), [ir.DoubleType()])
        return builder.asm(fnty, "", f"={_FLOAT_REGISTER},0", [args[0]], False, "opaque")

    return sig, codegen


@_jit
def _pow(x, y):
    """libm ``pow(x, y)``, as CPython's ``x ** y`` for the finite values used here."""
    return math.pow(x, _opaque(y))


@_jit
def _squares_below(x, y, bound):
    """``x ** 2 + y ** 2 < bound`` as CPython evaluates it (libm's pow).

    ``x * x`` is within an ulp of libm's ``pow(x, 2)``; pow is called only when the sum
    is too close to ``bound`` for that ulp to be ruled out.
    """
    s = x * x + y * y
    if abs(s - bound) > 1e-12 * (s + bound):
        return s < bound
    return _pow(x, 2.0) + _pow(y, 2.0) < bound


@_jit
def _square_below(x, y):
    """``x ** 2 < y ** 2`` as CPython evaluates it (see :func:`_squares_below`)."""
    ax, ay = abs(x), abs(y)
    if abs(ax - ay) > 1e-12 * (ax + ay):
        return ax < ay
    return _pow(x, 2.0) < _pow(y, 2.0)


@_jit
def _pymin(a, b):
    """Python's ``min(a, b)``."""
    return b if b < a else a


@_jit
def _pymax(a, b):
    """Python's ``max(a, b)``."""
    return b if b > a else a


@_jit
def _two_prod(x, y):
    """x * y and its exact rounding error (Dekker; equals ``fma(x, y, -x*y)``)."""
    p = x * y
    t = x * 134217729.0
    xh = t - (t - x)
    xl = x - xh
    t = y * 134217729.0
    yh = t - (t - y)
    yl = y - yh
    return p, ((xh * yh - p) + xh * yl + xl * yh) + xl * yl


@_jit
def _py_hypot(x, y):
    """CPython's ``math.hypot(x, y)`` (its ``vector_norm``), bit for bit."""
    ax, ay = abs(x), abs(y)
    if math.isinf(ax) or math.isinf(ay):
        return math.inf
    if math.isnan(ax) or math.isnan(ay):
        return math.nan
    mx = _pymax(ax, ay)
    if mx == 0.0:
        return mx
    e = math.frexp(mx)[1]
    if e < -1023:
        return math.sqrt(ax * ax + ay * ay)  # subnormal inputs: not met at metre scale
    scale = math.ldexp(1.0, -e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (ax * scale, ay * scale):
        hi, lo = _two_prod(v, v)
        s = csum + hi
        frac2 += (csum - s) + hi
        csum = s
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _two_prod(-h, h)
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
    return h / scale


# --- 3-vectors as tuples -----------------------------------------------------------------
@_jit
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@_jit
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@_jit
def _mul(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


@_jit
def _axpy(a, s, b):
    return (a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2])


@_jit
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@_jit
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@_jit
def _norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@_jit
def _unit(a):
    n = _norm(a)
    if n > 0.0:
        return (a[0] / n, a[1] / n, a[2] / n)
    return Z3


@_jit
def _normalized(v):
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if n == 0.0:
        return Z3
    k = 1.0 / n
    return (k * v[0], k * v[1], k * v[2])


@_jit
def _dist2(a, b):
    d = _sub(a, b)
    return _dot(d, d)


@_jit
def _acos(c):
    return math.acos(_pymax(-1.0, _pymin(1.0, c)))


@_jit
def _sign(x):
    return 1 if x >= 0.0 else -1


@_jit
def _with(a, i, v):
    """The tuple ``a`` with element ``i`` replaced by ``v``."""
    return (v if i == 0 else a[0], v if i == 1 else a[1], v if i == 2 else a[2])


@_jit
def _row(x, i):
    return (x[i, 0], x[i, 1], x[i, 2])


# --- cylinder ----------------------------------------------------------------------------
@_jit
def _line_line(p1, p2, p3, p4):
    """(ok, point on p1p2, s along p1p2 in [0, 1] units, point on p3p4)."""
    d1 = _sub(p2, p1)
    m1 = _norm(d1)
    d2 = _sub(p4, p3)
    m2 = _norm(d2)
    if m1 == 0.0 or m2 == 0.0:
        return False, Z3, 0.0, Z3
    d1 = _mul(d1, 1.0 / m1)
    d2 = _mul(d2, 1.0 / m2)
    c = _cross(d1, d2)
    den = _dot(c, c)
    if abs(den) <= 1e-13:
        return False, Z3, 0.0, Z3
    w = _sub(p3, p1)
    t = _dot(_cross(w, d1), c) / den
    s = _dot(_cross(w, d2), c) / den
    return True, _axpy(p1, s, d1), s / m1, _axpy(p3, t, d2)


@_jit
def _spiral_angle(r1, r2, long_wrap):
    cross_z = r1[0] * r2[1] - r1[1] * r2[0]
    theta = math.atan2(cross_z, r1[0] * r2[0] + r1[1] * r2[1])
    if long_wrap:
        theta = 2.0 * math.pi - theta
    return theta, r2[2] - r1[2]


@_jit
def _spiral_point(r, theta, rise, sense, t):
    ang = sense * t * theta
    c, s = math.cos(ang), math.sin(ang)
    return (c * r[0] - s * r[1], s * r[0] + c * r[1], r[2] + t * rise)


COS_TANGENCY = math.cos(TANGENCY)


@_jit
def _within_tangency(ca, co):
    """``abs(_acos(ca) - _acos(co)) <= TANGENCY``, the reference's test, mostly without acos.

    With A, B the two angles, ``cos(A - B) = ca co + sin A sin B`` is formed with an error
    below 4e-15 when both sines exceed 0.1, i.e. below 3e-12 rad in ``A - B`` near the
    0.0017 rad threshold, and libm's acos is within an ulp (4e-16 rad): beyond a margin
    of 1e-13 in the cosine (6e-11 rad) the two tests agree. Inside it, or for steep
    directions, libm's acos decides, as in the reference.
    """
    ca = _pymax(-1.0, _pymin(1.0, ca))
    co = _pymax(-1.0, _pymin(1.0, co))
    sa2 = 1.0 - ca * ca
    so2 = 1.0 - co * co
    if sa2 > 0.01 and so2 > 0.01:
        cd = ca * co + math.sqrt(sa2 * so2)  # sin A sin B, one sqrt (within 2 ulp of two)
        if abs(cd - COS_TANGENCY) > 1e-13:
            return cd > COS_TANGENCY
    return abs(math.acos(ca) - math.acos(co)) <= TANGENCY


@_jit
def _cos_z(d):
    """``_dot(_unit(d), (0, 0, 1))`` bit for bit, without the unit vector's x and y.

    For a finite norm ``n``, ``(d0 / n) * 0 + (d1 / n) * 0 + d2 / n`` is ``d2 / n`` (a
    signed zero at most, where ``d2`` is zero, which the tangency test reads alike).
    """
    n = _norm(d)
    if n > 0.0 and n < math.inf:
        return d[2] / n
    return _dot(_unit(d), (0.0, 0.0, 1.0))


@_jit
def _slide_to_tangency(p, r, w, ca):
    """(moved, new r): the reference's ``_slide_to_tangency`` (None: moved False);
    ``ca`` is ``_cos_z(_sub(r, p))``, kept by the caller while r stays."""
    if _within_tangency(ca, _cos_z(_sub(w, r))):
        return False, r
    pa = (r[0], r[1], p[2])
    wa = (r[0], r[1], w[2])
    ok, _, _, q = _line_line(p, w, pa, wa)
    if not ok:
        return False, r
    return True, (r[0] + 1.5 * (q[0] - r[0]), r[1] + 1.5 * (q[1] - r[1]),
                  r[2] + 1.5 * (q[2] - r[2]))


@_jit
def _plane_hit_z(r, n, d):
    a = (r[0], r[1], r[2] - 10.0)
    dot = 20.0 * n[2]
    if abs(dot) < 1e-5:
        return False, Z3
    t = (-d - _dot(n, a)) / dot
    if t < -1e-5 or t > 1.0 + 1e-5:
        return False, Z3
    return True, (a[0], a[1], a[2] + 20.0 * t)


@_jit
def _cylinder_tangents(p, pa, radius, r2sq):
    v = _sub(p, pa)
    dist = _norm(v)
    v = _mul(v, 1.0 / dist) if dist > 0 else Z3
    h = radius * (radius / dist)
    base = _axpy(pa, h, v)
    side = math.sqrt(_pymax(r2sq - h * h, 0.0))
    u = (-v[1], v[0], 0.0)
    return _axpy(base, side, u), _axpy(base, -side, u), dist


@_jit
def _same_bits(x, y):
    """x and y are the same float (zeros of either sign told apart; NaN never matches)."""
    return x == y and (x != 0.0 or math.copysign(1.0, x) == math.copysign(1.0, y))


@_jit
def _same_state(a1, a2, b1, b2):
    return (_same_bits(a1[0], b1[0]) and _same_bits(a1[1], b1[1]) and _same_bits(a1[2], b1[2])
            and _same_bits(a2[0], b2[0]) and _same_bits(a2[1], b2[1])
            and _same_bits(a2[2], b2[2]))


@_jit
def cylinder(p1, p2, radius, length, axis, sign, single):
    """The reference ``wrap_cylinder``: (code, r1, r2, surface length), zeros without a wrap."""
    code, r1, r2, long_wrap = _cylinder_start(p1, p2, radius, length, axis, sign)
    if code != WRAPPED and code != MANDATORY_WRAP:
        return code, Z3, Z3, 0.0
    r1, r2, wl = _cylinder_slide(p1, p2, radius, r1, r2, long_wrap, single)
    return code, r1, r2, wl


@_jit
def _cylinder_start(p1, p2, radius, length, axis, sign):
    """:func:`cylinder` up to the tangency slide: (code, r1, r2, long_wrap).

    With a code other than WRAPPED or MANDATORY_WRAP the wrap is done (no contact).
    Otherwise r1 and r2 are the contact points before the slide, which moves them
    along the axis (z) only: their x and y, and so the wrap's angle, are final.
    """
    r2sq = radius * radius
    if _squares_below(p1[0], p1[1], r2sq) or _squares_below(p2[0], p2[1], r2sq):
        return INSIDE_RADIUS, Z3, Z3, False
    ok, near12, t12, near00 = _line_line(p1, p2, (0.0, 0.0, -0.5 * length),
                                         (0.0, 0.0, 0.5 * length))
    if not ok:
        return NO_WRAP, Z3, Z3, False
    crosses = _dist2(near12, near00) < r2sq and 0.0 < t12 < 1.0
    code = WRAPPED
    if sign == 0:
        if not crosses:
            return NO_WRAP, Z3, Z3, False
        code = MANDATORY_WRAP
    p11 = (0.0, 0.0, p1[2])
    p22 = (0.0, 0.0, p2[2])
    r1a, r1b, dist1 = _cylinder_tangents(p1, p11, radius, r2sq)
    r2a, r2b, dist2 = _cylinder_tangents(p2, p22, radius, r2sq)
    far_side = False
    long_wrap = False
    if sign != 0:
        s1, s2 = _sign(p1[axis]), _sign(p2[axis])
        if s1 == sign or s2 == sign:
            if crosses:
                code = MANDATORY_WRAP
            elif s1 != s2 and _sign(near12[axis]) != sign:
                code = WRAPPED
            else:
                return NO_WRAP, Z3, Z3, False
        r1am, r1bm = _sub(r1a, p11), _sub(r1b, p11)
        r2am, r2bm = _sub(r2a, p22), _sub(r2b, p22)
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
    t = dist1 / (dist1 + dist2)
    mpt = _axpy(p1, t, _sub(p2, p1))
    axispt = (0.0, 0.0, mpt[2])
    n = _unit(_cross(_unit(_sub(p1, axispt)), _unit(_sub(p2, axispt))))
    vert = _unit((-n[1], n[0], 0.0))
    apex1 = _axpy(axispt, radius, vert)
    apex2 = _axpy(axispt, -radius, vert)
    near_first = _dist2(mpt, apex1) < _dist2(mpt, apex2)
    if far_side:
        apex = apex2 if near_first else apex1
    else:
        apex = apex1 if near_first else apex2
    n = _unit(_cross(_unit(_sub(p1, apex)), _unit(_sub(p2, apex))))
    d = -_dot(p1, n)
    ok, r1p = _plane_hit_z(r1, n, d)
    if ok and _square_below(r1p[2] - p22[2], p11[2] - p22[2]):
        r1 = r1p
    ok, r2p = _plane_hit_z(r2, n, d)
    if ok and _square_below(r2p[2] - p11[2], p22[2] - p11[2]):
        r2 = r2p
    half = 0.5 * length
    if (r1[2] < -half or r1[2] > half) and (r2[2] < -half or r2[2] > half):
        return NO_WRAP, Z3, Z3, False
    return code, r1, r2, long_wrap


@_jit
def _cylinder_slide(p1, p2, radius, r1, r2, long_wrap, single):
    """:func:`cylinder`'s tangency slide from :func:`_cylinder_start`'s r1, r2: (r1, r2, length).

    The slide is a map of the state (r1, r2) alone. Where it runs to its 100 steps it
    often ends in an exact cycle: Brent's cycle detection (one saved state, compared bit
    for bit, saved anew at steps 1, 2, 4, 8, ...) finds its period, and the slide then
    stops at the first later step whose state is the one of step 100: the same result,
    sooner. The surface length is only needed at the end; on the way, the number of
    pieces comes from a plain ``sqrt`` (:func:`_pieces`). The slide moves r1 and r2
    along z only, so the wrap angle (``atan2`` of their x and y) and the spiral's
    ``cos``/``sin`` (of that angle times 1/pieces) mostly repeat: each is recomputed
    only when its arguments' bits change (a function of the same bits gives the same
    bits).
    """
    sense = -1.0 if long_wrap else 1.0
    saved1, saved2 = r1, r2
    power, lam = 1, 0
    stop = MAX_TANGENCY_ITERATIONS  # the step whose state is the answer
    key = (math.nan, math.nan, math.nan, math.nan)  # r1, r2's x and y of ``theta``
    theta = 0.0
    ang1 = ang2 = math.nan  # the spiral points' angles and their cos, sin
    c1 = s1 = c2 = s2 = 0.0
    x = rise = 0.0
    ca1 = _cos_z(_sub(r1, p1))  # the tangency test's cosines of p -> r, while r stays
    ca2 = _cos_z(_sub(r2, p2))
    for iteration in range(MAX_TANGENCY_ITERATIONS + 1):
        if not (_same_bits(r1[0], key[0]) and _same_bits(r1[1], key[1])
                and _same_bits(r2[0], key[2]) and _same_bits(r2[1], key[3])):
            theta, _ = _spiral_angle(r1, r2, long_wrap)
            key = (r1[0], r1[1], r2[0], r2[1])
        rise = r2[2] - r1[2]
        x = radius * theta
        if single or iteration == stop:
            break
        n_seg = _pieces(x, rise)
        if n_seg < 2:
            break
        tt = 1.0 / n_seg
        a = sense * tt * theta  # _spiral_point's angle at t = tt
        if not _same_bits(a, ang1):
            ang1, c1, s1 = a, math.cos(a), math.sin(a)
        moved1, new1 = _slide_to_tangency(p1, r1, (c1 * r1[0] - s1 * r1[1],
                                                   s1 * r1[0] + c1 * r1[1], r1[2] + tt * rise),
                                          ca1)
        r1_now = new1 if moved1 else r1
        t2 = 1.0 - tt
        a = sense * t2 * theta
        if not _same_bits(a, ang2):
            ang2, c2, s2 = a, math.cos(a), math.sin(a)
        moved2, new2 = _slide_to_tangency(p2, r2, (c2 * r1_now[0] - s2 * r1_now[1],
                                                   s2 * r1_now[0] + c2 * r1_now[1],
                                                   r1_now[2] + t2 * rise), ca2)
        if not moved1 and not moved2:
            break
        r1 = r1_now
        if moved1:
            ca1 = _cos_z(_sub(r1, p1))
        if moved2:
            r2 = new2
            ca2 = _cos_z(_sub(r2, p2))
        if stop == MAX_TANGENCY_ITERATIONS:  # (r1, r2) is now the state of step iteration + 1
            lam += 1
            if _same_state(r1, r2, saved1, saved2):  # a period of lam steps
                stop = iteration + 1 + (MAX_TANGENCY_ITERATIONS - iteration - 1) % lam
            elif lam == power:
                saved1, saved2 = r1, r2
                power *= 2
                lam = 0
    return r1, r2, _py_hypot(x, rise)


@_jit
def _pieces(x, rise):
    """``max(int(_py_hypot(x, rise) / SURFACE_STEP), 1)``, mostly without :func:`_py_hypot`.

    ``sqrt(x^2 + rise^2)`` is within 3 ulp of it; where the quotient is farther than
    1e-12 (relative) from an integer, both truncate alike.
    """
    v = math.sqrt(x * x + rise * rise) * (1.0 / SURFACE_STEP)  # within 2 ulp of the quotient
    if v < 1e12:  # also False for NaN
        k = int(v)
        margin = 1e-12 * (v + 1.0)
        if v - k > margin and (k + 1) - v > margin:
            return max(k, 1)
    return max(int(_py_hypot(x, rise) / SURFACE_STEP), 1)


# --- torus -------------------------------------------------------------------------------
# OpenSim's WrapTorus (WrapTorus.cpp): the point of the torus's centre circle (radius
# ``outer``, in the wrap frame's xy plane) nearest the segment is found by MINPACK's
# Levenberg-Marquardt ``lmdif`` (OpenSim's C port, Lmdif.cpp), from each end in turn,
# on one residual in one unknown; a cylinder of radius ``inner`` tangent to the circle
# there is then wrapped with OpenSim's cylinder rules. The constants below are OpenSim's.
TORUS_CYLINDER_LENGTH = 10000.0  # m, the tangent cylinder's length (CYL_LENGTH)
LM_FTOL = 1e-4  # lmdif's ftol and xtol as WrapTorus sets them
LM_XTOL = 1e-4
LM_MAX_EVALUATIONS = 500
LM_STEP_FACTOR = 0.2
LM_JACOBIAN_STEP = 1e-5  # Lmdif.cpp's fixed forward-difference step
LM_MACHEP = 1.2e-16
LM_DWARF = 1.0e-38
NAN3 = (math.nan, math.nan, math.nan)


@_jit
def _enorm1(x):
    """MINPACK's ``enorm`` of one number (its three ranges, as Lmdif.cpp computes them)."""
    a = abs(x)
    if 3.834e-20 < a < 1.304e19:
        return math.sqrt(a * a)
    return a


@_jit
def _circle_residual(u, p1, p2, radius):
    """WrapTorus's ``calcCircleResids``: d/du of the squared distance from the line
    point ``p1 + u n`` to the circle, halved: its root is the nearest line point."""
    dx, dy, dz = p2[0] - p1[0], p2[1] - p1[1], p2[2] - p1[2]
    mag = math.sqrt(dx * dx + dy * dy + dz * dz)
    nx, ny, nz = dx / mag, dy / mag, dz / mag
    c2 = 2.0 * (p1[0] * nx + p1[1] * ny + p1[2] * nz)
    c3 = p1[0] * nx + p1[1] * ny
    c4 = nx * nx + ny * ny
    c5 = p1[0] * p1[0] + p1[1] * p1[1]
    return (c2 + 2.0 * u
            - 2.0 * radius * (2.0 * c4 * u + 2.0 * c3) / math.sqrt(u * u * c4 + 2.0 * c3 * u + c5))


@_jit
def _lm_step(r, qtb, diag, delta, par):
    """MINPACK's ``lmpar`` for one unknown: the step x and the new parameter par."""
    nsing = 0 if r == 0.0 else 1
    x = qtb / r if nsing == 1 else 0.0
    wa2 = diag * x
    dxnorm = _enorm1(wa2)
    fp = dxnorm - delta
    if fp <= 0.1 * delta:
        return x, 0.0
    parl = 0.0
    if nsing == 1:
        wa1 = diag * (wa2 / dxnorm)
        wa1 = (wa1 - 0.0) / r
        temp = _enorm1(wa1)
        parl = ((fp / delta) / temp) / temp
    s = 0.0 + r * qtb
    gnorm = _enorm1(s / diag)
    paru = gnorm / delta
    if paru == 0.0:
        paru = LM_DWARF / (delta if delta <= 0.1 else 0.1)
    par = par if par >= parl else parl
    par = par if par <= paru else paru
    if par == 0.0:
        par = gnorm / dxnorm
    it = 0
    while True:
        it += 1
        if par == 0.0:
            v = 0.001 * paru
            par = LM_DWARF if LM_DWARF >= v else v
        d = math.sqrt(par) * diag
        # qrsolv of the 1x1 system: a Givens rotation eliminates d
        rr, wa, sdiag = r, qtb, d
        if d != 0.0:
            if abs(rr) < abs(d):
                cotan = rr / d
                sn = 0.5 / math.sqrt(0.25 + 0.25 * cotan * cotan)
                cs = sn * cotan
            else:
                tn = d / rr
                cs = 0.5 / math.sqrt(0.25 + 0.25 * tn * tn)
                sn = cs * tn
            rr = cs * rr + sn * d
            wa = cs * wa + sn * 0.0
            sdiag = rr
        else:
            sdiag = r
        x = (wa - 0.0) / sdiag if sdiag != 0.0 else 0.0
        wa2 = diag * x
        dxnorm = _enorm1(wa2)
        temp = fp
        fp = dxnorm - delta
        if abs(fp) <= 0.1 * delta or (parl == 0.0 and fp <= temp and temp < 0.0) or it == 10:
            return x, par
        wa1 = diag * (wa2 / dxnorm)
        wa1 = wa1 / sdiag
        temp = _enorm1(wa1)
        parc = ((fp / delta) / temp) / temp
        if fp > 0.0:
            parl = parl if parl >= par else par
        if fp < 0.0:
            paru = paru if paru <= par else par
        v = par + parc
        par = parl if parl >= v else v


@_jit
def _lm_circle(p1, p2, radius):
    """``lmdif_C`` as WrapTorus calls it (u from 0, ftol = xtol = 1e-4, gtol 0, 500
    evaluations, mode 1, step factor 0.2): the distance u along p1 -> p2."""
    x = 0.0
    f = _circle_residual(x, p1, p2, radius)
    nfev = 1
    fnorm = _enorm1(f)
    par = 0.0
    it = 1
    diag = 1.0
    delta = 0.0
    xnorm = 0.0
    while True:  # outer loop (L30)
        jac = (_circle_residual(x + LM_JACOBIAN_STEP, p1, p2, radius) - f) / LM_JACOBIAN_STEP
        # qrfac of the 1x1 Jacobian: R = rdiag, column norm acnorm
        acnorm = _enorm1(jac)
        a = jac
        ajnorm = _enorm1(a)
        if ajnorm != 0.0:
            if a < 0.0:
                ajnorm = -ajnorm
            a = a / ajnorm
            a = a + 1.0
        rdiag = -ajnorm
        if it == 1:
            diag = acnorm if acnorm != 0.0 else 1.0
            xnorm = _enorm1(diag * x)
            delta = LM_STEP_FACTOR * xnorm
            if abs(delta) <= 1e-4:
                delta = LM_STEP_FACTOR
        wa4 = f
        if a != 0.0:
            s = 0.0 + a * wa4
            temp = -s / a
            wa4 = wa4 + a * temp
        r = rdiag
        qtf = wa4
        gnorm = 0.0
        if fnorm != 0.0 and acnorm != 0.0:
            s = 0.0 + r * (qtf / fnorm)
            g = abs(s / acnorm)
            gnorm = gnorm if gnorm >= g else g
        if gnorm <= 0.0:
            return x  # info 4
        diag = diag if diag >= acnorm else acnorm
        while True:  # inner loop (L200)
            step, par = _lm_step(r, qtf, diag, delta, par)
            wa1 = -step
            wa2 = x + wa1
            pnorm = _enorm1(diag * wa1)
            if it == 1:
                delta = delta if delta <= pnorm else pnorm
            f1 = _circle_residual(wa2, p1, p2, radius)
            nfev += 1
            fnorm1 = _enorm1(f1)
            actred = -1.0
            if 0.1 * fnorm1 < fnorm:
                temp = fnorm1 / fnorm
                actred = 1.0 - temp * temp
            wa3 = 0.0 + r * wa1
            temp1 = _enorm1(wa3) / fnorm
            temp2 = (math.sqrt(par) * pnorm) / fnorm
            prered = temp1 * temp1 + (temp2 * temp2) / 0.5
            dirder = -(temp1 * temp1 + temp2 * temp2)
            ratio = 0.0
            if prered != 0.0:
                ratio = actred / prered
            if ratio <= 0.25:
                if actred >= 0.0:
                    temp = 0.5
                else:
                    temp = 0.5 * dirder / (dirder + 0.5 * actred)
                if 0.1 * fnorm1 >= fnorm or temp < 0.1:
                    temp = 0.1
                v = pnorm / 0.1
                delta = temp * (delta if delta <= v else v)
                par = par / temp
            elif par == 0.0 or ratio >= 0.75:
                delta = pnorm / 0.5
                par = 0.5 * par
            if ratio >= 1e-4:
                x = wa2
                f = f1
                xnorm = _enorm1(diag * x)
                fnorm = fnorm1
                it += 1
            info = 0
            if abs(actred) <= LM_FTOL and prered <= LM_FTOL and 0.5 * ratio <= 1.0:
                info = 1
            if delta <= LM_XTOL * xnorm:
                info = 2
            if info != 0:
                return x
            if nfev >= LM_MAX_EVALUATIONS:
                info = 5
            if abs(actred) <= LM_MACHEP and prered <= LM_MACHEP and 0.5 * ratio <= 1.0:
                info = 6
            if delta <= LM_MACHEP * xnorm:
                info = 7
            if gnorm <= LM_MACHEP:
                info = 8
            if info != 0:
                return x
            if ratio >= 1e-4:
                break


@_jit
def _torus_circle_point(radius, p1, p2, axis, sign):
    """WrapTorus's ``findClosestPoint``: (found, circle point) in the torus frame."""
    dx, dy, dz = p2[0] - p1[0], p2[1] - p1[1], p2[2] - p1[2]
    mag = math.sqrt(dx * dx + dy * dy + dz * dz)
    u = _lm_circle(p1, p2, radius)
    a1 = (p1[0] + u * (dx / mag), p1[1] + u * (dy / mag), p1[2] + u * (dz / mag))
    d1 = math.sqrt(a1[0] * a1[0] + a1[1] * a1[1] + a1[2] * a1[2] + radius * radius
                   - 2.0 * radius * math.sqrt(a1[0] * a1[0] + a1[1] * a1[1]))
    u = _lm_circle(p2, p1, radius)
    a2 = (p2[0] + u * ((p1[0] - p2[0]) / mag), p2[1] + u * ((p1[1] - p2[1]) / mag),
          p2[2] + u * ((p1[2] - p2[2]) / mag))
    d2 = math.sqrt(a2[0] * a2[0] + a2[1] * a2[1] + a2[2] * a2[2] + radius * radius
                   - 2.0 * radius * math.sqrt(a2[0] * a2[0] + a2[1] * a2[1]))
    if sign != 0:
        ok1, ok2 = _sign(a1[axis]) == sign, _sign(a2[axis]) == sign
        if ok1 and ok2:
            first = d1 < d2
        elif ok1:
            first = True
        elif ok2:
            first = False
        else:
            return False, Z3
    else:
        first = d1 < d2
    a = a1 if first else a2
    m = math.sqrt(a[0] * a[0] + a[1] * a[1])
    return True, (a[0] * radius / m, a[1] * radius / m, 0.0)


@_jit
def torus(p1, p2, inner, outer, axis, sign, single):
    """OpenSim's ``WrapTorus::wrapLine``: (code, r1, r2, surface length) in the torus frame.

    Codes as OpenSim's: NO_WRAP when no circle point is on the quadrant's side, else
    WRAPPED, also when the tangent cylinder wraps nothing; then r1 and r2 are NaN
    (OpenSim's unset result), so that the segment never counts as the best wrap.
    """
    code, q1, q2, r1, r2, long_wrap, ex, ez, o = _torus_start(p1, p2, inner, outer, axis, sign)
    if code == NO_WRAP:
        return NO_WRAP, Z3, Z3, 0.0
    if code != WRAPPED and code != MANDATORY_WRAP:
        return WRAPPED, NAN3, NAN3, 0.0
    r1, r2, wl = _cylinder_slide(q1, q2, inner, r1, r2, long_wrap, single)
    w1, w2 = _torus_back(r1, r2, ex, ez, o)
    return WRAPPED, w1, w2, wl


TORUS_EY = (0.0, 0.0, -1.0)


@_jit
def _torus_start(p1, p2, inner, outer, axis, sign):
    """:func:`torus` up to the tangent cylinder's slide: (code, q1, q2, r1, r2, long_wrap,
    ex, ez, o), in the tangent cylinder's frame (x ``ex``, y ``TORUS_EY``, z ``ez``,
    the torus point ``o``): the segment q1 -> q2 and :func:`_cylinder_start`'s result.
    Code NO_WRAP: no circle point on the quadrant's side; a tangent cylinder that wraps
    nothing gives :data:`TORUS_CYLINDER_MISSES` instead of its NO_WRAP."""
    found, c = _torus_circle_point(outer, p1, p2, axis, sign)
    if not found:
        return NO_WRAP, Z3, Z3, Z3, Z3, False, Z3, Z3, Z3
    # the cylinder frame: x from the circle point toward the torus axis, y = -z of
    # the torus, z (the cylinder axis) = x cross y, tangent to the circle
    nc = (-c[0], -c[1], -c[2])
    ex = _normalized(nc)
    ey = TORUS_EY
    ez = _cross(ex, ey)
    o = (-_dot(ex, c), -_dot(ey, c), -_dot(ez, c))  # the torus point c, in the cylinder frame
    q1 = (_dot(ex, p1) + o[0], _dot(ey, p1) + o[1], _dot(ez, p1) + o[2])
    q2 = (_dot(ex, p2) + o[0], _dot(ey, p2) + o[1], _dot(ez, p2) + o[2])
    code, r1, r2, long_wrap = _cylinder_start(q1, q2, inner, TORUS_CYLINDER_LENGTH, 0, 1)
    if code == NO_WRAP:
        code = TORUS_CYLINDER_MISSES
    return code, q1, q2, r1, r2, long_wrap, ex, ez, o


TORUS_CYLINDER_MISSES = 10  # _torus_start's code for a tangent cylinder wrapping nothing


@_jit
def _torus_back(r1, r2, ex, ez, o):
    """The tangent cylinder's contact points r1, r2 in the torus frame."""
    ey = TORUS_EY
    b1 = _sub(r1, o)
    b2 = _sub(r2, o)
    w1 = (ex[0] * b1[0] + ey[0] * b1[1] + ez[0] * b1[2], ex[1] * b1[0] + ey[1] * b1[1] + ez[1] * b1[2],
          ex[2] * b1[0] + ey[2] * b1[1] + ez[2] * b1[2])
    w2 = (ex[0] * b2[0] + ey[0] * b2[1] + ez[0] * b2[2], ex[1] * b2[0] + ey[1] * b2[1] + ez[1] * b2[2],
          ex[2] * b2[0] + ey[2] * b2[1] + ez[2] * b2[2])
    return w1, w2


# --- sphere ------------------------------------------------------------------------------
@_jit
def _sphere_tangents(p, mag, n, radius):
    y = _unit(_mul(p, -1.0))
    z = _cross(n, y)
    ang = math.asin(radius / mag)
    reach = mag * math.cos(ang)
    ca, sa = math.cos(ang), math.sin(ang)
    return (_axpy(p, reach, _axpy(_mul(y, ca), -sa, z)),
            _axpy(p, reach, _axpy(_mul(y, ca), sa, z)))


@_jit
def sphere(p1, p2, radius, axis, sign):
    """The reference ``wrap_sphere``: (code, r1, r2, surface length), zeros without a wrap."""
    m1, m2 = _norm(p1), _norm(p2)
    if m1 < radius or m2 < radius:
        return INSIDE_RADIUS, Z3, Z3, 0.0
    ri = _sub(p1, p2)
    mp = _mul(p2, -1.0)
    a = _dot(ri, ri)
    b = -2.0 * _dot(mp, ri)
    c = _dot(mp, mp) - radius * radius
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return NO_WRAP, Z3, Z3, 0.0
    l1 = (-b + math.sqrt(disc)) / (2.0 * a)
    l2 = (-b - math.sqrt(disc)) / (2.0 * a)
    if not (0.0 < l1 < 1.0) or not (0.0 < l2 < 1.0) or l1 < l2:
        return NO_WRAP, Z3, Z3, 0.0
    u12 = _unit(ri)
    hp2 = _cross(u12, _unit(p2))
    if _norm(hp2) < 1e-5:
        return NO_WRAP, Z3, Z3, 0.0
    n = _unit(hp2)
    r1a, r1b = _sphere_tangents(p1, m1, n, radius)
    r2a, r2b = _sphere_tangents(p2, m2, n, radius)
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
            d = u12
            tproj = _dot(_mul(p1, -1.0), d)
            mm = _axpy(p1, tproj, d)
            tt = -tproj
            if _dot(mm, mm) < radius * radius and 0.0 < tt < 1.0:
                code = MANDATORY_WRAP
            elif s1 != s2 and _sign(mm[axis]) != sign:
                code = WRAPPED
            else:
                return NO_WRAP, Z3, Z3, 0.0
        if s1 != sign or s2 != sign:
            wax = _with(Z3, axis, float(sign))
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
        angle = -(2.0 * math.pi - angle)
    return code, r1, r2, radius * angle


# --- ellipsoid ---------------------------------------------------------------------------
@_jit
def _ellipse_nearest(a, b, u, v):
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
        t = _pymax(a, b) * math.sqrt(u * u + v * v)
    pp, qq = t + a2, t + b2
    for _ in range(64):
        pp, qq = t + a2, t + b2
        pp2, qq2 = pp * pp, qq * qq
        f = pp2 * qq2 - au2 * qq2 - bv2 * pp2
        if abs(f) < 1e-9:
            break
        t -= f / (2.0 * (pp * qq * (pp + qq) - au2 * qq - bv2 * pp))
    return a2 * u / pp, b2 * v / qq


@_jit
def _ellipsoid_nearest(dims, p, plane, fb_ok, fallback):
    """(ok, point): the reference ``_ellipsoid_nearest``; a None fallback is ``fb_ok`` False."""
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
        return True, (p[0], y, z)
    if plane == 1:
        z, x = _ellipse_nearest(c, a, p[2], p[0])
        return True, (x, p[1], z)
    if plane == 2:
        x, y = _ellipse_nearest(a, b, p[0], p[1])
        return True, (x, y, p[2])
    u, v, w = p
    a2, b2, c2 = a * a, b * b, c * c
    au2, bv2, cw2 = a2 * (u * u), b2 * (v * v), c2 * (w * w)
    if (u / a) * (u / a) + (v / b) * (v / b) + (w / c) * (w / c) < 1.0:
        t = 0.0
    else:
        t = _pymax(_pymax(a, b), c) * math.sqrt(u * u + v * v + w * w)
    for _ in range(64):
        pp, qq, rr = t + a2, t + b2, t + c2
        pp2, qq2, rr2 = pp * pp, qq * qq, rr * rr
        f = pp2 * qq2 * rr2 - au2 * qq2 * rr2 - bv2 * pp2 * rr2 - cw2 * pp2 * qq2
        if abs(f) < 1e-9:
            return True, (a2 * u / pp, b2 * v / qq, c2 * w / rr)
        pq, pr, qr = pp * qq, pp * rr, qq * rr
        fp = 2.0 * (pp * qq * rr * (qr + pr + pq) - au2 * qr * (qq + rr) - bv2 * pr * (pp + rr)
                    - cw2 * pq * (pp + qq))
        t -= f / fp
    return fb_ok, fallback


@_jit
def _solve4(m, scale, v, a, inv):
    """The reference ``_solve4`` on (4, 4) ``m``; ``a``, ``inv`` are (4, 4) scratch.

    Returns (ok, step tuple of 4).
    """
    n = 4
    for i in range(n):
        for j in range(n):
            a[i, j] = m[i, j]
            inv[i, j] = 1.0 if i == j else 0.0
    zero = (0.0, 0.0, 0.0, 0.0)
    for r in range(n - 1):
        if a[r, r] == 0.0:
            swap = -1
            for i in range(r + 1, n):
                if a[i, r] != 0.0:
                    swap = i
                    break
            if swap < 0:
                return False, zero
            for j in range(n):
                a[r, j], a[swap, j] = a[swap, j], a[r, j]
                inv[r, j], inv[swap, j] = inv[swap, j], inv[r, j]
        for i in range(r + 1, n):
            if a[i, r] == 0.0:
                continue
            k = a[i, r] / a[r, r]
            a[i, r] = 0.0
            for j in range(r + 1, n):
                a[i, j] -= a[r, j] * k
            for j in range(n):
                inv[i, j] -= inv[r, j] * k
    for r in range(n - 1, -1, -1):
        if a[r, r] == 0.0:
            return False, zero
        k = 1.0 / a[r, r]
        for j in range(n):
            inv[r, j] = inv[r, j] * k
        for i in range(r - 1, -1, -1):
            k2 = a[i, r]
            if k2 != 0.0:
                for j in range(n):
                    inv[i, j] = inv[i, j] - inv[r, j] * k2
    out0 = 0.0
    out1 = 0.0
    out2 = 0.0
    out3 = 0.0
    for j in range(n):
        out0 += scale * inv[0, j] * v[j] / 16.0
    for j in range(n):
        out1 += scale * inv[1, j] * v[j] / 16.0
    for j in range(n):
        out2 += scale * inv[2, j] * v[j] / 16.0
    for j in range(n):
        out3 += scale * inv[3, j] * v[j] / 16.0
    return True, (out0, out1, out2, out3)


@_jit
def _tangency_residual(r, d, p, a, a2, vs, vs4):
    n = (2.0 * r[0] / a2[0], 2.0 * r[1] / a2[1], 2.0 * r[2] / a2[2])
    x, y, z = r[0] / a[0], r[1] / a[1], r[2] / a[2]
    e = (vs[0] * r[0] + vs[1] * r[1] + vs[2] * r[2] + vs4,
         -1.0 + x * x + y * y + z * z,
         n[0] * r[0] + n[1] * r[1] + n[2] * r[2] + d,
         n[0] * p[0] + n[1] * p[1] + n[2] * p[2] + d)
    return e, e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + e[3] * e[3]


@_jit
def _ellipsoid_tangent(pe, r, p, a, vs, vs4, work):
    """The reference ``_ellipsoid_tangent``; ``work`` (3, 4, 4) scratch."""
    if abs(pe) < ELLIPSOID_INSIDE:
        return p
    h = work[0]
    a2 = (a[0] * a[0], a[1] * a[1], a[2] * a[2])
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
        j0 = (vs[0], 2.0 * r[0] / a2[0], 2.0 * (2.0 * r[0]) / a2[0], jp[0])
        j1 = (vs[1], 2.0 * r[1] / a2[1], 2.0 * (2.0 * r[1]) / a2[1], jp[1])
        j2 = (vs[2], 2.0 * r[2] / a2[2], 2.0 * (2.0 * r[2]) / a2[2], jp[2])
        j3 = (0.0, 0.0, 1.0, 1.0)
        jac = (j0, j1, j2, j3)
        pr = _normalized((p[0] - r[0], p[1] - r[1], p[2] - r[2]))
        cos_pc = pr[0] * pc[0] + pr[1] * pc[1] + pr[2] * pc[2]
        damp = 1.0 - _pow(cos_pc, 100.0) if cos_pc > 0.1 else 1.0
        g = (-(j0[0] * e[0]) - j0[1] * e[1] - j0[2] * e[2] - j0[3] * e[3],
             -(j1[0] * e[0]) - j1[1] * e[1] - j1[2] * e[2] - j1[3] * e[3],
             -(j2[0] * e[0]) - j2[1] * e[1] - j2[2] * e[2] - j2[3] * e[3],
             -(j3[0] * e[0]) - j3[1] * e[1] - j3[2] * e[2] - j3[3] * e[3])
        for i in range(4):
            ji = jac[i]
            for j in range(4):
                jj = jac[j]
                h[i, j] = ji[0] * jj[0] + ji[1] * jj[1] + ji[2] * jj[2] + ji[3] * jj[3]
        diag = (h[0, 0], h[1, 1], h[2, 2], h[3, 3])
        step = (0.0, 0.0, 0.0, 0.0)
        k = 0
        while ssq >= ssq_old and k < ELLIPSOID_MAX_LINE_STEPS:
            for i in range(4):
                h[i, i] = diag[i] * (1.0 + alpha)
            ok, sol = _solve4(h, damp, g, work[1], work[2])
            if ok:
                step = sol
            r = (r[0] + step[0], r[1] + step[1], r[2] + step[2])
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
            r = (r[0] + step[0] * scale, r[1] + step[1] * scale, r[2] + step[2] * scale)
            d += step[3] * scale
            ssq_old = ssq
            e, ssq = _tangency_residual(r, d, p, a, a2, vs, vs4)
            k += 1
        r = (r[0] - step[0] * scale, r[1] - step[1] * scale, r[2] - step[2] * scale)
        d -= step[3] * scale
        e, ssq = _tangency_residual(r, d, p, a, a2, vs, vs4)
        ssq_old = ssq
    return r


@_jit
def _ellipsoid_surface(r1, r2, a, vs, vs4, far_side, factor):
    """The reference ``_ellipsoid_surface`` without storing the polyline.

    Returns (length, more than two points, second point, second-to-last point).
    """
    chord = _norm(_sub(r1, r2)) / factor
    if chord < ELLIPSOID_PIECE:
        return chord * factor, False, r2, r1
    n_pieces = min(int(chord / ELLIPSOID_PIECE), ELLIPSOID_MAX_PIECES)
    k = 0
    for i in (1, 2):
        if abs(vs[i]) > abs(vs[k]):
            k = i
    a0 = _with(Z3, k, -vs4 / vs[k])
    u1 = _normalized(_sub(r1, a0))
    u2 = _normalized(_sub(r2, a0))
    cos0 = _dot(u1, u2)
    if not -1.0 <= cos0 <= 1.0:
        return math.nan, False, r2, r1
    phi0 = math.acos(cos0)
    dphi = -(2.0 * math.pi - phi0) / n_pieces if far_side else phi0 / n_pieces
    ez = _normalized(_cross(u1, u2))
    ey = _cross(ez, u1)
    f2 = (a0[0] / a[0], a0[1] / a[1], a0[2] / a[2])
    cc = _dot(f2, f2) - 1.0
    length = 0.0
    prev = r1
    second = r2
    for i in range(n_pieces - 1):
        phi = (i + 1) * dphi
        c, s = math.cos(phi), math.sin(phi)
        ray = (u1[0] * c + ey[0] * s, u1[1] * c + ey[1] * s, u1[2] * c + ey[2] * s)
        f1 = (ray[0] / a[0], ray[1] / a[1], ray[2] / a[2])
        aa = _dot(f1, f1)
        bb = 2.0 * _dot(f1, f2)
        disc = bb * bb - 4.0 * aa * cc
        if disc < 0.0:
            return math.nan, False, r2, r1
        reach = (-bb + math.sqrt(disc)) / (2.0 * aa)
        pt = (a0[0] + reach * ray[0], a0[1] + reach * ray[1], a0[2] + reach * ray[2])
        if i == 0:
            second = pt
        length += _norm(_sub(pt, prev))
        prev = pt
    length += _norm(_sub(r2, prev))
    return length, n_pieces > 1, second, prev


FAN_ROWS = 17


@_jit
def _fan(a, r1, chord, near, buf):
    """Sum of the unit vectors from the chord points ``r1 + i/300 chord`` (i = 1..298) to
    their nearest surface points: the reference's fan loop, unnormalised.

    The reference solves the 298 nearest-point problems one after the other
    (``_ellipsoid_nearest``, 3-D Newton on the Lagrange multiplier); they are independent
    except that one whose Newton search fails takes the previous point. Here each step
    runs for all samples side by side in branch-free loops that LLVM vectorises (each
    sample's arithmetic unchanged); only the fallbacks and the sum (whose order fixes its
    rounding) run one sample after the other: the same bits, several times sooner.
    ``buf`` is flat (FAN_ROWS * FAN_SAMPLES,) scratch: row ``k`` of the sample table starts
    at ``k * FAN_SAMPLES``, a constant, so that LLVM can tell the rows apart.
    """
    n = FAN_SAMPLES - 2
    S = FAN_SAMPLES
    ea, eb, ec = a
    a2, b2, c2 = ea * ea, eb * eb, ec * ec
    big = _pymax(_pymax(ea, eb), ec)
    # rows: 0 t, 1-3 a2 u^2, b2 v^2, c2 w^2, 4 state, 5-7 t + a2, t + b2, t + c2 at
    # convergence, 8-10 the sample, 11-13 its nearest point, 14-16 the unit vector to it;
    # state: 1 searching, 2 converged, 0 not converged in 64 steps, -1 on a coordinate plane
    for i in range(n):
        u, v, w = _axpy(r1, (i + 1) / FAN_SAMPLES, chord)
        buf[8 * S + i], buf[9 * S + i], buf[10 * S + i] = u, v, w
        buf[S + i], buf[2 * S + i], buf[3 * S + i] = a2 * (u * u), b2 * (v * v), c2 * (w * w)
        inside = (u / ea) * (u / ea) + (v / eb) * (v / eb) + (w / ec) * (w / ec) < 1.0
        buf[i] = 0.0 if inside else big * math.sqrt(u * u + v * v + w * w)
        on_plane = abs(u) <= NEAR_ZERO or abs(v) <= NEAR_ZERO or abs(w) <= NEAR_ZERO
        buf[4 * S + i] = -1.0 if on_plane else 1.0
    for _ in range(64):
        left = 0
        for i in range(n):
            tt = buf[i]
            au2, bv2, cw2 = buf[S + i], buf[2 * S + i], buf[3 * S + i]
            pp, qq, rr = tt + a2, tt + b2, tt + c2
            pp2, qq2, rr2 = pp * pp, qq * qq, rr * rr
            f = pp2 * qq2 * rr2 - au2 * qq2 * rr2 - bv2 * pp2 * rr2 - cw2 * pp2 * qq2
            pq, pr, qr = pp * qq, pp * rr, qq * rr
            fp = 2.0 * (pp * qq * rr * (qr + pr + pq) - au2 * qr * (qq + rr) - bv2 * pr * (pp + rr)
                        - cw2 * pq * (pp + qq))
            st, old_p, old_q, old_r = buf[4 * S + i], buf[5 * S + i], buf[6 * S + i], buf[7 * S + i]
            searching = st == 1.0
            done = abs(f) < 1e-9
            hit = searching & done
            go = searching & (not done)
            # (everything loaded up front: selects between values, no loads in branches)
            buf[5 * S + i] = pp if hit else old_p
            buf[6 * S + i] = qq if hit else old_q
            buf[7 * S + i] = rr if hit else old_r
            buf[i] = tt - f / fp if go else tt
            buf[4 * S + i] = 2.0 if hit else st
            left += 1 if go else 0
        if left == 0:
            break
    for i in range(n):
        done = buf[4 * S + i] == 2.0
        buf[11 * S + i] = a2 * buf[8 * S + i] / buf[5 * S + i] if done else 0.0
        buf[12 * S + i] = b2 * buf[9 * S + i] / buf[6 * S + i] if done else 0.0
        buf[13 * S + i] = c2 * buf[10 * S + i] / buf[7 * S + i] if done else 0.0
    for i in range(n):
        st = buf[4 * S + i]
        if st == 2.0:
            near = (buf[11 * S + i], buf[12 * S + i], buf[13 * S + i])
        else:
            if st == -1.0:
                x = (buf[8 * S + i], buf[9 * S + i], buf[10 * S + i])
                near = _ellipsoid_nearest(a, x, -1, True, near)[1]
            # else: the search failed, OpenSim keeps the previous point
            buf[11 * S + i], buf[12 * S + i], buf[13 * S + i] = near
    for i in range(n):
        dx = buf[11 * S + i] - buf[8 * S + i]
        dy = buf[12 * S + i] - buf[9 * S + i]
        dz = buf[13 * S + i] - buf[10 * S + i]
        nn = math.sqrt(dx * dx + dy * dy + dz * dz)
        k = 1.0 / nn
        zero = nn == 0.0
        buf[14 * S + i] = 0.0 if zero else k * dx
        buf[15 * S + i] = 0.0 if zero else k * dy
        buf[16 * S + i] = 0.0 if zero else k * dz
    acc0, acc1, acc2 = 0.0, 0.0, 0.0
    for i in range(n):
        acc0 += buf[14 * S + i]
        acc1 += buf[15 * S + i]
        acc2 += buf[16 * S + i]
    return (acc0, acc1, acc2)


@_jit
def _pick(i, x0, x1, x2):
    if i == 0:
        return x0
    if i == 1:
        return x1
    return x2


@_jit
def ellipsoid(p1, p2, dims, axis, sign, method, work, fan):
    """The reference ``wrap_ellipsoid`` (``method``: HYBRID, MIDPOINT, AXIAL).

    ``work`` (3, 4, 4) and ``fan`` (FAN_ROWS * FAN_SAMPLES,) are scratch. Returns (code, r1,
    r2, surface length).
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
        return INSIDE_RADIUS, Z3, Z3, 0.0
    d12 = _sub(p1, p2)
    if abs(_dot(_normalized(p1), _normalized(p2)) - 1.0) < ELLIPSOID_COLLINEAR:
        return NO_WRAP, Z3, Z3, 0.0
    f1 = (d12[0] / a[0], d12[1] / a[1], d12[2] / a[2])
    f2 = (p2[0] / a[0], p2[1] / a[1], p2[2] / a[2])
    qa, qb, qc = _dot(f1, f1), 2.0 * _dot(f1, f2), _dot(f2, f2) - 1.0
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0.0:
        return NO_WRAP, Z3, Z3, 0.0
    l1 = (-qb + math.sqrt(disc)) / (2.0 * qa)
    l2 = (-qb - math.sqrt(disc)) / (2.0 * qa)
    if not (0.0 < l1 < 1.0) or not (0.0 < l2 < 1.0):
        return NO_WRAP, Z3, Z3, 0.0
    r1 = _axpy(p2, l1, d12)
    r2 = _axpy(p2, l2, d12)
    chord = _sub(r2, r1)
    mu = _normalized(d12)
    mu = (abs(mu[0]), abs(mu[1]), abs(mu[2]))
    # per axis: t, the chord point on that axis' zero plane and its nearest surface point
    ok0 = chord[0] != 0.0
    ok1 = chord[1] != 0.0
    ok2 = chord[2] != 0.0
    t0 = -r1[0] / chord[0] if ok0 else math.nan
    t1 = -r1[1] / chord[1] if ok1 else math.nan
    t2 = -r1[2] / chord[2] if ok2 else math.nan
    sv0 = _axpy(r1, t0, chord) if ok0 else Z3
    sv1 = _axpy(r1, t1, chord) if ok1 else Z3
    sv2 = _axpy(r1, t2, chord) if ok2 else Z3
    c10 = _ellipsoid_nearest(a, sv0, 0, False, Z3)[1] if ok0 else Z3
    c11 = _ellipsoid_nearest(a, sv1, 1, False, Z3)[1] if ok1 else Z3
    c12 = _ellipsoid_nearest(a, sv2, 2, False, Z3)[1] if ok2 else Z3
    best = 0
    for i in (1, 2):
        if mu[i] > mu[best]:
            best = i
    mub = mu[best]
    tb = _pick(best, t0, t1, t2)
    fan_weight = -math.inf
    c1_ok = False
    c1 = Z3
    sv = Z3
    if method == HYBRID or method == AXIAL:
        if method == HYBRID and mub > BLEND_LOW:
            s = 1.0
            if tb < 0.0 or tb > 1.0:
                s = 0.0
            elif tb < AXIAL_EDGE_BLEND:
                s = tb / AXIAL_EDGE_BLEND
            elif tb > 1.0 - AXIAL_EDGE_BLEND:
                s = (1.0 - tb) / AXIAL_EDGE_BLEND
            if s < 1.0:
                mub = BLEND_LOW + s * (mub - BLEND_LOW)
        if method == AXIAL or mub > BLEND_LOW:
            c1_ok = _pick(best, ok0, ok1, ok2)
            c1 = _pick(best, c10, c11, c12)
            sv = _pick(best, sv0, sv1, sv2)
        if method == HYBRID and mub < BLEND_HIGH:
            # the "fan": mean direction from chord points to their nearest surface points
            mid = _axpy(r1, 0.5, chord)
            near = c10 if ok0 else Z3
            fan_pt = _add(mid, _normalized(_fan(a, r1, chord, near, fan)))
            if mub <= BLEND_LOW:
                c1_ok, c1 = _ellipsoid_nearest(a, fan_pt, -1, c1_ok, c1)
                sv = mid
                fan_weight = 1.0
            else:
                w = (mub - BLEND_LOW) / (BLEND_HIGH - BLEND_LOW)
                fan_c1 = _ellipsoid_nearest(a, fan_pt, -1, True, c11 if ok1 else near)[1]
                mixed = (w * c1[0] + (1.0 - w) * fan_c1[0], w * c1[1] + (1.0 - w) * fan_c1[1],
                         w * c1[2] + (1.0 - w) * fan_c1[2])
                sv = (w * sv[0] + (1.0 - w) * mid[0], w * sv[1] + (1.0 - w) * mid[1],
                      w * sv[2] + (1.0 - w) * mid[2])
                c1_ok, c1 = _ellipsoid_nearest(a, mixed, -1, c1_ok, c1)
                fan_weight = 1.0 - w
    else:  # midpoint
        sv = _axpy(r1, 0.5, _sub(r2, r1))
        c1_ok, c1 = _ellipsoid_nearest(a, sv, -1, True, Z3)
    if not c1_ok:
        return NO_WRAP, Z3, Z3, 0.0
    if method != AXIAL or 0.0 < tb < 1.0:
        r1 = c1
        r2 = c1
    if sign != 0 and _sign(c1[axis]) != sign:
        flipped = _with(c1, axis, -c1[axis])
        r1 = flipped
        r2 = flipped
        c1 = flipped
        if fan_weight > 0.0:
            fan_weight = _pymin(fan_weight, 1.0)
            mid_axis = (-flipped[axis] + flipped[axis]) / 2.0
            flipped = _with(flipped, axis, flipped[axis] + fan_weight * (mid_axis - flipped[axis]))
            c1 = _ellipsoid_nearest(a, flipped, -1, True, flipped)[1]
    vs = _normalized(_cross(d12, _sub(p1, c1)))
    vs4 = -_dot(vs, c1)
    r1 = _ellipsoid_tangent(p1e, r1, p1, a, vs, vs4, work)
    r2 = _ellipsoid_tangent(p2e, r2, p2, a, vs, vs4, work)
    length, many, second, before_last = _ellipsoid_surface(r1, r2, a, vs, vs4, False, factor)
    if sign != 0 and many:
        out1 = _dot(_normalized(_sub(p1, r1)), _normalized(_sub(second, r1)))
        out2 = _dot(_normalized(_sub(p2, r2)), _normalized(_sub(before_last, r2)))
        if out1 > 0.0 or out2 > 0.0:
            length = _ellipsoid_surface(r1, r2, a, vs, vs4, True, factor)[0]
    return (MANDATORY_WRAP, (r1[0] / factor, r1[1] / factor, r1[2] / factor),
            (r2[0] / factor, r2[1] / factor, r2[2] / factor), length / factor)


# --- moving points -----------------------------------------------------------------------
@_jit
def moving_points(pos, rot, coords, has, chosen, f, d, dq, with_jacobian, loc, jac):
    """Moving points' segment-frame locations and their derivatives, from their functions.

    Point ``k`` (where ``chosen[k]``) at pose ``p``: ``loc[p, k] = pos[k] + rot[k] @ f[p, k]``
    (m) and, with ``with_jacobian``, ``jac[p, k] = rot[k] @ df`` (3, n_dof), ``df[a] =
    d[p, k, a] * dq[p, coords[k, a]]`` where ``has[k, a]`` (a function of a coordinate),
    else 0. Shapes: pos (n_mv, 3), rot (n_mv, 3, 3), coords (n_mv, 3), has (n_mv, 3),
    chosen (n_mv,), f and d (n, n_mv, 3), dq (n, n_all, n_dof), loc (n, n_mv, 3), jac
    (n, n_mv, 3, n_dof). Each element is summed in numpy's order (no fused multiply-adds).
    """
    n, n_mv = f.shape[0], f.shape[1]
    n_dof = jac.shape[3]
    for p in range(n):
        for k in range(n_mv):
            if not chosen[k]:
                continue
            for i in range(3):
                loc[p, k, i] = pos[k, i] + (rot[k, i, 0] * f[p, k, 0] + rot[k, i, 1] * f[p, k, 1]
                                            + rot[k, i, 2] * f[p, k, 2])
            if not with_jacobian:
                continue
            for j in range(n_dof):
                df0 = d[p, k, 0] * dq[p, coords[k, 0], j] if has[k, 0] else 0.0
                df1 = d[p, k, 1] * dq[p, coords[k, 1], j] if has[k, 1] else 0.0
                df2 = d[p, k, 2] * dq[p, coords[k, 2], j] if has[k, 2] else 0.0
                for i in range(3):
                    jac[p, k, i, j] = rot[k, i, 0] * df0 + rot[k, i, 1] * df1 + rot[k, i, 2] * df2


# --- paths -------------------------------------------------------------------------------
# A path entry is a point index i >= 0 (into the muscle's points) or a contact point
# -(2 slot + side) - 1 of the muscle's path wrap ``slot``, side 0 (r1) or 1 (r2).
@_jit
def _slot(e):
    return (-e - 1) >> 1


@_jit
def _side(e):
    return (-e - 1) & 1


@_jit
def _where(e, world, c_pt):
    """Current location of entry ``e``."""
    if e >= 0:
        return (world[e, 0], world[e, 1], world[e, 2])
    s, k = _slot(e), _side(e)
    return (c_pt[s, k, 0], c_pt[s, k, 1], c_pt[s, k, 2])


@_jit
def _ground(e, world, c_pt, f_has, f_pt):
    """OpenSim's cached location: a contact point as it was first queried in this pose."""
    if e >= 0:
        return (world[e, 0], world[e, 1], world[e, 2])
    s, k = _slot(e), _side(e)
    if not f_has[s, k]:
        f_has[s, k] = True
        f_pt[s, k, 0] = c_pt[s, k, 0]
        f_pt[s, k, 1] = c_pt[s, k, 1]
        f_pt[s, k, 2] = c_pt[s, k, 2]
    return (f_pt[s, k, 0], f_pt[s, k, 1], f_pt[s, k, 2])


@_jit
def _drop_slot(path, n_path, slot):
    """Remove the contact entries of ``slot`` from ``path[:n_path]``; the new count."""
    k = 0
    for i in range(n_path):
        e = path[i]
        if e < 0 and _slot(e) == slot:
            continue
        path[k] = e
        k += 1
    return k


@_jit
def _same_object(a, b, w0, wr_obj):
    return a < 0 and b < 0 and wr_obj[w0 + _slot(a)] == wr_obj[w0 + _slot(b)]


@_jit
def _total(path, n_path, world, c_pt, c_len, f_has, f_pt, w0, wr_obj):
    """Path length from the cached locations (the reference's ``total``)."""
    length = 0.0
    if n_path == 0:
        return length
    prev = _ground(path[0], world, c_pt, f_has, f_pt)
    for k in range(n_path - 1):
        a, b = path[k], path[k + 1]
        nxt = _ground(b, world, c_pt, f_has, f_pt)
        if _same_object(a, b, w0, wr_obj):
            length += c_len[_slot(b)]
        else:
            length += _norm(_sub(prev, nxt))
        prev = nxt
    return length


@_jit
def _to_frame(r, s, c, x):
    """r[s].T @ (x - c)."""
    d = _sub(x, c)
    return (r[s, 0, 0] * d[0] + r[s, 1, 0] * d[1] + r[s, 2, 0] * d[2],
            r[s, 0, 1] * d[0] + r[s, 1, 1] * d[1] + r[s, 2, 1] * d[2],
            r[s, 0, 2] * d[0] + r[s, 1, 2] * d[1] + r[s, 2, 2] * d[2])


@_jit
def _from_frame(r, s, c, x):
    """r[s] @ x + c."""
    return (r[s, 0, 0] * x[0] + r[s, 0, 1] * x[1] + r[s, 0, 2] * x[2] + c[0],
            r[s, 1, 0] * x[0] + r[s, 1, 1] * x[1] + r[s, 1, 2] * x[2] + c[1],
            r[s, 2, 0] * x[0] + r[s, 2, 1] * x[1] + r[s, 2, 2] * x[2] + c[2])


@_jit
def _to_world(rot, trans, n, s, x):
    """rot[n, s] @ x + trans[n, s]: a segment-frame point in the world."""
    return (rot[n, s, 0, 0] * x[0] + rot[n, s, 0, 1] * x[1] + rot[n, s, 0, 2] * x[2]
            + trans[n, s, 0],
            rot[n, s, 1, 0] * x[0] + rot[n, s, 1, 1] * x[1] + rot[n, s, 1, 2] * x[2]
            + trans[n, s, 1],
            rot[n, s, 2, 0] * x[0] + rot[n, s, 2, 1] * x[1] + rot[n, s, 2, 2] * x[2]
            + trans[n, s, 2])


@_jit
def _piece(k, path, world, c_pt, fr_r, slot, c, w0, wr_obj):
    """Piece ``k`` of the path for path wrap ``slot``: (ok, a, b, pa, pb), its entries and
    their current locations in the wrap's frame; ok False (no straight piece to wrap)
    where both ends are contact points of one object."""
    a, b = path[k], path[k + 1]
    if _same_object(a, b, w0, wr_obj):
        return False, a, b, Z3, Z3
    return (True, a, b, _to_frame(fr_r, slot, c, _where(a, world, c_pt)),
            _to_frame(fr_r, slot, c, _where(b, world, c_pt)))


@_jit
def _wrap(pa, pb, o, single, method, obj_kind, obj_size, obj_axis, obj_sign, work, fan):
    """Object ``o``'s wrap rule on the segment pa -> pb (its frame): (code, r1, r2, length)."""
    kind, axis, sign = obj_kind[o], obj_axis[o], obj_sign[o]
    if kind == CYLINDER:
        return cylinder(pa, pb, obj_size[o, 0], obj_size[o, 1], axis, sign, single)
    if kind == ELLIPSOID:
        return ellipsoid(pa, pb, (obj_size[o, 0], obj_size[o, 1], obj_size[o, 2]), axis, sign,
                         method, work, fan)
    if kind == TORUS:
        return torus(pa, pb, obj_size[o, 0], obj_size[o, 1], axis, sign, single)
    return sphere(pa, pb, obj_size[o, 0], axis, sign)


@_jit
def _wrap_memo(slot, pa, pb, o, single, method, obj_kind, obj_size, obj_axis, obj_sign, work,
               fan, memo_x, memo_y, memo_n):
    """:func:`_wrap`, remembered: path wrap ``slot``'s answer for the same segment, bit for bit.

    A wrap rule is a function of its segment alone (the object, its method and ``single``
    fixed per path wrap), so an answer found before for the same two points, compared
    bit for bit (:func:`_same_bits`), is the answer. Within one path the passes after the
    first re-wrap mostly unchanged pieces, and the sliding's +-h paths share every piece
    that does not touch the moving point. ``memo_x`` (max_w, cap, 6) holds the segments,
    ``memo_y`` (max_w, cap, 8) the answers (code, r1, r2, length), ``memo_n`` (max_w,) how
    many were stored (the oldest are overwritten past ``cap``); the caller sets
    ``memo_n`` to 0 when the segments' frames change (another muscle or pose).
    """
    if memo_x.shape[1] == 0:
        return _wrap(pa, pb, o, single, method, obj_kind, obj_size, obj_axis, obj_sign, work, fan)
    hit, code, r1, r2, wl = _memo_find(slot, pa, pb, memo_x, memo_y, memo_n)
    if hit:
        return code, r1, r2, wl
    code, r1, r2, wl = _wrap(pa, pb, o, single, method, obj_kind, obj_size, obj_axis, obj_sign,
                             work, fan)
    _memo_store(slot, pa, pb, code, r1, r2, wl, memo_x, memo_y, memo_n)
    return code, r1, r2, wl


@_jit
def _memo_find(slot, pa, pb, memo_x, memo_y, memo_n):
    """(found, code, r1, r2, length): the memo's answer for segment pa -> pb of ``slot``."""
    cap = memo_x.shape[1]
    n_have = memo_n[slot] if memo_n[slot] < cap else cap
    for t in range(n_have):
        if (_same_bits(memo_x[slot, t, 0], pa[0]) and _same_bits(memo_x[slot, t, 1], pa[1])
                and _same_bits(memo_x[slot, t, 2], pa[2])
                and _same_bits(memo_x[slot, t, 3], pb[0])
                and _same_bits(memo_x[slot, t, 4], pb[1])
                and _same_bits(memo_x[slot, t, 5], pb[2])):
            return (True, int(memo_y[slot, t, 0]),
                    (memo_y[slot, t, 1], memo_y[slot, t, 2], memo_y[slot, t, 3]),
                    (memo_y[slot, t, 4], memo_y[slot, t, 5], memo_y[slot, t, 6]),
                    memo_y[slot, t, 7])
    return False, NO_WRAP, Z3, Z3, 0.0


@_jit
def _memo_store(slot, pa, pb, code, r1, r2, wl, memo_x, memo_y, memo_n):
    """Remember ``slot``'s answer for segment pa -> pb (no-op without a memo)."""
    cap = memo_x.shape[1]
    if cap == 0:
        return
    t = memo_n[slot] % cap
    memo_n[slot] += 1
    memo_x[slot, t, 0], memo_x[slot, t, 1], memo_x[slot, t, 2] = pa
    memo_x[slot, t, 3], memo_x[slot, t, 4], memo_x[slot, t, 5] = pb
    memo_y[slot, t, 0] = code
    memo_y[slot, t, 1], memo_y[slot, t, 2], memo_y[slot, t, 3] = r1
    memo_y[slot, t, 4], memo_y[slot, t, 5], memo_y[slot, t, 6] = r2
    memo_y[slot, t, 7] = wl


# A sliding wrap (cylinder or torus in a path with several wraps: OpenSim's tangency slide
# runs up to 100 steps) is tried on every piece of its range, and the piece whose wrap
# lengthens the path least is kept. The slide moves the contact points along the axis
# only, so before it runs, the wrap's path p -> r1 -> helix -> r2 -> p' is bounded below
# by its unrolled straight line: sqrt((d1 + R theta + d2)^2 + dz^2), d1 and d2 the
# distances from the ends to r1 and r2 across the axis, theta the (final) wrap angle,
# dz the ends' distance along the axis. _pick_sliding slides the pieces in the order of
# that bound and stops when the bound of the next exceeds the best change found by more
# than SLIDE_BOUND_MARGIN: the same piece, contact points and length as trying them all.
SLIDE_BOUND_MARGIN = 1e-9  # m, far above the bound's rounding (1e-15 m)
CAND_COLS = 32  # _pick_sliding's scratch row: k, bound, state, pa, pb, r1, r2, long_wrap, q1, q2, ex, ez, o


@_jit
def _pick_sliding(slot, o, i, start, end, path, world, c_pt, f_has, f_pt, fr_r, c, w0, wr_obj,
                  obj_kind, obj_size, obj_axis, obj_sign, memo_x, memo_y, memo_n, result, cand):
    """The best piece of ``path[start:end + 1]`` for sliding wrap ``slot`` (object ``o``),
    as the plain loop of :func:`_build_path` finds it: (best_k, b1, b2, length)."""
    kind, axis, sign = obj_kind[o], obj_axis[o], obj_sign[o]
    radius = obj_size[o, 0]  # the cylinder's radius, the torus's inner radius
    best_k = -1
    best_change = math.inf
    b1 = Z3
    b2 = Z3
    b_len = 0.0
    n_c = 0
    ex, ez, oo = Z3, Z3, Z3
    for k in range(start, end):
        ok, a, b, pa, pb = _piece(k, path, world, c_pt, fr_r, slot, c, w0, wr_obj)
        if not ok:
            continue
        hit, code, r1, r2, wl = _memo_find(slot, pa, pb, memo_x, memo_y, memo_n)
        if hit:
            result[i] = code
            if code == MANDATORY_WRAP or code == WRAPPED:
                w1 = _from_frame(fr_r, slot, c, r1)
                w2 = _from_frame(fr_r, slot, c, r2)
                if code == MANDATORY_WRAP:
                    return k, w1, w2, wl
                ga = _ground(a, world, c_pt, f_has, f_pt)
                gb = _ground(b, world, c_pt, f_has, f_pt)
                change = (_norm(_sub(ga, w1)) + wl + _norm(_sub(gb, w2)) - _norm(_sub(ga, gb)))
                if change < best_change or (change == best_change and k < best_k):
                    best_k, b1, b2, b_len = k, w1, w2, wl
                    best_change = change
            continue
        if kind == CYLINDER:
            code, r1, r2, long_wrap = _cylinder_start(pa, pb, radius, obj_size[o, 1], axis, sign)
            result[i] = code
            if code != WRAPPED and code != MANDATORY_WRAP:
                _memo_store(slot, pa, pb, code, Z3, Z3, 0.0, memo_x, memo_y, memo_n)
                continue
            if code == MANDATORY_WRAP:  # taken at once, as in the plain loop
                r1, r2, wl = _cylinder_slide(pa, pb, radius, r1, r2, long_wrap, False)
                _memo_store(slot, pa, pb, code, r1, r2, wl, memo_x, memo_y, memo_n)
                return k, _from_frame(fr_r, slot, c, r1), _from_frame(fr_r, slot, c, r2), wl
            q1, q2 = pa, pb
        else:
            code, q1, q2, r1, r2, long_wrap, ex, ez, oo = _torus_start(pa, pb, radius,
                                                                       obj_size[o, 1], axis, sign)
            if code == NO_WRAP:
                result[i] = NO_WRAP
                _memo_store(slot, pa, pb, NO_WRAP, Z3, Z3, 0.0, memo_x, memo_y, memo_n)
                continue
            result[i] = WRAPPED
            if code != WRAPPED and code != MANDATORY_WRAP:  # NaN contact points: never best
                _memo_store(slot, pa, pb, WRAPPED, NAN3, NAN3, 0.0, memo_x, memo_y, memo_n)
                _ground(a, world, c_pt, f_has, f_pt)
                _ground(b, world, c_pt, f_has, f_pt)
                continue
        ga = _ground(a, world, c_pt, f_has, f_pt)
        gb = _ground(b, world, c_pt, f_has, f_pt)
        ta = _to_frame(fr_r, slot, c, ga)
        tb = _to_frame(fr_r, slot, c, gb)
        if kind == TORUS:
            ta = (_dot(ex, ta) + oo[0], _dot(TORUS_EY, ta) + oo[1], _dot(ez, ta) + oo[2])
            tb = (_dot(ex, tb) + oo[0], _dot(TORUS_EY, tb) + oo[1], _dot(ez, tb) + oo[2])
        theta, _ = _spiral_angle(r1, r2, long_wrap)
        across = (math.sqrt((ta[0] - r1[0]) ** 2 + (ta[1] - r1[1]) ** 2) + radius * abs(theta)
                  + math.sqrt((tb[0] - r2[0]) ** 2 + (tb[1] - r2[1]) ** 2))
        bound = math.sqrt(across * across + (tb[2] - ta[2]) ** 2) - _norm(_sub(ga, gb))
        if not bound >= -math.inf:
            bound = -math.inf  # NaN: slide it
        row = cand[n_c]
        row[0], row[1], row[2] = k, bound, 0.0
        row[3], row[4], row[5] = pa
        row[6], row[7], row[8] = pb
        row[9], row[10], row[11] = r1
        row[12], row[13], row[14] = r2
        row[15] = 1.0 if long_wrap else 0.0
        row[16], row[17], row[18] = q1
        row[19], row[20], row[21] = q2
        row[22], row[23], row[24] = ex
        row[25], row[26], row[27] = ez
        row[28], row[29], row[30] = oo
        n_c += 1
    for _ in range(n_c):
        j = -1
        for t in range(n_c):
            if cand[t, 2] == 0.0 and (j < 0 or cand[t, 1] < cand[j, 1]):
                j = t
        if j < 0 or cand[j, 1] - SLIDE_BOUND_MARGIN > best_change:
            break  # no piece left can lengthen the path less than the best
        row = cand[j]
        row[2] = 1.0
        k = int(row[0])
        q1, q2 = (row[16], row[17], row[18]), (row[19], row[20], row[21])
        r1, r2, wl = _cylinder_slide(q1, q2, radius, (row[9], row[10], row[11]),
                                     (row[12], row[13], row[14]), row[15] != 0.0, False)
        if kind == TORUS:
            r1, r2 = _torus_back(r1, r2, (row[22], row[23], row[24]), (row[25], row[26], row[27]),
                                 (row[28], row[29], row[30]))
        _memo_store(slot, (row[3], row[4], row[5]), (row[6], row[7], row[8]), WRAPPED, r1, r2, wl,
                    memo_x, memo_y, memo_n)
        w1 = _from_frame(fr_r, slot, c, r1)
        w2 = _from_frame(fr_r, slot, c, r2)
        ga = _ground(path[k], world, c_pt, f_has, f_pt)
        gb = _ground(path[k + 1], world, c_pt, f_has, f_pt)
        change = (_norm(_sub(ga, w1)) + wl + _norm(_sub(gb, w2)) - _norm(_sub(ga, gb)))
        if change < best_change or (change == best_change and k < best_k):
            best_k, b1, b2, b_len = k, w1, w2, wl
            best_change = change
    return best_k, b1, b2, b_len


@_jit
def _build_path(m, n, rot, trans, q, mv_loc, pt0, pt_seg, pt_local, pt_cc, pt_lo, pt_hi, pt_mv, wr0,
                wr_obj, wr_lo, wr_hi, wr_method, obj_kind, obj_seg, obj_rot, obj_trans, obj_size,
                obj_axis, obj_sign, obj_active, world, active, path, c_pt, c_len, f_has, f_pt, fr_r,
                fr_c, order, result, work, fan, memo_x, memo_y, memo_n, cand):
    """The reference's ``_path`` for muscle ``m`` at pose ``n``; returns the entry count.

    Fills ``world``/``active`` (its points), ``path``, the contact points ``c_pt``/``c_len``
    and the first-seen cache ``f_has``/``f_pt``; ``fr_r``/``fr_c`` get each path wrap's
    frame, ``order``/``result`` the pass order and results, as in the reference.
    ``memo_x``/``memo_y``/``memo_n`` (see :func:`_wrap_memo`) remember the wrap rules'
    answers; a capacity ``memo_x.shape[1]`` of 0 turns that off. ``cand`` (n_piece,
    CAND_COLS) is :func:`_pick_sliding`'s scratch; with no rows every piece is slid.
    """
    p0, n_pt = pt0[m], pt0[m + 1] - pt0[m]
    w0, n_w = wr0[m], wr0[m + 1] - wr0[m]
    n_path = 0
    for i in range(n_pt):
        g = p0 + i
        sg = pt_seg[g]
        mv = pt_mv[g]
        if mv >= 0:
            loc = (mv_loc[n, mv, 0], mv_loc[n, mv, 1], mv_loc[n, mv, 2])
        else:
            loc = (pt_local[g, 0], pt_local[g, 1], pt_local[g, 2])
        world[i, 0], world[i, 1], world[i, 2] = _to_world(rot, trans, n, sg, loc)
        cc = pt_cc[g]
        active[i] = cc < 0 or (pt_lo[g] <= q[n, cc] <= pt_hi[g])
        if active[i]:
            path[n_path] = i
            n_path += 1
    for k in range(n_w):
        f_has[k, 0] = False
        f_has[k, 1] = False
        order[k] = k
        o = wr_obj[w0 + k]
        sg = obj_seg[o]
        for i in range(3):
            for j in range(3):
                fr_r[k, i, j] = (rot[n, sg, i, 0] * obj_rot[o, 0, j]
                                 + rot[n, sg, i, 1] * obj_rot[o, 1, j]
                                 + rot[n, sg, i, 2] * obj_rot[o, 2, j])
        fr_c[k, 0], fr_c[k, 1], fr_c[k, 2] = _to_world(
            rot, trans, n, sg, (obj_trans[o, 0], obj_trans[o, 1], obj_trans[o, 2]))
    last = math.inf
    n_pass = 1 if n_w < 2 else MAX_PATH_ITERATIONS
    for kk in range(n_pass):
        for i in range(n_w):
            result[i] = NO_WRAP
        for i in range(n_w):
            slot = order[i]
            o = wr_obj[w0 + slot]
            n_path = _drop_slot(path, n_path, slot)
            if not obj_active[o]:
                continue
            first, final = -1, -1
            for j in range(wr_lo[w0 + slot], wr_hi[w0 + slot] + 1):
                if active[j]:
                    if first < 0:
                        first = j
                    final = j
            if first < 0:
                return n_path
            start = end = 0
            for k in range(n_path):
                if path[k] == first:
                    start = k
                if path[k] == final:
                    end = k
            c = (fr_c[slot, 0], fr_c[slot, 1], fr_c[slot, 2])
            best_k = -1
            best_change = math.inf
            b1 = Z3
            b2 = Z3
            b_len = 0.0
            sliding = n_w > 1 and (obj_kind[o] == CYLINDER or obj_kind[o] == TORUS)
            if sliding and cand.shape[0] > 0:
                best_k, b1, b2, b_len = _pick_sliding(
                    slot, o, i, start, end, path, world, c_pt, f_has, f_pt, fr_r, c, w0, wr_obj,
                    obj_kind, obj_size, obj_axis, obj_sign, memo_x, memo_y, memo_n, result, cand)
                end = start  # done: the plain loop below runs no piece
            for k in range(start, end):
                ok, a, b, pa, pb = _piece(k, path, world, c_pt, fr_r, slot, c, w0, wr_obj)
                if not ok:
                    continue
                code, r1, r2, wl = _wrap_memo(slot, pa, pb, o, n_w == 1, wr_method[w0 + slot],
                                              obj_kind, obj_size, obj_axis, obj_sign, work, fan,
                                              memo_x, memo_y, memo_n)
                result[i] = code
                if code == MANDATORY_WRAP or code == WRAPPED:
                    w1 = _from_frame(fr_r, slot, c, r1)
                    w2 = _from_frame(fr_r, slot, c, r2)
                    if code == MANDATORY_WRAP:
                        best_k, b1, b2, b_len = k, w1, w2, wl
                        break
                    ga = _ground(a, world, c_pt, f_has, f_pt)
                    gb = _ground(b, world, c_pt, f_has, f_pt)
                    change = (_norm(_sub(ga, w1)) + wl + _norm(_sub(gb, w2))
                              - _norm(_sub(ga, gb)))
                    if change < best_change:
                        best_k, b1, b2, b_len = k, w1, w2, wl
                        best_change = change
            if best_k >= 0:
                c_pt[slot, 0, 0], c_pt[slot, 0, 1], c_pt[slot, 0, 2] = b1
                c_pt[slot, 1, 0], c_pt[slot, 1, 1], c_pt[slot, 1, 2] = b2
                c_len[slot] = b_len
                for k in range(n_path - 1, best_k, -1):
                    path[k + 2] = path[k]
                path[best_k + 1] = -(2 * slot) - 1
                path[best_k + 2] = -(2 * slot + 1) - 1
                n_path += 2
        length = _total(path, n_path, world, c_pt, c_len, f_has, f_pt, w0, wr_obj)
        if abs(length - last) < PATH_TOLERANCE:
            break
        last = length
        if kk == 0 and n_w > 1 and result[0] == NO_WRAP and result[1] == INSIDE_RADIUS:
            order[0], order[1] = 1, 0
            n_path = _drop_slot(path, n_path, 0)
    return n_path


@_jit
def _entry_segment(e, p0, pt_seg, w0, wr_obj, obj_seg):
    if e >= 0:
        return pt_seg[p0 + e]
    return obj_seg[wr_obj[w0 + _slot(e)]]


@_jit
def _point_jacobian(e, n, s, x, rot, wj, vj, mv_jac, p0, pt_mv, rigid, out):
    """out (3, n_dof): velocity of entry ``e`` at ``x`` per qdot (a moving point slides too).

    Without ``rigid`` only the sliding of a moving point (zero for other entries): the
    velocity relative to its segment.
    """
    n_dof = out.shape[1]
    mv = pt_mv[p0 + e] if e >= 0 else -1
    for j in range(n_dof):
        if rigid:
            w0_, w1_, w2_ = wj[n, s, 0, j], wj[n, s, 1, j], wj[n, s, 2, j]
            out[0, j] = w1_ * x[2] - w2_ * x[1] + vj[n, s, 0, j]
            out[1, j] = w2_ * x[0] - w0_ * x[2] + vj[n, s, 1, j]
            out[2, j] = w0_ * x[1] - w1_ * x[0] + vj[n, s, 2, j]
        else:
            out[0, j] = 0.0
            out[1, j] = 0.0
            out[2, j] = 0.0
        if mv >= 0:
            for i in range(3):
                out[i, j] += (rot[n, s, i, 0] * mv_jac[n, mv, 0, j]
                              + rot[n, s, i, 1] * mv_jac[n, mv, 1, j]
                              + rot[n, s, i, 2] * mv_jac[n, mv, 2, j])


@_jit
def _arms(m, n, path, n_path, world, c_pt, f_has, f_pt, rot, wj, vj, mv_jac, pt0, pt_seg, pt_mv,
          wr0, wr_obj, obj_seg, ja, jb, out_arm):
    """The reference ``_one``'s moment arms (OpenSim's ``computeMomentArm``): out_arm[n, m]."""
    p0, w0 = pt0[m], wr0[m]
    n_dof = out_arm.shape[2]
    for j in range(n_dof):
        out_arm[n, m, j] = 0.0
    for k in range(n_path - 1):
        a, b = path[k], path[k + 1]
        sa = _entry_segment(a, p0, pt_seg, w0, wr_obj, obj_seg)
        sb = _entry_segment(b, p0, pt_seg, w0, wr_obj, obj_seg)
        mov = (a >= 0 and pt_mv[p0 + a] >= 0) or (b >= 0 and pt_mv[p0 + b] >= 0)
        if sa == sb and not mov:
            continue  # rigid: no length change (OpenSim skips these pieces too)
        # a piece with both ends on one segment changes length only by a moving point's
        # sliding: the segment's own motion is left out (with OpenSim's cached direction
        # ``u`` and the current contact point it would not cancel exactly)
        rigid = sa != sb
        xa = _where(a, world, c_pt)
        xb = _where(b, world, c_pt)
        d = _sub(_ground(b, world, c_pt, f_has, f_pt), _ground(a, world, c_pt, f_has, f_pt))
        dn = _norm(d)
        if dn < 1e-300:
            for j in range(n_dof):
                out_arm[n, m, j] = math.nan
            continue
        u = (d[0] / dn, d[1] / dn, d[2] / dn)
        _point_jacobian(a, n, sa, xa, rot, wj, vj, mv_jac, p0, pt_mv, rigid, ja)
        _point_jacobian(b, n, sb, xb, rot, wj, vj, mv_jac, p0, pt_mv, rigid, jb)
        for j in range(n_dof):
            out_arm[n, m, j] -= (u[0] * (jb[0, j] - ja[0, j]) + u[1] * (jb[1, j] - ja[1, j])
                                 + u[2] * (jb[2, j] - ja[2, j]))


@_jit
def _pulls(m, n, path, n_path, world, c_pt, f_has, f_pt, seg_on, pt0, pt_seg, wr0, wr_obj, obj_seg,
           out_pull):
    """The reference ``_pulls``: force and moment (world origin) per unit tension, in
    out_pull[n, m]."""
    p0, w0 = pt0[m], wr0[m]
    for i in range(6):
        out_pull[n, m, i] = 0.0
    for k in range(n_path - 1):
        a, b = path[k], path[k + 1]
        if a < 0 and b < 0 and _slot(a) == _slot(b):
            continue  # the surface piece: its ends pull through the straight pieces
        in_a = seg_on[_entry_segment(a, p0, pt_seg, w0, wr_obj, obj_seg)]
        in_b = seg_on[_entry_segment(b, p0, pt_seg, w0, wr_obj, obj_seg)]
        if in_a == in_b:
            continue
        d = _sub(_ground(b, world, c_pt, f_has, f_pt), _ground(a, world, c_pt, f_has, f_pt))
        dn = _norm(d)
        u = (d[0] / dn, d[1] / dn, d[2] / dn) if dn > 0 else (math.nan, math.nan, math.nan)
        if in_a:
            at, pull = _where(a, world, c_pt), u
        else:
            at, pull = _where(b, world, c_pt), (-u[0], -u[1], -u[2])
        mo = _cross(at, pull)
        for i in range(3):
            out_pull[n, m, i] += pull[i]
            out_pull[n, m, 3 + i] += mo[i]


@_jit
def _poses(start, stop, step, mode, rot, trans, wj, vj, q, mv_loc, mv_jac, seg_on, pt0, pt_seg,
           pt_local, pt_cc, pt_lo, pt_hi, pt_mv, wr0, wr_obj, wr_lo, wr_hi, wr_method, obj_kind,
           obj_seg, obj_rot, obj_trans, obj_size, obj_axis, obj_sign, obj_active, out_len,
           out_arm, out_pull, world, active, path, c_pt, c_len, f_has, f_pt, fr_r, fr_c, order,
           result, work, fan, ja, jb):
    """Every muscle of the set at poses ``start:stop:step``, one pose after the other.

    :func:`_poses_memo` without its memo and without the sliding's differences (the
    moving points' sliding, if any, is in ``mv_jac``).
    """
    _poses_memo(start, stop, step, mode, rot, trans, wj, vj, q, mv_loc, mv_jac, seg_on, pt0,
                pt_seg, pt_local, pt_cc, pt_lo, pt_hi, pt_mv, wr0, wr_obj, wr_lo, wr_hi,
                wr_method, obj_kind, obj_seg, obj_rot, obj_trans, obj_size, obj_axis, obj_sign,
                obj_active, out_len, out_arm, out_pull, world, active, path, c_pt, c_len, f_has,
                f_pt, fr_r, fr_c, order, result, work, fan, ja, jb, c_pt[:, :0], c_pt[:, :0],
                order[:0], c_pt[:0, 0], order[:0], f_has[:, :0], mv_jac[:0])


@_jit
def _poses_memo(start, stop, step, mode, rot, trans, wj, vj, q, mv_loc, mv_jac, seg_on, pt0,
                pt_seg, pt_local, pt_cc, pt_lo, pt_hi, pt_mv, wr0, wr_obj, wr_lo, wr_hi,
                wr_method, obj_kind, obj_seg, obj_rot, obj_trans, obj_size, obj_axis, obj_sign,
                obj_active, out_len, out_arm, out_pull, world, active, path, c_pt, c_len, f_has,
                f_pt, fr_r, fr_c, order, result, work, fan, ja, jb, memo_x, memo_y, memo_n,
                cand, sl_dof, sl_mask, mv_loc_sl):
    """:func:`_poses` with the wrap answers remembered per muscle and pose (:func:`_wrap_memo`)
    and the sliding of the moving points beside a wrap differentiated through the wraps.

    In mode ARMS, muscle ``m`` with ``sl_mask[m, s]`` gets ``-(L+ - L-) / (2 SLIDE_STEP)``
    added to its moment arm about dof ``sl_dof[s]``, ``L+-`` its lengths with the moving
    points at ``mv_loc_sl[2 s]`` and ``mv_loc_sl[2 s + 1]`` (n, n_mv, 3; the coordinates
    that dof drives moved by ``+-SLIDE_STEP``) and the segments held; their sliding is
    then left out of ``mv_jac``. The three paths share the memo.
    """
    n_sl = sl_dof.shape[0]
    for n in range(start, stop, step):
        for m in range(pt0.shape[0] - 1):
            for i in range(memo_n.shape[0]):
                memo_n[i] = 0
            n_path = _build_path(m, n, rot, trans, q, mv_loc, pt0, pt_seg, pt_local, pt_cc, pt_lo,
                                 pt_hi, pt_mv, wr0, wr_obj, wr_lo, wr_hi, wr_method, obj_kind,
                                 obj_seg, obj_rot, obj_trans, obj_size, obj_axis, obj_sign,
                                 obj_active, world, active, path, c_pt, c_len, f_has, f_pt, fr_r,
                                 fr_c, order, result, work, fan, memo_x, memo_y, memo_n, cand)
            out_len[n, m] = _total(path, n_path, world, c_pt, c_len, f_has, f_pt, wr0[m], wr_obj)
            if mode == ARMS:
                _arms(m, n, path, n_path, world, c_pt, f_has, f_pt, rot, wj, vj, mv_jac, pt0,
                      pt_seg, pt_mv, wr0, wr_obj, obj_seg, ja, jb, out_arm)
                for s in range(n_sl):
                    if not sl_mask[m, s]:
                        continue
                    lp = _frozen_length(m, n, rot, trans, q, mv_loc_sl[2 * s], pt0, pt_seg,
                                        pt_local, pt_cc, pt_lo, pt_hi, pt_mv, wr0, wr_obj, wr_lo,
                                        wr_hi, wr_method, obj_kind, obj_seg, obj_rot, obj_trans,
                                        obj_size, obj_axis, obj_sign, obj_active, world, active,
                                        path, c_pt, c_len, f_has, f_pt, fr_r, fr_c, order,
                                        result, work, fan, memo_x, memo_y, memo_n, cand)
                    lm = _frozen_length(m, n, rot, trans, q, mv_loc_sl[2 * s + 1], pt0, pt_seg,
                                        pt_local, pt_cc, pt_lo, pt_hi, pt_mv, wr0, wr_obj, wr_lo,
                                        wr_hi, wr_method, obj_kind, obj_seg, obj_rot, obj_trans,
                                        obj_size, obj_axis, obj_sign, obj_active, world, active,
                                        path, c_pt, c_len, f_has, f_pt, fr_r, fr_c, order,
                                        result, work, fan, memo_x, memo_y, memo_n, cand)
                    out_arm[n, m, sl_dof[s]] -= (lp - lm) / (2 * SLIDE_STEP)
            elif mode == PULLS:
                _pulls(m, n, path, n_path, world, c_pt, f_has, f_pt, seg_on, pt0, pt_seg, wr0,
                       wr_obj, obj_seg, out_pull)


@_jit
def _frozen_length(m, n, rot, trans, q, mv_loc, pt0, pt_seg, pt_local, pt_cc, pt_lo, pt_hi, pt_mv,
                   wr0, wr_obj, wr_lo, wr_hi, wr_method, obj_kind, obj_seg, obj_rot, obj_trans,
                   obj_size, obj_axis, obj_sign, obj_active, world, active, path, c_pt, c_len,
                   f_has, f_pt, fr_r, fr_c, order, result, work, fan, memo_x, memo_y, memo_n,
                   cand):
    """Muscle ``m``'s length at pose ``n`` with its moving points at ``mv_loc`` (m)."""
    n_path = _build_path(m, n, rot, trans, q, mv_loc, pt0, pt_seg, pt_local, pt_cc, pt_lo, pt_hi,
                         pt_mv, wr0, wr_obj, wr_lo, wr_hi, wr_method, obj_kind, obj_seg, obj_rot,
                         obj_trans, obj_size, obj_axis, obj_sign, obj_active, world, active, path,
                         c_pt, c_len, f_has, f_pt, fr_r, fr_c, order, result, work, fan, memo_x,
                         memo_y, memo_n, cand)
    return _total(path, n_path, world, c_pt, c_len, f_has, f_pt, wr0[m], wr_obj)


def _osim_paths(mode, rot, trans, wj, vj, q, mv_loc, mv_jac, seg_on, pt0, pt_seg, pt_local, pt_cc,
                pt_lo, pt_hi, pt_mv, wr0, wr_obj, wr_lo, wr_hi, wr_method, obj_kind, obj_seg,
                obj_rot, obj_trans, obj_size, obj_axis, obj_sign, obj_active, out_len, out_arm,
                out_pull, sl_dof, sl_mask, mv_loc_sl, memo_cap):
    """Lengths, and moment arms (``mode`` ARMS) or wrenches (PULLS), pose by pose.

    Shapes: rot (N, n_seg, 3, 3), trans (N, n_seg, 3), wj/vj (N, n_seg, 3, n_dof), q
    (N, n_all), mv_loc (N, n_mv, 3) and mv_jac (N, n_mv, 3, n_dof) the moving points'
    segment-frame locations and their derivatives; out_len (N, n_m), out_arm (N, n_m,
    n_dof), out_pull (N, n_m, 6) (unused outputs may have a leading size 1). The sliding
    beside a wrap (:func:`_poses_memo`): sl_dof (n_sl,), sl_mask (n_m, n_sl), mv_loc_sl
    (2 n_sl, N, n_mv, 3) (n_sl may be 0). ``memo_cap``: the wrap memo holds that many
    answers per path wrap and piece of the longest path (0: no memo). Poses run in
    blocks, in parallel in the prange variant; each pose is independent.
    """
    n_pose = rot.shape[0]
    n_dof = wj.shape[3]
    max_pt = 1
    for m in range(pt0.shape[0] - 1):
        max_pt = max(max_pt, pt0[m + 1] - pt0[m])
    max_w = 1
    for m in range(wr0.shape[0] - 1):
        max_w = max(max_w, wr0[m + 1] - wr0[m])
    # blocks of about 64 poses, and at least 16 of them (when there are as many poses)
    # so that small batches still spread over the threads
    n_block = min(n_pose, max(16, (n_pose + 63) // 64))
    # room for every piece of a path a few times over: its passes, and the sliding's paths
    cap = memo_cap * (max_pt + 2 * max_w)
    for bl in prange(n_block):
        world = np.empty((max_pt, 3))
        active = np.empty(max_pt, np.bool_)
        path = np.empty(max_pt + 2 * max_w, np.int64)
        c_pt = np.empty((max_w, 2, 3))
        c_len = np.empty(max_w)
        f_has = np.empty((max_w, 2), np.bool_)
        f_pt = np.empty((max_w, 2, 3))
        fr_r = np.empty((max_w, 3, 3))
        fr_c = np.empty((max_w, 3))
        order = np.empty(max_w, np.int64)
        result = np.empty(max_w, np.int64)
        work = np.empty((3, 4, 4))
        fan = np.empty(FAN_ROWS * FAN_SAMPLES)
        ja = np.empty((3, n_dof))
        jb = np.empty((3, n_dof))
        memo_x = np.empty((max_w, cap, 6))
        memo_y = np.empty((max_w, cap, 8))
        memo_n = np.zeros(max_w, np.int64)
        cand = np.empty((max_pt + 2 * max_w if memo_cap > 0 else 0, CAND_COLS))
        # Block ``bl`` takes every ``n_block``-th pose from ``bl`` on: neighbouring poses
        # (a grid row) cost alike, and the threads, each given a run of blocks, get the
        # same mix of them. One call per block: calls from this function count references
        # to every array they pass.
        _poses_memo(bl, n_pose, n_block, mode, rot, trans, wj, vj, q, mv_loc, mv_jac, seg_on, pt0,
                    pt_seg, pt_local, pt_cc, pt_lo, pt_hi, pt_mv, wr0, wr_obj, wr_lo, wr_hi,
                    wr_method, obj_kind, obj_seg, obj_rot, obj_trans, obj_size, obj_axis,
                    obj_sign, obj_active, out_len, out_arm, out_pull, world, active, path, c_pt,
                    c_len, f_has, f_pt, fr_r, fr_c, order, result, work, fan, ja, jb, memo_x,
                    memo_y, memo_n, cand, sl_dof, sl_mask, mv_loc_sl)


_osim_paths_serial, _osim_paths_parallel = serial_and_parallel(_osim_paths)


def osim_paths(mode, rot, *args, parallel=None):
    """Run :func:`_osim_paths`, in parallel from :data:`PARALLEL_MIN_POSES` poses (or as told)."""
    if parallel is None:
        parallel = rot.shape[0] >= PARALLEL_MIN_POSES
    (_osim_paths_parallel if parallel else _osim_paths_serial)(mode, rot, *args)

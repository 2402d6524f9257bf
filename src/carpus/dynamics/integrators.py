"""Compiled ODE integrators: explicit Dormand-Prince 5(4) and 8(5,3), implicit Radau IIA
order 5, and fixed-step semi-implicit Euler.

One place for the integrators of carpus. Both are numba functions that take the
right-hand side as an argument, so every model's compiled ``rhs`` can use them::

    status, n_steps, n_rejected, n_rhs, t_reached = dopri5(
        rhs, data, y0, t_out, breakpoints, rtol, atol, h0, max_step, max_steps, out, y_end,
        detect_stiffness=True, fixed_step=False)
    status, n_steps, n_rejected, n_rhs, t_reached = radau5(
        rhs, data, y0, t_out, breakpoints, rtol, atol, h0, max_step, max_steps, out, y_end,
        fixed_step=False)

The right-hand side is a numba-compiled function ``rhs(t, y, dy, data) -> int``: it
writes dy/dt into ``dy`` (n,) and returns 0, or a nonzero code when it cannot be
evaluated. A failed evaluation inside a trial step rejects the step and retries a
quarter of it (a trial state may leave the model's domain, e.g. a fibre shorter than
its pennation height, where the accepted states do not); the integration stops with
status 1 when the step size underflows that way, or at once with ``fixed_step``, or
when the evaluation at an accepted state fails. ``data`` is any tuple of arrays,
passed through untouched. The integrators are compiled once per ``rhs`` (plain
``@numba.njit``: numba would write a new cache entry per process for functions taking a
dispatcher argument); every helper that does not take ``rhs`` is cached.

Common arguments
----------------
y0 : (n,)
    State at ``t_out[0]``.
t_out : (n_t,) s
    Strictly increasing output times; the integration runs from ``t_out[0]`` to
    ``t_out[-1]`` and ``out`` (n_t, n) receives the dense output at these times.
breakpoints : (n_b,) s
    Sorted times at which the right-hand side is discontinuous (control steps,
    stimulation edges). No step crosses one: a step ends exactly on it and the next one
    starts there afresh. Inside a step, the stages that fall on the step's ends are
    evaluated one floating-point number inside the step (``nextafter``), so a rhs that
    switches at ``t >= t_b`` (or at ``t > t_b``) sees the branch of the step it belongs
    to. Breakpoints outside ``(t_out[0], t_out[-1])`` are ignored.
rtol : float; atol : (n,)
    Error per component ``err_i / (atol_i + rtol max(|y_i|, |y_new_i|))``, RMS over the
    components (Hairer, Norsett & Wanner 1993, II.4), accepted when <= 1.
h0 : float
    s; first step, ``<= 0``: Hairer's automatic choice (HNW 1993, II.4, "starting step
    size").
max_step : float
    s; ``<= 0``: no limit other than the span.
max_steps : int
    Cap on attempted (accepted + rejected) steps.
out : (n_t, n); y_end : (n,)
    Filled in place: ``out`` is set to NaN first, then each row reached is written;
    ``y_end`` is the state at ``t_reached`` (the last accepted time).
fixed_step : bool
    Steps of ``h0`` (or ``max_step`` when ``h0 <= 0``) without error control, shortened
    only at breakpoints and at the end (for convergence studies). For Radau the
    tolerances then only set the stopping test of the Newton iteration, so give tight
    ones (e.g. ``rtol = 1e-13``).

Semi-implicit Euler
-------------------
:func:`semi_implicit_euler` is MuJoCo's ``Euler`` integrator (velocities first, from the
accelerations at the step's start; positions from the new velocities): fixed steps, one
evaluation each, first order, symplectic. It takes ``(rhs, data, y0, t_out,
breakpoints, h, n_pos, max_steps, out, y_end)``.

Returns ``(status, n_steps, n_rejected, n_rhs, t_reached)``; status codes are the
``STATUS_*`` constants, described in :data:`STATUS_MESSAGES`.

The kernels do not validate their input (the Python wrappers and settings records do):
``atol_i > 0`` and ``rtol > 0`` are required, and arrays are float64, 1-D except ``out``.
Pass every argument explicitly, with the same types (e.g. Python ``bool`` for the flags,
int64 ``max_steps``), so that all callers share one compiled specialisation per ``rhs``:
compiling costs about 3.5 s (dopri5) and 7 s (radau5) of CPU time per right-hand side
and process.

Dormand-Prince 5(4)
-------------------
Dormand & Prince (1980) with the FSAL property, the free 4th-order continuous extension
of Shampine (1986) (as in scipy's ``RK45``), the step-size controller with Lund
stabilisation (beta = 0.04) and the stiffness detection of Hairer's DOPRI5 (HNW 1993,
II.4 and IV.2): after each accepted step ``h |f(y7) - f(y6)| / |y7 - y6|`` (both stages
at ``t + h``) estimates ``h |lambda|``; when it exceeds 3.25 on 15 accepted steps
without 6 consecutive non-stiff ones in between, the integration stops with status 4.
Departure: DOPRI5 tests only every 1000th step until it first sees stiffness; here every
accepted step is tested (one pass over the state).

Radau IIA of order 5
--------------------
The 3-stage collocation method of Hairer & Wanner's RADAU5 (HW 1996, IV.8): simplified
Newton iteration on the collocation system with a forward-difference Jacobian
(increments ``sqrt(eps max(1e-5, |y_i|))``, computed in the kernel), decoupled by the
eigen-decomposition of ``A^-1`` into one real n x n system ``(gamma/h I - J)`` and one
complex n x n system ``((alpha - i beta)/h I - J)``, each LU-factored (partial
pivoting, carpus's own kernel) once per Jacobian and step size; starting values from
the previous step's collocation polynomial; the embedded 3rd-order error estimate
filtered by ``(gamma/h I - J)^-1`` (with the refined estimate after a rejection);
Gustafsson's predictive step-size controller; the Jacobian kept across steps while
Newton converges fast (contraction rate <= 1e-3 or at most 2 iterations), and the LU
kept while the step size would change by a factor in [1, 1.2]. Dense output is the
collocation polynomial (local error O(h^4)). The transformation matrices, the error
weights and the interpolation matrix are computed at import from the Butcher tableau
(the tests compare them with Hairer's closed forms).
Departures: the tolerances are used as given (RADAU5 maps them to
``0.1 rtol^(2/3)``); the Newton tolerance is ``max(10 eps / rtol, min(0.03, sqrt(rtol)))``
as in scipy's ``Radau``; the Newton iteration always takes at least two iterations (so
that its contraction rate is measured); a failed Newton iteration first refreshes the
Jacobian, then halves the step; 30 failures in a row stop with status 5.

References
----------
Dormand, J. R. & Prince, P. J. (1980) J Comput Appl Math 6:19-26.
Shampine, L. F. (1986) Math Comp 46:135-150.
Hairer, E., Norsett, S. P. & Wanner, G. (1993) Solving ODEs I, 2nd ed., Springer.
Hairer, E. & Wanner, G. (1996) Solving ODEs II, 2nd ed., Springer.
"""

from __future__ import annotations

import inspect
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numba
import numpy as np
from numpy.typing import NDArray

from carpus._deprecated import renamed
from carpus._readonly import frozen
from carpus.dynamics import _dop853_tableau as _tab8
from carpus.errors import CarpusError, SpecError

__all__ = [
    "STATUS_MESSAGES",
    "BoundIntegrators",
    "bind",
    "STATUS_NEWTON_FAILED",
    "STATUS_OK",
    "STATUS_RHS_FAILED",
    "STATUS_STEP_UNDERFLOW",
    "STATUS_STIFF",
    "STATUS_TOO_MANY_STEPS",
    "ExplicitSettings",
    "ImplicitSettings",
    "INTEGRATOR_NAMES",
    "SemiImplicitSettings",
    "semi_implicit_euler",
    "settings_for",
    "IntegrationResult",
    "dop853",
    "dopri5",
    "integrator_function",
    "radau5",
    "solve_ivp_compiled",
]

FloatArray = NDArray[np.float64]

STATUS_OK = 0
STATUS_RHS_FAILED = 1
STATUS_STEP_UNDERFLOW = 2
STATUS_TOO_MANY_STEPS = 3
STATUS_STIFF = 4
STATUS_NEWTON_FAILED = 5

#: Integrator status code -> message.
STATUS_MESSAGES: dict[int, str] = {
    STATUS_OK: "ok",
    STATUS_RHS_FAILED: "the right-hand side could not be evaluated (it returned a nonzero code)",
    STATUS_STEP_UNDERFLOW: "step size underflow (the solution became non-finite, or the "
                           "problem is too stiff or singular)",
    STATUS_TOO_MANY_STEPS: "too many steps (max_steps reached)",
    STATUS_STIFF: "the problem is stiff: the explicit method is stability-limited; use the "
                  "implicit integrator (ImplicitSettings, radau5)",
    STATUS_NEWTON_FAILED: "the Newton iteration of the implicit method failed repeatedly",
}

_EPS = float(np.finfo(np.float64).eps)

# ----------------------------------------------------------------------------- Dormand-Prince
_DP_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_DP_A = np.array([
    [0, 0, 0, 0, 0, 0],
    [1 / 5, 0, 0, 0, 0, 0],
    [3 / 40, 9 / 40, 0, 0, 0, 0],
    [44 / 45, -56 / 15, 32 / 9, 0, 0, 0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0],
    [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
], dtype=np.float64)
_DP_B = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0])
# 5th minus 4th order weights (stage 7 is f(t + h, y_new), FSAL)
_DP_E = np.array([71 / 57600, 0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])
# Shampine's continuous extension: y(t + th h) = y + h sum_r K_r sum_k P[r, k] th^(k+1)
_DP_P = np.array([
    [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0, 0, 0, 0],
    [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
], dtype=np.float64)


# ----------------------------------------------------------------------------- DOP853
_H8_A = np.ascontiguousarray(_tab8.A)
_H8_C = np.ascontiguousarray(_tab8.C)
_H8_E5 = np.ascontiguousarray(_tab8.E5)
_H8_E3 = np.ascontiguousarray(_tab8.E3)
_H8_D = np.ascontiguousarray(_tab8.D)


# ----------------------------------------------------------------------------- Radau IIA
def _radau_constants() -> dict[str, Any]:
    """Tableau, eigen-decomposition of A^-1, embedded error weights and interpolation.

    Radau IIA, s = 3 (HW 1996, Table IV.5.6). ``A^-1 = T diag(gamma, [[alpha, beta],
    [-beta, alpha]]) T^-1``; the embedded method ``y_hat = y0 + h (gamma0 f(t0, y0) +
    sum_i b_hat_i f(Y_i))`` with ``gamma0 = 1/gamma`` has order 3 (HW 1996, IV.8, eq. 8.19),
    so ``y_hat - y1 = gamma0 (h f0 + sum_j e_j Z_j)`` with ``e = gamma A^-T (b_hat - b)``.
    The collocation polynomial is ``y0 + sum_k Q_k theta^k`` (k = 1..3), ``Q = PI Z``.
    """
    s6 = math.sqrt(6.0)
    a = np.array([
        [(88 - 7 * s6) / 360, (296 - 169 * s6) / 1800, (-2 + 3 * s6) / 225],
        [(296 + 169 * s6) / 1800, (88 + 7 * s6) / 360, (-2 - 3 * s6) / 225],
        [(16 - s6) / 36, (16 + s6) / 36, 1 / 9],
    ])
    c = np.array([(4 - s6) / 10, (4 + s6) / 10, 1.0])
    a_inv = np.linalg.inv(a)
    lam, vec = np.linalg.eig(a_inv)
    ir = int(np.argmin(np.abs(lam.imag)))
    ic = int(np.argmax(lam.imag))
    gamma = float(lam[ir].real)
    alpha = float(lam[ic].real)
    beta = float(lam[ic].imag)
    v_r = vec[:, ir] / vec[2, ir]  # scaled so that the last row of T is (1, 1, 0)
    v_c = vec[:, ic] / vec[2, ic]
    t = np.column_stack([v_r.real, v_c.real, v_c.imag])
    ti = np.linalg.inv(t)
    b = a[2]
    vander = np.vstack([c ** 0, c, c ** 2])
    b_hat = np.linalg.solve(vander, np.array([1.0 - 1.0 / gamma, 0.5, 1.0 / 3.0]))
    e = gamma * (a_inv.T @ (b_hat - b))
    pi = np.linalg.inv(c[:, None] ** np.arange(1, 4)[None, :])
    return {"A": a, "C": c, "gamma": gamma, "alpha": alpha, "beta": beta, "T": t, "TI": ti,
            "E": e, "PI": pi}


_RADAU = _radau_constants()
_RA_C = np.ascontiguousarray(_RADAU["C"])
_RA_T = np.ascontiguousarray(_RADAU["T"])
_RA_TI = np.ascontiguousarray(_RADAU["TI"])
_RA_E = np.ascontiguousarray(_RADAU["E"])
_RA_PI = np.ascontiguousarray(_RADAU["PI"])
_RA_GAMMA = _RADAU["gamma"]
_RA_ALPHA = _RADAU["alpha"]
_RA_BETA = _RADAU["beta"]
_NEWTON_MAXITER = 7
_NEWTON_MAXITER_FIXED = 20
_MAX_NEWTON_FAILURES = 30


# ----------------------------------------------------------------------------- helpers (cached)
@numba.njit(cache=True)
def _scaled_rms(err: Any, y: Any, y_new: Any, atol: Any, rtol: float) -> float:  # pragma: no cover
    """RMS of ``err_i / (atol_i + rtol max(|y_i|, |y_new_i|))``."""
    n = err.shape[0]
    s = 0.0
    for i in range(n):
        sc = atol[i] + rtol * max(abs(y[i]), abs(y_new[i]))
        q = err[i] / sc
        s += q * q
    return math.sqrt(s / n)


@numba.njit(cache=True)
def _all_finite(x: Any) -> bool:  # pragma: no cover
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
    return True


@numba.njit(cache=True)
def _clamp(ts: float, lo: float, hi: float) -> float:  # pragma: no cover
    if ts < lo:
        return lo
    if ts > hi:
        return hi
    return ts


@numba.njit(cache=True)
def _lu_factor(a: Any, piv: Any) -> int:  # pragma: no cover
    """In-place LU with partial pivoting of a square real or complex matrix; 1 if singular."""
    n = a.shape[0]
    for k in range(n):
        p = k
        amax = abs(a[k, k])
        for i in range(k + 1, n):
            v = abs(a[i, k])
            if v > amax:
                amax = v
                p = i
        piv[k] = p
        if amax == 0.0 or not math.isfinite(amax):
            return 1
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            m = a[i, k] * inv
            a[i, k] = m
            if m != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= m * a[k, j]
    return 0


@numba.njit(cache=True)
def _lu_solve(lu: Any, piv: Any, b: Any) -> None:  # pragma: no cover
    """Solve ``A x = b`` in place from :func:`_lu_factor`'s output."""
    n = lu.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= lu[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= lu[i, j] * b[j]
        b[i] = s / lu[i, i]


@numba.njit(cache=True)
def _radau_matrices(jac: Any, h: float, lu_r: Any, piv_r: Any, lu_c: Any,
                    piv_c: Any) -> int:  # pragma: no cover
    """Factor ``gamma/h I - J`` and ``(alpha - i beta)/h I - J``; nonzero if singular."""
    n = jac.shape[0]
    fr = _RA_GAMMA / h
    fc = complex(_RA_ALPHA / h, -_RA_BETA / h)
    for i in range(n):
        for j in range(n):
            lu_r[i, j] = -jac[i, j]
            lu_c[i, j] = -jac[i, j]
        lu_r[i, i] += fr
        lu_c[i, i] += fc
    return _lu_factor(lu_r, piv_r) + _lu_factor(lu_c, piv_c)


@numba.njit(cache=True)
def _next_stop(t: float, t_end: float, breakpoints: Any, ib: int) -> tuple[float, bool]:  # pragma: no cover
    if ib < breakpoints.shape[0] and breakpoints[ib] < t_end:
        return breakpoints[ib], True
    return t_end, False


@numba.njit(cache=True)
def _skip_breakpoints(t: float, breakpoints: Any, ib: int) -> int:  # pragma: no cover
    while ib < breakpoints.shape[0] and breakpoints[ib] <= t:
        ib += 1
    return ib


# ----------------------------------------------------------------------------- helpers (with rhs)
@numba.njit
def _initial_step(rhs: Any, data: Any, t: float, y: Any, f0: Any, inv_order: float, rtol: float,
                  atol: Any, h_max: float, t_hi: float, ytmp: Any, ftmp: Any) -> float:  # pragma: no cover
    """Hairer's starting step (HNW 1993, II.4): ``h ~ (0.01 / max(|f|, |f'|))^(1/order)``.

    ``inv_order`` is 1/order as a float (one compiled specialisation for both methods).
    """
    n = y.shape[0]
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sk = atol[i] + rtol * abs(y[i])
        d0 += (y[i] / sk) ** 2
        d1 += (f0[i] / sk) ** 2
    d0 = math.sqrt(d0 / n)
    d1 = math.sqrt(d1 / n)
    h = 1e-6 if (d0 < 1e-10 or d1 < 1e-10) else 0.01 * d0 / d1
    h = min(h, h_max)
    for i in range(n):
        ytmp[i] = y[i] + h * f0[i]
    if rhs(min(t + h, t_hi), ytmp, ftmp, data) != 0 or not _all_finite(ftmp):
        return 0.01 * h
    d2 = 0.0
    for i in range(n):
        sk = atol[i] + rtol * abs(y[i])
        d2 += ((ftmp[i] - f0[i]) / sk) ** 2
    d2 = math.sqrt(d2 / n) / h
    der = max(d1, d2)
    h1 = max(1e-6, 1e-3 * h) if der <= 1e-15 else (0.01 / der) ** inv_order
    return min(100.0 * h, h1, h_max)


@numba.njit
def _fd_jacobian(rhs: Any, data: Any, t: float, y: Any, f0: Any, jac: Any, ytmp: Any,
                 ftmp: Any) -> int:  # pragma: no cover
    """Forward differences, column j with increment ``sqrt(eps max(1e-5, |y_j|))``."""
    n = y.shape[0]
    for j in range(n):
        ytmp[j] = y[j]
    for j in range(n):
        ytmp[j] = y[j] + math.sqrt(_EPS * max(1e-5, abs(y[j])))
        if ytmp[j] == y[j]:  # |y_j| > ~1e15: the absolute increment is below one ulp
            ytmp[j] = y[j] + abs(y[j]) * 1.5e-8
        delta = ytmp[j] - y[j]
        st = rhs(t, ytmp, ftmp, data)
        ytmp[j] = y[j]
        if st != 0:
            return st
        for i in range(n):
            jac[i, j] = (ftmp[i] - f0[i]) / delta
    return 0


# ----------------------------------------------------------------------------- kernel pieces (cached)
# The integrators below take ``rhs`` and are compiled once per right-hand side; all their
# arithmetic lives in these cached pieces, so that the per-rhs compilation stays short.
@numba.njit(cache=True)
def _up(x: float) -> float:  # pragma: no cover
    return np.nextafter(x, np.inf)


@numba.njit(cache=True)
def _down(x: float) -> float:  # pragma: no cover
    return np.nextafter(x, -np.inf)


@numba.njit(cache=True)
def _start(y0: Any, out: Any, y_end: Any) -> None:  # pragma: no cover
    out[:, :] = np.nan
    for c in range(y0.shape[0]):
        out[0, c] = y0[c]
        y_end[c] = y0[c]


@numba.njit(cache=True)
def _copy(src: Any, dst: Any) -> None:  # pragma: no cover
    for c in range(src.shape[0]):
        dst[c] = src[c]


@numba.njit(cache=True)
def _step_plan(t: float, h: float, t_end: float, breakpoints: Any, ib: int, on_bp: bool,
               max_step: float) -> tuple[float, float, float, float, float, bool, bool, bool]:  # pragma: no cover
    """``(h, h_try, t_new, t_lo, t_hi, last, stop_bp, underflow)`` of the next step.

    A step within 1 % of the next stop (breakpoint or end) is stretched to it (as in
    DOPRI5); stages at the ends of a step adjacent to a breakpoint are evaluated at
    ``t_lo``/``t_hi``, one floating-point number inside the step.
    """
    t_stop, stop_bp = _next_stop(t, t_end, breakpoints, ib)
    if max_step > 0 and h > max_step:
        h = max_step
    h_try = h
    last = False
    if t + 1.01 * h >= t_stop:
        h = t_stop - t
        last = True
    underflow = h <= 16.0 * _EPS * abs(t) or h < 1e-300
    t_new = t_stop if last else t + h
    t_lo = _up(t) if on_bp else t
    t_hi = _down(t_new) if (last and stop_bp) else t_new
    return h, h_try, t_new, t_lo, t_hi, last, stop_bp, underflow


@numba.njit(cache=True)
def _stage_state(a: Any, y: Any, K: Any, s: int, h: float, y_st: Any) -> None:  # pragma: no cover
    """``y_st = y + h sum_{r<s} a_sr K_r`` for the tableau ``a`` (:data:`_DP_A` or
    :data:`_H8_A`; its solution row, 6 or 12, gives ``y_new``)."""
    for c in range(y.shape[0]):
        acc = 0.0
        for r in range(s):
            acc += a[s, r] * K[r, c]
        y_st[c] = y[c] + h * acc


@numba.njit(cache=True)
def _dp_error(y: Any, y_new: Any, K: Any, h: float, atol: Any, rtol: float,
              err: Any) -> float:  # pragma: no cover
    """Scaled RMS of the embedded error ``h sum_r e_r K_r``; inf when non-finite."""
    if not (_all_finite(y_new) and _all_finite(K[6])):
        return np.inf
    for c in range(y.shape[0]):
        e = 0.0
        for r in range(7):
            e += _DP_E[r] * K[r, c]
        err[c] = h * e
    return _scaled_rms(err, y, y_new, atol, rtol)


@numba.njit(cache=True)
def _stiffness(K: Any, fsal: int, y_new: Any, y_last: Any, h: float, limit: float,
               n_stiff: int, n_nonstiff: int) -> tuple[int, int]:  # pragma: no cover
    """Hairer's test on the two stages at ``t + h``: ``h |K[fsal] - K[fsal-1]| /
    |y_new - y_last| > limit`` counts as a stiff step (DOPRI5: 3.25, DOP853: 6.1)."""
    num = 0.0
    den = 0.0
    for c in range(y_new.shape[0]):
        num += (K[fsal, c] - K[fsal - 1, c]) ** 2
        den += (y_new[c] - y_last[c]) ** 2
    if den > 0.0:
        if h * math.sqrt(num / den) > limit:
            return n_stiff + 1, 0
        n_nonstiff += 1
        if n_nonstiff == 6:
            return 0, n_nonstiff
    return n_stiff, n_nonstiff


@numba.njit(cache=True)
def _dp_dense(out: Any, io: int, t_out: Any, t: float, t_new: float, h: float, y: Any,
              K: Any) -> int:  # pragma: no cover
    """Shampine's interpolant at the output times in ``(t, t_new]``; the next row index."""
    n = y.shape[0]
    while io < t_out.shape[0] and t_out[io] <= t_new:
        th = (t_out[io] - t) / h
        for c in range(n):
            acc = 0.0
            for r in range(7):
                acc += K[r, c] * th * (_DP_P[r, 0] + th * (_DP_P[r, 1] + th * (
                    _DP_P[r, 2] + th * _DP_P[r, 3])))
            out[io, c] = y[c] + h * acc
        io += 1
    return io


@numba.njit(cache=True)
def _radau_predict(Q: Any, have_poly: bool, h: float, h_prev: float, Z: Any,
                   W: Any) -> None:  # pragma: no cover
    """Starting values ``Z_i = u(t + c_i h) - y`` from the last collocation polynomial."""
    n = Z.shape[1]
    for i in range(3):
        th = 1.0 + _RA_C[i] * h / h_prev
        for c in range(n):
            if have_poly:
                Z[i, c] = Q[0, c] * (th - 1.0) + Q[1, c] * (th * th - 1.0) + Q[2, c] * (
                    th * th * th - 1.0)
            else:
                Z[i, c] = 0.0
    for i in range(3):
        for c in range(n):
            W[i, c] = _RA_TI[i, 0] * Z[0, c] + _RA_TI[i, 1] * Z[1, c] + _RA_TI[i, 2] * Z[2, c]


@numba.njit(cache=True)
def _radau_increment(F: Any, W: Any, dW: Any, h: float, lu_r: Any, piv_r: Any, lu_c: Any,
                     piv_c: Any, scale: Any, v_r: Any, v_c: Any) -> float:  # pragma: no cover
    """One simplified-Newton increment ``dW`` of the transformed system; its scaled RMS."""
    n = W.shape[1]
    if not (_all_finite(F[0]) and _all_finite(F[1]) and _all_finite(F[2])):
        return np.inf
    fr = _RA_GAMMA / h
    fc = complex(_RA_ALPHA / h, -_RA_BETA / h)
    for c in range(n):
        v_r[c] = (_RA_TI[0, 0] * F[0, c] + _RA_TI[0, 1] * F[1, c] + _RA_TI[0, 2] * F[2, c]
                  - fr * W[0, c])
        v_c[c] = (complex(_RA_TI[1, 0] * F[0, c] + _RA_TI[1, 1] * F[1, c] + _RA_TI[1, 2] * F[2, c],
                          _RA_TI[2, 0] * F[0, c] + _RA_TI[2, 1] * F[1, c] + _RA_TI[2, 2] * F[2, c])
                  - fc * complex(W[1, c], W[2, c]))
    _lu_solve(lu_r, piv_r, v_r)
    _lu_solve(lu_c, piv_c, v_c)
    dw = 0.0
    for c in range(n):
        dW[0, c] = v_r[c]
        dW[1, c] = v_c[c].real
        dW[2, c] = v_c[c].imag
        for i in range(3):
            q = dW[i, c] / scale[c]
            dw += q * q
    dw = math.sqrt(dw / (3 * n))
    return dw if math.isfinite(dw) else np.inf


@numba.njit(cache=True)
def _radau_apply(W: Any, dW: Any, Z: Any) -> None:  # pragma: no cover
    """``W += dW``, ``Z = T W``."""
    n = W.shape[1]
    for i in range(3):
        for c in range(n):
            W[i, c] += dW[i, c]
    for i in range(3):
        for c in range(n):
            Z[i, c] = _RA_T[i, 0] * W[0, c] + _RA_T[i, 1] * W[1, c] + _RA_T[i, 2] * W[2, c]


@numba.njit(cache=True)
def _radau_stage_state(y: Any, Z: Any, i: int, ytmp: Any) -> None:  # pragma: no cover
    for c in range(y.shape[0]):
        ytmp[c] = y[c] + Z[i, c]


@numba.njit(cache=True)
def _radau_error(y: Any, Z: Any, f: Any, h: float, lu_r: Any, piv_r: Any, atol: Any,
                 rtol: float, y_new: Any, ze: Any, err: Any, fresh: bool) -> float:  # pragma: no cover
    """``err = (gamma/h I - J)^-1 (f + sum_i e_i Z_i / h)``, scaled RMS (HW 1996, eq. 8.20).

    ``fresh``: also form ``y_new`` and ``ze``; otherwise ``f`` is ``rhs(y + err_old)`` of
    the refined estimate.
    """
    n = y.shape[0]
    if fresh:
        for c in range(n):
            y_new[c] = y[c] + Z[2, c]
            ze[c] = (_RA_E[0] * Z[0, c] + _RA_E[1] * Z[1, c] + _RA_E[2] * Z[2, c]) / h
    if not _all_finite(f):
        return np.inf
    for c in range(n):
        err[c] = f[c] + ze[c]
    _lu_solve(lu_r, piv_r, err)
    if not (_all_finite(y_new) and _all_finite(err)):
        return np.inf
    e = _scaled_rms(err, y, y_new, atol, rtol)
    return e if math.isfinite(e) else np.inf


@numba.njit(cache=True)
def _radau_dense(out: Any, io: int, t_out: Any, t: float, t_new: float, h: float, y: Any,
                 Z: Any, Q: Any) -> int:  # pragma: no cover
    """Collocation polynomial ``Q = PI Z``, written at the output times in ``(t, t_new]``."""
    n = y.shape[0]
    for k in range(3):
        for c in range(n):
            Q[k, c] = _RA_PI[k, 0] * Z[0, c] + _RA_PI[k, 1] * Z[1, c] + _RA_PI[k, 2] * Z[2, c]
    while io < t_out.shape[0] and t_out[io] <= t_new:
        th = (t_out[io] - t) / h
        for c in range(n):
            out[io, c] = y[c] + th * (Q[0, c] + th * (Q[1, c] + th * Q[2, c]))
        io += 1
    return io


@numba.njit(cache=True)
def _radau_accept_factor(h: float, err_norm: float, safety: float, h_acc: float,
                         err_acc: float) -> float:  # pragma: no cover
    """Step-size factor after an accepted step, with Gustafsson's predictive controller."""
    e = max(err_norm, 1e-10)
    fac = min(8.0, max(0.2, safety * e ** -0.25))
    if h_acc > 0.0:
        fac_g = (h / h_acc) * (err_acc / (e * e)) ** 0.25 * safety
        fac = min(fac, min(8.0, max(0.2, fac_g)))
    return fac


# ----------------------------------------------------------------------------- Dormand-Prince
# ----------------------------------------------------------------------------- DOP853 pieces (cached)
@numba.njit(cache=True)
def _h8_error(y: Any, y_new: Any, K: Any, h: float, atol: Any, rtol: float) -> float:  # pragma: no cover
    """Hairer's DOP853 error norm: the 5th-order estimate, damped where the 3rd-order
    one is small (HNW 1993, II.10, eq. 10.17); inf when non-finite."""
    if not (_all_finite(y_new) and _all_finite(K[12])):
        return np.inf
    n = y.shape[0]
    e5 = 0.0
    e3 = 0.0
    for c in range(n):
        a = 0.0
        b = 0.0
        for r in range(13):
            a += _H8_E5[r] * K[r, c]
            b += _H8_E3[r] * K[r, c]
        sk = atol[c] + rtol * max(abs(y[c]), abs(y_new[c]))
        e5 += (a / sk) ** 2
        e3 += (b / sk) ** 2
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * n)


@numba.njit(cache=True)
def _h8_dense_coefficients(y: Any, y_new: Any, K: Any, h: float, F: Any) -> None:  # pragma: no cover
    """The 7 rows of the 7th-order interpolant (HNW 1993, II.6, DOP853's CONTD8)."""
    for c in range(y.shape[0]):
        dy = y_new[c] - y[c]
        F[0, c] = dy
        F[1, c] = h * K[0, c] - dy
        F[2, c] = 2.0 * dy - h * (K[12, c] + K[0, c])
        for i in range(4):
            acc = 0.0
            for r in range(16):
                acc += _H8_D[i, r] * K[r, c]
            F[3 + i, c] = h * acc


@numba.njit(cache=True)
def _h8_dense(out: Any, io: int, t_out: Any, t: float, t_new: float, h: float, y: Any,
              F: Any) -> int:  # pragma: no cover
    """The interpolant at the output times in ``(t, t_new]``; the next row index."""
    n = y.shape[0]
    while io < t_out.shape[0] and t_out[io] <= t_new:
        x = (t_out[io] - t) / h
        for c in range(n):
            acc = 0.0
            for i in range(6, -1, -1):
                acc += F[i, c]
                acc *= x if (6 - i) % 2 == 0 else 1.0 - x
            out[io, c] = y[c] + acc
        io += 1
    return io


# ----------------------------------------------------------------------------- explicit pairs (cached)
@numba.njit(cache=True)
def _rk_controller(high: bool, err_norm: float, fac_old: float, h: float, h_try: float,
                   rejected: bool, last: bool) -> tuple[bool, float, float]:  # pragma: no cover
    """``(accepted, next h, fac_old)`` for a finite error norm.

    DP5: Hairer's DOPRI5 controller with Lund stabilisation (beta = 0.04), growth <= 10
    and decrease >= 0.2 (1/5 on a rejection); DOP853: its own (beta = 0), growth <= 6
    and decrease >= 1/3.
    """
    if high:
        fac11 = err_norm ** 0.125
        if err_norm > 1.0:
            return False, h / min(3.0, fac11 / 0.9), fac_old
        h_new = h / max(1.0 / 6.0, min(3.0, fac11 / 0.9))
        grow = 6.0
    else:
        fac11 = err_norm ** 0.17
        if err_norm > 1.0:
            return False, h / min(5.0, fac11 / 0.9), fac_old
        fac = max(0.1, min(5.0, fac11 / fac_old ** 0.04 / 0.9))
        fac_old = max(err_norm, 1e-4)
        h_new = h / fac
        grow = 10.0
    if rejected:
        h_new = min(h_new, h)
    elif last and h_try > h_new:
        h_new = min(h_try, grow * h_new)
    return True, h_new, fac_old


@numba.njit
def _explicit_rk(rhs: Any, data: Any, y0: Any, t_out: Any, breakpoints: Any, rtol: float,
                 atol: Any, h0: float, max_step: float, max_steps: int, out: Any, y_end: Any,
                 detect_stiffness: bool, fixed_step: bool,
                 high: bool) -> tuple[int, int, int, int, float]:  # pragma: no cover
    """The step loop of :func:`dopri5` (``high`` False) and :func:`dop853` (True).

    The pairs differ in their tableau (7 or 13 stages, the last at the new state and
    reused by the next step, FSAL), error norm, controller, stiffness test and dense
    output (DOP853's needs three more stages on a step with outputs); the rest (steps
    ended on breakpoints, rejected trial states, fixed steps, the counters) is shared.
    """
    n = y0.shape[0]
    t = t_out[0]
    t_end = t_out[t_out.shape[0] - 1]
    fsal = 12 if high else 6
    tableau = _H8_A if high else _DP_A
    K = np.empty((16 if high else 7, n))
    F = np.empty((7, n))
    y = np.empty(n)
    y_new = np.empty(n)
    y_st = np.empty(n)
    y_last = np.empty(n)
    err = np.empty(n)
    _copy(y0, y)
    _start(y0, out, y_end)
    io = 1
    ib = _skip_breakpoints(t, breakpoints, 0)
    on_bp = ib > 0 and breakpoints[ib - 1] == t
    n_steps = 0
    n_rej = 0
    n_rhs = 1
    if rhs(_up(t) if on_bp else t, y, K[0], data) != 0:
        return STATUS_RHS_FAILED, 0, 0, n_rhs, t
    if fixed_step:
        h = h0 if h0 > 0 else (max_step if max_step > 0 else t_end - t)
    elif h0 > 0:
        h = h0
    else:
        hp, _, _, t_lo, t_hi, _, _, _ = _step_plan(t, t_end - t, t_end, breakpoints, ib, on_bp,
                                                   max_step)
        h = _initial_step(rhs, data, t_lo, y, K[0], 0.125 if high else 0.2, rtol, atol, hp,
                          t_hi, y_st, err)
        n_rhs += 1
    fac_old = 1e-4
    rejected = False
    rhs_failed_last = False
    n_stiff = 0
    n_nonstiff = 0
    status = STATUS_OK
    while t < t_end:
        if n_steps + n_rej >= max_steps:
            status = STATUS_TOO_MANY_STEPS
            break
        h, h_try, t_new, t_lo, t_hi, last, stop_bp, underflow = _step_plan(
            t, h, t_end, breakpoints, ib, on_bp, max_step)
        if underflow:
            status = STATUS_RHS_FAILED if rhs_failed_last else STATUS_STEP_UNDERFLOW
            break
        failed = False
        for s in range(1, fsal):
            _stage_state(tableau, y, K, s, h, y_st)
            if s == fsal - 1:
                _copy(y_st, y_last)
            c_s = _H8_C[s] if high else _DP_C[s]
            if rhs(_clamp(t + c_s * h, t_lo, t_hi), y_st, K[s], data) != 0:
                failed = True
                break
        if not failed:
            _stage_state(tableau, y, K, fsal, h, y_new)
            failed = rhs(t_hi, y_new, K[fsal], data) != 0
        n_rhs += fsal
        accepted = True
        h_new = h_try
        if not failed:
            err_norm = (_h8_error(y, y_new, K, h, atol, rtol) if high
                        else _dp_error(y, y_new, K, h, atol, rtol, err))
            if fixed_step:
                if not math.isfinite(err_norm):
                    status = STATUS_STEP_UNDERFLOW
                    break
            elif not math.isfinite(err_norm):
                accepted = False
                h_new = 0.2 * h
            else:
                accepted, h_new, fac_old = _rk_controller(high, err_norm, fac_old, h, h_try,
                                                          rejected, last)
        # DOP853's dense output: three more stages, only for an accepted step with outputs
        dense = high and accepted and not failed and io < t_out.shape[0] and t_out[io] <= t_new
        if dense:
            for s in range(13, 16):
                _stage_state(_H8_A, y, K, s, h, y_st)
                n_rhs += 1
                if rhs(_clamp(t + _H8_C[s] * h, t_lo, t_hi), y_st, K[s], data) != 0:
                    failed = True
                    break
        if failed:
            # a trial state the model cannot evaluate: a smaller step, as for a large error
            if fixed_step:
                status = STATUS_RHS_FAILED
                break
            rhs_failed_last = True
            n_rej += 1
            rejected = True
            h = 0.25 * h
            continue
        rhs_failed_last = False
        if not accepted:
            n_rej += 1
            rejected = True
            h = h_new
            continue
        n_steps += 1
        if detect_stiffness:
            n_stiff, n_nonstiff = _stiffness(K, fsal, y_new, y_last, h, 6.1 if high else 3.25,
                                             n_stiff, n_nonstiff)
        if dense:
            _h8_dense_coefficients(y, y_new, K, h, F)
            io = _h8_dense(out, io, t_out, t, t_new, h, y, F)
        elif not high:
            io = _dp_dense(out, io, t_out, t, t_new, h, y, K)
        t = t_new
        _copy(y_new, y)
        rejected = False
        if last and stop_bp:
            ib = _skip_breakpoints(t, breakpoints, ib)
            on_bp = True
            n_rhs += 1
            if rhs(_up(t), y, K[0], data) != 0:
                status = STATUS_RHS_FAILED
                break
        else:
            on_bp = False
            _copy(K[fsal], K[0])
        if n_stiff >= 15:
            status = STATUS_STIFF
            break
        h = h_new
    _copy(y, y_end)
    return status, n_steps, n_rej, n_rhs, t


@numba.njit
def dopri5(rhs: Any, data: Any, y0: Any, t_out: Any, breakpoints: Any, rtol: float, atol: Any,
           h0: float, max_step: float, max_steps: int, out: Any, y_end: Any,
           detect_stiffness: bool = True,
           fixed_step: bool = False) -> tuple[int, int, int, int, float]:  # pragma: no cover
    """Dormand-Prince 5(4) with dense output; see the module docstring for the arguments.

    Returns
    -------
    status, n_steps, n_rejected, n_rhs : int
    t_reached : float
        s, the last accepted time (``t_out[-1]`` when status is 0).
    """
    return _explicit_rk(rhs, data, y0, t_out, breakpoints, rtol, atol, h0, max_step, max_steps,
                        out, y_end, detect_stiffness, fixed_step, False)


@numba.njit
def dop853(rhs: Any, data: Any, y0: Any, t_out: Any, breakpoints: Any, rtol: float, atol: Any,
           h0: float, max_step: float, max_steps: int, out: Any, y_end: Any,
           detect_stiffness: bool = True,
           fixed_step: bool = False) -> tuple[int, int, int, int, float]:  # pragma: no cover
    """Dormand-Prince 8(5,3) (Hairer's DOP853) with 7th-order dense output.

    The arguments and returns of :func:`dopri5`. Per step 12 evaluations (the 13th,
    at the new state, is the next step's first, FSAL), and 3 more for the dense output
    when an output time falls inside the step.
    """
    return _explicit_rk(rhs, data, y0, t_out, breakpoints, rtol, atol, h0, max_step, max_steps,
                        out, y_end, detect_stiffness, fixed_step, True)


# ----------------------------------------------------------------------------- Radau IIA
@numba.njit
def radau5(rhs: Any, data: Any, y0: Any, t_out: Any, breakpoints: Any, rtol: float, atol: Any,
           h0: float, max_step: float, max_steps: int, out: Any, y_end: Any,
           fixed_step: bool = False) -> tuple[int, int, int, int, float]:  # pragma: no cover
    """Radau IIA order 5 (RADAU5 of Hairer & Wanner); see the module docstring.

    Linear algebra: one real and one complex n x n LU (the transformed systems of
    RADAU5), refactored only when the Jacobian or the step size changes.

    Returns
    -------
    status, n_steps, n_rejected, n_rhs : int
    t_reached : float
        s, the last accepted time (``t_out[-1]`` when status is 0).
    """
    n = y0.shape[0]
    t = t_out[0]
    t_end = t_out[t_out.shape[0] - 1]
    y = np.empty(n)
    y_new = np.empty(n)
    f0 = np.empty(n)
    ytmp = np.empty(n)
    ftmp = np.empty(n)
    err = np.empty(n)
    scale = np.empty(n)
    ze = np.empty(n)
    jac = np.empty((n, n))
    lu_r = np.empty((n, n))
    lu_c = np.empty((n, n), dtype=np.complex128)
    piv_r = np.empty(n, dtype=np.int64)
    piv_c = np.empty(n, dtype=np.int64)
    v_r = np.empty(n)
    v_c = np.empty(n, dtype=np.complex128)
    Z = np.zeros((3, n))
    W = np.zeros((3, n))
    dW = np.zeros((3, n))
    F = np.empty((3, n))
    Q = np.zeros((3, n))
    _copy(y0, y)
    _start(y0, out, y_end)
    io = 1
    ib = _skip_breakpoints(t, breakpoints, 0)
    on_bp = ib > 0 and breakpoints[ib - 1] == t
    n_steps = 0
    n_rej = 0
    n_rhs = 1
    if rhs(_up(t) if on_bp else t, y, f0, data) != 0:
        return STATUS_RHS_FAILED, 0, 0, n_rhs, t
    if fixed_step:
        h = h0 if h0 > 0 else (max_step if max_step > 0 else t_end - t)
    elif h0 > 0:
        h = h0
    else:
        hp, _, _, t_lo, t_hi, _, _, _ = _step_plan(t, t_end - t, t_end, breakpoints, ib, on_bp,
                                                   max_step)
        h = _initial_step(rhs, data, t_lo, y, f0, 1.0 / 3.0, rtol, atol, hp, t_hi, ytmp, ftmp)
        n_rhs += 1
    newton_tol = max(10.0 * _EPS / rtol, min(0.03, math.sqrt(rtol)))
    max_iter = _NEWTON_MAXITER_FIXED if fixed_step else _NEWTON_MAXITER
    need_jac = True
    jac_current = False
    lu_h = -1.0
    have_poly = False
    h_prev = 1.0
    h_acc = 0.0
    err_acc = 1e-2
    rejected = False
    first = True
    n_newton_fail = 0
    status = STATUS_OK
    while t < t_end:
        if n_steps + n_rej >= max_steps:
            status = STATUS_TOO_MANY_STEPS
            break
        h, h_try, t_new, t_lo, t_hi, last, stop_bp, underflow = _step_plan(
            t, h, t_end, breakpoints, ib, on_bp, max_step)
        if underflow:
            status = STATUS_STEP_UNDERFLOW
            break
        if need_jac:
            n_rhs += n
            if _fd_jacobian(rhs, data, t_lo, y, f0, jac, ytmp, ftmp) != 0:
                status = STATUS_RHS_FAILED
                break
            need_jac = False
            jac_current = True
            lu_h = -1.0
        singular = False
        if h != lu_h:
            singular = _radau_matrices(jac, h, lu_r, piv_r, lu_c, piv_c) != 0
            lu_h = -1.0 if singular else h
        _radau_predict(Q, have_poly, h, h_prev, Z, W)
        for c in range(n):
            scale[c] = atol[c] + rtol * abs(y[c])
        converged = False
        rhs_failed = False
        rate = 0.0
        dw_old = 0.0
        n_iter = 0
        for k in range(0 if singular else max_iter):
            n_iter = k + 1
            for i in range(3):
                _radau_stage_state(y, Z, i, ytmp)
                if rhs(t_hi if i == 2 else t + _RA_C[i] * h, ytmp, F[i], data) != 0:
                    rhs_failed = True
                    break
            n_rhs += 3
            if rhs_failed:
                break
            dw = _radau_increment(F, W, dW, h, lu_r, piv_r, lu_c, piv_c, scale, v_r, v_c)
            if not math.isfinite(dw):
                break
            if k > 0:
                rate = dw / dw_old
                if rate >= 1.0 or rate ** (max_iter - k) / (1.0 - rate) * dw > newton_tol:
                    break
            _radau_apply(W, dW, Z)
            if dw == 0.0 or (k > 0 and rate / (1.0 - rate) * dw < newton_tol):
                converged = True
                break
            dw_old = dw
        if rhs_failed and (fixed_step or h <= 1e-14 * max(1.0, abs(t))):
            status = STATUS_RHS_FAILED
            break
        if rhs_failed:  # a trial state the model cannot evaluate: a smaller step
            n_rej += 1
            h = 0.25 * h
            rejected = True
            continue
        if not converged:
            if not jac_current:
                need_jac = True
                continue
            if fixed_step:
                status = STATUS_NEWTON_FAILED
                break
            n_newton_fail += 1
            n_rej += 1
            if n_newton_fail >= _MAX_NEWTON_FAILURES:
                status = STATUS_NEWTON_FAILED
                break
            h = 0.5 * h
            rejected = True
            continue
        err_norm = _radau_error(y, Z, f0, h, lu_r, piv_r, atol, rtol, y_new, ze, err, True)
        if (not fixed_step and (first or rejected) and err_norm > 1.0
                and math.isfinite(err_norm)):
            # refined estimate (HW 1996, IV.8): one more filtering by (I - h gamma0 J)^-1
            for c in range(n):
                ytmp[c] = y[c] + err[c]
            n_rhs += 1
            if rhs(t_lo, ytmp, ftmp, data) == 0:
                err_norm = _radau_error(y, Z, ftmp, h, lu_r, piv_r, atol, rtol, y_new, ze,
                                        err, False)
        safety = 0.9 * (2 * max_iter + 1) / (2 * max_iter + n_iter)
        if fixed_step:
            if not math.isfinite(err_norm):
                status = STATUS_STEP_UNDERFLOW
                break
            fac = 1.0
        else:
            if err_norm > 1.0:
                n_rej += 1
                rejected = True
                first = False
                h *= 0.2 if not math.isfinite(err_norm) else max(0.2, safety * err_norm ** -0.25)
                continue
            fac = _radau_accept_factor(h, err_norm, safety, h_acc, err_acc)
            h_acc = h
            err_acc = max(1e-2, err_norm)
        n_steps += 1
        n_newton_fail = 0
        first = False
        io = _radau_dense(out, io, t_out, t, t_new, h, y, Z, Q)
        t = t_new
        _copy(y_new, y)
        h_prev = h
        have_poly = True
        if last and stop_bp:
            # restart after a discontinuity: no extrapolated starting values, no step history
            ib = _skip_breakpoints(t, breakpoints, ib)
            on_bp = True
            have_poly = False
            h_acc = 0.0
            first = True
        else:
            on_bp = False
        n_rhs += 1
        if rhs(_up(t) if on_bp else t, y, f0, data) != 0:
            status = STATUS_RHS_FAILED
            break
        recompute_jac = n_iter > 2 and rate > 1e-3
        need_jac = recompute_jac
        jac_current = False
        if fixed_step:
            h_new = h_try
        else:
            h_new = h * fac
            if rejected:
                h_new = min(h_new, h)
            elif last and h_try > h_new:
                h_new = min(h_try, 10.0 * h_new)
            elif not recompute_jac and 1.0 <= fac <= 1.2:
                h_new = h  # keep the LU factors
        rejected = False
        h = h_new
    _copy(y, y_end)
    return status, n_steps, n_rej, n_rhs, t


# ----------------------------------------------------------------------------- semi-implicit Euler
@numba.njit(cache=True)
def _euler_update(y: Any, f: Any, h: float, n_pos: int, y_new: Any) -> None:  # pragma: no cover
    """``y_new``: the non-position components by an explicit Euler step, then the
    ``n_pos`` positions from the new velocities (components ``n_pos .. 2 n_pos``)."""
    for c in range(n_pos, y.shape[0]):
        y_new[c] = y[c] + h * f[c]
    for c in range(n_pos):
        y_new[c] = y[c] + h * y_new[n_pos + c]


@numba.njit(cache=True)
def _linear_dense(out: Any, io: int, t_out: Any, t: float, t_new: float, y: Any,
                  y_new: Any) -> int:  # pragma: no cover
    """Linear interpolation between the step's ends at the output times in ``(t, t_new]``."""
    while io < t_out.shape[0] and t_out[io] <= t_new:
        th = (t_out[io] - t) / (t_new - t)
        for c in range(y.shape[0]):
            out[io, c] = y[c] + th * (y_new[c] - y[c])
        io += 1
    return io


@numba.njit
def semi_implicit_euler(rhs: Any, data: Any, y0: Any, t_out: Any, breakpoints: Any, h: float,
                        n_pos: int, max_steps: int, out: Any,
                        y_end: Any) -> tuple[int, int, int, int, float]:  # pragma: no cover
    """Fixed-step semi-implicit (symplectic) Euler, as MuJoCo's ``Euler`` integrator.

    The state is ``[positions (n_pos), velocities (n_pos), others]`` with d(position)/dt
    equal to the velocity. One evaluation per step, at ``(t, y)``; the velocities and the
    other components (activations, ...) take the explicit Euler step
    ``v_new = v + h dv/dt``, then the positions move with the new velocities,
    ``q_new = q + h v_new`` (Hairer, Lubich & Wanner 2006, I.1.2, the symplectic Euler
    method; first order, symplectic for separable Hamiltonian systems). ``n_pos = 0`` is
    the explicit Euler method. Step ``k`` after the start or a breakpoint ``t_b`` ends at
    ``t_b + k h`` (no drift from summing ``h``), shortened at the next breakpoint and at
    the end (a last step within 1 % of ``h`` of it stretched to it, as in
    :func:`dopri5`); outputs between two steps are interpolated linearly. The other arguments and the returns are those of
    :func:`dopri5` (``n_rejected`` is always 0); a non-finite state stops with status 2,
    a failed evaluation with status 1.
    """
    n = y0.shape[0]
    t = t_out[0]
    t_end = t_out[t_out.shape[0] - 1]
    f = np.empty(n)
    y = np.empty(n)
    y_new = np.empty(n)
    _copy(y0, y)
    _start(y0, out, y_end)
    io = 1
    ib = _skip_breakpoints(t, breakpoints, 0)
    on_bp = ib > 0 and breakpoints[ib - 1] == t
    n_steps = 0
    n_rhs = 0
    status = STATUS_OK
    # step k of a stretch between stops ends at t_seg + k h (no drift from summing h)
    t_seg = t
    k_seg = 0
    while t < t_end:
        if n_steps >= max_steps:
            status = STATUS_TOO_MANY_STEPS
            break
        t_stop, stop_bp = _next_stop(t, t_end, breakpoints, ib)
        t_new = t_seg + (k_seg + 1) * h
        last = t_new + 0.01 * h >= t_stop
        if last:
            t_new = t_stop
        hs = t_new - t
        if hs <= 16.0 * _EPS * abs(t) or hs < 1e-300:
            status = STATUS_STEP_UNDERFLOW
            break
        t_lo = _up(t) if on_bp else t
        n_rhs += 1
        if rhs(t_lo, y, f, data) != 0:
            status = STATUS_RHS_FAILED
            break
        _euler_update(y, f, hs, n_pos, y_new)
        if not _all_finite(y_new):
            status = STATUS_STEP_UNDERFLOW
            break
        n_steps += 1
        io = _linear_dense(out, io, t_out, t, t_new, y, y_new)
        t = t_new
        k_seg += 1
        _copy(y_new, y)
        if last and stop_bp:
            ib = _skip_breakpoints(t, breakpoints, ib)
            on_bp = True
            t_seg = t
            k_seg = 0
        else:
            on_bp = False
    _copy(y, y_end)
    return status, n_steps, 0, n_rhs, t


# ----------------------------------------------------------------------------- Python side
def _positive(owner: str, name: str, value: Any, *, zero_ok: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SpecError(f"{owner}.{name} must be a finite number; got {value!r}")
    if value < 0 or (value == 0 and not zero_ok):
        raise SpecError(f"{owner}.{name} must be {'>= 0' if zero_ok else '> 0'}; got {value!r}")
    return float(value)


#: Smallest absolute tolerance: below it the error norm's scale underflows toward a
#: division by zero (a state near 0 with atol 1e-300).
MIN_ATOL = 1e-15


def _check_atol(owner: str, atol: Any) -> None:
    values = list(enumerate(atol)) if isinstance(atol, tuple) else [(None, atol)]
    if not values:
        raise SpecError(f"{owner}.atol must not be an empty tuple")
    for k, a in values:
        name = "atol" if k is None else f"atol[{k}]"
        _positive(owner, name, a)
        if a < MIN_ATOL:
            raise SpecError(f"{owner}.{name} must be >= {MIN_ATOL:g}; got {a!r}")


def _check_common(owner: str, s: Any) -> None:
    _positive(owner, "rtol", s.rtol)
    if s.rtol < 10 * _EPS:
        raise SpecError(f"{owner}.rtol must be >= {10 * _EPS:.3g} (10 eps); got {s.rtol!r}")
    _check_atol(owner, s.atol)
    _positive(owner, "max_step", s.max_step, zero_ok=True)
    _positive(owner, "h0", s.h0, zero_ok=True)
    if isinstance(s.max_steps, bool) or not isinstance(s.max_steps, int) or s.max_steps < 1:
        raise SpecError(f"{owner}.max_steps must be a positive integer; got {s.max_steps!r}")


@dataclass(frozen=True, slots=True, kw_only=True)
class ExplicitSettings:
    """Settings of the explicit Runge-Kutta integrators (:func:`dopri5`, :func:`dop853`).

    Attributes
    ----------
    rtol : float
        Relative tolerance (unit-free), >= 10 eps.
    atol : float or tuple of float
        Absolute tolerance, in the units of each state component (> 0); a tuple gives
        one per component.
    max_step : float
        s, largest step; 0: no limit.
    max_steps : int
        Cap on attempted steps.
    h0 : float
        s, first step; 0: automatic (Hairer).
    detect_stiffness : bool
        Stop with status 4 when the problem turns out stiff (Hairer's test).
    fixed_step : float
        s; > 0: steps of this size without error control (shortened only at control
        breakpoints and output ends), for convergence studies and like-for-like
        comparisons with fixed-step engines; 0 (default): error-controlled.
    order : int
        5: Dormand-Prince 5(4) (:func:`dopri5`, default); 8: Hairer's DOP853
        (:func:`dop853`), fewer steps at tight tolerances (rtol <= 1e-7 or so).
    """

    rtol: float = 1e-8
    atol: float | tuple[float, ...] = 1e-10
    max_step: float = 0.0
    max_steps: int = 1_000_000
    h0: float = 0.0
    detect_stiffness: bool = True
    fixed_step: float = 0.0
    order: int = 5

    @property
    def method(self) -> str:
        """"dopri5" (``order`` 5) or "dop853" (``order`` 8)."""
        return "dopri5" if self.order == 5 else "dop853"

    def __post_init__(self) -> None:
        if type(self.order) is not int or self.order not in (5, 8):
            raise SpecError(f"ExplicitSettings.order must be 5 (Dormand-Prince 5(4)) or 8 "
                            f"(DOP853); got {self.order!r}")
        _check_common("ExplicitSettings", self)
        _positive("ExplicitSettings", "fixed_step", self.fixed_step, zero_ok=True)
        if not isinstance(self.detect_stiffness, bool):
            raise SpecError("ExplicitSettings.detect_stiffness must be a bool; got "
                            f"{self.detect_stiffness!r}")


@dataclass(frozen=True, slots=True, kw_only=True)
class ImplicitSettings:
    """Settings of the implicit Radau IIA order-5 integrator (:func:`radau5`).

    Attributes
    ----------
    rtol : float
        Relative tolerance (unit-free), >= 10 eps.
    atol : float or tuple of float
        Absolute tolerance per state component (> 0).
    max_step : float
        s; 0: no limit.
    max_steps : int
        Cap on attempted steps.
    h0 : float
        s; 0: automatic.
    """

    method: ClassVar[str] = "radau5"
    rtol: float = 1e-8
    atol: float | tuple[float, ...] = 1e-10
    max_step: float = 0.0
    max_steps: int = 200_000
    h0: float = 0.0

    def __post_init__(self) -> None:
        _check_common("ImplicitSettings", self)


@dataclass(frozen=True, slots=True, kw_only=True)
class SemiImplicitSettings:
    """Settings of the fixed-step semi-implicit Euler method (:func:`semi_implicit_euler`).

    Attributes
    ----------
    step : float
        s, the step (default 2 ms, MuJoCo's default ``timestep``); > 0.
    max_steps : int
        Cap on steps.
    """

    method: ClassVar[str] = "semi_implicit"
    step: float = 0.002
    max_steps: int = 100_000_000

    def __post_init__(self) -> None:
        _positive("SemiImplicitSettings", "step", self.step)
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, int) \
                or self.max_steps < 1:
            raise SpecError("SemiImplicitSettings.max_steps must be a positive integer; got "
                            f"{self.max_steps!r}")


#: Any integrator's settings record.
Settings = ExplicitSettings | ImplicitSettings | SemiImplicitSettings


def integrator_function(settings: Settings) -> Any:
    """The numba kernel for ``settings``: :func:`dopri5`, :func:`dop853`, :func:`radau5`
    or :func:`semi_implicit_euler`.

    The first three take ``(rhs, data, y0, t_out, breakpoints, rtol, atol, h0, max_step,
    max_steps, out, y_end)`` (the explicit ones then ``detect_stiffness`` and
    ``fixed_step``); :func:`semi_implicit_euler` takes ``(rhs, data, y0, t_out,
    breakpoints, h, n_pos, max_steps, out, y_end)``.
    """
    if isinstance(settings, ExplicitSettings):
        return dopri5 if settings.order == 5 else dop853
    if isinstance(settings, ImplicitSettings):
        return radau5
    if isinstance(settings, SemiImplicitSettings):
        return semi_implicit_euler
    raise CarpusError("integrator_function: settings must be ExplicitSettings, "
                      f"ImplicitSettings or SemiImplicitSettings; got {type(settings).__name__}")


#: Integrator names of the CLI's ``--integrator`` and of :func:`settings_for`.
INTEGRATOR_NAMES = ("explicit", "explicit8", "implicit", "semi-implicit")


def settings_for(name: str, **fields: Any) -> Settings:
    """Settings of the integrator called ``name``: "explicit" (Dormand-Prince 5(4)),
    "explicit8" (DOP853), "implicit" (Radau IIA 5) or "semi-implicit" (fixed-step
    semi-implicit Euler), with ``fields`` (rtol, atol, max_step, ...; ``fixed_step``
    only for the explicit ones). "semi-implicit" has no tolerances: ``rtol``, ``atol``
    and ``h0`` are not used; its step is ``fixed_step``, else ``max_step``, else 2 ms."""
    if name not in INTEGRATOR_NAMES:
        raise CarpusError(f"integrator {name!r}: use one of {', '.join(INTEGRATOR_NAMES)}")
    if name == "semi-implicit":
        for unused in ("rtol", "atol", "h0"):
            fields.pop(unused, None)
        step = fields.pop("fixed_step", 0.0) or fields.pop("max_step", 0.0)
        fields.pop("max_step", None)
        unknown = sorted(set(fields) - {"max_steps"})
        if unknown:
            raise CarpusError(f"integrator 'semi-implicit': no field {unknown[0]!r}")
        return SemiImplicitSettings(**({"step": step} if step else {}), **fields)
    if name == "implicit":
        if fields.pop("fixed_step", 0.0):
            raise CarpusError("integrator 'implicit': fixed steps are for the explicit methods")
        return ImplicitSettings(**fields)
    return ExplicitSettings(order=8 if name == "explicit8" else 5, **fields)


@dataclass(frozen=True, slots=True, kw_only=True)
class IntegrationResult:
    """The result of :func:`solve_ivp_compiled`.

    Attributes
    ----------
    t : (n_t,) s
        Output times.
    y : (n_t, n)
        State at ``t``; rows not reached (on failure) are NaN.
    y_end : (n,)
        State at ``t_reached``.
    status : int
        0 on success, else one of the ``STATUS_*`` codes.
    message : str
        :data:`STATUS_MESSAGES` of ``status`` (with the time reached on failure).
    n_steps, n_rejected, n_rhs : int
        Accepted steps, rejected steps, right-hand-side evaluations (including those of
        the finite-difference Jacobians).
    t_reached : float
        s, the last accepted time.
    method : str
        "dopri5", "dop853", "radau5" or "semi_implicit".
    """

    t: FloatArray
    y: FloatArray
    y_end: FloatArray
    status: int
    message: str
    n_steps: int
    n_rejected: int
    n_rhs: int
    t_reached: float
    method: str

    @property
    def ok(self) -> bool:
        """True when the integration reached ``t[-1]``."""
        return self.status == STATUS_OK


def _as_atol(atol: float | tuple[float, ...], n: int) -> FloatArray:
    a = np.asarray(atol, dtype=np.float64).reshape(-1)
    if a.size == 1:
        return np.full(n, float(a[0]))
    if a.size != n:
        raise CarpusError(f"solve_ivp_compiled: atol has {a.size} components, the state {n}")
    return np.ascontiguousarray(a)


def solve_ivp_compiled(rhs: Any, data: tuple[Any, ...], y0: Any, t_out: Any,
                       settings: Settings,
                       breakpoints: Sequence[float] | FloatArray = (),
                       n_positions: int = 0) -> IntegrationResult:
    """Integrate ``dy/dt = rhs(t, y)`` once with a compiled integrator.

    Parameters
    ----------
    rhs : numba dispatcher
        ``rhs(t, y, dy, data) -> int`` (see the module docstring).
    data : tuple
        Passed to ``rhs`` untouched.
    y0 : (n,)
        Initial state at ``t_out[0]``, finite.
    t_out : (n_t,) s
        Strictly increasing output times, at least two.
    settings : ExplicitSettings, ImplicitSettings or SemiImplicitSettings
        Chooses the method.
    breakpoints : (n_b,) s
        Sorted times of discontinuities of ``rhs``.
    n_positions : int
        Semi-implicit Euler only: the state's first ``n_positions`` components are
        positions whose derivatives are the next ``n_positions`` (velocities); 0: every
        component takes the explicit Euler step.

    Returns
    -------
    IntegrationResult
        Failures are reported in ``status``/``message``, not raised.

    Raises
    ------
    CarpusError
        Invalid input (non-finite state, non-increasing times, wrong shapes).
    """
    if not hasattr(rhs, "py_func"):
        raise CarpusError("solve_ivp_compiled: rhs must be a numba-compiled function "
                          f"(numba.njit); got {type(rhs).__name__}")
    if not isinstance(data, tuple):
        raise CarpusError(f"solve_ivp_compiled: data must be a tuple; got {type(data).__name__}")
    y0a = np.ascontiguousarray(np.asarray(y0, dtype=np.float64))
    if y0a.ndim != 1 or y0a.size == 0 or not np.all(np.isfinite(y0a)):
        raise CarpusError(f"solve_ivp_compiled: y0 must be a finite, non-empty 1-D array; "
                          f"got shape {y0a.shape}")
    ta = np.ascontiguousarray(np.asarray(t_out, dtype=np.float64))
    if ta.ndim != 1 or ta.size < 2 or not np.all(np.isfinite(ta)) or np.any(np.diff(ta) <= 0):
        raise CarpusError("solve_ivp_compiled: t_out must be finite and strictly increasing, "
                          "with at least two times")
    bp = np.ascontiguousarray(np.asarray(breakpoints, dtype=np.float64).reshape(-1))
    if not np.all(np.isfinite(bp)) or np.any(np.diff(bp) < 0):
        raise CarpusError("solve_ivp_compiled: breakpoints must be finite and sorted")
    kernel = integrator_function(settings)
    n = y0a.size
    out = np.empty((ta.size, n))
    y_end = np.empty(n)
    if isinstance(settings, SemiImplicitSettings):
        if isinstance(n_positions, bool) or not isinstance(n_positions, int) \
                or not 0 <= 2 * n_positions <= n:
            raise CarpusError(f"solve_ivp_compiled: n_positions must be an integer in "
                              f"[0, {n // 2}]; got {n_positions!r}")
        res = kernel(rhs, data, y0a, ta, bp, float(settings.step), int(n_positions),
                     int(settings.max_steps), out, y_end)
    else:
        atol = _as_atol(settings.atol, n)
        args = (rhs, data, y0a, ta, bp, float(settings.rtol), atol, float(settings.h0),
                float(settings.max_step), int(settings.max_steps), out, y_end)
        # all arguments given explicitly: one compiled specialisation per rhs, shared with callers
        if isinstance(settings, ExplicitSettings):
            res = kernel(*args, bool(settings.detect_stiffness), False)
        else:
            res = kernel(*args, False)
    status, n_steps, n_rej, n_rhs, t_reached = res
    message = STATUS_MESSAGES[int(status)]
    if status != STATUS_OK:
        message = f"{message} (stopped at t = {t_reached:.9g} s)"
    return IntegrationResult(t=frozen(ta), y=frozen(out), y_end=frozen(y_end), status=int(status),
                             message=message, n_steps=int(n_steps), n_rejected=int(n_rej),
                             n_rhs=int(n_rhs), t_reached=float(t_reached), method=settings.method)


# ----------------------------------------------------------------------------- cached binding
_BOUND_TEMPLATES = ("_initial_step", "_fd_jacobian", "_explicit_rk", "dopri5", "dop853",
                     "radau5", "semi_implicit_euler")
_DEF_WITH_RHS = re.compile(r"^def (\w+)\(rhs: Any, ", re.MULTILINE)
_HELPER_CALL = re.compile(r"\b(_initial_step|_fd_jacobian|_explicit_rk)\(rhs, ")


@dataclass(frozen=True, slots=True)
class BoundIntegrators:
    """:func:`dopri5`, :func:`dop853`, :func:`radau5` and :func:`semi_implicit_euler`
    compiled for one right-hand side (cached).

    Same arguments as the free functions, without ``rhs``.
    """

    dopri5: Any
    radau5: Any
    dop853: Any
    semi_implicit_euler: Any


def _bound_source(fn: Any) -> tuple[str, int]:
    lines, first = inspect.getsourcelines(fn.py_func)
    body = [ln for ln in lines if not ln.lstrip().startswith("@numba.njit")]
    skipped = len(lines) - len(body)
    src = "".join(body)
    src, n_def = _DEF_WITH_RHS.subn(r"def \1(", src)
    src = _HELPER_CALL.sub(r"\1(", src)
    if n_def != 1 or "(rhs," in src or "rhs: Any" in src:
        raise RuntimeError(f"integrators.bind: cannot specialise {fn.__name__}: its signature "
                           "no longer starts with 'rhs: Any, '")
    return src, first + skipped


def bind(rhs: Any, tag: str) -> BoundIntegrators:
    """Compile :func:`dopri5` and :func:`radau5` for ``rhs``, with numba's on-disk cache.

    The free functions take ``rhs`` as an argument, which numba cannot cache (a new
    compilation in every process, several seconds). Here each template is compiled
    from this file's own source with ``rhs`` as a global instead, under the name
    ``<template>_<tag>``; numba then caches it like any function of this file.

    Parameters
    ----------
    rhs : numba dispatcher ``rhs(t, y, dy, data) -> int``.
    tag : identifier naming this right-hand side; change it when the right-hand side's
        source changes (e.g. a hash of its files), since numba does not see changes in
        called functions of other files.
    """
    if not tag.isidentifier():
        raise CarpusError(f"integrators.bind: tag must be an identifier; got {tag!r}")
    namespace = dict(globals())
    namespace["rhs"] = rhs
    compiled: dict[str, Any] = {}
    for name in _BOUND_TEMPLATES:
        src, first = _bound_source(globals()[name])
        code = compile("\n" * (first - 1) + src, __file__, "exec")
        local: dict[str, Any] = {}
        exec(code, namespace, local)  # noqa: S102 - this file's own source
        fn = local[name]
        fn.__qualname__ = f"{name}_{tag}"
        fn.__name__ = f"{name}_{tag}"
        compiled[name] = numba.njit(cache=True, nogil=True)(fn)
        namespace[name] = compiled[name]
    return BoundIntegrators(dopri5=compiled["dopri5"], radau5=compiled["radau5"],
                            dop853=compiled["dop853"],
                            semi_implicit_euler=compiled["semi_implicit_euler"])


#: Old names (issue 14) that still import, with a DeprecationWarning.
__getattr__ = renamed(__name__, {"Solution": "IntegrationResult"})

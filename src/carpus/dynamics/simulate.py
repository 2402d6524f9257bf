"""Forward dynamics of the FES-driven Yao 2012 wrist, batched and compiled.

:func:`simulate` integrates, for each of ``N`` members (parameter sets and/or
stimulation protocols), the 3-DoF uncoupled wrist of spec 1.1 driven by four Hill
muscles (spec 1.2-1.3) with FES activation and fatigue (spec 1.5)::

    J_j thdd_j = sum_i r_ij(q) F_i + M_p,j(th_j, thd_j) - K_j th_j + [j = RUD] m g d cos th_RUD
    F_i        = F_max,i f_l(l~_i) f_v(v~_i) p_i a_i
    da_i/dt    = (u_i^2 - u_i a_i)/tau_act + (u_i - a_i)/tau_deact,  u_i = a_r(PW_i) a_f(f_i)
    dp_i/dt    = (p_min - p_i) x_i/T_fat + (1 - p_i)(1 - x_i)/T_rec,  x_i = min(a_i lam(f_i), 1)

State layout per member: ``[theta (3), theta_dot (3), a (n_mus), p (n_mus)]``
(rad, rad/s, unit-free). The muscle lengths come from the model's polynomial paths
(:class:`carpus.spec.PolynomialPathSpec`), so the constant moment-arm matrix of Yao
and the posture-dependent option share one code path.

Integrator
----------
Dormand-Prince 5(4) with the free 4th-order dense output (Dormand & Prince 1980;
Shampine 1986, as in scipy's ``RK45``), error per component ``|err| / (atol + rtol
max(|y|, |y_new|))`` in the RMS norm, compiled with numba, one call for the whole
batch (members run in parallel threads, each with its own step size). Steps never
cross a discontinuity of the stimulation (burst edges, sample times of a sampled
train): the excitation is piecewise linear in time between knots, so every step
integrates a smooth right-hand side and keeps 5th order. With the default
parameters the stiffest mode (RUD passive stiffness plus damping, |lambda| of a few
hundred 1/s) is far from the stability limit of the explicit method at the steps
accuracy asks for; very large damping (B >~ 5 N m s/rad) makes the problem stiff
and the step size drops accordingly (results stay correct, only slower).

Departures from the published model
-----------------------------------
Yao integrated in Simulink (solver unknown). Fatigue and calcium dynamics are
integrated with the mechanics in one error-controlled system. The FES pulses are
not resolved: only the pulse frequency enters, through ``a_f(f)`` and ``lam(f)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numba
import numpy as np
from numpy.typing import NDArray

from carpus._readonly import frozen
from carpus._compiled import serial_and_parallel
from carpus.activation.fes import (
    AbstractPulseWidthTrain,
    ConstantTrain,
    SampledTrain,
    SquareBurstTrain,
    StimulationProtocol,
    train_edges,
)
from carpus.dynamics.passive import EdrichPassiveMoment
from carpus.errors import CarpusError, unknown
from carpus.model import Model

__all__ = ["TremorTrajectory", "simulate", "initial_state", "STATUS"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Integrator status codes per member.
STATUS = {0: "ok", 1: "angle beyond max_angle", 2: "step size underflow (non-finite or stiff)",
          3: "too many steps"}

# ----------------------------------------------------------------------------- tableau
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
_A = np.array([
    [0, 0, 0, 0, 0],
    [1 / 5, 0, 0, 0, 0],
    [3 / 40, 9 / 40, 0, 0, 0],
    [44 / 45, -56 / 15, 32 / 9, 0, 0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
], dtype=np.float64)
_B = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
_E = np.array([-71 / 57600, 0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
_P = np.array([
    [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0, 0, 0, 0],
    [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
], dtype=np.float64)

N_DOF = 3
_EXP_CAP = 700.0
_RAD2DEG = 180.0 / math.pi

# Column layout of the per-member arrays.
# skel[n, j, :] = J, K, B, k1, k2, k3, k4, k5 ; mus[n, i, :] = Fmax, lopt, vmax_abs
# act[n, :] = eps, fv_a, fv_b, fv_c, fv_d, tau_act, tau_deact, fatigue, p_min, T_fat, T_rec, mgd


@numba.njit(cache=True, inline="always")
def _muscle_state(x: Any, exps: Any, coef: Any, mus: Any, act: Any, n_mus: int,
                  lengths: Any, speeds: Any, arms: Any, forces: Any) -> None:  # pragma: no cover
    n_terms = exps.shape[0]
    for i in range(n_mus):
        lengths[i] = 0.0
        speeds[i] = 0.0
        for j in range(N_DOF):
            arms[i, j] = 0.0
    for k in range(n_terms):
        mono = 1.0
        for j in range(N_DOF):
            e = exps[k, j]
            for _ in range(e):
                mono *= x[j]
        for j in range(N_DOF):
            e = exps[k, j]
            if e == 0:
                continue
            d = float(e)
            for jj in range(N_DOF):
                ee = exps[k, jj] - 1 if jj == j else exps[k, jj]
                for _ in range(ee):
                    d *= x[jj]
            for i in range(n_mus):
                arms[i, j] -= coef[i, k] * d
        for i in range(n_mus):
            lengths[i] += coef[i, k] * mono
    eps = act[0]
    for i in range(n_mus):
        v = 0.0
        for j in range(N_DOF):
            v -= arms[i, j] * x[N_DOF + j]
        speeds[i] = v
        lt = lengths[i] / mus[i, 1]
        vt = v / mus[i, 2]
        z = (lt - 1.0) / eps
        fl = math.exp(-min(z * z, _EXP_CAP))
        fv = act[1] * math.atan(act[2] * vt + act[3]) + act[4]
        if fv < 0.0:
            fv = 0.0
        a = x[2 * N_DOF + i]
        p = x[2 * N_DOF + n_mus + i]
        forces[i] = mus[i, 0] * fl * fv * p * a


@numba.njit(cache=True, inline="always")
def _passive(theta: float, omega: float, sk: Any) -> float:  # pragma: no cover
    deg = theta * _RAD2DEG
    e1 = math.exp(min(sk[3] + sk[4] * deg, _EXP_CAP))
    e2 = math.exp(min(sk[5] + sk[6] * deg, _EXP_CAP))
    return e1 - e2 + sk[7] - sk[2] * omega - sk[1] * theta


@numba.njit(cache=True)
def _rhs(t: float, x: Any, dx: Any, exps: Any, coef: Any, mus: Any, skel: Any, act: Any,
         lam: Any, t0k: float, t1k: float, u0: Any, u1: Any, n_mus: int,
         lengths: Any, speeds: Any, arms: Any, forces: Any) -> None:  # pragma: no cover
    _muscle_state(x, exps, coef, mus, act, n_mus, lengths, speeds, arms, forces)
    for j in range(N_DOF):
        m = 0.0
        for i in range(n_mus):
            m += arms[i, j] * forces[i]
        m += _passive(x[j], x[N_DOF + j], skel[j])
        if j == 1:
            m += act[11] * math.cos(x[1])
        dx[j] = x[N_DOF + j]
        dx[N_DOF + j] = m / skel[j, 0]
    span = t1k - t0k
    s = (t - t0k) / span if span > 0 else 0.0
    for i in range(n_mus):
        u = u0[i] + (u1[i] - u0[i]) * s
        a = x[2 * N_DOF + i]
        p = x[2 * N_DOF + n_mus + i]
        dx[2 * N_DOF + i] = (u * u - u * a) / act[5] + (u - a) / act[6]
        if act[7] > 0.0:
            xl = a * lam[i]
            xl = min(max(xl, 0.0), 1.0)
            dx[2 * N_DOF + n_mus + i] = (act[8] - p) * xl / act[9] + (1.0 - p) * (1.0 - xl) / act[10]
        else:
            dx[2 * N_DOF + n_mus + i] = 0.0


@numba.njit(cache=True)
def _integrate_one(t_out: Any, x0: Any, h0: float, exps: Any, coef: Any, mus: Any, skel: Any,
                   act: Any, lam: Any, knots: Any, n_knots: int, u0: Any, u1: Any, rtol: float,
                   atol: float, max_step: float, fixed_step: float, max_angle: float,
                   max_steps: int, out: Any, fail_x: Any, stats: Any, A: Any, B: Any, C: Any,
                   E: Any, P: Any) -> float:  # pragma: no cover
    n = x0.shape[0]
    n_mus = coef.shape[0]
    lengths = np.empty(n_mus)
    speeds = np.empty(n_mus)
    arms = np.empty((n_mus, N_DOF))
    forces = np.empty(n_mus)
    K = np.empty((7, n))
    y = x0.copy()
    y_new = np.empty(n)
    ytmp = np.empty(n)
    n_out = t_out.shape[0]
    t = t_out[0]
    t_end = t_out[n_out - 1]
    for c in range(n):
        out[0, c] = y[c]
    io = 1
    # segment index: knots[k] <= t < knots[k + 1]
    k = 0
    while k < n_knots - 2 and knots[k + 1] <= t:
        k += 1
    hp = h0 if h0 > 0 else min(1e-3, max_step)
    if fixed_step > 0:
        hp = fixed_step
    _rhs(t, y, K[0], exps, coef, mus, skel, act, lam[k], knots[k], knots[k + 1], u0[k], u1[k],
         n_mus, lengths, speeds, arms, forces)
    stats[3] = 1
    n_steps = 0
    n_rej = 0
    status = 0
    while t < t_end:
        if n_steps + n_rej >= max_steps:
            status = 3
            break
        t_stop = min(t_end, knots[k + 1])
        h = min(hp, max_step)
        last = False
        if t + h >= t_stop - 1e-12 * max(1.0, abs(t_stop)):
            h = t_stop - t
            last = True
        if h < 1e-14 * max(1.0, abs(t)):
            status = 2
            break
        # stages
        for s in range(1, 6):
            for c in range(n):
                acc = y[c]
                for r in range(s):
                    acc += h * A[s, r] * K[r, c]
                ytmp[c] = acc
            _rhs(t + C[s] * h, ytmp, K[s], exps, coef, mus, skel, act, lam[k], knots[k],
                 knots[k + 1], u0[k], u1[k], n_mus, lengths, speeds, arms, forces)
        for c in range(n):
            acc = y[c]
            for r in range(6):
                acc += h * B[r] * K[r, c]
            y_new[c] = acc
        t_new = t_stop if last else t + h
        _rhs(t_new, y_new, K[6], exps, coef, mus, skel, act, lam[k], knots[k], knots[k + 1],
             u0[k], u1[k], n_mus, lengths, speeds, arms, forces)
        stats[3] += 6
        finite = True
        err = 0.0
        for c in range(n):
            if not math.isfinite(y_new[c]) or not math.isfinite(K[6, c]):
                finite = False
                break
            e = 0.0
            for r in range(7):
                e += E[r] * K[r, c]
            sc = atol + rtol * max(abs(y[c]), abs(y_new[c]))
            q = h * e / sc
            err += q * q
        if fixed_step > 0:
            if not finite:
                status = 2
                break
            accept = True
            factor = 1.0
        elif not finite:
            accept = False
            factor = 0.2
        else:
            err = math.sqrt(err / n)
            accept = err <= 1.0
            if err == 0.0:
                factor = 5.0
            else:
                factor = min(5.0, max(0.2, 0.9 * err ** -0.2))
            if not accept:
                factor = min(factor, 1.0)
        if not accept:
            n_rej += 1
            hp = h * factor
            continue
        n_steps += 1
        # dense output at the requested times in (t, t_new]
        while io < n_out and t_out[io] <= t_new + 1e-12 * max(1.0, abs(t_new)):
            th = (t_out[io] - t) / h
            if th > 1.0:
                th = 1.0
            p1 = th
            p2 = th * th
            p3 = p2 * th
            p4 = p3 * th
            for c in range(n):
                acc = 0.0
                for r in range(7):
                    acc += K[r, c] * (P[r, 0] * p1 + P[r, 1] * p2 + P[r, 2] * p3 + P[r, 3] * p4)
                out[io, c] = y[c] + h * acc
            io += 1
        t = t_new
        for c in range(n):
            y[c] = y_new[c]
        bad = False
        for j in range(N_DOF):
            if abs(y[j]) > max_angle:
                bad = True
        if bad:
            status = 1
            break
        if last and k + 1 < n_knots - 1 and t >= knots[k + 1]:
            k += 1  # crossed a knot: the stimulation may jump, restart the FSAL stage
            _rhs(t, y, K[0], exps, coef, mus, skel, act, lam[k], knots[k], knots[k + 1], u0[k],
                 u1[k], n_mus, lengths, speeds, arms, forces)
            stats[3] += 1
        else:
            for c in range(n):
                K[0, c] = K[6, c]
        if fixed_step > 0:
            hp = fixed_step
        elif last:
            hp = max(hp, h * factor)
        else:
            hp = h * factor
    stats[0] = status
    stats[1] = n_steps
    stats[2] = n_rej
    for c in range(n):
        fail_x[c] = y[c]
    stats[4] = io
    return t if status != 0 else hp


def _integrate(t_out: Any, x0: Any, h0: Any, exps: Any, coef: Any, mus: Any, skel: Any,
                act: Any, lam: Any, knots: Any, n_knots: Any, u0: Any, u1: Any, rtol: float,
                atol: float, max_step: float, fixed_step: float, max_angle: float,
                max_steps: int, A: Any, B: Any, C: Any, E: Any,
                P: Any) -> Any:  # pragma: no cover
    """Integrate every member (the loop over members is ``prange``)."""
    n_mem = x0.shape[0]
    n = x0.shape[1]
    out = np.empty((n_mem, t_out.shape[0], n))
    fail_x = np.empty((n_mem, n))
    stats = np.zeros((n_mem, 5), dtype=np.int64)
    h_last = np.empty(n_mem)
    for m in numba.prange(n_mem):
        h_last[m] = _integrate_one(t_out, x0[m], h0[m], exps, coef[m], mus[m], skel[m], act[m],
                                   lam[m], knots[m], n_knots[m], u0[m], u1[m], rtol, atol,
                                   max_step, fixed_step, max_angle, max_steps, out[m], fail_x[m],
                                   stats[m], A, B, C, E, P)
    return out, fail_x, stats, h_last


_integrate_serial, _integrate_batch = serial_and_parallel(_integrate)


@numba.njit(cache=True)
def _derived_one(states: Any, exps: Any, coef: Any, mus: Any, skel: Any, act: Any, acc: Any,
                 frc: Any, m_act: Any, m_pas: Any, m_grv: Any) -> None:  # pragma: no cover
    n_t = states.shape[0]
    n_mus = coef.shape[0]
    lengths = np.empty(n_mus)
    speeds = np.empty(n_mus)
    arms = np.empty((n_mus, N_DOF))
    forces = np.empty(n_mus)
    for it in range(n_t):
        x = states[it]
        _muscle_state(x, exps, coef, mus, act, n_mus, lengths, speeds, arms, forces)
        for i in range(n_mus):
            frc[it, i] = forces[i]
        for j in range(N_DOF):
            ma = 0.0
            for i in range(n_mus):
                ma += arms[i, j] * forces[i]
            mp = _passive(x[j], x[N_DOF + j], skel[j])
            mg = act[11] * math.cos(x[1]) if j == 1 else 0.0
            m_act[it, j] = ma
            m_pas[it, j] = mp
            m_grv[it, j] = mg
            acc[it, j] = (ma + mp + mg) / skel[j, 0]


@numba.njit(cache=True, parallel=True)
def _derived_batch(states: Any, exps: Any, coef: Any, mus: Any, skel: Any, act: Any, acc: Any,
                   frc: Any, m_act: Any, m_pas: Any, m_grv: Any) -> None:  # pragma: no cover
    for m in numba.prange(states.shape[0]):
        _derived_one(states[m], exps, coef[m], mus[m], skel[m], act[m], acc[m], frc[m],
                     m_act[m], m_pas[m], m_grv[m])


def _derived(states: FloatArray, exps: IntArray, coef: FloatArray, mus: FloatArray,
             skel: FloatArray, act: FloatArray) -> tuple[FloatArray, ...]:
    n_mem, n_t, _ = states.shape
    n_mus = coef.shape[1]
    acc = np.empty((n_mem, n_t, N_DOF))
    frc = np.empty((n_mem, n_t, n_mus))
    m_act = np.empty((n_mem, n_t, N_DOF))
    m_pas = np.empty((n_mem, n_t, N_DOF))
    m_grv = np.empty((n_mem, n_t, N_DOF))
    if n_mem == 1:
        _derived_one(states[0], exps, coef[0], mus[0], skel[0], act[0], acc[0], frc[0],
                     m_act[0], m_pas[0], m_grv[0])
    else:
        _derived_batch(states, exps, coef, mus, skel, act, acc, frc, m_act, m_pas, m_grv)
    return acc, frc, m_act, m_pas, m_grv


# ----------------------------------------------------------------------------- records
@dataclass(frozen=True, slots=True, kw_only=True)
class TremorTrajectory:
    """Result of :func:`simulate`. ``...`` is ``()`` for one run and ``(N,)`` for a batch.

    Attributes
    ----------
    time : (n_t,) s
    coordinate_names : ("flexion", "deviation", "pro_sup")
    muscle_names : tuple of str, ``n_mus`` names
    angles, velocities, accelerations : (..., n_t, 3) rad, rad/s, rad/s^2
    activations : (..., n_t, n_mus) calcium activation ``a`` (unit-free)
    fatigue : (..., n_t, n_mus) fitness ``p`` in ``[p_min, 1]``
    pulse_width : (..., n_t, n_mus) s, the stimulation at ``time``
    forces : (..., n_t, n_mus) N, active muscle forces
    active_moments : (..., n_t, 3) N m, ``R(q) F``
    passive_moments : (..., n_t, 3) N m, elastic + damping (+ extra linear stiffness)
    gravity_moments : (..., n_t, 3) N m, ``m g d cos(theta_RUD)`` on RUD
    n_steps, n_rejected, n_rhs : (...,) int, accepted steps, rejected steps and
        right-hand-side evaluations.
    """

    time: FloatArray
    coordinate_names: tuple[str, ...]
    muscle_names: tuple[str, ...]
    angles: FloatArray
    velocities: FloatArray
    accelerations: FloatArray
    activations: FloatArray
    fatigue: FloatArray
    pulse_width: FloatArray
    forces: FloatArray
    active_moments: FloatArray
    passive_moments: FloatArray
    gravity_moments: FloatArray
    n_steps: IntArray
    n_rejected: IntArray
    n_rhs: IntArray

    @property
    def batch_size(self) -> int | None:
        """``N`` for a batch, None for a single run."""
        return None if self.angles.ndim == 2 else int(self.angles.shape[0])

    def member(self, i: int) -> TremorTrajectory:
        """Member ``i`` of a batch as a single-run trajectory."""
        if self.batch_size is None:
            raise CarpusError("member(): this trajectory is a single run, not a batch")
        if not -self.batch_size <= i < self.batch_size:
            raise CarpusError(f"member(): index {i} out of range for a batch of {self.batch_size}")
        kw = {f: getattr(self, f)[i] for f in _BATCHED}
        return TremorTrajectory(time=self.time, coordinate_names=self.coordinate_names,
                                muscle_names=self.muscle_names, **kw)


_BATCHED = ("angles", "velocities", "accelerations", "activations", "fatigue", "pulse_width",
            "forces", "active_moments", "passive_moments", "gravity_moments", "n_steps",
            "n_rejected", "n_rhs")


# ----------------------------------------------------------------------------- members
@dataclass(frozen=True, slots=True)
class _Member:
    muscle_names: tuple[str, ...]
    exps: IntArray
    coef: FloatArray
    mus: FloatArray
    skel: FloatArray
    act: FloatArray
    params: Any


def _act_row(p: Any) -> FloatArray:
    return np.array([p.eps_FL, p.fv_a, p.fv_b, p.fv_c, p.fv_d, p.tau_act, p.tau_deact,
                     float(p.fatigue), p.p_min, p.T_fat, p.T_rec, p.m * p.g * p.d])


def _skel(p: Any, passive: Sequence[Any]) -> FloatArray:
    skel = np.zeros((N_DOF, 8))
    skel[:, 0] = p.inertia()
    skel[:, 1] = [p.K_FE, p.K_RUD, p.K_PS]
    # Without a passive moment about a DoF: exp(-700) terms, i.e. zero.
    skel[:, 3] = -_EXP_CAP
    skel[:, 5] = -_EXP_CAP
    for j, pm in enumerate(passive):
        if pm is None:
            continue
        skel[j, 2:] = [pm.damping, pm.k1, pm.k2, pm.k3, pm.k4, pm.k5]
    return skel


def _from_params(p: Any, moment_arms: str) -> _Member:
    from carpus.models.yao2012 import DOFS, MUSCLES, _monsabert_fit

    r = p.moment_arms()
    l0 = np.array([getattr(p, f"ltilde0_{m}") * getattr(p, f"lopt_{m}") for m in MUSCLES])
    if moment_arms == "constant":
        exps = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.int64)
        coef = np.column_stack([l0, -r.T])
    elif moment_arms == "monsabert2018":
        fit_exps, fit = _monsabert_fit()
        exps = np.array(list(fit_exps) + [(0, 0, 1)], np.int64)
        coef = np.array([list(fit[m]) + [-r[2, i]] for i, m in enumerate(MUSCLES)])
        coef[:, 0] = l0
    elif str(moment_arms).lower().endswith(".osim"):
        from carpus.models.yao2012 import _osim_fit

        fit_exps, fit = _osim_fit(str(moment_arms))
        exps = np.array(fit_exps, np.int64)
        coef = np.array([list(fit[m]) for m in MUSCLES])
        coef[:, 0] = l0
    else:
        raise CarpusError(
            f"moment_arms must be 'constant', 'monsabert2018' or a path to wrist.osim; "
            f"got {moment_arms!r}")
    lopt = np.array([getattr(p, f"lopt_{m}") for m in MUSCLES])
    mus = np.column_stack([[getattr(p, f"Fmax_{m}") for m in MUSCLES], lopt, p.vmax * lopt])
    return _Member(MUSCLES, exps, coef, mus, _skel(p, [p.passive_moment(d) for d in DOFS]),
                   _act_row(p), p)


def _from_model(model: Model, p: Any) -> _Member:
    from carpus.geometry.paths import PolynomialPathSet
    from carpus.models.yao2012 import COORDINATES

    if tuple(model.coordinate_names) != COORDINATES:
        raise CarpusError(
            f"simulate: model {model.name!r} must have the coordinates {', '.join(COORDINATES)} "
            f"in this order; it has {', '.join(model.coordinate_names)}")
    if model.n_muscles == 0:
        raise CarpusError(f"simulate: model {model.name!r} has no muscles")
    if not all(isinstance(ps, PolynomialPathSet) for ps in model.paths):
        raise CarpusError(
            f"simulate: model {model.name!r} must use polynomial paths (PolynomialPathSpec); "
            "fit a surrogate of point paths first")
    exps = np.zeros((0, N_DOF), np.int64)
    rows: dict[tuple[int, ...], int] = {}
    for ps in model.paths:
        for e in np.asarray(ps.exponents):
            rows.setdefault(tuple(int(v) for v in e), len(rows))
    exps = np.array(list(rows), np.int64).reshape(len(rows), N_DOF)
    coef = np.zeros((model.n_muscles, len(rows)))
    for ps in model.paths:
        for r_, mi in enumerate(np.asarray(ps.muscles)):
            for t_, e in enumerate(np.asarray(ps.exponents)):
                coef[mi, rows[tuple(int(v) for v in e)]] += ps.coefficients[r_, t_]
    lopt = np.asarray(model.optimal_fiber_length, dtype=np.float64)
    mus = np.column_stack([model.max_isometric_force, lopt,
                           np.asarray(model.max_contraction_velocity) * lopt])
    passive: list[Any] = [None] * N_DOF
    for pm in model.passive_moments:
        if not isinstance(pm, EdrichPassiveMoment):
            raise CarpusError(
                f"simulate: passive moment {type(pm).__name__} about {pm.coordinate!r} is not "
                "supported (only EdrichPassiveMoment)")
        j = model.coordinate(pm.coordinate)
        if passive[j] is not None:
            raise CarpusError(f"simulate: two passive moments about {pm.coordinate!r}")
        passive[j] = pm
    return _Member(tuple(model.muscle_names), exps, coef, mus, _skel(p, passive), _act_row(p), p)


# ----------------------------------------------------------------------------- stimulation
def _train_knots(train: AbstractPulseWidthTrain, t0: float, t1: float,
                 fallback_step: float) -> FloatArray:
    return train_edges(train, t0, t1, fallback_step)


def _stimulation_arrays(protocol: StimulationProtocol | None, muscle_names: tuple[str, ...],
                        p: Any, t0: float, t1: float) -> tuple[FloatArray, FloatArray, FloatArray,
                                                               FloatArray, bool]:
    """Knots (K+1,), u at segment starts and ends (K, n_mus), lam (n_mus,), hold flag."""
    n_mus = len(muscle_names)
    if protocol is None:
        knots = np.array([t0, t1])
        z = np.zeros((1, n_mus))
        return knots, z, z.copy(), np.zeros(n_mus), False
    cols = []
    for name in protocol.muscle_names:
        if name not in muscle_names:
            raise unknown("muscle", name, muscle_names)
        cols.append(muscle_names.index(name))
    edges = [np.array([t0, t1])]
    if protocol.duration is not None:
        edges.append(np.array([0.0, protocol.duration]))
    for tr in protocol.trains:
        edges.append(_train_knots(tr, t0, t1, 1e-3))
    knots = np.unique(np.concatenate(edges))
    knots = knots[(knots >= t0) & (knots <= t1)]
    # merge knots closer than 1e-9 s (floating-point duplicates of the same edge)
    keep = np.concatenate([[True], np.diff(knots) > 1e-9])
    knots = knots[keep]
    knots[-1] = t1
    if knots.size < 2:
        knots = np.array([t0, t1])
    a, b = knots[:-1], knots[1:]
    span = b - a
    ta, tb = a + 1e-6 * span, b - 1e-6 * span
    freq = np.asarray(protocol.frequency, dtype=np.float64)

    def exc(t: FloatArray) -> FloatArray:
        pw = protocol.pulse_width(t)
        ar = np.clip((pw - p.PWd) / (p.PWs - p.PWd), 0.0, 1.0)
        x = (p.q * freq) ** 2
        return ar * (x / (1.0 + x))

    ua, ub = exc(ta), exc(tb)
    slope = (ub - ua) / (tb - ta)[:, None]
    u_start = np.zeros((a.size, n_mus))
    u_end = np.zeros((a.size, n_mus))
    u_start[:, cols] = ua - slope * (ta - a)[:, None]
    u_end[:, cols] = ub + slope * (b - tb)[:, None]
    lam = np.zeros(n_mus)
    lam[cols] = 1.0 - p.beta + p.beta * (freq / p.f_ref) ** 2
    return knots, u_start, u_end, lam, True


# ----------------------------------------------------------------------------- API
def initial_state(*, angles: Any = (0.0, 0.0, 0.0), velocities: Any = (0.0, 0.0, 0.0),
                  activation: Any = 0.0, fitness: Any = 1.0, n_muscles: int = 4) -> FloatArray:
    """A state vector ``[theta (3) rad, theta_dot (3) rad/s, a (n_mus), p (n_mus)]``.

    Defaults are spec 1.6's initial state: at rest, neutral, ``a = 0``, ``p = 1``.
    """
    th = np.broadcast_to(np.asarray(angles, np.float64), (N_DOF,))
    om = np.broadcast_to(np.asarray(velocities, np.float64), (N_DOF,))
    a = np.broadcast_to(np.asarray(activation, np.float64), (n_muscles,))
    p = np.broadcast_to(np.asarray(fitness, np.float64), (n_muscles,))
    return np.concatenate([th, om, a, p])


def _as_list(x: Any, kind: type) -> tuple[list[Any], bool]:
    if x is None or isinstance(x, kind):
        return [x], False
    if isinstance(x, Sequence) and not isinstance(x, str):
        items = list(x)
        if not items:
            raise CarpusError(f"simulate: an empty sequence of {kind.__name__}")
        return items, True
    raise CarpusError(f"simulate: expected a {kind.__name__} or a sequence of them; got "
                      f"{type(x).__name__}")


def simulate(
    model_or_params: Any,
    stimulation: StimulationProtocol | Sequence[StimulationProtocol] | None,
    t_span: tuple[float, float],
    x0: Any = None,
    *,
    rtol: float = 1e-6,
    atol: float = 1e-6,
    batch: Sequence[Mapping[str, float]] | None = None,
    params: Any = None,
    moment_arms: Literal["constant", "monsabert2018"] = "constant",
    t_eval: Any = None,
    output_step: float = 1e-3,
    max_step: float = 0.02,
    fixed_step: float | None = None,
    max_angle: float = 2.0 * math.pi,
    max_steps: int = 10_000_000,
    chunk: int = 64,
    progress: Callable[[int, int], None] | None = None,
) -> TremorTrajectory:
    """Forward-simulate the FES-driven Yao 2012 wrist (spec 1.1-1.6), one run or a batch.

    Parameters
    ----------
    model_or_params : Yao2012Parameters, sequence of them, or Model
        Parameters (the constant moment-arm model, or ``moment_arms``), or a compiled
        model with coordinates ``flexion, deviation, pro_sup``, polynomial paths
        and Edrich passive moments (e.g. ``carpus.load_model("yao2012", ...)``); a
        model supplies geometry, F_max, l_opt, v_max and passive moments, while
        inertia, gravity, curves and FES constants come from ``params``.
    stimulation : StimulationProtocol, sequence of them, or None
        Pulse widths (s) and frequencies (Hz) per muscle (names must be model
        muscles; muscles not named are unstimulated). None: no stimulation.
        Square-burst, constant and sampled trains are integrated exactly at their
        switching times; any other :class:`AbstractPulseWidthTrain` is sampled
        every 1 ms and held.
    t_span : (t0, t1) s
    x0 : (n_state,) or (N, n_state), optional
        Initial state(s), see :func:`initial_state`; default rest at neutral, a = 0, p = 1.
    rtol, atol : float
        Relative and absolute tolerances of the error control (state units: rad,
        rad/s, unit-free).
    batch : sequence of mappings, optional
        Per-member overrides of :class:`Yao2012Parameters` fields applied to the
        base parameters (e.g. randomised parameter sets); names are checked.
    params : Yao2012Parameters, optional
        With a Model: the non-geometric parameters (default the documented ones).
    moment_arms : "constant" or "monsabert2018"
        Geometry used with parameter records (see :func:`carpus.models.yao2012.yao2012_spec`).
    t_eval : (n_t,) s, optional
        Output times inside ``t_span``, increasing, starting at t0; default
        ``t0, t0 + output_step, ..., t1``.
    output_step : float
        s, default 1 ms.
    max_step : float
        Largest step (s).
    fixed_step : float, optional
        Fixed step (s) without error control, for convergence studies.
    max_angle : float
        rad; a member whose angle exceeds it has diverged.
    max_steps : int
        Per member.
    chunk : int
        Members per compiled call (progress granularity).
    progress : callable(done, total), optional
        Called after each chunk of members (and time slice of a long run).

    Returns
    -------
    TremorTrajectory
        Leading axis ``N`` when any of ``model_or_params``, ``stimulation``,
        ``x0`` or ``batch`` is a batch, else none. The batch size is the common
        length (length-1 inputs broadcast).

    Raises
    ------
    CarpusError
        Bad input, or a diverged member: the message gives the member, the time
        and the state (degrees) at failure. Nothing is returned partially.
    """
    from carpus.models.yao2012 import Yao2012Parameters, with_overrides

    if isinstance(model_or_params, Model):
        base = params if params is not None else Yao2012Parameters()
        if not isinstance(base, Yao2012Parameters):
            raise CarpusError("simulate: params must be a Yao2012Parameters")
        bases, b1 = [base], False
        model: Model | None = model_or_params
    else:
        bases, b1 = _as_list(model_or_params, Yao2012Parameters)
        if bases[0] is None:
            raise CarpusError("simulate: give a Yao2012Parameters or a Model")
        model = None
    protocols, b2 = _as_list(stimulation, StimulationProtocol)
    overrides = list(batch) if batch is not None else [{}]
    b3 = batch is not None
    if b3 and not overrides:
        raise CarpusError("simulate: batch is empty")
    x0_arr = None if x0 is None else np.asarray(x0, dtype=np.float64)
    b4 = x0_arr is not None and x0_arr.ndim == 2
    sizes = {len(bases), len(protocols), len(overrides), 1 if not b4 else x0_arr.shape[0]}
    sizes.discard(1)
    if len(sizes) > 1:
        raise CarpusError(f"simulate: batch sizes do not match: {sorted(sizes)}")
    n_mem = sizes.pop() if sizes else 1
    batched = b1 or b2 or b3 or b4

    try:
        t0, t1 = (float(v) for v in t_span)
    except (TypeError, ValueError):
        raise CarpusError(f"simulate: t_span must be (t0, t1) in s; got {t_span!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t1)) or t1 <= t0:
        raise CarpusError(f"simulate: t_span must be finite with t1 > t0; got {t_span!r}")
    for name, val in (("rtol", rtol), ("atol", atol), ("max_step", max_step),
                      ("output_step", output_step), ("max_angle", max_angle)):
        if not (isinstance(val, int | float) and math.isfinite(val) and val > 0):
            raise CarpusError(f"simulate: {name} must be a positive number; got {val!r}")
    if fixed_step is not None and not (math.isfinite(fixed_step) and fixed_step > 0):
        raise CarpusError(f"simulate: fixed_step must be > 0; got {fixed_step!r}")
    if t_eval is None:
        n = int(math.floor((t1 - t0) / output_step + 1e-9))
        t_out = t0 + output_step * np.arange(n + 1)
        if t_out[-1] < t1 - 1e-12:
            t_out = np.append(t_out, t1)
        t_out[-1] = t1 if abs(t_out[-1] - t1) < 1e-9 else t_out[-1]
    else:
        t_out = np.asarray(t_eval, dtype=np.float64).reshape(-1)
        if (t_out.size < 2 or not np.all(np.isfinite(t_out)) or np.any(np.diff(t_out) <= 0)
                or t_out[0] != t0 or t_out[-1] > t1):
            raise CarpusError("simulate: t_eval must increase strictly from t0 and stay within "
                              "t_span, with at least 2 times")

    members: list[_Member] = []
    for k in range(n_mem):
        b = bases[k if len(bases) > 1 else 0]
        ov = overrides[k if len(overrides) > 1 else 0]
        p = with_overrides(b, dict(ov)) if ov else b
        members.append(_from_model(model, p) if model is not None else _from_params(p, moment_arms))
    muscle_names = members[0].muscle_names
    exps = members[0].exps
    if any(m.exps.shape != exps.shape or np.any(m.exps != exps) for m in members):
        raise CarpusError("simulate: all batch members must share the path structure")
    n_mus = len(muscle_names)
    n_state = 2 * N_DOF + 2 * n_mus

    stim = [_stimulation_arrays(protocols[k if len(protocols) > 1 else 0], muscle_names,
                                members[k].params, t0, t1) for k in range(n_mem)]
    kmax = max(s[0].size for s in stim)
    knots = np.empty((n_mem, kmax))
    n_knots = np.empty(n_mem, np.int64)
    u0 = np.zeros((n_mem, kmax - 1, n_mus))
    u1 = np.zeros((n_mem, kmax - 1, n_mus))
    lam = np.zeros((n_mem, kmax - 1, n_mus))
    for k, (kn, ua, ub, lm, _) in enumerate(stim):
        knots[k, :kn.size] = kn
        knots[k, kn.size:] = t1
        n_knots[k] = kn.size
        u0[k, :kn.size - 1] = ua
        u1[k, :kn.size - 1] = ub
        lam[k] = lm

    if x0_arr is None:
        x0_all = np.tile(initial_state(n_muscles=n_mus), (n_mem, 1))
    else:
        if x0_arr.shape[-1] != n_state or x0_arr.ndim > 2:
            raise CarpusError(f"simulate: x0 must have shape ({n_state},) or (N, {n_state}); "
                              f"got {x0_arr.shape}")
        if not np.all(np.isfinite(x0_arr)):
            raise CarpusError("simulate: x0 must be finite")
        x0_all = np.ascontiguousarray(np.broadcast_to(x0_arr, (n_mem, n_state)))
    coef = np.stack([m.coef for m in members])
    mus = np.stack([m.mus for m in members])
    skel = np.stack([m.skel for m in members])
    act = np.stack([m.act for m in members])

    states = np.empty((n_mem, t_out.size, n_state))
    stats = np.zeros((n_mem, 5), np.int64)
    # Time slices of ~5 s simulated time, so that long runs report progress too.
    n_slices = max(1, int(math.ceil((t_out[-1] - t0) / 5.0))) if progress else 1
    bounds = np.unique(np.linspace(0, t_out.size - 1, n_slices + 1).round().astype(np.int64))
    total = int(math.ceil(n_mem / chunk)) * (bounds.size - 1)
    done = 0
    fs = -1.0 if fixed_step is None else float(fixed_step)
    for c0 in range(0, n_mem, chunk):
        sl = slice(c0, min(n_mem, c0 + chunk))
        x_start = x0_all[sl].copy()
        h0 = np.zeros(x_start.shape[0])
        for s0, s1 in zip(bounds[:-1], bounds[1:], strict=True):
            kernel = _integrate_batch if sl.stop - sl.start > 1 else _integrate_serial
            out, fail_x, st, h_last = kernel(
                np.ascontiguousarray(t_out[s0:s1 + 1]), x_start, h0, exps, coef[sl], mus[sl],
                skel[sl], act[sl], lam[sl], knots[sl], n_knots[sl], u0[sl], u1[sl], float(rtol),
                float(atol), float(max_step), fs, float(max_angle), int(max_steps), _A, _B, _C,
                _E, _P)
            bad = np.flatnonzero(st[:, 0] != 0)
            if bad.size:
                i = int(bad[0])
                t_fail = float(h_last[i])
                xs = fail_x[i]
                raise CarpusError(
                    f"integration diverged ({STATUS[int(st[i, 0])]}) for member {c0 + i} at "
                    f"t = {t_fail:.6g} s: angles (deg) {np.round(np.rad2deg(xs[:3]), 3).tolist()}, "
                    f"velocities (deg/s) {np.round(np.rad2deg(xs[3:6]), 3).tolist()}, "
                    f"activations {np.round(xs[6:6 + n_mus], 4).tolist()}")
            states[sl, s0:s1 + 1] = out
            stats[sl, 1:4] += st[:, 1:4]
            x_start = np.ascontiguousarray(out[:, -1])
            h0 = h_last
            done += 1
            if progress is not None:
                progress(done, total)

    acc, frc, m_act, m_pas, m_grv = _derived(states, exps, coef, mus, skel, act)
    pw = np.zeros((n_mem, t_out.size, n_mus))
    for k in range(n_mem):
        prot = protocols[k if len(protocols) > 1 else 0]
        if prot is not None:
            cols = [muscle_names.index(nm) for nm in prot.muscle_names]
            pw[k][:, cols] = prot.pulse_width(t_out)
    fields = {
        "angles": states[..., :N_DOF], "velocities": states[..., N_DOF:2 * N_DOF],
        "accelerations": acc, "activations": states[..., 2 * N_DOF:2 * N_DOF + n_mus],
        "fatigue": states[..., 2 * N_DOF + n_mus:], "pulse_width": pw, "forces": frc,
        "active_moments": m_act, "passive_moments": m_pas, "gravity_moments": m_grv,
        "n_steps": stats[:, 1], "n_rejected": stats[:, 2], "n_rhs": stats[:, 3],
    }
    if not batched:
        fields = {k: v[0] for k, v in fields.items()}
    from carpus.models.yao2012 import COORDINATES

    return TremorTrajectory(time=frozen(t_out, dtype=None), coordinate_names=COORDINATES,
                            muscle_names=muscle_names,
                            **{k: frozen(v, dtype=None) for k, v in fields.items()})

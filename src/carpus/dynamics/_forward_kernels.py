"""Compiled right-hand side of :mod:`carpus.dynamics.forward` (numba).

One function, :func:`evaluate`, computes for one member at one instant the state
derivative and, on request, the outputs (MTU lengths, tendon forces, excitations):

1. coordinates: the free ones from the state, locked ones held (``q_full``);
2. the chain: poses, Jacobians, mass matrix and bias forces
   (:func:`carpus.dynamics.multibody.pose_dynamics_into`, free coordinates only), or,
   for a chain whose mass matrix no pose changes and whose bias forces vanish
   (:func:`carpus.dynamics.multibody.constant_mass_matrix`, e.g. Yao's rotors), that
   matrix and the poses alone;
3. the muscle paths (the compiled via-point/cylinder kernel, OpenSim's wrap objects
   through :mod:`carpus.geometry._osim_wrap_kernels`, or polynomials);
4. each muscle: excitation (interpolated, clamped to its control limits),
   activation derivative, tendon force (rigid: inline, without the general muscle
   kernel's output table; equilibrium; or fibre-length state with the muscle class's
   own fibre-velocity rule);
5. generalised forces: muscles, passive joint moments, constant external
   moments; then ``M q̈ = τ − h`` by Cholesky.

The data tuple layout is built by ``forward._pack`` and documented there.
"""

from __future__ import annotations

import math

import numba

from carpus.activation.dynamics import activation_derivative
from carpus.dynamics.multibody import pose_dynamics_into
from carpus.geometry import _osim_wrap_kernels as OWK
from carpus.geometry._kernels import _one_pose, chain_pose
from carpus.muscles import _kernels as K
from carpus.muscles.fiber_dynamics import fiber_state

# muscle modes
RIGID, EQUILIBRIUM, FIBER_STATE = 0, 1, 2
# passive-moment codes
PASSIVE_MONSABERT, PASSIVE_EDRICH, PASSIVE_LINEAR, PASSIVE_COSINE = 0, 1, 2, 3
# control interpolation
LINEAR, HOLD = 0, 1
# evaluation status
OK, NON_FINITE, FIBER_COLLAPSED, SINGULAR_MASS = 0, 1, 2, 3

_EXP_CAP = 700.0
_RAD2DEG = 180.0 / math.pi


@numba.njit(cache=True)
def _branch(p, j, theta):  # pragma: no cover
    m_max, theta_max, k, zeta = p[j], p[j + 1], p[j + 2], p[j + 3]
    e = math.exp(min(zeta * theta / theta_max, _EXP_CAP))
    return -k * theta + m_max * math.exp(-zeta) * (e - 1.0)


@numba.njit(cache=True)
def passive_moment(code, p, theta, omega):  # pragma: no cover
    """One passive joint moment (N m) at angle ``theta`` (rad) and speed ``omega`` (rad/s)."""
    if code == PASSIVE_MONSABERT:
        m = _branch(p, 0, theta) if theta > 0.0 else _branch(p, 4, theta)
        return m - p[8] * omega
    if code == PASSIVE_LINEAR:  # p = [stiffness, rest, damping]
        return -p[0] * (theta - p[1]) - p[2] * omega
    if code == PASSIVE_COSINE:  # p = [amplitude, phase]
        return p[0] * math.cos(theta + p[1])
    deg = theta * _RAD2DEG
    e1 = math.exp(min(p[0] + p[1] * deg, _EXP_CAP))
    e2 = math.exp(min(p[2] + p[3] * deg, _EXP_CAP))
    return e1 - e2 + p[4] - p[5] * omega


@numba.njit(cache=True)
def excitation(tk, uk, mode, t, i):  # pragma: no cover
    """Excitation of muscle ``i`` at ``t`` from knots ``tk`` (n_k,), ``uk`` (n_k, n_mus).

    LINEAR: interpolated between knots. HOLD: the value of the last knot at or before
    ``t`` (right-continuous); the integrators stop every step at the knots and
    evaluate a step's end one float before a knot and its start one float after it,
    so each step sees its own interval's value.
    """
    n = tk.shape[0]
    if n == 1 or t <= tk[0]:
        return uk[0, i]
    if t >= tk[n - 1]:
        return uk[n - 1, i]
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if tk[mid] <= t:
            lo = mid
        else:
            hi = mid
    if mode == HOLD:
        return uk[lo, i]
    s = (t - tk[lo]) / (tk[hi] - tk[lo])
    return uk[lo, i] + (uk[hi, i] - uk[lo, i]) * s


@numba.njit(cache=True)
def _cholesky_solve(a, b, n):  # pragma: no cover
    """Solve a x = b in place (b becomes x) for a symmetric positive definite a; False if not."""
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k]
        if not (d > 0.0):
            return False
        d = math.sqrt(d)
        a[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= a[i, k] * b[k]
        b[i] = s / a[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= a[k, i] * b[k]
        b[i] = s / a[i, i]
    return True


@numba.njit(cache=True, inline="always")
def _rigid_tendon(kinds, cp, mp, lmt, vmt, a):  # pragma: no cover
    """A rigid-tendon muscle: tendon force (N), fibre length (m), active fibre force (N)
    and cos(pennation).

    The rigid branch of :func:`carpus.muscles._kernels._one` (fibre length and velocity
    from the MTU's, spec 2.4.1), without its output table, its ``asin`` and its call:
    cos(pennation) is the fibre's projection on the tendon, ``sqrt(l_m^2 - h^2) / l_m``.
    """
    h = mp[K.HEIGHT]
    lopt = mp[K.L_OPT]
    slack = lmt - mp[K.L_TS]
    lm = math.sqrt(slack * slack + h * h)
    if lm <= 0.0:
        lm = 1e-3 * lopt
    vt = max(-1.0, min(1.0, vmt * slack / lm / (lopt * mp[K.V_MAX])))
    act, pas, _ = K._fiber_force(kinds, cp, mp, lm, vt, a)
    along = math.sqrt(max(lm * lm - h * h, 0.0))
    return (act + pas) * along / lm, lm, act, along / lm  # _one's rounding, bit for bit


@numba.njit(cache=True)
def _osim_one_pose(rot, trans, wjac, vjac, qall, osa, osw):  # pragma: no cover
    """Lengths and moment arms of the OpenSim wrap paths (no moving points) at pose 0."""
    (_, pt0, pt_seg, pt_local, pt_cc, pt_lo, pt_hi, pt_mv, wr0, wr_obj, wr_lo, wr_hi,
     wr_method, obj_kind, obj_seg, obj_rot, obj_trans, obj_size, obj_axis, obj_sign,
     obj_active) = osa
    (out_len, out_arm, out_pull, mv_loc, mv_jac, seg_on, world, active, path, c_pt, c_len,
     f_has, f_pt, fr_r, fr_c, order, result, work, fan, ja, jb) = osw
    OWK._poses(0, 1, 1, OWK.ARMS, rot, trans, wjac, vjac, qall, mv_loc, mv_jac, seg_on, pt0,
               pt_seg, pt_local, pt_cc, pt_lo, pt_hi, pt_mv, wr0, wr_obj, wr_lo, wr_hi,
               wr_method, obj_kind, obj_seg, obj_rot, obj_trans, obj_size, obj_axis, obj_sign,
               obj_active, out_len, out_arm, out_pull, world, active, path, c_pt, c_len, f_has,
               f_pt, fr_r, fr_c, order, result, work, fan, ja, jb)


# inlined (numba IR) into rhs, its one compiled caller: the three data tuples are
# then not passed through a second call (wrist6: 11.4 -> 10.6 us per rhs call)
@numba.njit(cache=True, inline="always", error_model="numpy")
def evaluate(t, y, dy, shared, member, work, want_outputs, fout):  # pragma: no cover
    """State derivative ``dy`` of one member at ``t``; returns a status code (0 ok).

    With ``want_outputs``, ``fout`` (4, n_mus) receives MTU length (m), tendon
    force (N), excitation and fibre length (m) per muscle.
    """
    (parent, hfirst, hcount, haxis, hpoint, htrans, seg_rot, seg_off, hoff, hgrad, all_off,
     all_grad, free, q_fixed, pp_muscles, pt_seg, pt_local, n_points, cond_coord, cond_lo,
     cond_hi, slot_row, slot_after, slot_cyl, slot_cc, slot_lo, slot_hi, cyl_seg, cyl_point,
     cyl_axis, cyl_side, cyl_radius, poly_muscles, poly_exps, poly_coefs, mode, state_index,
     fcode, acode, pm_code, pm_free, fat_index, osa, const_mass) = shared
    (mass, com, inertia, gravity, kinds, cp, mp, fp, ap, umin, umax, pm_params, tau_ext, tk, uk,
     cmode, fat, m_const) = member
    (amount, rot, trans, wjac, vjac, hw, hc, mm, h, q, qd, qall, out_len, out_arm, out_cyl,
     out_slot, x, jac, jc_p, jc_q, buf, best, frame, seg_on, eff, out_wrench, lengths, arms,
     tau, qfull, res, vb, jcw, osw) = work
    n_f = free.shape[0]
    n_mus = mode.shape[0]
    for j in range(n_f):
        q[j] = y[j]
        qd[j] = y[n_f + j]
    if const_mass[0]:
        # the mass matrix of every pose, no bias forces: only the poses, for the paths
        for i in range(n_f):
            h[i] = 0.0
            for j in range(n_f):
                mm[i, j] = m_const[i, j]
        if pp_muscles.shape[0] > 0 or osa[0].shape[0] > 0:
            for k in range(haxis.shape[0]):
                s = hoff[k]
                for j in range(n_f):
                    s += hgrad[k, j] * q[j]
                amount[k] = s
            chain_pose(parent, hfirst, hcount, haxis, hpoint, htrans, amount, hgrad, seg_rot,
                       seg_off, rot[0], trans[0], wjac[0], vjac[0], hw, hc)
    else:
        pose_dynamics_into(parent, hfirst, hcount, haxis, hpoint, htrans, seg_rot, seg_off, hoff,
                           hgrad, mass, com, inertia, gravity, q, qd, amount, rot[0], trans[0],
                           wjac[0], vjac[0], hw, hc, mm, h, vb, jcw)
    # every coordinate (coupled ones too) for the path conditions and polynomials
    for c in range(all_off.shape[0]):
        s = all_off[c]
        for j in range(n_f):
            s += all_grad[c, j] * q[j]
        qall[0, c] = s
    for c in range(qfull.shape[0]):
        qfull[c] = q_fixed[c]
    for j in range(n_f):
        qfull[free[j]] = q[j]
    if pp_muscles.shape[0] > 0:
        _one_pose(0, rot, trans, wjac, vjac, qall, pt_seg, pt_local, n_points, cond_coord,
                  cond_lo, cond_hi, slot_row, slot_after, slot_cyl, slot_cc, slot_lo, slot_hi,
                  cyl_seg, cyl_point, cyl_axis, cyl_side, cyl_radius, out_len, out_arm, out_cyl,
                  out_slot, x, jac, jc_p, jc_q, buf, best, frame, False, seg_on, eff,
                  out_wrench)
        for r in range(pp_muscles.shape[0]):
            m = pp_muscles[r]
            lengths[m] = out_len[0, r]
            for j in range(n_f):
                arms[m, j] = out_arm[0, r, j]
    os_muscles = osa[0]
    if os_muscles.shape[0] > 0:
        _osim_one_pose(rot, trans, wjac, vjac, qall, osa, osw)
        os_len, os_arm = osw[0], osw[1]
        for r in range(os_muscles.shape[0]):
            m = os_muscles[r]
            lengths[m] = os_len[0, r]
            for j in range(n_f):
                arms[m, j] = os_arm[0, r, j]
    n_terms = poly_exps.shape[0]
    for r in range(poly_muscles.shape[0]):
        m = poly_muscles[r]
        lengths[m] = 0.0
        for j in range(n_f):
            arms[m, j] = 0.0
        for k in range(n_terms):
            mono = 1.0
            for c in range(poly_exps.shape[1]):
                for _ in range(poly_exps[k, c]):
                    mono *= qfull[c]
            lengths[m] += poly_coefs[r, k] * mono
            for j in range(n_f):
                c = free[j]
                e = poly_exps[k, c]
                if e == 0:
                    continue
                d = float(e)
                for cc in range(poly_exps.shape[1]):
                    ee = poly_exps[k, cc] - 1 if cc == c else poly_exps[k, cc]
                    for _ in range(ee):
                        d *= qfull[cc]
                arms[m, j] -= poly_coefs[r, k] * d
    for j in range(n_f):
        tau[j] = tau_ext[j] - h[j]
    status = OK
    n_y0 = 2 * n_f
    for i in range(n_mus):
        vmt = 0.0
        for j in range(n_f):
            vmt -= arms[i, j] * qd[j]
        u = excitation(tk, uk, cmode, t, i)
        u = min(max(u, umin[i]), umax[i])
        a = y[n_y0 + i]
        dy[n_y0 + i] = activation_derivative(acode[i], ap[i], a, u)
        lmt = lengths[i]
        lm = math.nan
        if mode[i] == FIBER_STATE:
            k = n_y0 + n_mus + state_index[i]
            lm = y[k]
            dlm, ft, st = fiber_state(fcode[i], fp[i], kinds[i], cp[i], mp[i], lm, lmt, vmt, a)
            if st >= 2:  # 1 = clamped at the minimum fibre length: valid (OpenSim too)
                status = FIBER_COLLAPSED
            dy[k] = dlm
        else:
            if mode[i] == RIGID:
                ft, lm, fact, cphi = _rigid_tendon(kinds[i], cp[i], mp[i], lmt, vmt, a)
            else:
                K._one(kinds[i], cp[i], mp[i], lmt, vmt, a, True, True, 0.3, 1.8, 1e-9, 60,
                       res)
                ft = res[K.O_FT]
                lm = res[K.O_LM]
                fact = res[K.O_FACT]
                cphi = math.cos(res[K.O_PHI])
            kp = fat_index[i]
            if kp >= 0:  # FES fatigue (Yao 2012): fitness p scales the active force
                pf = y[kp]
                ft -= (1.0 - pf) * fact * cphi
                x = min(max(a * fat[i, 3], 0.0), 1.0)
                dy[kp] = (fat[i, 0] - pf) * x / fat[i, 1] + (1.0 - pf) * (1.0 - x) / fat[i, 2]
        for j in range(n_f):
            tau[j] += arms[i, j] * ft
        if want_outputs:
            fout[0, i] = lmt
            fout[1, i] = ft
            fout[2, i] = u
            fout[3, i] = lm
    for p in range(pm_code.shape[0]):
        j = pm_free[p]
        if j >= 0:
            tau[j] += passive_moment(pm_code[p], pm_params[p], q[j], qd[j])
    if not _cholesky_solve(mm, tau, n_f):
        return SINGULAR_MASS
    for j in range(n_f):
        dy[j] = qd[j]
        dy[n_f + j] = tau[j]
    for k in range(dy.shape[0]):
        if not math.isfinite(dy[k]):
            return NON_FINITE
    return status


@numba.njit(cache=True, error_model="numpy")
def rhs(t, y, dy, data):  # pragma: no cover
    """The integrators' right-hand side: ``data = (shared, member, work, fout)``."""
    shared, member, work, fout = data
    return evaluate(t, y, dy, shared, member, work, False, fout)

"""Compiled (numba) kernels: cylinder wrapping and point-path evaluation.

These loops are the single implementation of the wrap and path arithmetic; the
public functions in :mod:`carpus.geometry.wrapping` and
:mod:`carpus.geometry.paths` reshape arrays and call them. See those modules for
the mathematics.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from carpus._compiled import serial_and_parallel

TWO_PI = 2.0 * math.pi
N_WRAP_OUT = 15  # active, length, arc, tangent_in(3), tangent_out(3), dir_start(3), dir_end(3)


@njit(cache=True, fastmath=False)
def wrap_one(px, py, pz, qx, qy, qz, cx, cy, cz, ax, ay, az, sx, sy, sz, r, out):
    """Wrap segment P→Q over a cylinder; writes N_WRAP_OUT values into ``out``."""
    an = math.sqrt(ax * ax + ay * ay + az * az)
    ax, ay, az = ax / an, ay / an, az / an
    sd = sx * ax + sy * ay + sz * az
    ex, ey_, ez_ = sx - sd * ax, sy - sd * ay, sz - sd * az
    en = math.sqrt(ex * ex + ey_ * ey_ + ez_ * ez_)
    ex, ey_, ez_ = ex / en, ey_ / en, ez_ / en
    # e_y = axis x e_x
    fx = ay * ez_ - az * ey_
    fy = az * ex - ax * ez_
    fz = ax * ey_ - ay * ex
    dpx, dpy, dpz = px - cx, py - cy, pz - cz
    dqx, dqy, dqz = qx - cx, qy - cy, qz - cz
    p1 = dpx * ex + dpy * ey_ + dpz * ez_
    p2 = dpx * fx + dpy * fy + dpz * fz
    p3 = dpx * ax + dpy * ay + dpz * az
    q1 = dqx * ex + dqy * ey_ + dqz * ez_
    q2 = dqx * fx + dqy * fy + dqz * fz
    q3 = dqx * ax + dqy * ay + dqz * az
    # Counter-clockwise about the axis puts the path on the side half iff P→Q runs along +e_y.
    sense = 1.0 if q2 - p2 >= 0.0 else -1.0
    rho_p = math.hypot(p1, p2)
    rho_q = math.hypot(q1, q2)
    dx, dy, dz = qx - px, qy - py, qz - pz
    straight = math.sqrt(dx * dx + dy * dy + dz * dz)
    inv = 1.0 / straight if straight > 0.0 else 0.0
    active = False
    if rho_p > r and rho_q > r:
        acos_p = math.acos(r / rho_p)
        acos_q = math.acos(r / rho_q)
        phi_p = sense * math.atan2(p2, p1)
        phi_q = sense * math.atan2(q2, q1)
        dphi = (phi_q - phi_p) % TWO_PI
        dpsi = dphi - acos_p - acos_q
        active = dpsi > 0.0
    if not active:
        out[0] = 0.0
        out[1] = straight
        out[2] = 0.0
        out[3], out[4], out[5] = px, py, pz
        out[6], out[7], out[8] = px, py, pz
        out[9], out[10], out[11] = dx * inv, dy * inv, dz * inv
        out[12], out[13], out[14] = dx * inv, dy * inv, dz * inv
        return
    alpha = phi_p + acos_p
    beta = alpha + dpsi
    s_p = math.sqrt(rho_p * rho_p - r * r)
    s_q = math.sqrt(rho_q * rho_q - r * r)
    arc2d = r * dpsi
    l2 = s_p + arc2d + s_q
    dzc = q3 - p3
    length = math.hypot(l2, dzc)
    z1 = p3 + dzc * s_p / l2
    z2 = p3 + dzc * (s_p + arc2d) / l2
    out[0] = 1.0
    out[1] = length
    out[2] = arc2d * length / l2
    for base, ang, z in ((3, alpha, z1), (6, beta, z2)):
        u1, u2 = r * math.cos(ang), sense * r * math.sin(ang)
        out[base] = cx + u1 * ex + u2 * fx + z * ax
        out[base + 1] = cy + u1 * ey_ + u2 * fy + z * ay
        out[base + 2] = cz + u1 * ez_ + u2 * fz + z * az
    for base, ang in ((9, alpha), (12, beta)):
        t1, t2 = -math.sin(ang) * l2 / length, sense * math.cos(ang) * l2 / length
        tz = dzc / length
        out[base] = t1 * ex + t2 * fx + tz * ax
        out[base + 1] = t1 * ey_ + t2 * fy + tz * ay
        out[base + 2] = t1 * ez_ + t2 * fz + tz * az


@njit(cache=True)
def wrap_many(p, q, c, a, s, r, out):
    """Row-wise :func:`wrap_one` over (n, 3) inputs and (n,) radii into (n, 15)."""
    for i in range(p.shape[0]):
        wrap_one(p[i, 0], p[i, 1], p[i, 2], q[i, 0], q[i, 1], q[i, 2], c[i, 0], c[i, 1], c[i, 2],
                 a[i, 0], a[i, 1], a[i, 2], s[i, 0], s[i, 1], s[i, 2], r[i], out[i])


@njit(cache=True, inline="always")
def _body_point_jacobian(w, v, n, seg, x, y, z, out, k):
    """out[k, :, j] = W[n, seg][:, j] x (x, y, z) + V[n, seg][:, j] (one pose ``n``).

    Full arrays and indices, no views: a view per point cost more than the arithmetic
    in the forward-dynamics right-hand side (array structs and reference counts).
    """
    for j in range(w.shape[3]):
        wx, wy, wz = w[n, seg, 0, j], w[n, seg, 1, j], w[n, seg, 2, j]
        out[k, 0, j] = wy * z - wz * y + v[n, seg, 0, j]
        out[k, 1, j] = wz * x - wx * z + v[n, seg, 1, j]
        out[k, 2, j] = wx * y - wy * x + v[n, seg, 2, j]


@njit(cache=True, inline="always")
def _body_point_jacobian_2d(w, v, n, seg, x, y, z, out):
    """:func:`_body_point_jacobian` into a (3, n_dof) ``out``."""
    for j in range(w.shape[3]):
        wx, wy, wz = w[n, seg, 0, j], w[n, seg, 1, j], w[n, seg, 2, j]
        out[0, j] = wy * z - wz * y + v[n, seg, 0, j]
        out[1, j] = wz * x - wx * z + v[n, seg, 1, j]
        out[2, j] = wx * y - wy * x + v[n, seg, 2, j]


def _point_paths(rot, trans, wjac, vjac, q, pt_seg, pt_local, n_points, cond_coord, cond_lo,
                cond_hi, slot_row, slot_after, slot_cyl, slot_cc, slot_lo, slot_hi, cyl_seg,
                cyl_point, cyl_axis, cyl_side, cyl_radius, seg_on, out_len, out_arm, out_slot_cyl,
                out_slot, out_wrench):
    """Lengths, moment arms and wrap states of padded point paths, pose by pose.

    Shapes: rot (N, n_seg, 3, 3), trans (N, n_seg, 3), wjac/vjac (N, n_seg, 3, n_dof),
    q (N, n_all) every coordinate (for the conditions); outputs out_len (N, n_m), out_arm (N, n_m, n_dof), out_slot_cyl
    (N, n_s) (-1 straight) and out_slot (N, n_s, 15) (the winning wrap). With any
    ``seg_on`` (n_seg,) True, out_wrench (N, n_m, 6) gets each muscle's force and
    moment about the origin, per unit tension, on those segments. Poses are split
    into blocks that run in parallel; each pose is independent.
    """
    n_pose = rot.shape[0]
    n_p = pt_seg.shape[1]
    n_dof = wjac.shape[3]
    block = 256
    want = False
    for i in range(seg_on.shape[0]):
        want = want or seg_on[i]
    n_block = (n_pose + block - 1) // block
    for b in prange(n_block):
        x = np.empty((n_p, 3))
        jac = np.empty((n_p, 3, n_dof))
        jc_p = np.empty((3, n_dof))
        jc_q = np.empty((3, n_dof))
        buf = np.empty(N_WRAP_OUT)
        best = np.empty(N_WRAP_OUT)
        frame = np.empty(9)
        eff = np.empty(n_p, np.int64)
        for n in range(b * block, min(n_pose, (b + 1) * block)):
            _one_pose(n, rot, trans, wjac, vjac, q, pt_seg, pt_local, n_points, cond_coord,
                      cond_lo, cond_hi, slot_row, slot_after, slot_cyl, slot_cc, slot_lo,
                      slot_hi, cyl_seg, cyl_point, cyl_axis, cyl_side, cyl_radius, out_len,
                      out_arm, out_slot_cyl, out_slot, x, jac, jc_p, jc_q, buf, best, frame,
                      want, seg_on, eff, out_wrench)


@njit(cache=True)
def _one_pose(n, rot, trans, wjac, vjac, q, pt_seg, pt_local, n_points, cond_coord, cond_lo,
              cond_hi, slot_row, slot_after, slot_cyl, slot_cc, slot_lo, slot_hi, cyl_seg,
              cyl_point, cyl_axis, cyl_side, cyl_radius, out_len, out_arm, out_slot_cyl,
              out_slot, x, jac, jc_p, jc_q, buf, best, frame, want, seg_on, eff, out_wrench):
    n_m = pt_seg.shape[0]
    n_dof = wjac.shape[3]
    n_s, n_c = slot_cyl.shape
    for m in range(n_m):
        for k in range(n_points[m]):
            cc = cond_coord[m, k]
            if cc >= 0 and not (cond_lo[m, k] <= q[n, cc] <= cond_hi[m, k]):
                x[k] = x[k - 1]
                jac[k] = jac[k - 1]
                eff[k] = eff[k - 1]
                continue
            s = pt_seg[m, k]
            eff[k] = s
            lx, ly, lz = pt_local[m, k, 0], pt_local[m, k, 1], pt_local[m, k, 2]
            for i in range(3):
                x[k, i] = (rot[n, s, i, 0] * lx + rot[n, s, i, 1] * ly + rot[n, s, i, 2] * lz
                           + trans[n, s, i])
            _body_point_jacobian(wjac, vjac, n, s, x[k, 0], x[k, 1], x[k, 2], jac, k)
        total = 0.0
        for j in range(n_dof):
            out_arm[n, m, j] = 0.0
        for k in range(n_points[m] - 1):
            dx, dy, dz = x[k + 1, 0] - x[k, 0], x[k + 1, 1] - x[k, 1], x[k + 1, 2] - x[k, 2]
            seg_len = math.sqrt(dx * dx + dy * dy + dz * dz)
            total += seg_len
            if seg_len > 0.0:
                for j in range(n_dof):
                    out_arm[n, m, j] -= (dx * (jac[k + 1, 0, j] - jac[k, 0, j])
                                         + dy * (jac[k + 1, 1, j] - jac[k, 1, j])
                                         + dz * (jac[k + 1, 2, j] - jac[k, 2, j])) / seg_len
        for sl in range(n_s):
            if slot_row[sl] != m:
                continue
            i0 = slot_after[sl]
            i1 = i0 + 1
            chosen = -1
            best_len = -1.0
            for ci in range(n_c):
                cyl = slot_cyl[sl, ci]
                if cyl < 0:
                    continue
                cc = slot_cc[sl, ci]
                if cc >= 0 and not (slot_lo[sl, ci] <= q[n, cc] <= slot_hi[sl, ci]):
                    continue
                s = cyl_seg[cyl]
                for i in range(3):
                    frame[i] = (rot[n, s, i, 0] * cyl_point[cyl, 0]
                                + rot[n, s, i, 1] * cyl_point[cyl, 1]
                                + rot[n, s, i, 2] * cyl_point[cyl, 2] + trans[n, s, i])
                    frame[3 + i] = (rot[n, s, i, 0] * cyl_axis[cyl, 0]
                                    + rot[n, s, i, 1] * cyl_axis[cyl, 1]
                                    + rot[n, s, i, 2] * cyl_axis[cyl, 2])
                    frame[6 + i] = (rot[n, s, i, 0] * cyl_side[cyl, 0]
                                    + rot[n, s, i, 1] * cyl_side[cyl, 1]
                                    + rot[n, s, i, 2] * cyl_side[cyl, 2])
                wrap_one(x[i0, 0], x[i0, 1], x[i0, 2], x[i1, 0], x[i1, 1], x[i1, 2],
                         frame[0], frame[1], frame[2], frame[3], frame[4], frame[5],
                         frame[6], frame[7], frame[8], cyl_radius[cyl], buf)
                if buf[0] > 0.5 and buf[1] > best_len:
                    best_len = buf[1]
                    chosen = cyl
                    best[:] = buf
            out_slot_cyl[n, sl] = chosen
            if chosen < 0:
                out_slot[n, sl, 0] = 0.0
                continue
            out_slot[n, sl] = best
            dx, dy, dz = x[i1, 0] - x[i0, 0], x[i1, 1] - x[i0, 1], x[i1, 2] - x[i0, 2]
            seg_len = math.sqrt(dx * dx + dy * dy + dz * dz)
            total += best[1] - seg_len
            s = cyl_seg[chosen]
            _body_point_jacobian_2d(wjac, vjac, n, s, x[i0, 0], x[i0, 1], x[i0, 2], jc_p)
            _body_point_jacobian_2d(wjac, vjac, n, s, x[i1, 0], x[i1, 1], x[i1, 2], jc_q)
            for j in range(n_dof):
                wrapped = 0.0
                plain = 0.0
                for i in range(3):
                    wrapped += best[9 + i] * (jac[i0, i, j] - jc_p[i, j])
                    wrapped -= best[12 + i] * (jac[i1, i, j] - jc_q[i, j])
                    if seg_len > 0.0:
                        plain -= (x[i1, i] - x[i0, i]) / seg_len * (jac[i1, i, j] - jac[i0, i, j])
                out_arm[n, m, j] += wrapped - plain
        out_len[n, m] = total
        if want:
            _muscle_wrench(n, m, x, eff, n_points[m], slot_row, slot_after, cyl_seg, seg_on,
                           out_slot_cyl, out_slot, out_wrench[n, m])


def _chain_kinematics(parent, hinge_first, hinge_count, hinge_axis, hinge_point, hinge_translation,
                     amount, grad, seg_rot, seg_off, rot, trans, wjac, vjac):
    """Compose each segment's hinges (product of exponentials), pose by pose.

    amount (N, n_h) and grad (N, n_h, n_dof) are the hinge amounts and their
    gradients; outputs rot (N, n_seg, 3, 3), trans (N, n_seg, 3) and the spatial
    Jacobians wjac, vjac (N, n_seg, 3, n_dof). Parents precede children.
    """
    n_pose = amount.shape[0]
    n_h = hinge_axis.shape[0]
    for n in prange(n_pose):
        hinge_w = np.empty((n_h, 3))
        hinge_c = np.empty((n_h, 3))
        chain_pose(parent, hinge_first, hinge_count, hinge_axis, hinge_point, hinge_translation,
                   amount[n], grad[n], seg_rot, seg_off, rot[n], trans[n], wjac[n], vjac[n],
                   hinge_w, hinge_c)


@njit(cache=True)
def chain_pose(parent, hinge_first, hinge_count, hinge_axis, hinge_point, hinge_translation,
               amount, grad, seg_rot, seg_off, rot, trans, wjac, vjac, hinge_w, hinge_c):
    """One pose of :func:`_chain_kinematics` (arrays without the pose axis).

    Also writes each hinge's world axis ``hinge_w`` (n_h, 3) and a world point on
    it ``hinge_c`` (n_h, 3) (for a sliding axis, the point is unused).

    The running rotation ``R_a`` and translation ``t_a`` of the segment being composed
    are held in scalars (no work arrays: this runs inside the forward-dynamics
    right-hand side); the arithmetic, and so every result bit, is that of the
    array form it replaced.
    """
    n_seg = parent.shape[0]
    n_dof = grad.shape[1]
    for s in range(n_seg):
        p = parent[s]
        if p < 0:
            r00, r01, r02 = 1.0, 0.0, 0.0
            r10, r11, r12 = 0.0, 1.0, 0.0
            r20, r21, r22 = 0.0, 0.0, 1.0
            t0, t1, t2 = 0.0, 0.0, 0.0
            for i in range(3):
                for j in range(n_dof):
                    wjac[s, i, j] = 0.0
                    vjac[s, i, j] = 0.0
        else:
            r00, r01, r02 = rot[p, 0, 0], rot[p, 0, 1], rot[p, 0, 2]
            r10, r11, r12 = rot[p, 1, 0], rot[p, 1, 1], rot[p, 1, 2]
            r20, r21, r22 = rot[p, 2, 0], rot[p, 2, 1], rot[p, 2, 2]
            t0, t1, t2 = trans[p, 0], trans[p, 1], trans[p, 2]
            for i in range(3):
                for j in range(n_dof):
                    wjac[s, i, j] = wjac[p, i, j]
                    vjac[s, i, j] = vjac[p, i, j]
        for k in range(hinge_first[s], hinge_first[s] + hinge_count[s]):
            ax, ay, az = hinge_axis[k, 0], hinge_axis[k, 1], hinge_axis[k, 2]
            wx = r00 * ax + r01 * ay + r02 * az
            wy = r10 * ax + r11 * ay + r12 * az
            wz = r20 * ax + r21 * ay + r22 * az
            hinge_w[k, 0], hinge_w[k, 1], hinge_w[k, 2] = wx, wy, wz
            th = amount[k]
            if hinge_translation[k]:
                hinge_c[k, 0], hinge_c[k, 1], hinge_c[k, 2] = t0, t1, t2
                for j in range(n_dof):
                    g = grad[k, j]
                    vjac[s, 0, j] += wx * g
                    vjac[s, 1, j] += wy * g
                    vjac[s, 2, j] += wz * g
                t0 += wx * th
                t1 += wy * th
                t2 += wz * th
                continue
            px, py, pz = hinge_point[k, 0], hinge_point[k, 1], hinge_point[k, 2]
            cx = r00 * px + r01 * py + r02 * pz + t0
            cy = r10 * px + r11 * py + r12 * pz + t1
            cz = r20 * px + r21 * py + r22 * pz + t2
            hinge_c[k, 0], hinge_c[k, 1], hinge_c[k, 2] = cx, cy, cz
            mx, my, mz = wy * cz - wz * cy, wz * cx - wx * cz, wx * cy - wy * cx
            for j in range(n_dof):
                g = grad[k, j]
                if g != 0.0:
                    wjac[s, 0, j] += wx * g
                    wjac[s, 1, j] += wy * g
                    wjac[s, 2, j] += wz * g
                    vjac[s, 0, j] -= mx * g
                    vjac[s, 1, j] -= my * g
                    vjac[s, 2, j] -= mz * g
            sn, cs = math.sin(th), math.cos(th)
            vc = 1.0 - cs
            k00 = cs + ax * ax * vc
            k01 = ax * ay * vc - az * sn
            k02 = ax * az * vc + ay * sn
            k10 = ay * ax * vc + az * sn
            k11 = cs + ay * ay * vc
            k12 = ay * az * vc - ax * sn
            k20 = az * ax * vc - ay * sn
            k21 = az * ay * vc + ax * sn
            k22 = cs + az * az * vc
            # t_a += R_a (p - R_k p); R_a = R_a R_k
            qx = px - (k00 * px + k01 * py + k02 * pz)
            qy = py - (k10 * px + k11 * py + k12 * pz)
            qz = pz - (k20 * px + k21 * py + k22 * pz)
            t0 += r00 * qx + r01 * qy + r02 * qz
            t1 += r10 * qx + r11 * qy + r12 * qz
            t2 += r20 * qx + r21 * qy + r22 * qz
            r00, r01, r02 = (r00 * k00 + r01 * k10 + r02 * k20, r00 * k01 + r01 * k11 + r02 * k21,
                             r00 * k02 + r01 * k12 + r02 * k22)
            r10, r11, r12 = (r10 * k00 + r11 * k10 + r12 * k20, r10 * k01 + r11 * k11 + r12 * k21,
                             r10 * k02 + r11 * k12 + r12 * k22)
            r20, r21, r22 = (r20 * k00 + r21 * k10 + r22 * k20, r20 * k01 + r21 * k11 + r22 * k21,
                             r20 * k02 + r21 * k12 + r22 * k22)
        ox, oy, oz = seg_off[s, 0], seg_off[s, 1], seg_off[s, 2]
        trans[s, 0] = r00 * ox + r01 * oy + r02 * oz + t0
        trans[s, 1] = r10 * ox + r11 * oy + r12 * oz + t1
        trans[s, 2] = r20 * ox + r21 * oy + r22 * oz + t2
        for j in range(3):
            a0, a1, a2 = seg_rot[s, 0, j], seg_rot[s, 1, j], seg_rot[s, 2, j]
            rot[s, 0, j] = r00 * a0 + r01 * a1 + r02 * a2
            rot[s, 1, j] = r10 * a0 + r11 * a1 + r12 * a2
            rot[s, 2, j] = r20 * a0 + r21 * a1 + r22 * a2


@njit(cache=True)
def _pull(px, py, pz, qx, qy, qz, p_on, q_on, w):
    """Add the pull of a straight piece P→Q (unit tension) on whichever end is 'on'."""
    if p_on == q_on:
        return
    dx, dy, dz = qx - px, qy - py, qz - pz
    ln = math.sqrt(dx * dx + dy * dy + dz * dz)
    if ln == 0.0:
        return
    ux, uy, uz = dx / ln, dy / ln, dz / ln
    if not p_on:  # the force acts at Q, toward P
        ux, uy, uz = -ux, -uy, -uz
        px, py, pz = qx, qy, qz
    w[0] += ux
    w[1] += uy
    w[2] += uz
    w[3] += py * uz - pz * uy
    w[4] += pz * ux - px * uz
    w[5] += px * uy - py * ux


@njit(cache=True)
def _muscle_wrench(n, m, x, eff, n_pt, slot_row, slot_after, cyl_seg, seg_on, out_slot_cyl,
                   out_slot, w):
    """Force and moment (about the origin) of muscle ``m`` on the 'on' segments, one pose."""
    for i in range(6):
        w[i] = 0.0
    for k in range(n_pt - 1):
        a_on, b_on = seg_on[eff[k]], seg_on[eff[k + 1]]
        wrapped = -1
        for sl in range(slot_row.shape[0]):
            if slot_row[sl] == m and slot_after[sl] == k and out_slot_cyl[n, sl] >= 0:
                wrapped = sl
        if wrapped < 0:
            _pull(x[k, 0], x[k, 1], x[k, 2], x[k + 1, 0], x[k + 1, 1], x[k + 1, 2], a_on, b_on, w)
            continue
        c_on = seg_on[cyl_seg[out_slot_cyl[n, wrapped]]]
        t = out_slot[n, wrapped]
        _pull(x[k, 0], x[k, 1], x[k, 2], t[3], t[4], t[5], a_on, c_on, w)
        _pull(t[6], t[7], t[8], x[k + 1, 0], x[k + 1, 1], x[k + 1, 2], c_on, b_on, w)


# Each loop over poses exists once, compiled twice: serial for small batches (thread
# start-up would dominate) and parallel over poses for large ones.
PARALLEL_MIN_POSES = 2048


_point_paths_serial, _point_paths_parallel = serial_and_parallel(_point_paths)
_chain_serial, _chain_parallel = serial_and_parallel(_chain_kinematics)


def point_paths(rot, *args):
    """Dispatch :func:`_point_paths` to the serial or parallel compiled version."""
    fn = _point_paths_parallel if rot.shape[0] >= PARALLEL_MIN_POSES else _point_paths_serial
    fn(rot, *args)


def chain_kinematics(*args):
    """Dispatch :func:`_chain_kinematics` to the serial or parallel compiled version."""
    amount = args[6]
    fn = _chain_parallel if amount.shape[0] >= PARALLEL_MIN_POSES else _chain_serial
    fn(*args)

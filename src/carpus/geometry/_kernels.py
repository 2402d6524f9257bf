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


@njit(cache=True)
def _body_point_jacobian(w, v, seg, x, y, z, out):
    """out[:, j] = W[seg][:, j] x (x, y, z) + V[seg][:, j] for one pose."""
    for j in range(w.shape[2]):
        wx, wy, wz = w[seg, 0, j], w[seg, 1, j], w[seg, 2, j]
        out[0, j] = wy * z - wz * y + v[seg, 0, j]
        out[1, j] = wz * x - wx * z + v[seg, 1, j]
        out[2, j] = wx * y - wy * x + v[seg, 2, j]


@njit(cache=True, parallel=True)
def point_paths(rot, trans, wjac, vjac, q, pt_seg, pt_local, n_points, cond_coord, cond_lo,
                cond_hi, slot_row, slot_after, slot_cyl, slot_cc, slot_lo, slot_hi, cyl_seg,
                cyl_point, cyl_axis, cyl_side, cyl_radius, out_len, out_arm, out_slot_cyl,
                out_slot):
    """Lengths, moment arms and wrap states of padded point paths, pose by pose.

    Shapes: rot (N, n_seg, 3, 3), trans (N, n_seg, 3), wjac/vjac (N, n_seg, 3, n_dof),
    q (N, n_all) every coordinate (for the conditions); outputs out_len (N, n_m), out_arm (N, n_m, n_dof), out_slot_cyl
    (N, n_s) (-1 straight) and out_slot (N, n_s, 15) (the winning wrap). Poses are
    split into blocks that run in parallel; each pose is independent.
    """
    n_pose = rot.shape[0]
    n_p = pt_seg.shape[1]
    n_dof = wjac.shape[3]
    block = 256
    n_block = (n_pose + block - 1) // block
    for b in prange(n_block):
        x = np.empty((n_p, 3))
        jac = np.empty((n_p, 3, n_dof))
        jc_p = np.empty((3, n_dof))
        jc_q = np.empty((3, n_dof))
        buf = np.empty(N_WRAP_OUT)
        best = np.empty(N_WRAP_OUT)
        frame = np.empty(9)
        for n in range(b * block, min(n_pose, (b + 1) * block)):
            _one_pose(n, rot, trans, wjac, vjac, q, pt_seg, pt_local, n_points, cond_coord,
                      cond_lo, cond_hi, slot_row, slot_after, slot_cyl, slot_cc, slot_lo,
                      slot_hi, cyl_seg, cyl_point, cyl_axis, cyl_side, cyl_radius, out_len,
                      out_arm, out_slot_cyl, out_slot, x, jac, jc_p, jc_q, buf, best, frame)


@njit(cache=True)
def _one_pose(n, rot, trans, wjac, vjac, q, pt_seg, pt_local, n_points, cond_coord, cond_lo,
              cond_hi, slot_row, slot_after, slot_cyl, slot_cc, slot_lo, slot_hi, cyl_seg,
              cyl_point, cyl_axis, cyl_side, cyl_radius, out_len, out_arm, out_slot_cyl,
              out_slot, x, jac, jc_p, jc_q, buf, best, frame):
    n_m = pt_seg.shape[0]
    n_dof = wjac.shape[3]
    n_s, n_c = slot_cyl.shape
    if True:
        for m in range(n_m):
            for k in range(n_points[m]):
                cc = cond_coord[m, k]
                if cc >= 0 and not (cond_lo[m, k] <= q[n, cc] <= cond_hi[m, k]):
                    x[k] = x[k - 1]
                    jac[k] = jac[k - 1]
                    continue
                s = pt_seg[m, k]
                lx, ly, lz = pt_local[m, k, 0], pt_local[m, k, 1], pt_local[m, k, 2]
                for i in range(3):
                    x[k, i] = (rot[n, s, i, 0] * lx + rot[n, s, i, 1] * ly + rot[n, s, i, 2] * lz
                               + trans[n, s, i])
                _body_point_jacobian(wjac[n], vjac[n], s, x[k, 0], x[k, 1], x[k, 2], jac[k])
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
                _body_point_jacobian(wjac[n], vjac[n], s, x[i0, 0], x[i0, 1], x[i0, 2], jc_p)
                _body_point_jacobian(wjac[n], vjac[n], s, x[i1, 0], x[i1, 1], x[i1, 2], jc_q)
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

"""Multibody dynamics of a model's chain: mass matrix, bias and gravity forces.

The equations of motion in the independent coordinates ``q`` are

    M(q) q̈ + h(q, q̇) = τ,      h = C(q, q̇) q̇ − G(q)

with, over the segments ``s`` (mass ``m_s``, centre of mass ``p_s``, inertia ``I_s``
about it, all in the world frame) and their point Jacobian ``J_c`` and angular
Jacobian ``J_ω``:

    M = Σ_s m_s J_cᵀ J_c + J_ωᵀ I_s J_ω
    h = Σ_s J_cᵀ m_s (a_c,bias − g) + J_ωᵀ (I_s α_bias + ω × I_s ω)

The velocity-product accelerations ``a_c,bias`` and ``α_bias`` are exact: each
hinge's spatial axis ``ξ_k`` (world frame) moves with the twist ``V`` of the body
it is fixed on, so ``ξ̇_k = [V, ξ_k]`` (the spatial cross product), and a segment's
bias acceleration is ``Σ_k ξ̇_k θ̇_k`` along its chain (Featherstone 2008, ch. 2-3,
in the spatial-frame form of the product of exponentials, Murray, Li & Sastry 1994).
Coupled coordinates enter through the hinge amounts, which must be *affine* in
``q`` (OpenSim's LinearFunction couplers and joint functions); the model is
checked once by :func:`skeleton` and refused with a named error otherwise.

This is the same balance that :func:`carpus.dynamics.inverse.inverse_dynamics`
evaluates with finite-difference Jacobian rates; the tests hold the two against
each other and against OpenSim's forward dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from carpus.errors import SpecError
from carpus.geometry._kernels import chain_pose
from carpus.geometry.kinematics import _hinge_amounts, expand_coordinates
from carpus.model import Model

__all__ = ["Skeleton", "skeleton", "mass_matrix", "bias_forces"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Largest departure (rad or m) from an affine map that a joint or coupler function may
#: have over the coordinate ranges. OpenSim files often store linear couplers as
#: SimmSplines through rounded points (wrist.osim: slopes 0.5 and 0.4999992), which
#: are linear to ~1e-7.
AFFINE_TOLERANCE = 1e-6


@dataclass(frozen=True, slots=True, kw_only=True)
class Skeleton:
    """A model's chain as the compiled dynamics kernels take it.

    Attributes
    ----------
    parent, hinge_first, hinge_count : (n_seg,) int
    hinge_axis, hinge_point : (n_h, 3); hinge_translation : (n_h,) bool
    segment_rotation (n_seg, 3, 3), segment_offset (n_seg, 3) m
    hinge_offset : (n_h,) rad or m, hinge amount at q = 0.
    hinge_gradient : (n_h, n_dof), d(amount)/dq (constant: affine hinges).
    all_offset : (n_all,), all_gradient : (n_all, n_dof): every coordinate (coupled
        ones included) as an affine function of q.
    mass : (n_seg,) kg; com : (n_seg, 3) m; inertia : (n_seg, 3, 3) kg m^2 (segment frames).
    free : (n_free,) int, the unlocked coordinates (the dynamic ones).
    """

    parent: IntArray
    hinge_first: IntArray
    hinge_count: IntArray
    hinge_axis: FloatArray
    hinge_point: FloatArray
    hinge_translation: NDArray[np.bool_]
    segment_rotation: FloatArray
    segment_offset: FloatArray
    hinge_offset: FloatArray
    hinge_gradient: FloatArray
    all_offset: FloatArray
    all_gradient: FloatArray
    mass: FloatArray
    com: FloatArray
    inertia: FloatArray
    free: IntArray

    def arrays(self) -> tuple:
        """The geometry arrays in the order of :func:`pose_dynamics`'s first arguments."""
        return (self.parent, self.hinge_first, self.hinge_count, self.hinge_axis,
                self.hinge_point, self.hinge_translation, self.segment_rotation,
                self.segment_offset, self.hinge_offset, self.hinge_gradient)


def _describe_hinge(model: Model, k: int) -> str:
    seg = model.segment_names[int(model.hinge_segment[k])]
    c = int(model.hinge_coordinate[k])
    coord = model.all_coordinate_names[c] if c >= 0 else "no coordinate"
    fn = model.hinge_function[k]
    what = type(fn).__name__ if fn is not None else "linear"
    return f"hinge {k} of segment {seg!r} ({what} of {coord})"


def skeleton(model: Model, *, q_probe: FloatArray | None = None) -> Skeleton:
    """Compile a model's chain for the dynamics kernels.

    The hinge amounts and coupled coordinates are fitted by an affine map of ``q``
    over the coordinate ranges (17 poses, least squares).

    Raises
    ------
    SpecError
        When a hinge amount or a coupled coordinate departs from that map by more than
        :data:`AFFINE_TOLERANCE` (a curved SimmSpline joint function, say): forward
        dynamics supports linear joint and coupler functions only; the error names the
        hinge or the coupler.

    Departures
    ----------
    A function that is linear only to within :data:`AFFINE_TOLERANCE` is replaced by
    its affine fit (wrist.osim's carpal couplers: ~1e-7 rad).
    """
    n_dof = model.n_dof
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(model.coordinate_range[:, 0]), model.coordinate_range[:, 0], -1.0)
    hi = np.where(np.isfinite(model.coordinate_range[:, 1]), model.coordinate_range[:, 1], 1.0)
    probes = lo + (hi - lo) * rng.random((16, n_dof)) if q_probe is None else np.atleast_2d(q_probe)
    qs = np.vstack([np.zeros((1, n_dof)), probes])
    design = np.hstack([np.ones((len(qs), 1)), qs])
    q_all, dq_all = expand_coordinates(model, qs)
    amounts, _ = _hinge_amounts(model, q_all, dq_all)
    n_h = len(model.hinge_segment)
    a = np.stack([np.broadcast_to(x, (len(qs),)) for x in amounts], axis=-1) if n_h else \
        np.zeros((len(qs), 0))
    fit_h = np.linalg.lstsq(design, a, rcond=None)[0]
    bad = np.flatnonzero(np.max(np.abs(design @ fit_h - a), axis=0) > AFFINE_TOLERANCE)
    if bad.size:
        raise SpecError(
            f"model {model.name!r}: {_describe_hinge(model, int(bad[0]))} is not linear in the "
            "coordinates; forward dynamics supports joints and couplers whose functions are "
            f"linear (to {AFFINE_TOLERANCE:g} rad or m over the coordinate ranges)")
    offset, gradient = fit_h[0].copy(), np.ascontiguousarray(fit_h[1:].T)
    fit_all = np.linalg.lstsq(design, q_all, rcond=None)[0]
    bad = np.flatnonzero(np.max(np.abs(design @ fit_all - q_all), axis=0) > AFFINE_TOLERANCE)
    if bad.size:
        name = model.all_coordinate_names[int(bad[0])]
        raise SpecError(f"model {model.name!r}: coupled coordinate {name!r} is not a linear "
                        "function of the independent coordinates; forward dynamics supports "
                        "linear couplers only")
    all_offset, all_gradient = fit_all[0].copy(), np.ascontiguousarray(fit_all[1:].T)
    n_seg = model.n_segments
    first = np.searchsorted(model.hinge_segment, np.arange(n_seg)).astype(np.int64)
    count = np.bincount(model.hinge_segment, minlength=n_seg).astype(np.int64)
    return Skeleton(
        parent=np.ascontiguousarray(model.segment_parent, np.int64), hinge_first=first,
        hinge_count=count, hinge_axis=np.ascontiguousarray(model.hinge_axis, np.float64),
        hinge_point=np.ascontiguousarray(model.hinge_point, np.float64),
        hinge_translation=np.ascontiguousarray(model.hinge_translation, np.bool_),
        segment_rotation=np.ascontiguousarray(model.segment_rotation, np.float64),
        segment_offset=np.ascontiguousarray(model.segment_offset, np.float64),
        hinge_offset=offset, hinge_gradient=gradient, all_offset=all_offset,
        all_gradient=all_gradient,
        mass=np.ascontiguousarray(model.segment_mass, np.float64),
        com=np.ascontiguousarray(model.segment_com, np.float64),
        inertia=np.ascontiguousarray(model.segment_inertia, np.float64),
        free=np.flatnonzero(~np.asarray(model.coordinate_locked, bool)).astype(np.int64),
    )


def lumped_mass_properties(parent: NDArray[np.int64], hinge_first: NDArray[np.int64],
                           hinge_count: NDArray[np.int64], hinge_axis: FloatArray,
                           hinge_point: FloatArray, hinge_translation: NDArray[np.bool_],
                           seg_rot: FloatArray, seg_off: FloatArray, hinge_offset: FloatArray,
                           hinge_grad: FloatArray, mass: FloatArray, com: FloatArray,
                           inertia: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Mass properties with every rigidly attached segment lumped into its group's root.

    A segment whose hinges all have constant amounts (no dependence on the free
    coordinates ``q``, e.g. fingers whose coordinates are locked, or no hinge at all)
    moves rigidly with its parent. Its mass, centre of mass and inertia are moved, once,
    into the frame of the first segment up its chain that does move (the group's root),
    so that :func:`pose_dynamics_into` forms one world inertia per moving group instead
    of one per segment. The dynamics are unchanged (the same rigid body, summed in
    another order: results agree to rounding).

    Parameters
    ----------
    parent ... seg_off : the chain (as :class:`Skeleton`).
    hinge_offset : (n_h,) rad or m, the hinge amounts at ``q = 0`` (locked coordinates
        folded in); hinge_grad : (n_h, n_free) their gradient in the free coordinates.
    mass : (n_seg,) kg; com : (n_seg, 3) m; inertia : (n_seg, 3, 3) kg m^2 about the
        centre of mass, each in its segment's frame.

    Returns
    -------
    mass, com, inertia
        The lumped arrays (the same shapes): zero for every lumped segment, the group's
        total on its root (centre of mass and inertia about it in the root's frame).
    """
    n_seg = parent.shape[0]
    n_f = hinge_grad.shape[1]
    moving = np.zeros(n_seg, bool)
    for s_ in range(n_seg):
        k0, k1 = hinge_first[s_], hinge_first[s_] + hinge_count[s_]
        moving[s_] = bool(np.any(hinge_grad[k0:k1] != 0.0))
    root = np.arange(n_seg)
    for s_ in range(n_seg):  # parents come before their children
        p = parent[s_]
        if p >= 0 and not moving[s_]:
            root[s_] = root[p]
    mass_out = np.array(mass, dtype=np.float64)
    com_out = np.array(com, dtype=np.float64)
    inertia_out = np.array(inertia, dtype=np.float64)
    if np.all(root == np.arange(n_seg)):
        return mass_out, com_out, inertia_out
    rot = np.zeros((n_seg, 3, 3))
    trans = np.zeros((n_seg, 3))
    wjac = np.zeros((n_seg, 3, n_f))
    vjac = np.zeros((n_seg, 3, n_f))
    n_h = hinge_axis.shape[0]
    chain_pose(parent, hinge_first, hinge_count, hinge_axis, hinge_point, hinge_translation,
               np.array(hinge_offset, dtype=np.float64), np.ascontiguousarray(hinge_grad),
               seg_rot, seg_off, rot, trans, wjac, vjac, np.zeros((n_h, 3)), np.zeros((n_h, 3)))
    for g in np.unique(root):
        members = np.flatnonzero(root == g)
        if members.size == 1:
            continue
        rg, tg = rot[g], trans[g]
        rel_rot = np.einsum("ji,sjk->sik", rg, rot[members])          # R_g^T R_s
        rel_com = np.einsum("ji,sj->si", rg, np.einsum("sij,sj->si", rot[members],
                                                       com[members]) + trans[members] - tg)
        m = mass[members]
        total = float(m.sum())
        centre = (m[:, None] * rel_com).sum(axis=0) / total if total > 0.0 else np.zeros(3)
        d = rel_com - centre
        spin = np.einsum("sij,sjk,slk->il", rel_rot, inertia[members], rel_rot)
        shift = (m[:, None, None] * (np.einsum("si,si->s", d, d)[:, None, None] * np.eye(3)
                                     - np.einsum("si,sj->sij", d, d))).sum(axis=0)
        mass_out[members], com_out[members], inertia_out[members] = 0.0, 0.0, 0.0
        mass_out[g], com_out[g] = total, centre
        inertia_out[g] = 0.5 * ((spin + shift) + (spin + shift).T)
    return mass_out, com_out, inertia_out


@numba.njit(cache=True)
def _pose_scratch(n_seg: int, n_h: int, n_dof: int) -> tuple:  # pragma: no cover
    """Work arrays of one pose for :func:`pose_dynamics`: ``amount`` (n_h,), ``rot``
    (n_seg, 3, 3), ``trans`` (n_seg, 3), ``wjac``/``vjac`` (n_seg, 3, n_dof),
    ``hinge_w``/``hinge_c`` (n_h, 3)."""
    return (np.empty(n_h), np.empty((n_seg, 3, 3)), np.empty((n_seg, 3)),
            np.empty((n_seg, 3, n_dof)), np.empty((n_seg, 3, n_dof)), np.empty((n_h, 3)),
            np.empty((n_h, 3)))


def constant_mass_matrix(parent: NDArray[np.int64], hinge_first: NDArray[np.int64],
                         hinge_count: NDArray[np.int64], hinge_axis: FloatArray,
                         hinge_point: FloatArray, hinge_translation: NDArray[np.bool_],
                         seg_rot: FloatArray, seg_off: FloatArray, hinge_offset: FloatArray,
                         hinge_grad: FloatArray, mass: FloatArray, com: FloatArray,
                         inertia: FloatArray, gravity: FloatArray) -> FloatArray | None:
    """The mass matrix (n_dof, n_dof) when it is the same at every pose and the bias
    forces ``h`` vanish at every state; None otherwise.

    That holds, exactly, when every segment with mass or inertia turns about one fixed
    axis: one hinge in its chain to the ground moves with the free coordinates, a
    rotational one, and the segment's centre of mass lies on its axis (or gravity is
    along the axis, or the segment is massless). The rotation about a fixed axis ``a``
    then keeps ``aᵀ I a`` and the centre of mass where they are, its gyroscopic and
    centripetal forces have no component about ``a``, and gravity none either. Yao
    2012's decoupled rotors are such a chain. Arguments as :func:`lumped_mass_properties`
    (pass the lumped masses) plus ``gravity`` (3,) m/s^2.

    The matrix is the general balance's own, evaluated once at ``q = 0``.
    """
    n_seg = parent.shape[0]
    n_dof = hinge_grad.shape[1]
    moving = np.any(hinge_grad != 0.0, axis=1)
    q0 = np.zeros(n_dof)
    amount, rot, trans, wjac, vjac, hw, hc = _pose_scratch(n_seg, hinge_axis.shape[0], n_dof)
    mm = np.empty((n_dof, n_dof))
    h = np.empty(n_dof)
    pose_dynamics(parent, hinge_first, hinge_count, hinge_axis, hinge_point, hinge_translation,
                  seg_rot, seg_off, hinge_offset, hinge_grad, mass, com, inertia, gravity, q0,
                  q0, amount, rot, trans, wjac, vjac, hw, hc, mm, h)
    g_norm = float(np.linalg.norm(gravity))
    for s in range(n_seg):
        if mass[s] == 0.0 and not np.any(inertia[s] != 0.0):
            continue
        chain = []
        a = s
        while a >= 0:
            chain += [k for k in range(hinge_first[a], hinge_first[a] + hinge_count[a]) if moving[k]]
            a = parent[a]
        if len(chain) != 1 or hinge_translation[chain[0]]:
            return None
        k = chain[0]
        axis = hw[k] / np.linalg.norm(hw[k])
        c = rot[s] @ com[s] + trans[s]
        off = (c - hc[k]) - axis * float(axis @ (c - hc[k]))
        scale = max(1.0, float(np.abs(c).max()), float(np.abs(hc[k]).max()))
        on_axis = float(np.linalg.norm(off)) <= 1e-12 * scale
        along = g_norm == 0.0 or float(np.linalg.norm(np.cross(gravity, axis))) <= 1e-12 * g_norm
        if not (mass[s] == 0.0 or on_axis or along):
            return None
    return mm.copy()


@numba.njit(cache=True)
def pose_dynamics(parent, hinge_first, hinge_count, hinge_axis, hinge_point, hinge_translation,
                  seg_rot, seg_off, hinge_offset, hinge_grad, mass, com, inertia, gravity, q, qd,
                  amount, rot, trans, wjac, vjac, hinge_w, hinge_c, mm, h):  # pragma: no cover
    """Kinematics, mass matrix ``mm`` (n_dof, n_dof) and ``h`` (n_dof,) at one pose.

    ``amount`` (n_h,), ``rot`` (n_seg, 3, 3), ``trans`` (n_seg, 3), ``wjac``/``vjac``
    (n_seg, 3, n_dof), ``hinge_w``/``hinge_c`` (n_h, 3) are work arrays that hold the
    pose's kinematics on return (for the muscle paths). Two small scratch arrays are
    allocated per call (see :func:`pose_dynamics_into` to pass them instead).
    """
    vb = np.empty((parent.shape[0], 25))
    jcw = np.empty((6, q.shape[0]))
    pose_dynamics_into(parent, hinge_first, hinge_count, hinge_axis, hinge_point,
                       hinge_translation, seg_rot, seg_off, hinge_offset, hinge_grad, mass, com,
                       inertia, gravity, q, qd, amount, rot, trans, wjac, vjac, hinge_w, hinge_c,
                       mm, h, vb, jcw)


@numba.njit(cache=True)
def pose_dynamics_into(parent, hinge_first, hinge_count, hinge_axis, hinge_point,
                       hinge_translation, seg_rot, seg_off, hinge_offset, hinge_grad, mass, com,
                       inertia, gravity, q, qd, amount, rot, trans, wjac, vjac, hinge_w, hinge_c,
                       mm, h, vb, jcw):  # pragma: no cover
    """:func:`pose_dynamics` with its scratch passed in (nothing allocated).

    ``vb`` (n_seg, 25) receives per segment its spatial twist ``V = (ω, ν)``
    (rad/s, m/s; ``ν`` is the velocity of the material point at the world origin),
    its velocity-product spatial acceleration (rad/s^2, m/s^2), in columns 12-21 the
    spatial inertia of the segment and of every segment welded to it (no hinge in
    between) about a reference point ``r_0``: mass (kg), first moment ``m (c − r_0)``
    (kg m) and rotational inertia ``I_0`` (xx, xy, xz, yy, yz, zz; kg m^2), and in
    columns 22-24 ``r_0`` (m): the world origin of the group's first segment (near
    its mass, so that no digits are lost to the parallel-axis terms).
    ``jcw`` (6, n_dof) is scratch: each column's spatial momentum ``Φ ξ_j``.

    Every segment welded to its parent shares the parent's Jacobian, twist and
    bias, so its inertia is summed into the parent's before the one product
    ``M += Jᵀ Φ J``, ``h += Jᵀ (Φ (A − g) + V ×* Φ V)`` (Featherstone 2008,
    eqs. 2.72, 2.92, with gravity as a fictitious base acceleration). Work skipped,
    exactly: a group whose Jacobian is zero (no free hinge up its chain) or whose
    inertia is zero adds nothing; a segment's world inertia is not formed when its
    inertia is zero.

    Departures
    ----------
    The same balance as the per-segment sum ``Σ m J_cᵀ J_c + J_ωᵀ I J_ω`` evaluated
    about one point per welded group instead of each centre of mass: results agree
    to rounding.
    """
    n_seg = parent.shape[0]
    n_dof = q.shape[0]
    n_h = hinge_axis.shape[0]
    for k in range(n_h):
        s = hinge_offset[k]
        for j in range(n_dof):
            s += hinge_grad[k, j] * q[j]
        amount[k] = s
    chain_pose(parent, hinge_first, hinge_count, hinge_axis, hinge_point, hinge_translation,
               amount, hinge_grad, seg_rot, seg_off, rot, trans, wjac, vjac, hinge_w, hinge_c)
    for i in range(n_dof):
        h[i] = 0.0
        for j in range(n_dof):
            mm[i, j] = 0.0
    # forward pass: twists, bias accelerations, each segment's own spatial inertia
    for s in range(n_seg):
        p = parent[s]
        if p >= 0:
            v0, v1, v2, v3, v4, v5 = vb[p, 0], vb[p, 1], vb[p, 2], vb[p, 3], vb[p, 4], vb[p, 5]
            b0, b1, b2, b3, b4, b5 = vb[p, 6], vb[p, 7], vb[p, 8], vb[p, 9], vb[p, 10], vb[p, 11]
        else:
            v0, v1, v2, v3, v4, v5 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
            b0, b1, b2, b3, b4, b5 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        for k in range(hinge_first[s], hinge_first[s] + hinge_count[s]):
            rate = 0.0
            for j in range(n_dof):
                rate += hinge_grad[k, j] * qd[j]
            if rate == 0.0:
                continue
            wx, wy, wz = hinge_w[k, 0], hinge_w[k, 1], hinge_w[k, 2]
            if hinge_translation[k]:
                xw0, xw1, xw2 = 0.0, 0.0, 0.0
                xv0, xv1, xv2 = wx, wy, wz
            else:
                cx, cy, cz = hinge_c[k, 0], hinge_c[k, 1], hinge_c[k, 2]
                xw0, xw1, xw2 = wx, wy, wz
                xv0, xv1, xv2 = cy * wz - cz * wy, cz * wx - cx * wz, cx * wy - cy * wx
            # [V, xi] = (omega x w, omega x v + nu x w)
            b0 += (v1 * xw2 - v2 * xw1) * rate
            b1 += (v2 * xw0 - v0 * xw2) * rate
            b2 += (v0 * xw1 - v1 * xw0) * rate
            b3 += (v1 * xv2 - v2 * xv1 + v4 * xw2 - v5 * xw1) * rate
            b4 += (v2 * xv0 - v0 * xv2 + v5 * xw0 - v3 * xw2) * rate
            b5 += (v0 * xv1 - v1 * xv0 + v3 * xw1 - v4 * xw0) * rate
            v0 += xw0 * rate
            v1 += xw1 * rate
            v2 += xw2 * rate
            v3 += xv0 * rate
            v4 += xv1 * rate
            v5 += xv2 * rate
        vb[s, 0], vb[s, 1], vb[s, 2], vb[s, 3], vb[s, 4], vb[s, 5] = v0, v1, v2, v3, v4, v5
        vb[s, 6], vb[s, 7], vb[s, 8], vb[s, 9], vb[s, 10], vb[s, 11] = b0, b1, b2, b3, b4, b5
        for c in range(12, 22):
            vb[s, c] = 0.0
        if p >= 0 and hinge_count[s] == 0:
            ox, oy, oz = vb[p, 22], vb[p, 23], vb[p, 24]
        else:
            ox, oy, oz = trans[s, 0], trans[s, 1], trans[s, 2]
        vb[s, 22], vb[s, 23], vb[s, 24] = ox, oy, oz
        m = mass[s]
        has_inertia = False
        for a in range(3):
            for c in range(3):
                if inertia[s, a, c] != 0.0:
                    has_inertia = True
        if m == 0.0 and not has_inertia:
            continue
        # world centre of mass and inertia R I R^T (symmetric), moved to the origin
        px = rot[s, 0, 0] * com[s, 0] + rot[s, 0, 1] * com[s, 1] + rot[s, 0, 2] * com[s, 2] + (trans[s, 0] - ox)
        py = rot[s, 1, 0] * com[s, 0] + rot[s, 1, 1] * com[s, 1] + rot[s, 1, 2] * com[s, 2] + (trans[s, 1] - oy)
        pz = rot[s, 2, 0] * com[s, 0] + rot[s, 2, 1] * com[s, 1] + rot[s, 2, 2] * com[s, 2] + (trans[s, 2] - oz)
        i00, i01, i02, i11, i12, i22 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        if has_inertia:
            r00, r01, r02 = rot[s, 0, 0], rot[s, 0, 1], rot[s, 0, 2]
            r10, r11, r12 = rot[s, 1, 0], rot[s, 1, 1], rot[s, 1, 2]
            r20, r21, r22 = rot[s, 2, 0], rot[s, 2, 1], rot[s, 2, 2]
            # rows of A = R I
            a00 = r00 * inertia[s, 0, 0] + r01 * inertia[s, 1, 0] + r02 * inertia[s, 2, 0]
            a01 = r00 * inertia[s, 0, 1] + r01 * inertia[s, 1, 1] + r02 * inertia[s, 2, 1]
            a02 = r00 * inertia[s, 0, 2] + r01 * inertia[s, 1, 2] + r02 * inertia[s, 2, 2]
            a10 = r10 * inertia[s, 0, 0] + r11 * inertia[s, 1, 0] + r12 * inertia[s, 2, 0]
            a11 = r10 * inertia[s, 0, 1] + r11 * inertia[s, 1, 1] + r12 * inertia[s, 2, 1]
            a12 = r10 * inertia[s, 0, 2] + r11 * inertia[s, 1, 2] + r12 * inertia[s, 2, 2]
            a20 = r20 * inertia[s, 0, 0] + r21 * inertia[s, 1, 0] + r22 * inertia[s, 2, 0]
            a21 = r20 * inertia[s, 0, 1] + r21 * inertia[s, 1, 1] + r22 * inertia[s, 2, 1]
            a22 = r20 * inertia[s, 0, 2] + r21 * inertia[s, 1, 2] + r22 * inertia[s, 2, 2]
            i00 = a00 * r00 + a01 * r01 + a02 * r02
            i01 = a00 * r10 + a01 * r11 + a02 * r12
            i02 = a00 * r20 + a01 * r21 + a02 * r22
            i11 = a10 * r10 + a11 * r11 + a12 * r12
            i12 = a10 * r20 + a11 * r21 + a12 * r22
            i22 = a20 * r20 + a21 * r21 + a22 * r22
        hx, hy, hz = m * px, m * py, m * pz
        vb[s, 12] = m
        vb[s, 13], vb[s, 14], vb[s, 15] = hx, hy, hz
        vb[s, 16] = i00 + (hy * py + hz * pz)
        vb[s, 17] = i01 - hx * py
        vb[s, 18] = i02 - hx * pz
        vb[s, 19] = i11 + (hx * px + hz * pz)
        vb[s, 20] = i12 - hy * pz
        vb[s, 21] = i22 + (hx * px + hy * py)
    g0, g1, g2 = gravity[0], gravity[1], gravity[2]
    # backward pass: welded segments into their parents, then one product per group
    for s in range(n_seg - 1, -1, -1):
        p = parent[s]
        if p >= 0 and hinge_count[s] == 0:
            for c in range(12, 22):
                vb[p, c] += vb[s, c]
            continue
        m = vb[s, 12]
        empty = True
        for c in range(12, 22):
            if vb[s, c] != 0.0:
                empty = False
        if empty:
            continue
        moves = False
        for a in range(3):
            for j in range(n_dof):
                if wjac[s, a, j] != 0.0 or vjac[s, a, j] != 0.0:
                    moves = True
        if not moves:
            continue
        hx, hy, hz = vb[s, 13], vb[s, 14], vb[s, 15]
        o00, o01, o02, o11, o12, o22 = (vb[s, 16], vb[s, 17], vb[s, 18], vb[s, 19], vb[s, 20],
                                        vb[s, 21])
        ox, oy, oz = vb[s, 22], vb[s, 23], vb[s, 24]
        # spatial momentum of each Jacobian column about r_0 (u: velocity of the point
        # at r_0): L = I_0 w + h x u, P = m u + w x h
        for j in range(n_dof):
            wx, wy, wz = wjac[s, 0, j], wjac[s, 1, j], wjac[s, 2, j]
            ux = vjac[s, 0, j] + (wy * oz - wz * oy)
            uy = vjac[s, 1, j] + (wz * ox - wx * oz)
            uz = vjac[s, 2, j] + (wx * oy - wy * ox)
            jcw[0, j] = o00 * wx + o01 * wy + o02 * wz + (hy * uz - hz * uy)
            jcw[1, j] = o01 * wx + o11 * wy + o12 * wz + (hz * ux - hx * uz)
            jcw[2, j] = o02 * wx + o12 * wy + o22 * wz + (hx * uy - hy * ux)
            jcw[3, j] = m * ux + (wy * hz - wz * hy)
            jcw[4, j] = m * uy + (wz * hx - wx * hz)
            jcw[5, j] = m * uz + (wx * hy - wy * hx)
        # twist and bias acceleration referred to r_0
        v0, v1, v2 = vb[s, 0], vb[s, 1], vb[s, 2]
        v3 = vb[s, 3] + (v1 * oz - v2 * oy)
        v4 = vb[s, 4] + (v2 * ox - v0 * oz)
        v5 = vb[s, 5] + (v0 * oy - v1 * ox)
        b0, b1, b2 = vb[s, 6], vb[s, 7], vb[s, 8]
        a0 = vb[s, 9] + (b1 * oz - b2 * oy) - g0
        a1 = vb[s, 10] + (b2 * ox - b0 * oz) - g1
        a2 = vb[s, 11] + (b0 * oy - b1 * ox) - g2
        # momentum of the twist, and Φ (A - g)
        lv0 = o00 * v0 + o01 * v1 + o02 * v2 + (hy * v5 - hz * v4)
        lv1 = o01 * v0 + o11 * v1 + o12 * v2 + (hz * v3 - hx * v5)
        lv2 = o02 * v0 + o12 * v1 + o22 * v2 + (hx * v4 - hy * v3)
        pv0 = m * v3 + (v1 * hz - v2 * hy)
        pv1 = m * v4 + (v2 * hx - v0 * hz)
        pv2 = m * v5 + (v0 * hy - v1 * hx)
        la0 = o00 * b0 + o01 * b1 + o02 * b2 + (hy * a2 - hz * a1)
        la1 = o01 * b0 + o11 * b1 + o12 * b2 + (hz * a0 - hx * a2)
        la2 = o02 * b0 + o12 * b1 + o22 * b2 + (hx * a1 - hy * a0)
        pa0 = m * a0 + (b1 * hz - b2 * hy)
        pa1 = m * a1 + (b2 * hx - b0 * hz)
        pa2 = m * a2 + (b0 * hy - b1 * hx)
        # F = Φ A + V x* Φ V: (ω x L + ν x P, ω x P)
        n0 = la0 + (v1 * lv2 - v2 * lv1) + (v4 * pv2 - v5 * pv1)
        n1 = la1 + (v2 * lv0 - v0 * lv2) + (v5 * pv0 - v3 * pv2)
        n2 = la2 + (v0 * lv1 - v1 * lv0) + (v3 * pv1 - v4 * pv0)
        f0 = pa0 + (v1 * pv2 - v2 * pv1)
        f1 = pa1 + (v2 * pv0 - v0 * pv2)
        f2 = pa2 + (v0 * pv1 - v1 * pv0)
        for i in range(n_dof):
            wx, wy, wz = wjac[s, 0, i], wjac[s, 1, i], wjac[s, 2, i]
            ux = vjac[s, 0, i] + (wy * oz - wz * oy)
            uy = vjac[s, 1, i] + (wz * ox - wx * oz)
            uz = vjac[s, 2, i] + (wx * oy - wy * ox)
            h[i] += wx * n0 + wy * n1 + wz * n2 + ux * f0 + uy * f1 + uz * f2
            for j in range(i, n_dof):
                mm[i, j] += (wx * jcw[0, j] + wy * jcw[1, j] + wz * jcw[2, j]
                             + ux * jcw[3, j] + uy * jcw[4, j] + uz * jcw[5, j])
    for i in range(n_dof):
        for j in range(i + 1, n_dof):
            mm[j, i] = mm[i, j]


@numba.njit(cache=True)
def _many(parent, hinge_first, hinge_count, hinge_axis, hinge_point, hinge_translation, seg_rot,
          seg_off, hinge_offset, hinge_grad, mass, com, inertia, gravity, q, qd, mm_out,
          h_out):  # pragma: no cover
    n_pose, n_dof = q.shape
    n_seg = parent.shape[0]
    amount, rot, trans, wjac, vjac, hw, hc = _pose_scratch(n_seg, hinge_axis.shape[0], n_dof)
    vb = np.empty((n_seg, 25))
    jcw = np.empty((6, n_dof))
    for n in range(n_pose):
        pose_dynamics_into(parent, hinge_first, hinge_count, hinge_axis, hinge_point,
                           hinge_translation, seg_rot, seg_off, hinge_offset, hinge_grad, mass,
                           com, inertia, gravity, q[n], qd[n], amount, rot, trans, wjac, vjac, hw,
                           hc, mm_out[n], h_out[n], vb, jcw)


def _evaluate(model: Model, q: FloatArray, qdot: FloatArray | None,
              gravity: FloatArray | None) -> tuple[FloatArray, FloatArray]:
    q = model.check_q(q)
    qd = np.zeros_like(q) if qdot is None else model.check_q(qdot, "qdot")
    q, qd = np.broadcast_arrays(q, qd)
    batch = q.shape[:-1]
    n_dof = model.n_dof
    g = np.asarray(model.gravity if gravity is None else gravity, dtype=np.float64)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise SpecError(f"gravity must be 3 finite numbers (m/s^2); got {g.tolist()}")
    sk = skeleton(model)
    qf = np.ascontiguousarray(q.reshape(-1, n_dof))
    qdf = np.ascontiguousarray(qd.reshape(-1, n_dof))
    mm = np.empty((len(qf), n_dof, n_dof))
    h = np.empty((len(qf), n_dof))
    _many(*sk.arrays(), sk.mass, sk.com, sk.inertia, g, qf, qdf, mm, h)
    return mm.reshape(batch + (n_dof, n_dof)), h.reshape(batch + (n_dof,))


def mass_matrix(model: Model, q: FloatArray) -> FloatArray:
    """Joint-space mass matrix ``M(q)``.

    Parameters
    ----------
    model : Model
    q : (..., n_dof) rad (m for sliding coordinates)

    Returns
    -------
    (..., n_dof, n_dof) kg m^2 (kg for sliding coordinates), symmetric, over every
    coordinate (locked ones included; forward dynamics uses the free block).
    """
    return _evaluate(model, q, None, None)[0]


def bias_forces(model: Model, q: FloatArray, qdot: FloatArray,
                gravity: FloatArray | None = None) -> FloatArray:
    """``h(q, q̇) = C(q, q̇) q̇ − G(q)``: what ``M q̈ + h = τ`` leaves besides the inertia.

    Parameters
    ----------
    q, qdot : (..., n_dof) rad, rad/s
    gravity : (3,) m/s^2, default ``model.gravity``.

    Returns
    -------
    (..., n_dof) N m (N for sliding coordinates).
    """
    return _evaluate(model, q, qdot, gravity)[1]

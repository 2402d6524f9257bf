"""Static optimisation with joint-reaction-force direction limits (Monsabert 2018).

Per frame, a convex QP (Goislard de Monsabert et al. 2018, eqs. 2-7; spec 3.8):

    minimise   Σ_m w_m f_m²                      (w_m = 1/PCSA_m², the paper's stress²;
                                                 or 1/F_max², OpenSim's Σ a²; or user weights)
    subject to Σ_m r_mj f_m + τ_res,j = τ_ID,j − τ_passive,j      for every free coordinate j
               0 ≤ f_m ≤ F_max,m                 (σ_max · PCSA for the built-in model)
               JRF direction limits, linear in f (below)

``τ_ID`` comes from :func:`carpus.dynamics.inverse.inverse_dynamics` and
``r = -dL/dq`` are the model's exact moment arms, so each passive moment acts in its
own coordinate's equation (spec 3.12.5). The joint reaction ``R`` is the force of the
proximal segment on the distal subtree, ``R = m (a_c − g) − Σ_m f_m F_m`` with ``F_m``
each muscle's line of action on the subtree (eq. 7 solved for R). With ``x, y, z``
the axes of the reference frame (for monsabert2018: the radius frame, x palmar,
y proximal, z ulnar), ``α = atan(R·x / R·y)`` and ``β = atan(R·z / R·y)``. Because
``R·y < 0`` (the forearm pushes the hand distally; this compression is itself a
constraint), ``α_min ≤ α ≤ α_max`` becomes the two linear rows
``R·x − tan α_min R·y ≤ 0`` and ``tan α_max R·y − R·x ≤ 0``, and likewise for β.

Departures from the published model
-----------------------------------
* The moment balance is written in generalised coordinates with ``r = -dL/dq``
  (OpenSim's form), not with the paper's ``(P_ins − O_w) × u`` projected on the axes;
  the two differ where O_w is off an axis (RUD, spec 3.12.3).
* The α/β limits follow spec 3.12.6: the paper's labels (30° dorsal, 60° palmar,
  85° radial, 30° ulnar) are read as limits on ``R`` of the forearm on the hand, the
  only mapping found feasible at every frame that produces the FCU co-contraction.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from carpus._types import FloatArray
from carpus.dynamics.inverse import inverse_dynamics
from carpus.dynamics.motion import Motion
from carpus.dynamics.passive import passive_moments
from carpus.errors import CarpusError
from carpus.geometry.kinematics import kinematics
from carpus.geometry.paths import PointPathSet, muscle_forces_on, muscle_wrenches_on, path_geometry
from carpus.model import Model
from carpus.optimization.qp import AbstractQPSolver, ProxsuiteSolver, QPBatch, QPStatus

__all__ = [
    "AssembledProblem",
    "JointReactionLimits",
    "StaticOptimizationProblem",
    "StaticOptimizationResult",
    "assemble",
    "static_optimization",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class JointReactionLimits:
    """Direction limits on the joint reaction force (Monsabert 2018 eqs. 5-6).

    The reference axes are either a named frame of the model (``frame``, a
    :class:`carpus.spec.FrameSpec`: its segment and axes are read from the model when
    the problem is assembled) or given here (``frame_segment`` and ``axes``).

    Attributes
    ----------
    segment : str
        Root of the distal subtree the reaction acts on (e.g. ``"hand"``).
    frame : str or None
        A named frame of the model (``model.frame_names``), e.g. ``"radius"``.
    frame_segment : str or None
        Segment whose frame carries the reference axes (e.g. ``"forearm"``); with ``axes``,
        instead of ``frame``.
    axes : (3, 3) or None
        Rows ``x`` (α numerator), ``y`` (the compression axis), ``z`` (β numerator),
        in ``frame_segment``'s frame.
    alpha, beta : (min, max) rad
    """

    segment: str
    frame: str | None = None
    frame_segment: str | None = None
    axes: tuple[tuple[float, float, float], ...] | None = None
    alpha: tuple[float, float] = (np.deg2rad(-30.0), np.deg2rad(60.0))
    beta: tuple[float, float] = (np.deg2rad(-85.0), np.deg2rad(30.0))

    def __post_init__(self) -> None:
        for name in ("alpha", "beta"):
            lo, hi = getattr(self, name)
            if not (-np.pi / 2 < lo < hi < np.pi / 2):
                raise CarpusError(f"JointReactionLimits: {name} must satisfy -90° < min < max < 90°; "
                                  f"got ({np.rad2deg(lo):.1f}°, {np.rad2deg(hi):.1f}°)")
        if (self.frame is None) == (self.frame_segment is None and self.axes is None):
            raise CarpusError("JointReactionLimits: give either frame (a named frame of the model) "
                              f"or frame_segment and axes; got frame={self.frame!r}, "
                              f"frame_segment={self.frame_segment!r}, axes={self.axes!r}")
        if self.frame is None:
            if self.frame_segment is None or self.axes is None:
                raise CarpusError("JointReactionLimits: frame_segment and axes go together; got "
                                  f"frame_segment={self.frame_segment!r}, axes={self.axes!r}")
            a = np.asarray(self.axes, dtype=np.float64)
            if a.shape != (3, 3) or not np.allclose(a @ a.T, np.eye(3), atol=1e-6):
                raise CarpusError("JointReactionLimits: axes must be 3 orthonormal rows")

    @classmethod
    def monsabert2018(cls, **overrides: object) -> JointReactionLimits:
        """The paper's limits: α 30° dorsal / 60° palmar, β 85° radial / 30° ulnar (spec 3.8, 3.12.6),
        on the hand, about the model's ``radius`` frame (x palmar, y proximal, z ulnar)."""
        return cls(segment="hand", frame="radius", **overrides)  # type: ignore[arg-type]

    def reference(self, model: Model) -> tuple[int, FloatArray]:
        """The segment index and the (3, 3) axes (rows, segment frame) of the reference frame.

        Raises
        ------
        SpecError
            ``frame`` is not a named frame of ``model`` (the message lists its frames,
            or says it has none), or ``frame_segment`` is not a segment.
        """
        model.segment(self.segment)
        if self.frame is not None:
            k = model.frame(self.frame)
            return int(model.frame_segment[k]), np.asarray(model.frame_axes[k])
        return model.segment(self.frame_segment), np.asarray(self.axes, dtype=np.float64)  # type: ignore[arg-type]

    def rows(self) -> FloatArray:
        """(5, 3) vectors w with ``w · R ≤ 0`` in the frame's axes (compression last)."""
        ta0, ta1 = np.tan(self.alpha)
        tb0, tb1 = np.tan(self.beta)
        x, y, z = np.eye(3)
        return np.array([x - ta0 * y, ta1 * y - x, z - tb0 * y, tb1 * y - z, y])


@dataclass(frozen=True, slots=True, kw_only=True)
class StaticOptimizationProblem:
    """What to solve; the solver is passed separately to :func:`static_optimization`.

    Attributes
    ----------
    model : Model
    motion : Motion
    gravity : (3,) m/s^2 or None (model default; see ``gravity_vector`` for postures).
    objective : "stress" (Σ (f/PCSA)², the paper's), "activation" (Σ (f/F_max)², OpenSim's
        with exponent 2) or "weights" (Σ w f² with ``weights``).
    weights : (n_mus,) or None
    jrf : JointReactionLimits or None (no direction constraint).
    reserve_weight : float or None
        Adds one reserve actuator per coordinate with cost ``reserve_weight · τ²``
        (per (N m)²); None means no reserves, so a frame may be infeasible.
    coordinates : names of the coordinates to balance; default all unlocked ones.
    max_forces : (n_frames, n_mus) N or None
        Upper bounds per frame (e.g. scaled by force-length-velocity); default
        ``max_activation · F_max``. Lower bounds are ``min_activation · F_max`` (OpenSim's
        ``min_control``; 0 for the built-in models).
    geometry : Model or None
        Model whose path geometry gives the JRF lines of action (default ``model``);
        lets a moment-arm surrogate variant keep the geometric lines of action.
    loads : :class:`carpus.dynamics.inverse.ExternalLoad` records
        External loads on the hand beyond gravity (forces in N, world frame, per frame).
    physiology : CurveSet, curve-family tag or None
        OpenSim's "use muscle physiology" with a rigid tendon: each muscle's force is
        its passive tendon force at the frame's length and speed plus an active part
        bounded by ``[min, max]_activation × (F(a=1) − F(a=0))`` from these curves
        (:func:`carpus.muscles.rigid_tendon`). None: ``0 ≤ f ≤ F_max`` (the paper's).
    balance : "auto", "generalized" or "joint_centre"
        "auto" (default): "joint_centre" when the model has the marker ``joint_centre``
        (the built-in monsabert2018 has O_w), else "generalized".
        "generalized": Σ r f = τ_ID − τ_passive with r = −dL/dq.
        "joint_centre": the paper's eq. 3, moments about the marker ``joint_centre``
        projected on each hinge axis, ``ê_j·(Σ (p_m − O) × u_m f_m) = ê_j·(I_O α) −
        ê_j·((c − O) × m g) − M_p,j``, with the distal subtree ``distal_segment``
        (inertia moved to O by Huygens-Steiner, no gyroscopic term, as printed).
    """

    model: Model
    motion: Motion
    gravity: FloatArray | None = None
    objective: Literal["stress", "activation", "weights"] = "stress"
    weights: FloatArray | None = None
    jrf: JointReactionLimits | None = None
    reserve_weight: float | None = None
    coordinates: Sequence[str] | None = None
    max_forces: FloatArray | None = None
    geometry: Model | None = None
    balance: Literal["auto", "generalized", "joint_centre"] = "auto"
    joint_centre: str = "O_w"
    distal_segment: str = "hand"
    physiology: object | None = None
    loads: tuple[object, ...] = ()

    def cost_weights(self) -> FloatArray:
        """w_m of the objective Σ w_m f_m²."""
        m = self.model
        if self.objective == "stress":
            if np.any(~np.isfinite(m.pcsa)):
                missing = [n for n, p in zip(m.muscle_names, m.pcsa, strict=True) if not np.isfinite(p)]
                raise CarpusError(f"objective 'stress' needs a PCSA for every muscle; missing: {', '.join(missing)}")
            return 1.0 / (m.pcsa * 1e4) ** 2  # PCSA in cm^2, as the paper's eq. 2
        if self.objective == "activation":
            return 1.0 / m.max_isometric_force**2
        if self.objective == "weights":
            w = np.asarray(self.weights, dtype=np.float64)
            if w.shape != (m.n_muscles,) or np.any(~(w > 0)):
                raise CarpusError(f"weights must be {m.n_muscles} positive numbers; got {self.weights!r}")
            return w
        raise CarpusError(f"unknown objective {self.objective!r}; available: stress, activation, weights")


@dataclass(frozen=True, slots=True, kw_only=True)
class StaticOptimizationResult:
    """Per-frame solution (``n`` frames).

    Attributes
    ----------
    t : (n,) s
    forces : (n, n_mus) N, NaN on frames that are not solved.
    activations : (n, n_mus) f / F_max; with muscle physiology, the active part over
        the active capacity, (f − f_passive) / (F(a=1) − F(a=0)).
    reserves : (n, n_eq) N m, reserve torques (zeros without reserves).
    jrf : (n, 3) N, force of the proximal segment on the distal subtree (world), NaN without JRF data.
    jrf_angles : (n, 2) rad, (α, β) in the reference frame.
    equality_residual : (n, n_eq) N m, ``R f + τ_res − (τ_ID − τ_passive)``.
    inequality_violation : (n,) largest violation of bounds and JRF rows (≤ 0 is none).
    status : (n,) QPStatus codes; ``message`` (= :attr:`messages`) one line per frame and
        ``ok`` (every frame solved), as every result record (:mod:`carpus.status`).
    balance : the moment balance used ("generalized" or "joint_centre").
    iterations : (n,) int, the solver's own iteration count per frame (proxsuite's counts
        its inner iterations, so it may exceed ``max_iter``). A frame that used up the
        solver's per-frame budget (``ProxsuiteSolver(max_iter=...)``, 2,000 by default)
        has status ``QPStatus.MAX_ITER``; :attr:`messages` says so.
    """

    t: FloatArray
    muscle_names: tuple[str, ...]
    coordinate_names: tuple[str, ...]
    forces: FloatArray
    activations: FloatArray
    reserves: FloatArray
    jrf: FloatArray
    jrf_angles: FloatArray
    equality_residual: FloatArray
    inequality_violation: FloatArray
    status: NDArray[np.int64]
    balance: str
    required: FloatArray = field(repr=False)
    iterations: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64), repr=False)

    @property
    def messages(self) -> tuple[str, ...]:
        """(n,) one line per frame: "solved", or why the frame is not (with its iterations)."""
        words = {QPStatus.SOLVED: "solved",
                 QPStatus.INFEASIBLE: "infeasible: no forces satisfy the balance, bounds and JRF limits",
                 QPStatus.MAX_ITER: "not solved: the solver's per-frame iteration budget ran out",
                 QPStatus.FAILED: "not solved: the solver failed"}
        its = self.iterations if len(self.iterations) == len(self.status) else None
        return tuple(words.get(QPStatus(int(s)), f"status {int(s)}")
                     + ("" if its is None or s == QPStatus.SOLVED else f" (after {int(its[k])} iterations)")
                     for k, s in enumerate(self.status))

    @property
    def message(self) -> tuple[str, ...]:
        """(n,) the same as :attr:`messages` (the name every result record uses)."""
        return self.messages

    @property
    def ok(self) -> bool:
        """True when every frame is solved."""
        return bool(np.all(self.status == QPStatus.SOLVED))

    @property
    def solved(self) -> NDArray[np.bool_]:
        """(n,) True where the QP was solved."""
        return self.status == QPStatus.SOLVED

    def summary(self, threshold: float = 0.1) -> dict[str, object]:
        """Per muscle: peak force (N) and its time, fraction of frames with f > threshold (N)."""
        ok = self.solved
        out: dict[str, object] = {"frames": len(self.t), "infeasible_frames": int((~ok).sum())}
        muscles = {}
        for i, name in enumerate(self.muscle_names):
            f = np.where(ok, self.forces[:, i], -np.inf)
            k = int(np.argmax(f))
            muscles[name] = {
                "peak_force_N": float(self.forces[k, i]) if ok.any() else None,
                "peak_time_s": float(self.t[k]) if ok.any() else None,
                "active_fraction": float(np.mean(self.forces[ok, i] > threshold)) if ok.any() else None,
            }
        out["muscles"] = muscles
        return out


def _free_coordinates(problem: StaticOptimizationProblem) -> list[int]:
    m = problem.model
    if problem.coordinates is None:
        return [j for j in range(m.n_dof) if not m.coordinate_locked[j]]
    return [m.coordinate(c) for c in problem.coordinates]


@dataclass(frozen=True, slots=True, kw_only=True)
class AssembledProblem:
    """The per-frame QPs of a static optimisation and what is needed to read them back.

    Variables are the muscle forces (N), then the reserve torques when enabled.
    """

    batch: QPBatch
    dofs: list[int]
    balance: str
    n_muscles: int
    with_reserves: bool
    jrf_net: FloatArray | None
    jrf_lines: FloatArray | None
    frame_axes: FloatArray | None
    passive: FloatArray


def assemble(problem: StaticOptimizationProblem) -> AssembledProblem:
    """Build the QP of every frame: objective, moment balance, bounds and JRF rows."""
    m, mo = problem.model, problem.motion
    if mo.q.shape[1] != m.n_dof:
        raise CarpusError(f"motion has {mo.q.shape[1]} coordinates; model {m.name!r} has {m.n_dof}")
    dofs = _free_coordinates(problem)
    n_f, n_m, n_e = len(mo.t), m.n_muscles, len(dofs)
    gravity = np.asarray(m.gravity if problem.gravity is None else problem.gravity, dtype=np.float64)
    inv = inverse_dynamics(m, mo.q, mo.qdot, mo.qddot, gravity, loads=tuple(problem.loads))
    passive = passive_moments(m, mo.q, mo.qdot)
    balance = problem.balance
    if balance == "auto":
        balance = "joint_centre" if problem.joint_centre in m.marker_index else "generalized"
    if balance == "generalized":
        required = inv.generalized_forces - passive
        arms = path_geometry(m, mo.q).moment_arms[:, :, dofs]  # (n, n_m, n_e)
    elif balance == "joint_centre":
        required, arms = _joint_centre_balance(problem, inv, gravity, passive, dofs)
    else:
        raise CarpusError(f"unknown balance {problem.balance!r}; available: generalized, joint_centre")
    use_res = problem.reserve_weight is not None
    n_x = n_m + (n_e if use_res else 0)
    w = problem.cost_weights()
    h_diag = np.concatenate([w, np.full(n_e if use_res else 0, float(problem.reserve_weight or 0.0))])
    H = np.broadcast_to(np.diag(2.0 * h_diag), (n_f, n_x, n_x)).copy()
    A = np.zeros((n_f, n_e, n_x))
    A[:, :, :n_m] = np.swapaxes(arms, 1, 2)
    if use_res:
        A[:, :, n_m:] = np.eye(n_e)
    b = required[:, dofs] if balance == "generalized" else required

    upper = np.broadcast_to(m.max_activation * m.max_isometric_force, (n_f, n_m)) \
        if problem.max_forces is None else np.asarray(problem.max_forces, dtype=np.float64)
    if upper.shape != (n_f, n_m):
        raise CarpusError(f"max_forces must have shape {(n_f, n_m)}; got {upper.shape}")
    lower = np.broadcast_to(m.min_activation * m.max_isometric_force, (n_f, n_m))
    passive_force = np.zeros((n_f, n_m))
    if problem.physiology is not None:
        capacity, passive_force = _physiology(problem)
        upper = np.minimum(upper, m.max_activation * capacity)
        lower = m.min_activation * capacity
    lb = np.concatenate([np.minimum(lower, upper), np.full((n_f, n_x - n_m), -np.inf)], axis=1)
    b = b - np.einsum("nme,nm->ne", arms, passive_force)  # passive tendon forces are not free
    ub = np.concatenate([upper, np.full((n_f, n_x - n_m), np.inf)], axis=1)

    jrf_net = jrf_lines = frame_axes = None
    if problem.jrf is not None:
        geo = problem.geometry or m
        lim = problem.jrf
        sub = geo.subtree(lim.segment)
        # (n, 3): m (a - g) minus the external loads, over the subtree
        jrf_net = (inv.net_force[:, sub] - inv.external_force[:, sub]).sum(axis=1)
        jrf_lines = muscle_forces_on(geo, mo.q, lim.segment)  # (n, n_m, 3)
        frame_segment, axes = lim.reference(geo)
        rot = kinematics(geo, mo.q).rotation[:, frame_segment]
        frame_axes = np.einsum("nij,kj->nki", rot, axes)  # (n, 3, 3) rows in world
        rows = np.einsum("rk,nkj->nrj", lim.rows(), frame_axes)  # (n, 5, 3) world
        # w·R ≤ 0 with R = N − Σ f F  ⇒  −Σ f (w·F) ≤ −w·N
        C = np.zeros((n_f, 5, n_x))
        C[:, :, :n_m] = -np.einsum("nrj,nmj->nrm", rows, jrf_lines)
        u = -np.einsum("nrj,nj->nr", rows, jrf_net) - np.einsum("nrm,nm->nr", C[:, :, :n_m], passive_force)
    else:
        C = np.zeros((n_f, 0, n_x))
        u = np.zeros((n_f, 0))
    batch = QPBatch(H=H, g=np.zeros((n_f, n_x)), A=A, b=b, C=C, u=u, lb=lb, ub=ub)
    return AssembledProblem(batch=batch, dofs=dofs, balance=balance, n_muscles=n_m,
                            with_reserves=use_res, jrf_net=jrf_net, jrf_lines=jrf_lines,
                            frame_axes=frame_axes, passive=passive_force)


def static_optimization(
    problem: StaticOptimizationProblem, solver: AbstractQPSolver | None = None
) -> StaticOptimizationResult:
    """Solve every frame of ``problem`` (batched QPs; default solver proxsuite)."""
    solver = solver or ProxsuiteSolver()
    qp = assemble(problem)
    m, mo, batch = problem.model, problem.motion, qp.batch
    n_f, n_m, n_e = len(mo.t), qp.n_muscles, len(qp.dofs)
    A, b = batch.A, batch.b
    jrf_net, jrf_lines, frame_axes = qp.jrf_net, qp.jrf_lines, qp.frame_axes
    use_res, dofs, balance = qp.with_reserves, qp.dofs, qp.balance
    res = solver.solve(batch)
    ok = res.status == QPStatus.SOLVED
    x = np.where(ok[:, None], np.clip(res.x, batch.lb, batch.ub), np.nan)  # drop ±tol round-off
    forces = x[:, :n_m] + qp.passive  # total tendon force
    reserves = x[:, n_m:] if use_res else np.zeros((n_f, n_e))
    eq_res = np.einsum("nem,nm->ne", A[:, :, :n_m], forces - qp.passive) + reserves - b
    _, viol = batch.violations(np.nan_to_num(res.x))
    if jrf_net is not None:
        jrf = jrf_net - np.einsum("nm,nmj->nj", forces, jrf_lines)
        comp = np.einsum("nkj,nj->nk", frame_axes, jrf)
        with np.errstate(invalid="ignore", divide="ignore"):
            angles = np.arctan(comp[:, [0, 2]] / comp[:, [1]])
    else:
        jrf = np.full((n_f, 3), np.nan)
        angles = np.full((n_f, 2), np.nan)
    return StaticOptimizationResult(
        t=mo.t,
        muscle_names=m.muscle_names,
        coordinate_names=tuple(m.coordinate_names[j] for j in dofs),
        forces=forces,
        activations=_activations(qp, forces, problem),
        reserves=reserves,
        jrf=jrf,
        jrf_angles=angles,
        equality_residual=eq_res,
        inequality_violation=np.where(ok, viol, np.nan),
        status=res.status,
        balance=balance,
        required=b,
        iterations=np.asarray(res.iterations, np.int64),
    )


def _joint_centre_balance(problem: StaticOptimizationProblem, inv: object, gravity: FloatArray,
                          passive: FloatArray, dofs: list[int]) -> tuple[FloatArray, FloatArray]:
    """Monsabert 2018 eq. 3 rows: required (n, n_e) and moment arms (n, n_m, n_e)."""
    m, mo = problem.model, problem.motion
    kin = kinematics(m, mo.q)
    sub = np.flatnonzero(m.subtree(problem.distal_segment))
    distal = m.segment(problem.distal_segment)
    k = m.marker(problem.joint_centre)
    rot_k = kin.rotation[:, m.marker_segment[k]]
    centre = np.einsum("nij,j->ni", rot_k, m.marker_position[k]) + kin.translation[:, m.marker_segment[k]]
    axes = kin.angular_jacobian[:, distal][:, :, dofs]  # (n, 3, n_e): ê_j in world
    d = inv.com[:, sub] - centre[:, None, :]  # type: ignore[attr-defined]
    mass = m.segment_mass[sub][None, :, None, None]
    steiner = mass * (np.einsum("nsi,nsi->ns", d, d)[..., None, None] * np.eye(3)
                      - np.einsum("nsi,nsj->nsij", d, d))
    inertia_o = (inv.inertia[:, sub] + steiner).sum(axis=1)  # type: ignore[attr-defined]
    alpha = inv.angular_acceleration[:, distal]  # type: ignore[attr-defined]
    gravity_moment = np.cross(d, m.segment_mass[sub][None, :, None] * gravity).sum(axis=1)
    ext = inv.external_moment[:, sub] - np.cross(centre[:, None, :], inv.external_force[:, sub])  # type: ignore[attr-defined]
    lhs = (inertia_o @ alpha[..., None])[..., 0] - gravity_moment - ext.sum(axis=1)
    force, moment0 = muscle_wrenches_on(m, mo.q, problem.distal_segment)
    moment_o = moment0 - np.cross(centre[:, None, :], force)
    required = np.einsum("nie,ni->ne", axes, lhs) - passive[:, dofs]
    arms = np.einsum("nie,nmi->nme", axes, moment_o)
    # Muscles on carpus point paths balance with their lines of action about the joint
    # centre (the paper's method). Surrogate paths have no line of action, and OpenSim
    # paths may hold moving points, whose sliding adds a generalised force no wrench
    # carries: both use their own moment arms.
    own_arms = np.setdiff1d(np.arange(m.n_muscles), np.concatenate(
        [s.muscles for s in m.paths if isinstance(s, PointPathSet)] + [np.zeros(0, np.int64)]))
    if len(own_arms):
        arms[:, own_arms] = path_geometry(m, mo.q).moment_arms[:, own_arms][:, :, dofs]
    return required, arms


def _physiology(problem: StaticOptimizationProblem) -> tuple[FloatArray, FloatArray]:
    """Active capacity and passive force (n, n_mus) of rigid-tendon muscles along the motion."""
    from carpus.geometry.paths import lengthening_speed
    from carpus.muscles import MuscleTendonParameters, rigid_tendon

    m, mo = problem.model, problem.motion
    params = MuscleTendonParameters.from_model(m, curves=problem.physiology)  # type: ignore[arg-type]
    l_mt = path_geometry(m, mo.q).length
    v_mt = lengthening_speed(m, mo.q, mo.qdot)
    full = rigid_tendon(params, l_mt, v_mt, np.ones_like(l_mt)).tendon_force
    rest = rigid_tendon(params, l_mt, v_mt, np.zeros_like(l_mt)).tendon_force
    return np.maximum(full - rest, 0.0), rest


def _activations(qp: AssembledProblem, forces: FloatArray, problem: StaticOptimizationProblem) -> FloatArray:
    """f / F_max, or (f − f_passive) / active capacity with muscle physiology."""
    if problem.physiology is None:
        return forces / problem.model.max_isometric_force
    capacity, _ = _physiology(problem)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(capacity > 0, (forces - qp.passive) / np.where(capacity > 0, capacity, 1.0), 0.0)

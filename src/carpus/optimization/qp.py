"""Batches of small, independent convex QPs, and adapters to well-kept solvers.

Every problem ``k`` of a batch is

    minimise   ½ xᵀ H_k x + g_kᵀ x
    subject to A_k x = b_k,   C_k x ≤ u_k,   lb_k ≤ x ≤ ub_k.

Solvers are immutable configuration objects; ``solve(batch)`` returns a
:class:`QPBatchResult` with a status per problem. The status is checked against
the constraints after solving, so a problem is never reported solved when its
solution violates them. Multipliers follow one convention for every backend:
``H x + g + Aᵀ y + Cᵀ z + z_box = 0`` with ``z ≥ 0`` and ``z_box`` positive on
active upper bounds, negative on active lower bounds.

``ProxsuiteSolver`` (the default) solves the whole batch in parallel threads
(proxsuite's ``solve_in_parallel``); ``ClarabelSolver`` and ``OsqpSolver`` loop
over problems. ``benchmarks/bench_qp_solvers.py`` compares them on the static
optimisation problems of this package.
"""

from __future__ import annotations

import abc
import enum
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from carpus._types import FloatArray
from carpus.errors import CarpusError
from carpus.status import StatusMixin, describe

__all__ = [
    "QPBatch",
    "QPBatchResult",
    "QPStatus",
    "AbstractQPSolver",
    "ProxsuiteSolver",
    "ClarabelSolver",
    "OsqpSolver",
    "solver_by_name",
]

INF = 1e20


class QPStatus(enum.IntEnum):
    """Outcome of one QP."""

    SOLVED = 0
    INFEASIBLE = 1
    MAX_ITER = 2
    FAILED = 3


@dataclass(frozen=True, slots=True, kw_only=True)
class QPBatch:
    """``N`` problems with ``n`` variables, ``m_eq`` equalities and ``m_in`` inequalities.

    Attributes
    ----------
    H : (N, n, n) symmetric positive semi-definite.
    g : (N, n)
    A : (N, m_eq, n); b : (N, m_eq)
    C : (N, m_in, n); u : (N, m_in)
    lb, ub : (N, n); use ±inf for free variables.
    """

    H: FloatArray
    g: FloatArray
    A: FloatArray
    b: FloatArray
    C: FloatArray
    u: FloatArray
    lb: FloatArray
    ub: FloatArray

    @property
    def size(self) -> tuple[int, int, int, int]:
        """(N, n, m_eq, m_in)."""
        return self.g.shape[0], self.g.shape[1], self.A.shape[1], self.C.shape[1]

    def violations(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Largest equality residual |A x - b| and inequality/bound violation, per problem."""
        eq = np.abs(np.einsum("kij,kj->ki", self.A, x) - self.b).max(axis=-1, initial=0.0)
        ineq = np.maximum(np.einsum("kij,kj->ki", self.C, x) - self.u, 0.0).max(axis=-1, initial=0.0)
        box = np.maximum(np.maximum(self.lb - x, x - self.ub), 0.0).max(axis=-1, initial=0.0)
        return eq, np.maximum(ineq, box)


@dataclass(frozen=True, slots=True, kw_only=True)
class QPBatchResult(StatusMixin):
    """Solutions ``x`` (N, n), multipliers ``y`` (N, m_eq), ``z`` (N, m_in), ``z_box`` (N, n).

    ``status`` (N,) :class:`QPStatus` codes, ``message`` one line per problem and ``ok``
    (every problem solved), as every result record (:mod:`carpus.status`).
    """

    x: FloatArray
    y: FloatArray
    z: FloatArray
    z_box: FloatArray
    status: NDArray[np.int64]
    iterations: NDArray[np.int64]

    @property
    def message(self) -> tuple[str, ...]:
        """(N,) "ok", or the problem's :class:`QPStatus` in words."""
        words = {int(c): ("ok" if c == QPStatus.SOLVED else c.name.lower().replace("_", " "))
                 for c in QPStatus}
        return describe(self.status, words)  # type: ignore[return-value]


class AbstractQPSolver(abc.ABC):
    """A QP backend: immutable settings, ``solve(batch)`` → :class:`QPBatchResult`."""

    tolerance: float

    @abc.abstractmethod
    def _solve(self, batch: QPBatch) -> QPBatchResult:
        """Backend call; statuses are re-checked by :meth:`solve`."""

    def solve(self, batch: QPBatch) -> QPBatchResult:
        """Solve every problem and mark as infeasible any whose solution violates a constraint."""
        res = self._solve(batch)
        eq, ineq = batch.violations(np.nan_to_num(res.x))
        scale = 1.0 + np.abs(batch.b).max(axis=-1, initial=0.0)
        bad = (eq > 1e3 * self.tolerance * scale) | (ineq > 1e3 * self.tolerance * scale)
        status = np.where((res.status == QPStatus.SOLVED) & bad, QPStatus.INFEASIBLE, res.status)
        return QPBatchResult(x=res.x, y=res.y, z=res.z, z_box=res.z_box, status=status,
                             iterations=res.iterations)


def _finite(a: FloatArray) -> FloatArray:
    return np.clip(a, -INF, INF)


@dataclass(frozen=True, slots=True, kw_only=True)
class ProxsuiteSolver(AbstractQPSolver):
    """proxsuite's dense ProxQP, the batch solved in parallel threads."""

    tolerance: float = 1e-10
    max_iter: int = 2_000
    threads: int = 2
    infeasibility_tolerance: float = 1e-12  # proxsuite's default flags feasible frames here
    precondition: bool = False  # Ruiz equilibration costs 4x the solve on these small QPs

    def _solve(self, batch: QPBatch) -> QPBatchResult:
        import proxsuite

        dense = proxsuite.proxqp.dense
        n_prob, n, m_eq, m_in = batch.size
        qps = dense.BatchQP()
        # Bounds become rows of C (the batch API has no box mode); arrays built once.
        c_all = np.ascontiguousarray(np.concatenate(
            [batch.C, np.broadcast_to(np.eye(n), (n_prob, n, n))], axis=1))
        lower = np.ascontiguousarray(np.concatenate(
            [np.full((n_prob, m_in), -INF), _finite(batch.lb)], axis=1))
        upper = np.ascontiguousarray(np.concatenate([_finite(batch.u), _finite(batch.ub)], axis=1))
        H, g = np.ascontiguousarray(batch.H), np.ascontiguousarray(batch.g)
        A, b = np.ascontiguousarray(batch.A), np.ascontiguousarray(batch.b)
        for k in range(n_prob):
            qp = qps.init_qp_in_place(n, m_eq, m_in + n)
            settings = qp.settings
            settings.eps_abs = self.tolerance
            settings.eps_rel = 0.0
            settings.max_iter = self.max_iter
            settings.eps_primal_inf = self.infeasibility_tolerance
            settings.eps_dual_inf = self.infeasibility_tolerance
            qp.init(H[k], g[k], A[k], b[k], c_all[k], lower[k], upper[k],
                    compute_preconditioner=self.precondition)
        dense.solve_in_parallel(qps, num_threads=self.threads)
        x = np.empty((n_prob, n))
        y = np.empty((n_prob, m_eq))
        z = np.empty((n_prob, m_in))
        zb = np.empty((n_prob, n))
        status = np.empty(n_prob, np.int64)
        iters = np.empty(n_prob, np.int64)
        out = proxsuite.proxqp.QPSolverOutput
        for k in range(n_prob):
            r = qps.get(k).results
            x[k], y[k] = r.x, r.y
            z[k], zb[k] = r.z[:m_in], r.z[m_in:]
            s = r.info.status
            status[k] = (QPStatus.SOLVED if s == out.PROXQP_SOLVED else
                         QPStatus.MAX_ITER if s == out.PROXQP_MAX_ITER_REACHED else
                         QPStatus.INFEASIBLE if s in (out.PROXQP_PRIMAL_INFEASIBLE, out.PROXQP_DUAL_INFEASIBLE)
                         else QPStatus.FAILED)
            iters[k] = r.info.iter
        return QPBatchResult(x=x, y=y, z=z, z_box=zb, status=status, iterations=iters)


def _empty_outputs(batch: QPBatch) -> tuple[FloatArray, ...]:
    """x (NaN), y, z, z_box, status (FAILED) and iterations, to be filled per problem."""
    n_prob, n, m_eq, m_in = batch.size
    return (np.full((n_prob, n), np.nan), np.zeros((n_prob, m_eq)), np.zeros((n_prob, m_in)),
            np.zeros((n_prob, n)), np.full(n_prob, QPStatus.FAILED, np.int64),
            np.zeros(n_prob, np.int64))


def _stack_rows(batch: QPBatch, k: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Rows [A; C; I] of problem ``k`` with their lower and upper bounds."""
    n = batch.g.shape[1]
    rows = np.vstack([batch.A[k], batch.C[k], np.eye(n)])
    lo = np.concatenate([batch.b[k], np.full(batch.C.shape[1], -np.inf), batch.lb[k]])
    hi = np.concatenate([batch.b[k], batch.u[k], batch.ub[k]])
    return rows, lo, hi


@dataclass(frozen=True, slots=True, kw_only=True)
class ClarabelSolver(AbstractQPSolver):
    """Clarabel's interior-point solver, one problem at a time."""

    tolerance: float = 1e-10
    max_iter: int = 200

    def _solve(self, batch: QPBatch) -> QPBatchResult:
        import clarabel
        from scipy import sparse

        n_prob, n, m_eq, m_in = batch.size
        x, y, z, zb, status, iters = _empty_outputs(batch)
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.tol_gap_abs = settings.tol_feas = self.tolerance
        settings.tol_gap_rel = self.tolerance
        settings.max_iter = self.max_iter
        for k in range(n_prob):
            fin_lb, fin_ub = np.isfinite(batch.lb[k]), np.isfinite(batch.ub[k])
            eye = np.eye(n)
            mat = np.vstack([batch.A[k], batch.C[k], eye[fin_ub], -eye[fin_lb]])
            rhs = np.concatenate([batch.b[k], batch.u[k], batch.ub[k][fin_ub], -batch.lb[k][fin_lb]])
            cones = [clarabel.ZeroConeT(m_eq), clarabel.NonnegativeConeT(len(rhs) - m_eq)]
            sol = clarabel.DefaultSolver(sparse.csc_matrix(np.triu(batch.H[k])), batch.g[k],
                                         sparse.csc_matrix(mat), rhs, cones, settings).solve()
            ok = str(sol.status) in ("Solved", "AlmostSolved")
            status[k] = (QPStatus.SOLVED if ok else QPStatus.INFEASIBLE
                         if "Infeasible" in str(sol.status) else QPStatus.MAX_ITER
                         if "MaxIterations" in str(sol.status) else QPStatus.FAILED)
            iters[k] = sol.iterations
            if ok:
                dual = np.asarray(sol.z)
                x[k] = sol.x
                y[k] = dual[:m_eq]
                z[k] = dual[m_eq:m_eq + m_in]
                up = dual[m_eq + m_in:m_eq + m_in + fin_ub.sum()]
                low = dual[m_eq + m_in + fin_ub.sum():]
                zb[k, fin_ub] += up
                zb[k, fin_lb] -= low
        return QPBatchResult(x=x, y=y, z=z, z_box=zb, status=status, iterations=iters)


@dataclass(frozen=True, slots=True, kw_only=True)
class OsqpSolver(AbstractQPSolver):
    """OSQP's first-order ADMM solver, one problem at a time (polished solutions)."""

    tolerance: float = 1e-10
    max_iter: int = 100_000

    def _solve(self, batch: QPBatch) -> QPBatchResult:
        import osqp
        from scipy import sparse

        n_prob, n, m_eq, m_in = batch.size
        x, y, z, zb, status, iters = _empty_outputs(batch)
        for k in range(n_prob):
            rows, lo, hi = _stack_rows(batch, k)
            solver = osqp.OSQP()
            solver.setup(sparse.csc_matrix(np.triu(batch.H[k])), batch.g[k], sparse.csc_matrix(rows),
                         np.maximum(lo, -INF), np.minimum(hi, INF), verbose=False,
                         eps_abs=self.tolerance, eps_rel=self.tolerance, max_iter=self.max_iter,
                         polishing=True)
            res = solver.solve(raise_error=False)
            text = str(res.info.status).lower()
            iters[k] = res.info.iter
            if "solved" in text and "inaccurate" not in text:
                status[k] = QPStatus.SOLVED
                x[k], dual = res.x, res.y
                y[k], z[k], zb[k] = dual[:m_eq], dual[m_eq:m_eq + m_in], dual[m_eq + m_in:]
            elif "infeasible" in text:
                status[k] = QPStatus.INFEASIBLE
            elif "max" in text:
                status[k] = QPStatus.MAX_ITER
        return QPBatchResult(x=x, y=y, z=z, z_box=zb, status=status, iterations=iters)


def solver_by_name(name: str) -> AbstractQPSolver:
    """``"proxsuite"`` (default), ``"clarabel"`` or ``"osqp"`` with default settings."""
    solvers = {"proxsuite": ProxsuiteSolver, "clarabel": ClarabelSolver, "osqp": OsqpSolver}
    if name not in solvers:
        raise CarpusError(f"unknown QP solver {name!r}; available: {', '.join(solvers)}")
    return solvers[name]()

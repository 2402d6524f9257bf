"""The QP layer: every backend solves random problems to KKT accuracy and agrees."""

from __future__ import annotations

import numpy as np
import pytest

from carpus.optimization import ClarabelSolver, OsqpSolver, ProxsuiteSolver, QPBatch, QPStatus, solver_by_name


def random_batch(n_prob=20, n=7, m_eq=2, m_in=4, seed=0):
    rng = np.random.default_rng(seed)
    H = np.empty((n_prob, n, n))
    for k in range(n_prob):
        a = rng.normal(size=(n, n))
        H[k] = a @ a.T + 0.5 * np.eye(n)
    x0 = rng.uniform(0.1, 0.9, (n_prob, n))  # a feasible point
    A = rng.normal(size=(n_prob, m_eq, n))
    C = rng.normal(size=(n_prob, m_in, n))
    u = np.einsum("kij,kj->ki", C, x0) + rng.uniform(0.0, 0.3, (n_prob, m_in))
    return QPBatch(H=H, g=rng.normal(size=(n_prob, n)), A=A, b=np.einsum("kij,kj->ki", A, x0),
                   C=C, u=u, lb=np.zeros((n_prob, n)), ub=np.ones((n_prob, n)))


@pytest.mark.parametrize("solver", [ProxsuiteSolver(), ClarabelSolver(), OsqpSolver()], ids=lambda s: type(s).__name__)
def test_kkt_conditions_hold(solver):
    batch = random_batch()
    res = solver.solve(batch)
    assert np.all(res.status == QPStatus.SOLVED)
    x, y, z, zb = res.x, res.y, res.z, res.z_box
    grad = np.einsum("kij,kj->ki", batch.H, x) + batch.g
    stationarity = grad + np.einsum("kji,kj->ki", batch.A, y) + np.einsum("kji,kj->ki", batch.C, z) + zb
    assert np.abs(stationarity).max() < 1e-5
    eq, ineq = batch.violations(x)
    assert eq.max() < 1e-7 and ineq.max() < 1e-7
    slack = batch.u - np.einsum("kij,kj->ki", batch.C, x)
    assert z.min() > -1e-6 and np.abs(z * slack).max() < 1e-5  # dual feasibility, complementarity


def test_backends_agree():
    batch = random_batch(seed=3)
    xs = [s.solve(batch).x for s in (ProxsuiteSolver(), ClarabelSolver(), OsqpSolver())]
    np.testing.assert_allclose(xs[1], xs[0], atol=1e-6)
    np.testing.assert_allclose(xs[2], xs[0], atol=1e-6)


def test_infeasible_problems_are_reported_by_every_backend():
    batch = random_batch(n_prob=3)
    impossible = QPBatch(H=batch.H, g=batch.g, A=batch.A, b=batch.b + 1e3, C=batch.C, u=batch.u,
                         lb=batch.lb, ub=batch.ub)
    for solver in (ProxsuiteSolver(max_iter=200), ClarabelSolver(), OsqpSolver(max_iter=2000)):
        assert np.all(solver.solve(impossible).status != QPStatus.SOLVED), type(solver).__name__


def test_unknown_solver_name():
    with pytest.raises(ValueError, match="unknown QP solver 'cplex'; available: proxsuite, clarabel, osqp"):
        solver_by_name("cplex")

"""Compiled integrators (carpus.dynamics.integrators) against closed forms and scipy.

Truths: exact solutions (damped oscillator y' = A y, logistic equation, a first-order
system with a step input), scipy's DOP853 and Radau (independent implementations), and
the closed forms of the Radau IIA and Dormand-Prince coefficients. One right-hand side
serves every problem (selected by ``p[0]``), so that each integrator is compiled once.
Measured figures are in the comments; bounds are at most 10x looser.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from carpus.dynamics import integrators as itg
from carpus.dynamics.integrators import (
    STATUS_MESSAGES,
    STATUS_OK,
    STATUS_RHS_FAILED,
    STATUS_STEP_UNDERFLOW,
    STATUS_STIFF,
    STATUS_TOO_MANY_STEPS,
    ExplicitSettings,
    ImplicitSettings,
    dop853,
    dopri5,
    integrator_function,
    radau5,
    solve_ivp_compiled,
)
from carpus.errors import CarpusError, SpecError

OSC, LOGISTIC, STEP, FAILS, VDP, LOTKA, BLOWUP, LINEAR, ROBERTSON = range(9)
T_STEP = 0.3  # time of the step input of problem STEP


@numba.njit(cache=True)
def _rhs(t, y, dy, data):  # pragma: no cover - compiled
    p = data[0]
    log = data[1]
    k = int(p[0])
    if k == 0:  # damped oscillator
        dy[0] = -0.1 * y[0] + y[1]
        dy[1] = -y[0] - 0.1 * y[1]
    elif k == 1:  # logistic
        dy[0] = y[0] * (1.0 - y[0])
    elif k == 2:  # step input at p[1]; logs the evaluation times
        m = int(log[0])
        if m + 1 < log.shape[0]:
            log[m + 1] = t
            log[0] = m + 1
        dy[0] = -y[0] + (1.0 if t >= p[1] else 0.0)
    elif k == 3:  # cannot be evaluated after p[1]
        if t > p[1]:
            return 7
        dy[0] = -y[0]
    elif k == 4:  # Van der Pol, mu = p[1]
        dy[0] = y[1]
        dy[1] = p[1] * (1.0 - y[0] * y[0]) * y[1] - y[0]
    elif k == 5:  # Lotka-Volterra
        dy[0] = 1.5 * y[0] - y[0] * y[1]
        dy[1] = -3.0 * y[1] + y[0] * y[1]
    elif k == 6:  # y' = y^2, blows up at t = 1 from y0 = 1
        dy[0] = y[0] * y[0]
    elif k == 7:  # y' = M y, M (m, m) stored row-major in p[2:]
        m = int(p[1])
        for i in range(m):
            acc = 0.0
            for j in range(m):
                acc += p[2 + i * m + j] * y[j]
            dy[i] = acc
    elif k == 8:  # Robertson's chemical kinetics (HW 1996, IV.1)
        dy[0] = -0.04 * y[0] + 1e4 * y[1] * y[2]
        dy[1] = 0.04 * y[0] - 1e4 * y[1] * y[2] - 3e7 * y[1] * y[1]
        dy[2] = 3e7 * y[1] * y[1]
    return 0


NO_BP = np.empty(0)


def _run(kernel, prob, y0, t_out, *, rtol=1e-13, atol=1e-15, h=0.0, fixed=False, bp=NO_BP,
         max_steps=10**6, log=None, stiffness=True):
    """Call a kernel directly, always with every argument (one compiled specialisation)."""
    p = np.asarray(prob, dtype=np.float64)
    log = np.zeros(2) if log is None else log
    y0 = np.asarray(y0, dtype=np.float64)
    t_out = np.asarray(t_out, dtype=np.float64)
    out = np.empty((t_out.size, y0.size))
    y_end = np.empty(y0.size)
    a = np.full(y0.size, atol)
    ms = h if fixed else 0.0
    if kernel is dopri5 or kernel is dop853:
        res = kernel(_rhs, (p, log), y0, t_out, bp, rtol, a, h, ms, max_steps, out, y_end,
                     stiffness, fixed)
    else:
        res = radau5(_rhs, (p, log), y0, t_out, bp, rtol, a, h, ms, max_steps, out, y_end, fixed)
    return res, out, y_end


def _osc(t):
    t = np.asarray(t)
    return np.stack([np.exp(-0.1 * t) * np.cos(t), -np.exp(-0.1 * t) * np.sin(t)], -1)


def _logistic(t):
    return (1.0 / (1.0 + 9.0 * np.exp(-np.asarray(t))))[..., None]


def _step_exact(t):
    yb = math.exp(-T_STEP)
    return np.where(t < T_STEP, np.exp(-t), 1.0 + (yb - 1.0) * np.exp(-(t - T_STEP)))


# ----------------------------------------------------------------------------- coefficients
def test_radau_coefficients_match_hairers_closed_forms():
    r = itg._RADAU
    # eigenvalues of A^-1 (HW 1996, IV.8): gamma = 3 + 3^(2/3) - 3^(1/3), alpha +- i beta
    assert r["gamma"] == pytest.approx(3 + 3 ** (2 / 3) - 3 ** (1 / 3), rel=1e-14)
    assert r["alpha"] == pytest.approx(3 + 0.5 * (3 ** (1 / 3) - 3 ** (2 / 3)), rel=1e-14)
    assert r["beta"] == pytest.approx(0.5 * (3 ** (5 / 6) + 3 ** (7 / 6)), rel=1e-14)
    lam = r["TI"] @ np.linalg.inv(r["A"]) @ r["T"]
    want = np.array([[r["gamma"], 0, 0], [0, r["alpha"], r["beta"]], [0, -r["beta"], r["alpha"]]])
    np.testing.assert_allclose(lam, want, atol=1e-12)
    s6 = math.sqrt(6)
    np.testing.assert_allclose(r["E"], np.array([-13 - 7 * s6, -13 + 7 * s6, -1]) / 3, rtol=1e-12)
    # collocation: row sums of A are the nodes, the last row is b (stiffly accurate)
    np.testing.assert_allclose(r["A"].sum(axis=1), r["C"], atol=1e-15)
    vander = r["C"][:, None] ** np.arange(1, 4)[None, :]
    np.testing.assert_allclose(vander @ r["PI"], np.eye(3), atol=1e-12)


def test_dormand_prince_order_conditions():
    b, c = itg._DP_B[:6], itg._DP_C[:6]
    np.testing.assert_allclose(itg._DP_A[:6, :6].sum(axis=1), c, atol=1e-15)
    for k in range(1, 6):  # quadrature conditions up to order 5
        assert b @ c ** (k - 1) == pytest.approx(1 / k, abs=1e-15)
    assert abs(itg._DP_E.sum()) < 1e-16
    # the interpolant ends on y_new: sum_k P[r, k] = b_r
    np.testing.assert_allclose(itg._DP_P.sum(axis=1), itg._DP_B, atol=1e-15)


def test_dop853_tableau_order_conditions():
    # the tableau's numbers against the conditions they must meet (measured <= 1e-15)
    a, c = itg._H8_A, itg._H8_C
    np.testing.assert_allclose(a.sum(axis=1), c, atol=2e-15)
    b, cc = a[12, :12], c[:12]
    for k in range(1, 9):  # quadrature conditions up to order 8
        assert b @ cc ** (k - 1) == pytest.approx(1 / k, abs=2e-15)
    assert abs(itg._H8_E5.sum()) < 1e-15 and abs(itg._H8_E3.sum()) < 1e-15
    assert c[11] == c[12] == 1.0  # the stiffness test compares two stages at t + h


# ----------------------------------------------------------------------------- order
def _fixed_step_errors(kernel, prob, y0, exact, t_end=4.0, steps=(0.4, 0.2, 0.1, 0.05)):
    end, dense = [], []
    for h in steps:
        res, out, _ = _run(kernel, prob, y0, [0.0, t_end], h=h, fixed=True)
        assert res[0] == STATUS_OK and res[1] == round(t_end / h) and res[2] == 0
        end.append(np.abs(out[-1] - exact(t_end)).max())
        t_d = np.concatenate([[0.0], np.arange(0.0, t_end - 1e-9, h) + 0.37 * h, [t_end]])
        res, out, _ = _run(kernel, prob, y0, t_d, h=h, fixed=True)
        dense.append(np.abs(out[1:-1] - exact(t_d[1:-1])).max())
    return np.log2(np.array(end[:-1]) / end[1:]), np.log2(np.array(dense[:-1]) / dense[1:])


def test_dopri5_is_fifth_order_at_the_steps_and_in_between():
    # measured log2 error ratios per halved step: oscillator end 4.76 4.94 4.99, dense
    # 5.17 5.07 5.01; logistic end 5.60 5.48 5.34, dense 5.21 5.11 5.07
    for prob, y0, exact in ((OSC, [1.0, 0.0], _osc), (LOGISTIC, [0.1], _logistic)):
        end, dense = _fixed_step_errors(dopri5, [prob], y0, exact)
        assert np.all(end > 4.6) and np.all(end < 5.8), (prob, end)
        assert np.all(dense > 4.8) and np.all(dense < 5.4), (prob, dense)


def test_radau5_is_fifth_order_at_the_steps_and_its_dense_output_fourth():
    # classical order 2s - 1 = 5 at the step points; the collocation polynomial (stage
    # order 3) has local error O(h^4). Measured: oscillator end 4.99 5.00 5.00, dense
    # 4.23 4.00 3.96; logistic dense 4.28 4.13 4.07 (its end error decays with the
    # attracting equilibrium, ratios 6.8-7.0, then the rounding floor)
    end, dense = _fixed_step_errors(radau5, [OSC], [1.0, 0.0], _osc)
    assert np.all(np.abs(end - 5.0) < 0.15), end
    assert np.all(np.abs(dense - 4.0) < 0.4), dense
    _, dense = _fixed_step_errors(radau5, [LOGISTIC], [0.1], _logistic)
    assert np.all(np.abs(dense - 4.0) < 0.4), dense


def test_dop853_is_eighth_order_at_the_steps_and_in_between():
    # measured log2 error ratios per halved step (h = 0.8 ... 0.2): oscillator end 8.05
    # 8.03, dense 8.01 8.00; logistic dense (h = 0.8 ... 0.1) 7.60 7.95 7.59
    end, dense = _fixed_step_errors(dop853, [OSC], [1.0, 0.0], _osc, steps=(0.8, 0.4, 0.2))
    assert np.all(np.abs(end - 8.0) < 0.4) and np.all(np.abs(dense - 8.0) < 0.4), (end, dense)
    _, dense = _fixed_step_errors(dop853, [LOGISTIC], [0.1], _logistic, steps=(0.8, 0.4, 0.2, 0.1))
    assert np.all(dense > 7.0) and np.all(dense < 8.6), dense


def test_dop853_reports_stiffness_quickly():
    # measured: status 4 after 19 accepted steps at t = 0.038 s (Van der Pol, mu = 1000)
    res, _, _ = _run(dop853, [VDP, 1000.0], [2.0, 0.0], T_VDP, rtol=1e-6, atol=1e-6)
    assert res[0] == STATUS_STIFF and res[1] < 300 and res[4] < 0.4


def test_dop853_takes_fewer_steps_than_dopri5_at_tight_tolerances():
    # oscillator to 1e-10 over 10 s: measured 29 steps (434 evaluations with the dense
    # output's extra stages) against dopri5's 231 steps (1388 evaluations)
    t_out = np.linspace(0.0, 10.0, 101)
    r8, out8, _ = _run(dop853, [OSC], [1.0, 0.0], t_out, rtol=1e-10, atol=1e-10)
    r5, _, _ = _run(dopri5, [OSC], [1.0, 0.0], t_out, rtol=1e-10, atol=1e-10)
    assert r8[0] == r5[0] == STATUS_OK and 3 * r8[1] < r5[1]
    assert np.abs(out8 - _osc(t_out)).max() < 50 * 1e-10


@pytest.mark.parametrize("kernel", [dopri5, dop853, radau5], ids=["dopri5", "dop853", "radau5"])
def test_global_error_is_proportional_to_the_tolerance(kernel):
    # error over 101 output times (dense output) for rtol = atol = 1e-4 ... 1e-10;
    # measured slopes of log(err) vs log(tol): dopri5 1.00 (oscillator), 0.80 (logistic);
    # radau5 1.00, 1.00; err/tol within 0.75-9.1 (dopri5) and 0.16-0.25 (radau5)
    t_out = np.linspace(0.0, 10.0, 101)
    tols = 10.0 ** -np.arange(4, 11)
    for prob, y0, exact in ((OSC, [1.0, 0.0], _osc), (LOGISTIC, [0.1], _logistic)):
        errs = np.array([np.abs(_run(kernel, [prob], y0, t_out, rtol=tol, atol=tol)[1]
                                - exact(t_out)).max() for tol in tols])
        slope = np.polyfit(np.log10(tols), np.log10(errs), 1)[0]
        assert 0.7 < slope < 1.2, (prob, slope)
        assert np.all(errs < 50 * tols), (prob, errs / tols)


# ----------------------------------------------------------------------------- breakpoints
@pytest.mark.parametrize("kernel", [dopri5, dop853, radau5], ids=["dopri5", "dop853", "radau5"])
def test_breakpoint_gives_the_exact_piecewise_solution(kernel):
    # measured max error over t_out: with the breakpoint 7.3e-10 (dopri5, 13 steps, 0
    # rejected), 7.2e-10 (radau5, 29 steps); without it 3.4e-7 with 16 rejections
    # (dopri5) and 6.4e-9 with 15 rejections (radau5)
    t_out = np.linspace(0.0, 1.0, 11)
    log = np.zeros(20001)
    res, out, _ = _run(kernel, [STEP, T_STEP], [1.0], t_out, rtol=1e-8, atol=1e-10,
                       bp=np.array([-1.0, T_STEP, 5.0]), log=log)
    assert res[0] == STATUS_OK and res[2] == 0
    err_bp = np.abs(out[:, 0] - _step_exact(t_out)).max()
    assert err_bp < 1e-8
    times = log[1:int(log[0]) + 1]
    # a step ended on the breakpoint (stages evaluated just before it), the next one
    # started just after it, and no evaluation straddles it within one step
    assert np.any(times == np.nextafter(T_STEP, -1.0))
    assert np.any(times == np.nextafter(T_STEP, 2.0))
    assert not np.any(times == T_STEP)
    log2 = np.zeros(20001)
    res2, out2, _ = _run(kernel, [STEP, T_STEP], [1.0], t_out, rtol=1e-8, atol=1e-10, log=log2)
    assert res2[0] == STATUS_OK
    assert res2[2] >= 5  # without the breakpoint the controller stumbles on the jump
    assert np.abs(out2[:, 0] - _step_exact(t_out)).max() > 5 * err_bp


# ----------------------------------------------------------------------------- stiffness
T_VDP = np.linspace(0.0, 1000.0, 21)


@pytest.fixture(scope="module")
def vdp_reference():
    def f(t, y):
        return [y[1], 1000.0 * (1 - y[0] ** 2) * y[1] - y[0]]

    def jac(t, y):
        return [[0.0, 1.0], [-2000.0 * y[0] * y[1] - 1.0, 1000.0 * (1 - y[0] ** 2)]]

    ref = solve_ivp(f, (0.0, 1000.0), [2.0, 0.0], method="Radau", rtol=1e-10, atol=1e-10,
                    t_eval=T_VDP, jac=jac)
    assert ref.status == 0
    return ref.y.T


def test_dopri5_reports_stiffness_quickly():
    # measured: status 4 after 29 accepted steps at t = 0.028 s (Van der Pol, mu = 1000)
    res, out, y_end = _run(dopri5, [VDP, 1000.0], [2.0, 0.0], T_VDP, rtol=1e-6, atol=1e-6)
    status, n_steps, _, _, t_reached = res
    assert status == STATUS_STIFF and n_steps < 300 and t_reached < 0.3
    assert "implicit" in STATUS_MESSAGES[STATUS_STIFF]
    assert np.all(np.isnan(out[1:])) and np.all(out[0] == [2.0, 0.0])
    assert np.all(np.isfinite(y_end))
    # switched off, the explicit method grinds on until max_steps (t = 5.5 s of 1000)
    res, _, _ = _run(dopri5, [VDP, 1000.0], [2.0, 0.0], T_VDP, rtol=1e-6, atol=1e-6,
                     max_steps=5000, stiffness=False)
    assert res[0] == STATUS_TOO_MANY_STEPS and res[1] + res[2] == 5000


def test_radau5_solves_van_der_pol_like_scipy(vdp_reference):
    # measured at rtol = atol = 1e-6: 315 steps (3 rejected), max |dy1| = 1.05e-6,
    # max |dy2| = 9.5e-9 against scipy's Radau at rtol = 1e-10 (|y2| <= 6.2e-3 off the jump)
    sol = solve_ivp_compiled(_rhs, (np.array([VDP, 1000.0]), np.zeros(2)), [2.0, 0.0], T_VDP,
                             ImplicitSettings(rtol=1e-6, atol=1e-6))
    assert sol.ok and sol.method == "radau5" and sol.n_steps < 1000
    d = np.abs(sol.y - vdp_reference)
    assert d[:, 0].max() < 1e-5 and d[:, 1].max() < 1e-7
    np.testing.assert_array_equal(sol.y_end, sol.y[-1])


def test_lu_kernels_solve_real_and_complex_systems():
    rng = np.random.default_rng(3)
    for dtype in (np.float64, np.complex128):
        a = rng.standard_normal((9, 9)).astype(dtype)
        if dtype is np.complex128:
            a = a + 1j * rng.standard_normal((9, 9))
        a[0, 0] = 0.0  # needs pivoting
        b = rng.standard_normal(9).astype(dtype)
        lu, piv, x = a.copy(), np.empty(9, dtype=np.int64), b.copy()
        assert itg._lu_factor(lu, piv) == 0
        itg._lu_solve(lu, piv, x)
        np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-10, atol=1e-12)
    assert itg._lu_factor(np.zeros((3, 3)), np.empty(3, dtype=np.int64)) == 1


def test_stiff_linear_system_against_the_matrix_exponential():
    # 20 modes with decay rates 1 ... 1e4 1/s in a random orthogonal basis; measured:
    # radau5 573 steps (scipy's Radau with the exact Jacobian: 577), max error 1.6e-10
    # (scipy: 2.3e-10) at rtol 1e-8, atol 1e-10; dopri5 reports stiffness at t = 0.15 s
    from scipy.linalg import expm

    m = 20
    rng = np.random.default_rng(7)
    v, _ = np.linalg.qr(rng.standard_normal((m, m)))
    a = -(v * np.logspace(0, 4, m)) @ v.T
    y0 = rng.standard_normal(m)
    t_out = np.linspace(0.0, 1.0, 11)
    exact = np.stack([expm(a * t) @ y0 for t in t_out])
    prob = np.concatenate([[LINEAR, m], a.ravel()])
    res, out, _ = _run(radau5, prob, y0, t_out, rtol=1e-8, atol=1e-10)
    assert res[0] == STATUS_OK and res[1] < 1000
    assert np.abs(out - exact).max() < 1.5e-9
    res, _, _ = _run(dopri5, prob, y0, t_out, rtol=1e-8, atol=1e-10)
    assert res[0] == STATUS_STIFF


def test_radau5_solves_robertson_with_per_component_atol():
    # t = 0 ... 1e5 s; measured: 211 steps, 0 rejected; max |dy| against scipy's Radau at
    # rtol 1e-10 is 1.8e-8 (y1, y3) and 8.9e-13 (y2 <= 3.7e-5); dopri5: stiff at t = 0.033
    def f(t, y):
        return [-0.04 * y[0] + 1e4 * y[1] * y[2],
                0.04 * y[0] - 1e4 * y[1] * y[2] - 3e7 * y[1] ** 2, 3e7 * y[1] ** 2]

    def jac(t, y):
        return [[-0.04, 1e4 * y[2], 1e4 * y[1]],
                [0.04, -1e4 * y[2] - 6e7 * y[1], -1e4 * y[1]], [0.0, 6e7 * y[1], 0.0]]

    t_out = np.concatenate([[0.0], np.logspace(-5, 5, 11)])
    ref = solve_ivp(f, (0.0, 1e5), [1.0, 0.0, 0.0], method="Radau", rtol=1e-10,
                    atol=[1e-14, 1e-18, 1e-14], jac=jac, t_eval=t_out).y.T
    data = (np.array([float(ROBERTSON)]), np.zeros(2))
    atol = (1e-10, 1e-14, 1e-10)
    sol = solve_ivp_compiled(_rhs, data, [1.0, 0.0, 0.0], t_out,
                             ImplicitSettings(rtol=1e-6, atol=atol))
    assert sol.ok and sol.n_steps < 1000
    d = np.abs(sol.y - ref).max(axis=0)
    assert d[0] < 2e-7 and d[2] < 2e-7 and d[1] < 1e-11, d
    sol = solve_ivp_compiled(_rhs, data, [1.0, 0.0, 0.0], t_out,
                             ExplicitSettings(rtol=1e-6, atol=atol))
    assert sol.status == STATUS_STIFF and sol.t_reached < 1.0


# ----------------------------------------------------------------------------- failures
@pytest.mark.parametrize("kernel", [dopri5, dop853, radau5], ids=["dopri5", "dop853", "radau5"])
def test_failed_rhs_stops_at_the_last_accepted_state(kernel):
    t_out = np.linspace(0.0, 1.0, 11)
    res, out, y_end = _run(kernel, [FAILS, 0.5], [1.0], t_out, rtol=1e-8, atol=1e-10)
    status, _, _, _, t_reached = res
    assert status == STATUS_RHS_FAILED
    assert 0.0 < t_reached <= 0.5
    reached = t_out <= t_reached
    assert np.all(np.isnan(out[~reached])) and np.all(np.isfinite(out[reached]))
    np.testing.assert_allclose(out[reached, 0], np.exp(-t_out[reached]), rtol=1e-7)
    assert y_end[0] == pytest.approx(math.exp(-t_reached), rel=1e-7)


@pytest.mark.parametrize("kernel", [dopri5, dop853, radau5], ids=["dopri5", "dop853", "radau5"])
def test_blow_up_is_a_step_size_underflow(kernel):
    # y' = y^2 from 1: the solution leaves the floats near t = 1 (measured t = 1 + 5e-10)
    t_out = np.linspace(0.0, 2.0, 11)
    res, out, _ = _run(kernel, [BLOWUP], [1.0], t_out, rtol=1e-8, atol=1e-10)
    assert res[0] == STATUS_STEP_UNDERFLOW
    assert res[4] == pytest.approx(1.0, abs=1e-6)
    assert np.all(np.isnan(out[t_out > 1.001]))
    np.testing.assert_allclose(out[t_out < 0.99, 0], 1.0 / (1.0 - t_out[t_out < 0.99]), rtol=1e-6)


@pytest.mark.parametrize("kernel", [dopri5, dop853, radau5], ids=["dopri5", "dop853", "radau5"])
def test_max_steps(kernel):
    res, out, _ = _run(kernel, [LOTKA], [10.0, 5.0], np.linspace(0.0, 15.0, 11), rtol=1e-8,
                       atol=1e-10, max_steps=50)
    assert res[0] == STATUS_TOO_MANY_STEPS and res[1] + res[2] == 50
    assert 0.0 < res[4] < 15.0 and np.isnan(out[-1]).all()


# ----------------------------------------------------------------------------- scipy agreement
@pytest.mark.parametrize("settings", [ExplicitSettings(rtol=1e-10, atol=1e-10),
                                      ExplicitSettings(rtol=1e-10, atol=1e-10, order=8),
                                      ImplicitSettings(rtol=1e-10, atol=1e-10)],
                         ids=["dopri5", "dop853", "radau5"])
def test_agrees_with_scipy_dop853_on_lotka_volterra(settings):
    # measured max |diff| against DOP853 at rtol = atol = 1e-13 (|y| <= 12.1): dopri5
    # 2.6e-8 (scipy's own RK45 at the same tolerance: 3.9e-8), radau5 1.1e-9
    t_out = np.linspace(0.0, 15.0, 151)
    ref = solve_ivp(lambda t, y: [1.5 * y[0] - y[0] * y[1], -3 * y[1] + y[0] * y[1]],
                    (0.0, 15.0), [10.0, 5.0], method="DOP853", rtol=1e-13, atol=1e-13,
                    t_eval=t_out)
    sol = solve_ivp_compiled(_rhs, (np.array([float(LOTKA)]), np.zeros(2)), [10.0, 5.0], t_out,
                             settings)
    assert sol.ok, sol.message
    assert np.abs(sol.y - ref.y.T).max() < 3e-7


# ----------------------------------------------------------------------------- calling from numba
@numba.njit
def _batch(p, log, y0s, t_out, bp, rtol, atol, h0, max_step, max_steps, out, y_end, stiffness,
           fixed):  # pragma: no cover - compiled
    status = np.empty(y0s.shape[0], dtype=np.int64)
    for m in range(y0s.shape[0]):
        status[m] = dopri5(_rhs, (p, log), y0s[m], t_out, bp, rtol, atol, h0, max_step,
                           max_steps, out[m], y_end[m], stiffness, fixed)[0]
    return status


def test_kernels_can_be_called_from_compiled_code():
    y0s = np.array([[1.0, 0.0], [0.0, 1.0]])
    t_out = np.linspace(0.0, 3.0, 7)
    out = np.empty((2, 7, 2))
    y_end = np.empty((2, 2))
    # arguments typed as in the Python calls, so the compiled dopri5 is reused
    status = _batch(np.array([float(OSC)]), np.zeros(2), y0s, t_out, NO_BP, 1e-10, np.full(2, 1e-12),
                    0.0, 0.0, 100_000, out, y_end, True, False)
    assert np.all(status == 0)
    np.testing.assert_allclose(out[0], _osc(t_out), atol=1e-9)
    # the second member starts from (0, 1): e^(-t/10) (sin t, cos t)
    e = np.exp(-0.1 * t_out)
    np.testing.assert_allclose(out[1], np.stack([e * np.sin(t_out), e * np.cos(t_out)], -1),
                               atol=1e-9)


# ----------------------------------------------------------------------------- settings
def test_settings_defaults_methods_and_kernels():
    e, i = ExplicitSettings(), ImplicitSettings()
    assert (e.method, i.method) == ("dopri5", "radau5")
    assert (e.rtol, e.atol, e.max_step, e.max_steps, e.h0, e.detect_stiffness) == (
        1e-8, 1e-10, 0.0, 1_000_000, 0.0, True)
    assert (i.rtol, i.atol, i.max_step, i.max_steps, i.h0) == (1e-8, 1e-10, 0.0, 200_000, 0.0)
    assert integrator_function(e) is dopri5 and integrator_function(i) is radau5
    e8 = ExplicitSettings(order=8)
    assert e8.method == "dop853" and integrator_function(e8) is dop853
    for bad in (4, 8.0, True, "8"):
        with pytest.raises(SpecError, match="order must be 5"):
            ExplicitSettings(order=bad)
    with pytest.raises(CarpusError, match="ExplicitSettings, ImplicitSettings or SemiImplicitSettings"):
        integrator_function("dopri5")


@pytest.mark.parametrize("cls", [ExplicitSettings, ImplicitSettings])
@pytest.mark.parametrize("field, value", [("rtol", 0.0), ("rtol", float("nan")), ("rtol", 1e-17),
                                          ("atol", -1.0), ("atol", ()), ("atol", (1e-6, 0.0)),
                                          ("max_step", -1.0), ("h0", float("inf")),
                                          ("max_steps", 0), ("max_steps", 2.5)])
def test_settings_reject_bad_values(cls, field, value):
    with pytest.raises(SpecError, match=f"{cls.__name__}.{field}"):
        cls(**{field: value})


def test_solve_ivp_compiled_checks_its_input():
    data = (np.array([float(OSC)]), np.zeros(2))
    s = ExplicitSettings()
    with pytest.raises(CarpusError, match="numba"):
        solve_ivp_compiled(lambda t, y, dy, d: 0, data, [1.0, 0.0], [0.0, 1.0], s)
    with pytest.raises(CarpusError, match="t_out"):
        solve_ivp_compiled(_rhs, data, [1.0, 0.0], [0.0, 1.0, 1.0], s)
    with pytest.raises(CarpusError, match="y0"):
        solve_ivp_compiled(_rhs, data, [np.nan, 0.0], [0.0, 1.0], s)
    with pytest.raises(CarpusError, match="atol"):
        solve_ivp_compiled(_rhs, data, [1.0, 0.0], [0.0, 1.0], ExplicitSettings(atol=(1e-8,) * 3))
    with pytest.raises(CarpusError, match="breakpoints"):
        solve_ivp_compiled(_rhs, data, [1.0, 0.0], [0.0, 1.0], s, breakpoints=[0.5, 0.2])
    with pytest.raises(CarpusError, match="tuple"):
        solve_ivp_compiled(_rhs, list(data), [1.0, 0.0], [0.0, 1.0], s)
    sol = solve_ivp_compiled(_rhs, (np.array([float(FAILS), 0.5]), np.zeros(2)), [1.0],
                             [0.0, 1.0], ImplicitSettings(atol=(1e-9,)))
    assert sol.status == STATUS_RHS_FAILED and not sol.ok and "stopped at t" in sol.message
    assert np.isnan(sol.y[-1]).all() and not sol.y.flags.writeable


def test_absolute_tolerance_below_the_floor_is_named():
    from carpus.dynamics.integrators import MIN_ATOL, ExplicitSettings, ImplicitSettings
    from carpus.errors import SpecError

    for cls in (ExplicitSettings, ImplicitSettings):
        with pytest.raises(SpecError, match=r"atol must be >= 1e-15; got 1e-300"):
            cls(atol=1e-300)
        with pytest.raises(SpecError, match=r"atol\[1\] must be >= 1e-15"):
            cls(atol=(1e-8, 1e-20))
        assert cls(atol=MIN_ATOL).atol == MIN_ATOL

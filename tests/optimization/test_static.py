"""Static optimisation: optimality, an independent NLP solver, and the paper's pattern."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

import carpus
from carpus.dynamics.gravity import gravity_vector
from carpus.dynamics.motion import Motion, sine_motion
from carpus.optimization import (
    JointReactionLimits,
    QPStatus,
    StaticOptimizationProblem,
    static_optimization,
)
from carpus.optimization.static import assemble


@pytest.fixture(scope="module")
def task(monsabert):
    return sine_motion(monsabert)


def solve(model, motion, posture="palm-down", jrf=True, **kw):
    problem = StaticOptimizationProblem(
        model=model, motion=motion, gravity=gravity_vector(model, posture),
        jrf=JointReactionLimits.monsabert2018() if jrf else None, **kw)
    return static_optimization(problem)


@pytest.fixture(scope="module")
def palm_down(monsabert, task):
    return solve(monsabert, task)


@pytest.fixture(scope="module")
def palm_down_no_jrf(monsabert, task):
    return solve(monsabert, task, jrf=False)


def test_every_frame_solves_with_tiny_equality_residuals(palm_down):
    assert np.all(palm_down.status == QPStatus.SOLVED)
    assert np.abs(palm_down.equality_residual).max() <= 1e-8
    assert np.nanmax(palm_down.inequality_violation) <= 1e-8
    lo, hi = np.deg2rad([-30.0, 60.0])
    assert np.all((palm_down.jrf_angles[:, 0] >= lo - 1e-6) & (palm_down.jrf_angles[:, 0] <= hi + 1e-6))


def test_matches_scipy_slsqp_on_sample_frames(monsabert, task):
    problem = StaticOptimizationProblem(model=monsabert, motion=task, jrf=JointReactionLimits.monsabert2018())
    qp = assemble(problem).batch
    ours = static_optimization(problem).forces
    for k in (10, 25, 50, 70, 75, 80):
        best = None
        for start in (np.full(qp.g.shape[1], 5.0), 0.1 * qp.ub[k], 0.3 * qp.ub[k]):  # SLSQP can stall
            res = minimize(
                lambda x, k=k: 0.5 * x @ qp.H[k] @ x, start,
                jac=lambda x, k=k: qp.H[k] @ x, method="SLSQP",
                bounds=list(zip(qp.lb[k], qp.ub[k], strict=True)),
                constraints=[{"type": "eq", "fun": lambda x, k=k: qp.A[k] @ x - qp.b[k], "jac": lambda x, k=k: qp.A[k]},
                             {"type": "ineq", "fun": lambda x, k=k: qp.u[k] - qp.C[k] @ x, "jac": lambda x, k=k: -qp.C[k]}],
                options={"ftol": 1e-14, "maxiter": 500})
            if res.success and (best is None or res.fun < best.fun):
                best = res
        assert best is not None, f"SLSQP failed from every start at frame {k}"
        np.testing.assert_allclose(ours[k], best.x, atol=1e-3 * max(1.0, np.abs(best.x).max()))


def test_without_jrf_it_is_the_stress_squared_solution(monsabert, task, palm_down_no_jrf):
    """KKT of min Σ w f² s.t. R f = b, f ≥ 0: on the free set f = W⁻¹Rᵀλ, elsewhere Rᵀλ ≤ 0."""
    qp = assemble(StaticOptimizationProblem(model=monsabert, motion=task)).batch
    w = qp.H[0].diagonal() / 2
    for k in range(0, 101, 5):
        f = palm_down_no_jrf.forces[k]
        free = f > 1e-6
        R = qp.A[k]
        lam = np.linalg.lstsq((R[:, free] / w[free]) @ R[:, free].T, qp.b[k], rcond=None)[0]
        np.testing.assert_allclose(f[free], (R[:, free].T @ lam) / w[free], rtol=1e-6, atol=1e-8)
        assert np.all((R[:, ~free].T @ lam) <= 1e-6 * np.abs(lam).max() + 1e-12)


def test_infeasible_frames_are_reported_and_reserves_keep_going(monsabert, task):
    weak = np.full((len(task.t), monsabert.n_muscles), 1.0)  # 1 N cannot hold the hand
    res = solve(monsabert, task, jrf=False, max_forces=weak)
    assert np.any(res.status != QPStatus.SOLVED)
    assert np.all(np.isnan(res.forces[res.status != QPStatus.SOLVED]))
    rescued = solve(monsabert, task, jrf=False, max_forces=weak, reserve_weight=1e3)
    assert np.all(rescued.status == QPStatus.SOLVED)
    assert np.abs(rescued.reserves).max() > 0.1
    assert np.abs(rescued.equality_residual).max() <= 1e-8


def test_generalized_balance_uses_minus_dl_dq(monsabert, task):
    res = solve(monsabert, task, jrf=False, balance="generalized")
    assert res.balance == "generalized" and np.all(res.status == QPStatus.SOLVED)
    arms = carpus.moment_arms(monsabert, task.q)
    torque = np.einsum("nm,nmj->nj", res.forces, arms)
    np.testing.assert_allclose(torque, res.required, atol=1e-8)


# --- the paper's pattern (Monsabert 2018, Figs. 6-7; spec 3.12.7) -------------------


def idx(model, *names):
    return [model.muscle(n) for n in names]


def test_palm_down_pattern_matches_the_paper(monsabert, palm_down, palm_down_no_jrf):
    t, f = palm_down.t, palm_down.forces
    ext = idx(monsabert, "ECU", "ECRL", "ECRB")
    fcu = monsabert.muscle("FCU")
    # Extensors carry the load most of the cycle and peak at 0.75 s (70 deg extension).
    assert np.mean(f[:, ext].sum(axis=1) > 0.1) > 0.75
    assert abs(t[np.argmax(f[:, monsabert.muscle("ECRL")])] - 0.75) <= 0.02
    # Extensors are (nearly) inactive between 0.2 and 0.3 s: under 2 % of their peaks.
    assert np.all(f[(t >= 0.2) & (t <= 0.3)][:, ext].max(axis=0) < 0.02 * f[:, ext].max(axis=0))
    # FCU co-contracts around 0.75 s only because of the JRF limit.
    assert abs(t[np.argmax(f[:, fcu])] - 0.75) <= 0.02
    window = (t > 0.55) & (t < 0.95)
    assert f[~window & (t > 0.4), fcu].max() < 1.0
    assert palm_down_no_jrf.forces[75, fcu] < 1e-6
    # Magnitudes: within a factor of 3 of the paper (spec 3.12.7 explains the knife edge).
    assert 62.6 / 3 < f[75, fcu] < 62.6 * 3
    assert 90.0 / 3 < f[:, monsabert.muscle("ECRL")].max() < 90.0 * 3


def test_results_match_the_independent_trial_implementation(monsabert, task, palm_down):
    """Spec 3.12.7 reports a separate implementation of the same rules (N, ±2 %)."""
    thumb = solve(monsabert, task, "thumb-up")
    for res, name, k, want in [(palm_down, "FCU", 75, 148), (palm_down, "ECRL", 75, 164),
                               (palm_down, "FCR", 25, 6.4), (thumb, "FCU", 75, 153), (thumb, "ECRL", 75, 175)]:
        assert res.forces[k, monsabert.muscle(name)] == pytest.approx(want, rel=0.02), name
    assert np.all(thumb.status == QPStatus.SOLVED)


def test_bad_motion_inputs(monsabert):
    with pytest.raises(carpus.CarpusError, match="sampling rate must be > 0"):
        sine_motion(monsabert, rate=0)
    t = np.array([0.0, 0.02, 0.01])
    q = np.zeros((3, 2))
    with pytest.raises(carpus.CarpusError, match=r"time must increase; t\[1\]=0.02 >= t\[2\]=0.01"):
        Motion(t=t, q=q, qdot=q, qddot=q)
    with pytest.raises(carpus.CarpusError, match="NaN"):
        Motion(t=np.array([0.0, 0.1, 0.2]), q=np.full((3, 2), np.nan), qdot=q, qddot=q)


def test_muscle_physiology_bounds_and_passive_forces(monsabert, task):
    from carpus.dynamics.inverse import inverse_dynamics
    from carpus.dynamics.passive import passive_moments
    from carpus.geometry.paths import lengthening_speed
    from carpus.muscles import MuscleTendonParameters, rigid_tendon

    res = solve(monsabert, task, jrf=False, balance="generalized", physiology="degroote2016",
                reserve_weight=1e3)
    assert np.all(res.solved)
    params = MuscleTendonParameters.from_model(monsabert, curves="degroote2016")
    l_mt, v_mt = carpus.length(monsabert, task.q), lengthening_speed(monsabert, task.q, task.qdot)
    full = rigid_tendon(params, l_mt, v_mt, np.ones_like(l_mt)).tendon_force
    rest = rigid_tendon(params, l_mt, v_mt, np.zeros_like(l_mt)).tendon_force
    assert np.all(res.forces >= rest - 1e-6) and np.all(res.forces <= full + 1e-6)
    active = np.where(full - rest > 0, (res.forces - rest) / np.where(full > rest, full - rest, 1), 0)
    np.testing.assert_allclose(res.activations, active, atol=1e-9)
    assert res.activations.min() >= -1e-9 and res.activations.max() <= 1 + 1e-9
    # Total tendon forces (passive included) and reserves balance the dynamics.
    tau = np.einsum("nm,nmj->nj", res.forces, carpus.moment_arms(monsabert, task.q)) + res.reserves
    g = carpus.dynamics.gravity.gravity_vector(monsabert, "palm-down")
    need = inverse_dynamics(monsabert, task.q, task.qdot, task.qddot, g).generalized_forces \
        - passive_moments(monsabert, task.q, task.qdot)
    np.testing.assert_allclose(tau, need, atol=1e-7)


@pytest.mark.parametrize("balance", ["joint_centre", "generalized"])
def test_an_external_load_at_the_centre_of_mass_acts_like_extra_gravity(monsabert, task, balance):
    from carpus.dynamics.inverse import ExternalLoad

    hand = monsabert.segment("hand")
    delta = np.array([0.0, 0.5, 1.5])  # m/s^2
    g = gravity_vector(monsabert, "palm-down")
    load = ExternalLoad(segment="hand", point=tuple(monsabert.segment_com[hand]),
                        force=monsabert.segment_mass[hand] * delta)
    common = dict(model=monsabert, motion=task, jrf=JointReactionLimits.monsabert2018(), balance=balance,
                  reserve_weight=1e4)
    with_load = static_optimization(StaticOptimizationProblem(gravity=g, loads=(load,), **common))
    heavier = static_optimization(StaticOptimizationProblem(gravity=g + delta, **common))
    assert np.all(with_load.solved) and np.all(heavier.solved)
    np.testing.assert_allclose(with_load.forces, heavier.forces, atol=1e-6)
    np.testing.assert_allclose(with_load.jrf, heavier.jrf, atol=1e-6)


@pytest.fixture(scope="module")
def renamed(monsabert):
    """monsabert2018 compiled from its spec under another name: frames and postures travel
    with the spec, nothing is chosen by the model's name."""
    import dataclasses

    spec = dataclasses.replace(carpus.model_spec("monsabert2018"), name="my_wrist")
    return carpus.compile(spec)


@pytest.mark.parametrize("posture", ["palm-down", "thumb-up"])
def test_a_renamed_copy_gives_identical_results_in_both_postures(monsabert, renamed, task, posture):
    assert renamed.name == "my_wrist"
    np.testing.assert_array_equal(gravity_vector(renamed, posture), gravity_vector(monsabert, posture))
    problems = [StaticOptimizationProblem(model=m, motion=task, gravity=gravity_vector(m, posture),
                                          jrf=JointReactionLimits.monsabert2018()) for m in (renamed, monsabert)]
    ours, theirs = (assemble(p).batch for p in problems)
    for name in ("H", "A", "b", "C", "u", "lb", "ub"):  # the same QPs, bit for bit
        np.testing.assert_array_equal(getattr(ours, name), getattr(theirs, name), err_msg=name)
    ours, theirs = (static_optimization(p) for p in problems)
    assert np.all(ours.status == QPStatus.SOLVED) and np.all(theirs.status == QPStatus.SOLVED)
    # The solver itself is not bitwise repeatable: two solves of one model differ by up to
    # 2.8e-14 N (measured), and so do the two models; bound 10x that.
    np.testing.assert_allclose(ours.forces, theirs.forces, rtol=0, atol=3e-13)
    np.testing.assert_allclose(ours.jrf_angles, theirs.jrf_angles, rtol=0, atol=1e-12)


def test_jrf_limits_read_the_model_frame(monsabert, task):
    """The paper's limits about the model's ``radius`` frame equal the same limits given as
    explicit axes: the ISB radius frame computed here from Table 3 (spec 3.1)."""
    from carpus.models.monsabert2018 import read_table

    lm = {r["landmark"]: np.array([float(r[k]) for k in ("x_mm", "y_mm", "z_mm")]) * 1e-3
          for r in read_table("monsabert2018_landmarks")}
    y = (lm["LE"] - lm["RS"]) / np.linalg.norm(lm["LE"] - lm["RS"])
    x = np.cross(lm["RS"] - lm["US"], lm["LE"] - lm["US"])
    x = x / np.linalg.norm(x) * np.sign(np.cross(lm["RS"] - lm["US"], lm["LE"] - lm["US"])[2])
    axes = np.array([x, y, np.cross(x, y)])
    np.testing.assert_allclose(monsabert.frame_axes[monsabert.frame("radius")], axes, atol=1e-15)
    short = Motion(t=task.t[::10], q=task.q[::10], qdot=task.qdot[::10], qddot=task.qddot[::10])
    named = static_optimization(StaticOptimizationProblem(
        model=monsabert, motion=short, jrf=JointReactionLimits.monsabert2018()))
    given = static_optimization(StaticOptimizationProblem(
        model=monsabert, motion=short,
        jrf=JointReactionLimits(segment="hand", frame_segment="forearm", axes=tuple(map(tuple, axes)))))
    # measured: equal to 1e-13 N (the two axes differ by round-off only)
    np.testing.assert_allclose(named.forces, given.forces, atol=1e-9)


def test_a_model_without_frames_refuses_named_jrf_limits(task):
    import dataclasses

    spec = dataclasses.replace(carpus.model_spec("monsabert2018"), name="bare", frames=[], postures=[],
                               gravity_posture=None)
    bare = carpus.compile(spec)
    problem = StaticOptimizationProblem(model=bare, motion=task, jrf=JointReactionLimits.monsabert2018())
    with pytest.raises(carpus.SpecError, match="model 'bare' has no named frames .* frame 'radius'"):
        static_optimization(problem)
    with pytest.raises(carpus.CarpusError, match="either frame .* or frame_segment and axes"):
        JointReactionLimits(segment="hand")
    with pytest.raises(carpus.CarpusError, match="either frame"):
        JointReactionLimits(segment="hand", frame="radius", frame_segment="forearm",
                            axes=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))


def test_an_unknown_frame_lists_the_model_frames(monsabert, task):
    problem = StaticOptimizationProblem(model=monsabert, motion=task,
                                        jrf=JointReactionLimits(segment="hand", frame="ulna"))
    with pytest.raises(carpus.UnknownNameError, match="unknown frame of model 'monsabert2018' 'ulna'; "
                       "available: radius"):
        static_optimization(problem)


def test_a_frame_out_of_iterations_says_so(monsabert, task):
    """The per-frame budget is the solver's ``max_iter``: a frame that runs out of it is
    MAX_ITER, with a message naming the budget and its iterations, never reported solved."""
    from carpus.optimization import ProxsuiteSolver

    short = Motion(t=task.t[:5], q=task.q[:5], qdot=task.qdot[:5], qddot=task.qddot[:5])
    problem = StaticOptimizationProblem(model=monsabert, motion=short, jrf=JointReactionLimits.monsabert2018())
    starved = static_optimization(problem, ProxsuiteSolver(max_iter=2))
    assert np.all(starved.status == QPStatus.MAX_ITER)
    assert starved.messages[0] == ("not solved: the solver's per-frame iteration budget ran out "
                                   f"(after {starved.iterations[0]} iterations)")
    assert np.all(np.isnan(starved.forces))
    full = static_optimization(problem)
    assert full.messages == ("solved",) * 5 and np.all(full.iterations > starved.iterations)

"""Path lengths and moment arms against independent truths (finite differences, geometry)."""

from __future__ import annotations

import numpy as np
import pytest

import carpus
from carpus.geometry.paths import CONDITION_TOLERANCE

from helpers import random_poses, two_link, two_link_spec

H = 1e-6


def central_difference_arms(model, q):
    arms = np.empty(q.shape[:-1] + (model.n_muscles, model.n_dof))
    for j in range(model.n_dof):
        dq = np.zeros(model.n_dof)
        dq[j] = H
        arms[..., j] = -(carpus.length(model, q + dq) - carpus.length(model, q - dq)) / (2 * H)
    return arms


def away_from_switches(model, q, margin=1e-4):
    """Drop poses within ``margin`` of a conditional-point boundary (a true kink)."""
    keep = np.ones(len(q), bool)
    for s in model.paths:
        cc = getattr(s, "condition_coordinate", None)
        if cc is None:
            continue
        for r, c in zip(*np.nonzero(cc >= 0), strict=True):
            lo, hi = s.condition_range[r, c]
            qc = q[:, cc[r, c]]
            for edge in (lo - CONDITION_TOLERANCE, hi + CONDITION_TOLERANCE):
                keep &= np.abs(qc - edge) > margin
    return q[keep]


@pytest.mark.parametrize("muscle", ["straight", "conditional", "wrapped", "wrapped_on_hand", "surrogate"])
def test_moment_arm_is_minus_dl_dq_on_every_path_type(muscle):
    model = two_link()
    q = away_from_switches(model, random_poses(400, model.n_dof, seed=1))
    i = model.muscle(muscle)
    exact = carpus.moment_arms(model, q)[:, i]
    fd = central_difference_arms(model, q)[:, i]
    assert np.max(np.abs(exact - fd)) <= 1e-8
    assert np.max(np.abs(exact)) > 1e-3  # the check is not vacuous


def test_wrapped_paths_exercise_both_active_and_inactive_wraps():
    model = two_link()
    q = random_poses(400, model.n_dof, seed=1)
    state = carpus.wrap_states(model, q)[0]
    active = state.result.active
    assert 0.05 < active.mean() < 0.95
    assert set(np.unique(state.cylinder[:, 0])) == {-1, 0, 1} or set(
        np.unique(state.cylinder[:, 0])
    ) >= {0, 1}


def test_monsabert_moment_arms_match_finite_differences(monsabert):
    q = np.column_stack([np.linspace(-1.4, 1.4, 301), np.linspace(-0.5, 0.65, 301)])
    err = np.abs(carpus.moment_arms(monsabert, q) - central_difference_arms(monsabert, q))
    assert err.max() <= 1e-8


def test_tangent_points_lie_on_the_cylinder_and_the_path_is_tangent_there():
    model = two_link()
    q = random_poses(300, model.n_dof, seed=2)
    state = carpus.wrap_states(model, q)[0]
    res = state.result
    for t, direction in ((res.tangent_in, res.direction_at_start), (res.tangent_out, res.direction_at_end)):
        rel = t - state.centre
        radial = rel - np.sum(rel * state.axis, axis=-1, keepdims=True) * state.axis
        dist = np.linalg.norm(radial, axis=-1)
        on = res.active
        assert np.allclose(dist[on], state.radius[on], atol=1e-12)
        # The path direction at the contact has no radial component: it is tangent.
        radial_unit = radial[on] / dist[on][:, None]
        assert np.max(np.abs(np.sum(direction[on] * radial_unit, axis=-1))) < 1e-10


def test_segment_to_tangent_point_is_straight_and_length_adds_up():
    model = two_link()
    q = random_poses(200, model.n_dof, seed=3)
    for k in range(len(q)):
        lines = carpus.path_points(model, q[k])
        state = carpus.wrap_states(model, q[k])[0]
        poly = lines["wrapped"]
        slot = 0
        if state.result.active[slot]:
            assert len(poly) == 4
            straight = np.linalg.norm(poly[1] - poly[0]) + np.linalg.norm(poly[3] - poly[2])
            total = straight + state.result.arc_length[slot]
            assert np.isclose(total, carpus.length(model, q[k])[model.muscle("wrapped")], rtol=0, atol=1e-12)
        else:
            assert len(poly) == 2


def test_no_wrap_when_the_straight_line_clears_the_cylinder():
    spec = two_link_spec()
    for c in spec.wrap_cylinders:
        c.radius = 1e-3  # far behind the path, on the side opposite its ``side``
        c.point = tuple(np.asarray(c.point) - 0.2 * np.asarray(c.side))
    model = carpus.compile(spec)
    q = random_poses(100, model.n_dof, seed=4, scale=0.3)
    i = model.muscle("wrapped")
    state = carpus.wrap_states(model, q)[0]
    assert not state.result.active.any()
    lines = [carpus.path_points(model, qq)["wrapped"] for qq in q]
    straight = np.array([np.linalg.norm(p[1] - p[0]) for p in lines])
    assert np.allclose(carpus.length(model, q)[:, i], straight, rtol=0, atol=1e-15)


def test_length_is_continuous_as_a_wrap_engages():
    model = two_link()
    i = model.muscle("wrapped")
    q = np.zeros((20001, model.n_dof))
    q[:, 0] = np.linspace(-1.5, 1.5, len(q))
    q[:, 1] = 0.1
    lengths = carpus.length(model, q)[:, i]
    active = carpus.wrap_states(model, q)[0].result.active[:, 0]
    assert active.any() and (~active).any()
    step = np.abs(np.diff(lengths))
    bound = np.abs(carpus.moment_arms(model, q)[:, i, 0]).max() * (q[1, 0] - q[0, 0])
    assert step.max() <= 1.01 * bound
    # And the moment arm has no jump where the wrap switches on or off.
    switch = np.flatnonzero(np.diff(active.astype(int)) != 0)
    arms = carpus.moment_arms(model, q)[:, i, 0]
    assert np.all(np.abs(arms[switch + 1] - arms[switch]) < 1e-4)


def test_analytic_wrap_length_over_a_half_cylinder():
    from carpus.geometry.wrapping import wrap_cylinder

    r, a, dz = 0.01, 0.03, 0.02
    p = np.array([-a, 0.0, 0.0])
    q = np.array([a, 0.0, dz])
    res = wrap_cylinder(p, q, np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), r)
    l2 = 2 * np.sqrt(a**2 - r**2) + r * (np.pi - 2 * np.arccos(r / a))
    assert res.active
    assert np.isclose(res.length, np.hypot(l2, dz), rtol=1e-14)
    assert res.tangent_in[1] > 0 and res.tangent_out[1] > 0  # over the +y side
    below = wrap_cylinder(p, q, np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array([0.0, -1.0, 0.0]), r)
    assert np.isclose(below.length, res.length) and below.tangent_in[1] < 0


def test_far_side_wrapping_when_the_line_has_crossed_to_the_wrong_side():
    from carpus.geometry.wrapping import wrap_cylinder

    axis, side = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    p, q = np.array([-0.05, 0.012, 0.0]), np.array([0.05, 0.012, 0.0])
    clear = wrap_cylinder(p, q, np.zeros(3), axis, side, 0.01)
    wrong = wrap_cylinder(p, q, np.zeros(3), axis, -side, 0.01)
    assert not clear.active and np.isclose(clear.length, 0.1)
    assert wrong.active and wrong.length > 0.1


def test_batch_equals_loop_and_shapes_broadcast():
    model = two_link()
    q = random_poses(24, model.n_dof, seed=5)
    batch = carpus.path_geometry(model, q)
    for k in range(len(q)):
        one = carpus.path_geometry(model, q[k])
        assert one.length.shape == (model.n_muscles,)
        assert one.moment_arms.shape == (model.n_muscles, model.n_dof)
        np.testing.assert_allclose(one.length, batch.length[k], rtol=0, atol=1e-15)
        np.testing.assert_allclose(one.moment_arms, batch.moment_arms[k], rtol=0, atol=1e-15)
    grid = q.reshape(2, 3, 4, model.n_dof)
    g = carpus.path_geometry(model, grid)
    assert g.length.shape == (2, 3, 4, model.n_muscles)
    assert g.moment_arms.shape == (2, 3, 4, model.n_muscles, model.n_dof)
    np.testing.assert_allclose(g.length.reshape(-1, model.n_muscles), batch.length, atol=1e-15)


def test_lengthening_speed_is_the_time_derivative_of_length():
    model = two_link()
    q0 = random_poses(50, model.n_dof, seed=6, scale=0.8)
    qdot = random_poses(50, model.n_dof, seed=7, scale=2.0)
    dt = 1e-7
    fd = (carpus.length(model, q0 + dt * qdot) - carpus.length(model, q0 - dt * qdot)) / (2 * dt)
    np.testing.assert_allclose(carpus.lengthening_speed(model, q0, qdot), fd, atol=1e-7)


def test_conditional_point_is_active_inclusively_with_opensim_tolerance():
    model = two_link()
    i = model.muscle("conditional")
    base = np.array([0.0, 0.5, 0.0])
    inside, outside = base.copy(), base.copy()
    inside[0] = 0.4 + 0.9e-5
    outside[0] = 0.4 + 1.1e-5
    lines_in = carpus.path_points(model, inside)["conditional"]
    lines_out = carpus.path_points(model, outside)["conditional"]
    assert len(np.unique(lines_in.round(12), axis=0)) == 4
    assert len(np.unique(lines_out.round(12), axis=0)) == 3
    assert carpus.length(model, inside)[i] != carpus.length(model, outside)[i]


def test_polynomial_path_matches_its_closed_form():
    model = two_link()
    q = random_poses(30, model.n_dof, seed=8)
    x, y = q[:, 0], q[:, 1]
    i = model.muscle("surrogate")
    expected = 0.25 - 0.012 * x + 0.003 * x**2 + 0.002 * x * y - 0.001 * y**3
    np.testing.assert_allclose(carpus.length(model, q)[:, i], expected, atol=1e-15)
    arms = carpus.moment_arms(model, q)[:, i]
    np.testing.assert_allclose(arms[:, 0], -(-0.012 + 0.006 * x + 0.002 * y), atol=1e-15)
    np.testing.assert_allclose(arms[:, 1], -(0.002 * x - 0.003 * y**2), atol=1e-15)
    np.testing.assert_array_equal(arms[:, 2], 0.0)


def test_bad_q_shape_is_a_clear_error(monsabert):
    with pytest.raises(carpus.SpecError, match=r"shape \(\.\.\., 2\).*flexion, deviation"):
        carpus.length(monsabert, np.zeros(3))


def test_polyline_keeps_wrap_points_after_an_inactive_conditional_point():
    from carpus.spec import (CoordinateSpec, HingeSpec, ModelSpec, MuscleSpec, PathCondition,
                             PathPointSpec, PointPathSpec, SegmentSpec, WrapCylinderSpec, WrapSpec)

    spec = ModelSpec(
        name="cond_wrap",
        coordinates=[CoordinateSpec("q")],
        segments=[SegmentSpec("a"), SegmentSpec("b", "a", [HingeSpec("q", (0.0, 0.0, 1.0))])],
        muscles=[MuscleSpec("m", PointPathSpec(
            [PathPointSpec("a", (0.0, 0.1, 0.0)),
             PathPointSpec("b", (0.0, 0.05, 0.0), condition=PathCondition("q", (0.5, 1.0))),
             PathPointSpec("b", (0.0, -0.1, 0.0))],
            [WrapSpec(1, ["c"])]), 10.0, 0.05, 0.1)],
        wrap_cylinders=[WrapCylinderSpec("c", "a", (0.002, 0.0, 0.0), (0.0, 0.0, 1.0), 0.01, (1.0, 0.0, 0.0))],
    )
    model = carpus.compile(spec)
    q = np.zeros(1)
    state = carpus.wrap_states(model, q)[0]
    assert state.result.active[0]
    line = carpus.path_points(model, q)["m"]
    polyline = np.linalg.norm(np.diff(line, axis=0), axis=1).sum() - np.linalg.norm(line[2] - line[1]) \
        + state.result.arc_length[0]
    assert len(line) == 4
    np.testing.assert_allclose(polyline, carpus.length(model, q)[0], atol=1e-12)

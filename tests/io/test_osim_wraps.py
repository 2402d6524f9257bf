"""OpenSim wrap objects read from .osim files, computed with OpenSim's own rules."""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import carpus
from carpus.geometry.osim_wrap import (
    INSIDE_RADIUS,
    MANDATORY_WRAP,
    NO_WRAP,
    WRAPPED,
    OsimWrappedPathSet,
    wrap_cylinder,
    wrap_ellipsoid,
    wrap_sphere,
)
from carpus.io.osim import OsimWarning

COORDS = ("r_shoulder_elev", "r_elbow_flex")


# --- the wrap rules alone (no OpenSim needed) -------------------------------------------
def test_unconstrained_cylinder_symmetric_wrap_is_exact():
    r, d = 0.02, 0.05
    p1, p2 = (-d, 0.03, 0.0), (d, 0.03, 0.0)  # segment passes 0.03 - ... inside? no: y=0.03 > r
    assert wrap_cylinder(p1, p2, r, 0.1, 0, 0, True)[0] == NO_WRAP
    p1, p2 = (-d, 0.01, 0.0), (d, 0.01, 0.0)
    code, r1, r2, length = wrap_cylinder(p1, p2, r, 0.1, 0, 0, True)
    assert code == MANDATORY_WRAP
    for p, c in ((p1, r1), (p2, r2)):
        assert math.isclose(math.hypot(c[0], c[1]), r, rel_tol=1e-12)
        # tangency: p - c is perpendicular to the radius at c
        assert abs((p[0] - c[0]) * c[0] + (p[1] - c[1]) * c[1]) < 1e-12
    theta = math.acos((r1[0] * r2[0] + r1[1] * r2[1]) / r**2)
    assert math.isclose(length, r * theta, rel_tol=1e-12)
    assert r1[1] > 0 and r2[1] > 0  # the short way round, on the segment's side


def test_cylinder_rules_inside_finite_length_and_quadrant():
    r = 0.02
    assert wrap_cylinder((0.01, 0.0, 0.0), (0.05, 0.0, 0.0), r, 0.1, 0, 0, True)[0] == INSIDE_RADIUS
    # crossing the axis line beyond the finite length: no wrap when unconstrained
    assert wrap_cylinder((-0.05, 0.0, 0.2), (0.05, 0.0, 0.2), r, 0.1, 0, 0, True)[0] == NO_WRAP
    # a +y quadrant forces the path round the +y side even from below the axis
    code, r1, r2, _ = wrap_cylinder((-0.05, -0.005, 0.0), (0.05, -0.005, 0.0), r, 0.1, 1, 1, True)
    assert code == WRAPPED and r1[1] > 0 and r2[1] > 0  # neither end on the +y side
    code, r1, r2, _ = wrap_cylinder((-0.05, -0.005, 0.0), (0.05, -0.005, 0.0), r, 0.1, 0, 0, True)
    assert r1[1] < 0 and r2[1] < 0


def test_cylinder_tangency_iteration_for_helical_wraps():
    r = 0.02
    p1, p2 = (-0.05, 0.005, -0.03), (0.05, 0.005, 0.03)
    single = wrap_cylinder(p1, p2, r, 0.2, 0, 0, True)
    multi = wrap_cylinder(p1, p2, r, 0.2, 0, 0, False)
    assert single[0] == multi[0] == MANDATORY_WRAP
    total = [math.dist(p1, w[1]) + w[3] + math.dist(w[2], p2) for w in (single, multi)]
    assert total[1] <= total[0] + 1e-12  # the iteration only tightens the path
    assert abs(total[1] - total[0]) < 1e-3


def test_sphere_symmetric_wrap_is_exact():
    r, d = 0.02, 0.05
    code, r1, r2, length = wrap_sphere((-d, 0.01, 0.0), (d, 0.01, 0.0), r, 0, 0)
    assert code == WRAPPED
    assert math.isclose(math.hypot(*r1), r, rel_tol=1e-12) and r1[1] > 0
    theta = math.acos(np.dot(r1, r2) / r**2)
    assert math.isclose(length, r * theta, rel_tol=1e-12)
    m = math.hypot(d, 0.01)
    assert math.isclose(theta, 2 * (math.atan2(d, 0.01) - math.acos(r / m)), rel_tol=1e-9)
    assert wrap_sphere((-d, 0.03, 0.0), (d, 0.03, 0.0), r, 0, 0)[0] == NO_WRAP
    assert wrap_sphere((0.0, 0.01, 0.0), (d, 0.0, 0.0), r, 0, 0)[0] == INSIDE_RADIUS


def test_ellipsoid_rules_inside_miss_and_round_case():
    r = 0.02
    dims = (r, r, r)
    assert wrap_ellipsoid((0.005, 0.0, 0.0), (0.05, 0.0, 0.0), dims, 0, 0)[0] == INSIDE_RADIUS
    assert wrap_ellipsoid((-0.05, 0.03, 0.0), (0.05, 0.03, 0.0), dims, 0, 0)[0] == NO_WRAP
    p1, p2 = (-0.05, 0.01, 0.002), (0.05, 0.01, 0.002)
    for method in ("hybrid", "midpoint", "axial"):
        code, r1, r2, length = wrap_ellipsoid(p1, p2, dims, 0, 0, method)
        assert code == MANDATORY_WRAP  # an ellipsoid wrap is always mandatory, as in OpenSim
        for p, c in ((p1, r1), (p2, r2)):
            assert math.isclose(math.hypot(*c), r, rel_tol=1e-3)
            assert abs(np.dot(np.subtract(p, c), c)) < 1e-3 * r * math.dist(p, c)  # tangent
        theta = math.acos(np.dot(r1, r2) / (np.linalg.norm(r1) * np.linalg.norm(r2)))
        assert length == pytest.approx(r * theta, rel=1e-3)  # a ~1 mm polyline on the arc
    # a +y quadrant sends the path round the +y side even from below the centre
    code, r1, r2, _ = wrap_ellipsoid((-0.05, -0.005, 0.0), (0.05, -0.005, 0.0), (0.03, r, r), 1, 1)
    assert code == MANDATORY_WRAP and r1[1] > 0 and r2[1] > 0


def _opensim_ground_paths(osim, pairs, wrap, extra=None):
    """OpenSim's lengths of straight ground-fixed paths ``pairs`` over ``wrap`` (on ground).

    ``extra``, a wrap object the paths also list but never reach, turns off OpenSim's
    single-wrap shortcut, so that a cylinder runs its tangency slide.
    """
    m = osim.Model()
    g = m.getGround()
    g.addWrapObject(wrap)
    if extra is not None:
        g.addWrapObject(extra)
    for k, (a, b) in enumerate(pairs):
        pa = osim.PathActuator()
        pa.setName(f"m{k}")
        pa.addNewPathPoint("a", g, osim.Vec3(*a))
        pa.addNewPathPoint("b", g, osim.Vec3(*b))
        pa.updGeometryPath().addPathWrap(wrap)
        if extra is not None:
            pa.updGeometryPath().addPathWrap(extra)
        m.addForce(pa)
    state = m.initSystem()
    m.realizePosition(state)
    return np.array([osim.PathActuator.safeDownCast(m.getForceSet().get(f"m{k}"))
                     .getGeometryPath().getLength(state) for k in range(len(pairs))])


@pytest.mark.parametrize("quadrant", ["all", "z", "-y"])
def test_ellipsoid_matches_opensim_on_random_segments(tmp_path, monkeypatch, quadrant):
    osim = pytest.importorskip("opensim")
    monkeypatch.chdir(tmp_path)
    from carpus.geometry.osim_wrap import QUADRANTS

    dims = (0.035, 0.02, 0.025)
    rng = np.random.default_rng(3)
    pairs = [(tuple(rng.normal(0, 0.04, 3)), tuple(rng.normal(0, 0.04, 3))) for _ in range(400)]
    e = osim.WrapEllipsoid()
    e.setName("E")
    e.set_dimensions(osim.Vec3(*dims))
    e.set_quadrant(quadrant)
    expected = _opensim_ground_paths(osim, pairs, e)
    axis, sign = QUADRANTS[quadrant]
    got, n_wrapped = [], 0
    for a, b in pairs:
        code, r1, r2, wl = wrap_ellipsoid(a, b, dims, axis, sign)
        if r1 is None:
            got.append(math.dist(a, b))
        else:
            n_wrapped += 1
            got.append(math.dist(a, r1) + wl + math.dist(r2, b))
    assert n_wrapped > 40
    got = np.array(got)
    # where OpenSim's surface polyline fails (acos / sqrt of a rounded-out value) its
    # length is NaN; carpus gives NaN at the same segments
    assert np.array_equal(np.isnan(got), np.isnan(expected))
    ok = ~np.isnan(expected)
    assert np.max(np.abs(got[ok] - expected[ok])) <= 1e-12


@pytest.mark.parametrize("quadrant", ["all", "x", "-y"])
@pytest.mark.parametrize("single", [True, False])
def test_cylinder_matches_opensim_on_random_segments(tmp_path, monkeypatch, quadrant, single):
    """With ``single=False`` every wrap runs OpenSim 4.6's tangency slide (up to 100 steps)."""
    osim = pytest.importorskip("opensim")
    monkeypatch.chdir(tmp_path)
    from carpus.geometry.osim_wrap import QUADRANTS

    radius, length = 0.015, 0.06
    rng = np.random.default_rng(5)
    pairs = [(tuple(rng.uniform(-0.05, 0.05, 3)), tuple(rng.uniform(-0.05, 0.05, 3)))
             for _ in range(300)]
    c = osim.WrapCylinder()
    c.setName("C")
    c.set_radius(radius)
    c.set_length(length)
    c.set_quadrant(quadrant)
    far = None
    if not single:
        far = osim.WrapSphere()
        far.setName("far")
        far.set_radius(0.001)
        far.set_translation(osim.Vec3(5, 5, 5))
    expected = _opensim_ground_paths(osim, pairs, c, far)
    axis, sign = QUADRANTS[quadrant]
    got, n_wrapped = [], 0
    for a, b in pairs:
        code, r1, r2, wl = wrap_cylinder(a, b, radius, length, axis, sign, single)
        if r1 is None:
            got.append(math.dist(a, b))
        else:
            n_wrapped += 1
            got.append(math.dist(a, r1) + wl + math.dist(r2, b))
    assert n_wrapped > 40
    # the slide's up-to-100 steps amplify rounding differences to ~1e-11 m
    assert np.max(np.abs(np.array(got) - expected)) <= 1e-10


# --- arm26 against OpenSim -------------------------------------------------------------
def load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        return carpus.load_model(str(path))


def grid(model, n=13):
    lo, hi = model.coordinate_range[:, 0], model.coordinate_range[:, 1]
    a, b = np.meshgrid(np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n), indexing="ij")
    return np.stack([a.ravel(), b.ravel()], axis=-1)


def opensim_paths(path, poses, muscles):
    osim = pytest.importorskip("opensim")
    om = osim.Model(str(path))
    state = om.initSystem()
    cs, ms = om.getCoordinateSet(), om.getMuscles()
    lengths = np.empty((len(poses), len(muscles)))
    arms = np.empty((len(poses), len(muscles), 2))
    for k, q in enumerate(poses):
        for c, v in zip(COORDS, q, strict=True):
            cs.get(c).setValue(state, float(v), False)
        om.assemble(state)
        om.realizePosition(state)
        for i, name in enumerate(muscles):
            mus = ms.get(name)
            lengths[k, i] = mus.getLength(state)
            arms[k, i] = [mus.computeMomentArm(state, cs.get(c)) for c in COORDS]
    return lengths, arms


def test_arm26_single_cylinder_muscles_match_opensim(opensim_dir, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = opensim_dir / "arm26.osim"
    model = load(path)
    names = ["TRIlat", "TRImed", "BRA", "BICshort"]
    cols = [model.muscle(n) for n in names]
    assert all(isinstance(s, OsimWrappedPathSet) for s in model.paths
               if set(cols[:3]) & set(s.muscles.tolist()))
    poses = grid(model)
    lengths, arms = opensim_paths(path, poses, names)
    g = carpus.path_geometry(model, poses)
    # measured 9.4e-16 m (BRA), rounding: the bound leaves a platform some ulps
    assert np.max(np.abs(g.length[:, cols] - lengths)) <= 9e-15
    assert np.max(np.abs(g.moment_arms[:, cols] - arms)) <= 9e-15
    # the wrap is really in use: contact points appear over part of the grid only
    wrapped = [s for s in model.paths if isinstance(s, OsimWrappedPathSet)][0]
    n_contacts = [max(len(p) for p in wrapped.polylines(model, q)) for q in poses[::6]]
    assert max(n_contacts) > min(n_contacts)


def test_arm26_two_cylinder_triceps_long_matches_opensim(opensim_dir, tmp_path, monkeypatch):
    """TRIlong over TRI (all quadrants) and TRIlongglen (quadrant x), without its ellipsoid."""
    monkeypatch.chdir(tmp_path)
    text = (opensim_dir / "arm26.osim").read_text()
    text = re.sub(r'<PathWrap name="TRIlong-wrap-ellipsoid">.*?</PathWrap>', "", text, flags=re.S)
    path = tmp_path / "arm26_cylinders.osim"
    path.write_text(text)
    model = load(path)
    poses = grid(model, 25)
    lengths, arms = opensim_paths(path, poses, ["TRIlong"])
    g = carpus.path_geometry(model, poses)
    i = model.muscle("TRIlong")
    # OpenSim 4.6's tangency slide, reproduced rule by rule, agrees to rounding
    assert np.max(np.abs(g.length[:, i] - lengths[:, 0])) <= 1e-12
    assert np.max(np.abs(g.moment_arms[:, i] - arms[:, 0])) <= 1e-12
    s = [p for p in model.paths if isinstance(p, OsimWrappedPathSet)][0]
    fd = s.length_gradient(model, poses[::7])[:, list(s.muscles).index(i)]
    assert np.all(np.isfinite(fd))


def test_arm26_ellipsoid_muscles_match_opensim(opensim_dir, tmp_path, monkeypatch):
    """BIClong (BIClonghh, range 2 3, quadrant -y) and TRIlong (TRI, TRIlonghh, TRIlongglen)."""
    monkeypatch.chdir(tmp_path)
    path = opensim_dir / "arm26.osim"
    model = load(path)
    poses = grid(model)
    names = ["BIClong", "TRIlong"]
    lengths, arms = opensim_paths(path, poses, names)
    g = carpus.path_geometry(model, poses)
    i, j = model.muscle("BIClong"), model.muscle("TRIlong")
    # measured 3.3e-16 m (BIClong) and 1.2e-15 m (TRIlong), rounding
    assert np.max(np.abs(g.length[:, i] - lengths[:, 0])) <= 1e-14
    assert np.max(np.abs(g.moment_arms[:, i] - arms[:, 0])) <= 1e-14
    # TRIlong: three wraps re-applied in turn, both cylinders running their tangency slide
    assert np.max(np.abs(g.length[:, j] - lengths[:, 1])) <= 1e-14
    assert np.max(np.abs(g.moment_arms[:, j] - arms[:, 1])) <= 1e-14


def test_arm26_warns_only_for_what_it_cannot_represent(opensim_dir):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = carpus.load_model(str(opensim_dir / "arm26.osim"))
    messages = [str(w.message) for w in caught if issubclass(w.category, OsimWarning)]
    assert not any("Wrap" in m or "path wrap over" in m for m in messages)
    assert model.n_muscles == 6
    s = [p for p in model.paths if isinstance(p, OsimWrappedPathSet)][0]
    assert {model.muscle(n) for n in ("TRIlong", "BIClong")} <= set(s.muscles.tolist())


@pytest.mark.parametrize(("segment", "coordinate"), [("r_ulna_radius_hand", 1), ("r_humerus", 0)])
def test_lines_of_action_of_opensim_wrapped_muscles_do_the_moment_arms_work(opensim_dir, segment,
                                                                             coordinate):
    """Virtual work: the wrench on the subtree that a coordinate turns, dotted with that
    subtree's twist per unit speed, is the generalised force of a unit tension, which is
    the moment arm (OpenSim's computeMomentArm, checked against OpenSim above)."""
    from carpus.geometry.kinematics import kinematics
    from carpus.geometry.paths import muscle_wrenches_on

    model = load(opensim_dir / "arm26.osim")
    q = grid(model, 5)
    force, moment = muscle_wrenches_on(model, q, segment)
    kin = kinematics(model, q)
    k = model.segment(segment)
    w = kin.angular_jacobian[:, k, :, coordinate]
    v = kin.linear_jacobian[:, k, :, coordinate]
    work = np.einsum("pmi,pi->pm", force, v) + np.einsum("pmi,pi->pm", moment, w)
    arms = carpus.path_geometry(model, q).moment_arms[..., coordinate]
    assert np.max(np.abs(arms)) > 0.01
    assert np.max(np.abs(work - arms)) <= 1e-12




def test_lines_of_action_with_moving_points_are_those_of_the_held_path():
    """With moving points the wrench is the pull of the path at its points: its virtual work
    is the moment arm of the same path with every moving point held where it is (the
    sliding of a point on its body is a generalised force no wrench carries)."""
    import dataclasses

    from carpus.geometry.kinematics import expand_coordinates, kinematics
    from carpus.geometry.paths import muscle_wrenches_on
    from carpus.spec import MovingPathPointSpec, PathPointSpec

    from carpus.io.osim import read_osim

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        spec = read_osim(Path(__file__).parent / "fixtures" / "moving_point.osim")
    model = carpus.compile(spec)
    rng = np.random.default_rng(4)
    lo, hi = model.coordinate_range[:, 0], model.coordinate_range[:, 1]
    names = list(model.all_coordinate_names)
    for q in lo + (hi - lo) * rng.random((6, len(model.coordinate_names))):
        q_all = expand_coordinates(model, q)[0]

        def held(p):
            if not isinstance(p, MovingPathPointSpec):
                return p
            f = [0.0 if fn_ is None else float(np.asarray(fn_.value(np.array([0.0 if c is None else
                 q_all[names.index(c)]])))[0]) for fn_, c in zip(p.functions, p.coordinates, strict=True)]
            local = np.asarray(p.position) + np.asarray(p.rotation) @ np.asarray(f)
            return PathPointSpec(p.segment, tuple(local), p.name, p.condition)

        frozen = carpus.compile(dataclasses.replace(spec, muscles=[
            dataclasses.replace(m, path=dataclasses.replace(m.path, points=[held(p) for p in m.path.points]))
            for m in spec.muscles]))
        arms = carpus.path_geometry(frozen, q).moment_arms
        np.testing.assert_allclose(carpus.path_geometry(frozen, q).length,
                                   carpus.path_geometry(model, q).length, rtol=0, atol=1e-15)
        kin = kinematics(model, q)
        # generalised force of a unit tension = sum over bodies of (their own wrench) . twist;
        # a body's own wrench is its subtree's minus its children's subtrees'
        sub = {k: np.concatenate(muscle_wrenches_on(model, q, model.segment_names[k]), axis=-1)
               for k in range(1, len(model.segment_names))}
        work = np.zeros((model.n_muscles, model.n_dof))
        for k, w in sub.items():
            own = w - sum((sub[c] for c in sub if model.segment_parent[c] == k), np.zeros_like(w))
            work += own[:, :3] @ kin.linear_jacobian[k] + own[:, 3:] @ kin.angular_jacobian[k]
        assert np.max(np.abs(arms)) > 0.01
        np.testing.assert_allclose(work, arms, rtol=0, atol=1e-12)
        sliding = carpus.path_geometry(model, q).moment_arms - arms  # the moving points' own share
        assert np.max(np.abs(sliding)) > 1e-3

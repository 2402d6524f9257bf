"""The compiled OpenSim-rule wraps (``_osim_wrap_kernels``) against the plain-Python reference.

Both do the same scalar arithmetic in the same order (libm included), and agree bit for
bit: the wrap rules and whole paths (lengths, moment arms, lines of action) are checked
for equality.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import carpus
from carpus.geometry import _osim_wrap_kernels as K
from carpus.geometry.osim_wrap import (
    QUADRANTS,
    OsimWrappedPathSet,
    wrap_cylinder,
    wrap_ellipsoid,
    wrap_sphere,
)
from carpus.io.osim import OsimWarning, read_osim
from carpus.spec import (
    CoordinateSpec,
    HingeSpec,
    ModelSpec,
    MuscleSpec,
    OsimPathWrapSpec,
    OsimWrapEllipsoidSpec,
    OsimWrapSphereSpec,
    PathCondition,
    PathPointSpec,
    PointPathSpec,
    SegmentSpec,
    WrapCylinderSpec,
)

TOL = 0.0  # m (and m/rad, N per N of tension): compiled vs reference on whole paths
MOVING = Path(__file__).parents[1] / "io" / "fixtures" / "moving_point.osim"


def _wrap_set(model) -> OsimWrappedPathSet:
    (s,) = [p for p in model.paths if isinstance(p, OsimWrappedPathSet)]
    return s


def _assert_same_wrap(ref, got):
    """One wrap: the same code, contact points and surface length, bit for bit."""
    code, r1, r2, length = ref
    assert got[0] == code
    if r1 is None:
        assert got[1:] == ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
        return
    assert got[1] == tuple(map(float, r1)) and got[2] == tuple(map(float, r2))
    assert got[3] == length or (math.isnan(got[3]) and math.isnan(length))


def _pairs(rng, n, kind):
    def draw():
        return rng.uniform(-0.05, 0.05, 3) if kind == "uniform" else rng.normal(0, 0.04, 3)

    return [(tuple(map(float, draw())), tuple(map(float, draw()))) for _ in range(n)]


# --- the wrap rules alone: bit for bit ---------------------------------------------------
@pytest.mark.parametrize("quadrant", ["all", "x", "-y", "z"])
@pytest.mark.parametrize("single", [True, False])
def test_cylinder_kernel_is_the_reference(quadrant, single):
    axis, sign = QUADRANTS[quadrant]
    n_wrapped = 0
    for a, b in _pairs(np.random.default_rng(5), 300, "uniform"):
        ref = wrap_cylinder(a, b, 0.015, 0.06, axis, sign, single)
        _assert_same_wrap(ref, K.cylinder(a, b, 0.015, 0.06, axis, sign, single))
        n_wrapped += ref[1] is not None
    assert n_wrapped > 40


@pytest.mark.parametrize("quadrant", ["all", "x", "-y", "z"])
def test_sphere_kernel_is_the_reference(quadrant):
    axis, sign = QUADRANTS[quadrant]
    n_wrapped = 0
    for a, b in _pairs(np.random.default_rng(7), 400, "normal"):
        ref = wrap_sphere(a, b, 0.02, axis, sign)
        _assert_same_wrap(ref, K.sphere(a, b, 0.02, axis, sign))
        n_wrapped += ref[1] is not None
    assert n_wrapped > 40


@pytest.mark.parametrize("quadrant", ["all", "x", "-y", "z"])
@pytest.mark.parametrize("method", ["hybrid", "midpoint", "axial"])
def test_ellipsoid_kernel_is_the_reference(quadrant, method):
    axis, sign = QUADRANTS[quadrant]
    dims = (0.035, 0.02, 0.025)
    work, fan = np.empty((3, 4, 4)), np.empty(K.FAN_ROWS * K.FAN_SAMPLES)
    n_wrapped = 0
    for a, b in _pairs(np.random.default_rng(3), 300, "normal"):
        ref = wrap_ellipsoid(a, b, dims, axis, sign, method)
        _assert_same_wrap(ref, K.ellipsoid(a, b, dims, axis, sign, K.METHODS[method], work, fan))
        n_wrapped += ref[1] is not None
    assert n_wrapped > 40


def test_python_hypot_and_pow_are_cpythons():
    rng = np.random.default_rng(11)
    for x, y in rng.normal(0, 0.05, (20000, 2)):
        x, y = float(x), float(y)
        assert K._py_hypot(x, y) == math.hypot(x, y)
        assert K._pow(x, 2.0) == x ** 2  # libm's pow, not x * x (they differ now and then)
    assert K._py_hypot(0.0, 0.0) == 0.0 and K._py_hypot(-3.0, 0.0) == 3.0
    # the x * x shortcut for x ** 2 comparisons, right at the bound
    for x, y in rng.normal(0, 0.05, (2000, 2)):
        x, y = float(x), float(y)
        s = x ** 2 + y ** 2
        for bound in (s, math.nextafter(s, 0.0), math.nextafter(s, 1.0), s * (1 + 1e-15)):
            assert K._squares_below(x, y, bound) == (x ** 2 + y ** 2 < bound)
        for z in (x, -x, math.nextafter(x, 0.0), math.nextafter(x, 1.0), y):
            assert K._square_below(z, x) == (z ** 2 < x ** 2)


def test_tangency_test_without_acos_is_the_references():
    from carpus.geometry.osim_wrap import TANGENCY, _acos

    rng = np.random.default_rng(13)
    ca = rng.uniform(-1.0, 1.0, 4000)
    cases = [(a, b) for a, b in zip(ca, rng.uniform(-1.0, 1.0, 4000), strict=True)]
    for a in ca:  # right at the threshold, from both sides, and at the ends
        for d in (TANGENCY, -TANGENCY, TANGENCY * (1 + 1e-12), TANGENCY * (1 - 1e-12), 0.0, 1e-9):
            cases.append((a, math.cos(min(max(math.acos(a) + d, 0.0), math.pi))))
    cases += [(1.0, 1.0), (-1.0, -1.0), (1.0, 0.99999), (0.3, math.nan), (1.5, 0.99)]
    for a, b in cases:
        a, b = float(a), float(b)
        assert K._within_tangency(a, b) == (abs(_acos(a) - _acos(b)) <= TANGENCY), (a, b)
    assert K._py_hypot(math.inf, math.nan) == math.inf and math.isnan(K._py_hypot(1.0, math.nan))


# --- whole paths -------------------------------------------------------------------------
def _compare(model, q, on_segments=()):
    """Compiled vs reference: lengths, moment arms, lines of action; returns the geometry."""
    s = _wrap_set(model)
    got = s.evaluate(model, q, None)
    ref = s.evaluate(model, q, None, backend="python")
    assert got.length.shape == ref.length.shape and got.moment_arms.shape == ref.moment_arms.shape
    assert np.array_equal(np.isnan(got.length), np.isnan(ref.length))
    assert np.nanmax(np.abs(got.length - ref.length), initial=0.0) <= TOL
    assert np.nanmax(np.abs(got.moment_arms - ref.moment_arms), initial=0.0) <= TOL
    for seg in on_segments:
        on = model.subtree(seg)
        f_got = s.forces_on(model, q, on)
        f_ref = s.forces_on(model, q, on, backend="python")
        assert np.array_equal(np.isnan(f_got), np.isnan(f_ref))
        assert np.nanmax(np.abs(f_got - f_ref), initial=0.0) <= TOL
    return got


def _grid(model, n):
    lo, hi = model.coordinate_range[:, 0], model.coordinate_range[:, 1]
    axes = np.meshgrid(*[np.linspace(a, b, n) for a, b in zip(lo, hi, strict=True)], indexing="ij")
    return np.stack([a.ravel() for a in axes], axis=-1)


@pytest.fixture(scope="module")
def arm26(opensim_dir):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        return carpus.load_model(str(opensim_dir / "arm26.osim"))


def test_arm26_compiled_matches_the_reference(arm26):
    q = _grid(arm26, 13)
    g = _compare(arm26, q, ("r_humerus", "r_ulna_radius_hand"))
    assert np.ptp(g.length, axis=0).min() > 0.01  # the muscles really move
    s = _wrap_set(arm26)
    fd = s.length_gradient(arm26, q[::17])
    fd_ref = s.length_gradient(arm26, q[::17], backend="python")
    assert np.max(np.abs(fd - fd_ref)) <= 1e-6  # a length difference of 1e-13 / 2e-6


def test_arm26_batch_shapes_broadcast(arm26):
    s = _wrap_set(arm26)
    q = _grid(arm26, 4)  # (16, 2)
    flat = s.evaluate(arm26, q, None)
    one = s.evaluate(arm26, q[5], None)
    assert one.length.shape == (len(s.muscles),) and one.moment_arms.shape == (len(s.muscles), 2)
    assert np.array_equal(one.length, flat.length[5])
    assert np.array_equal(one.moment_arms, flat.moment_arms[5])
    ref = s.evaluate(arm26, q[5], None, backend="python")
    assert np.max(np.abs(one.length - ref.length)) <= TOL
    grid = s.evaluate(arm26, q.reshape(4, 4, 2), None)
    assert grid.length.shape == (4, 4, len(s.muscles))
    assert np.array_equal(grid.length.reshape(16, -1), flat.length)
    assert np.array_equal(grid.moment_arms.reshape(16, len(s.muscles), 2), flat.moment_arms)
    on = arm26.subtree("r_ulna_radius_hand")
    f = s.forces_on(arm26, q.reshape(4, 4, 2), on)
    assert f.shape == (4, 4, len(s.muscles), 6)
    assert np.array_equal(f.reshape(16, -1, 6), s.forces_on(arm26, q, on))
    assert np.array_equal(s.forces_on(arm26, q[3], on), s.forces_on(arm26, q, on)[3])
    # the model-level functions go through the compiled set
    g = carpus.path_geometry(arm26, q.reshape(2, 8, 2))
    assert np.array_equal(g.length.reshape(16, -1)[:, s.muscles], flat.length)


def test_serial_and_parallel_agree_bit_for_bit(arm26):
    s = _wrap_set(arm26)
    q = np.random.default_rng(1).uniform(arm26.coordinate_range[:, 0], arm26.coordinate_range[:, 1],
                                         (3 * K.PARALLEL_MIN_POSES + 5, 2))
    serial = s.evaluate(arm26, q, None, backend="serial")
    parallel = s.evaluate(arm26, q, None, backend="parallel")
    auto = s.evaluate(arm26, q, None)
    for g in (parallel, auto):
        assert np.array_equal(g.length, serial.length)
        assert np.array_equal(g.moment_arms, serial.moment_arms)
    on = arm26.subtree("r_humerus")
    assert np.array_equal(s.forces_on(arm26, q, on, backend="serial"),
                          s.forces_on(arm26, q, on, backend="parallel"))
    with pytest.raises(ValueError, match="backend"):
        s.evaluate(arm26, q, None, backend="fortran")


def test_moving_points_compiled_matches_the_reference():
    model = carpus.compile(read_osim(MOVING))
    q = np.linspace(-0.5, 2.0, 61)[:, None]
    g = _compare(model, q, ("forearm", "hand"))
    assert np.all(np.isfinite(g.moment_arms))
    _compare(model, np.array([0.3]))


# random models: every wrap type, quadrants, methods, ranges, conditions, inactive objects
QUADS = ["all", "x", "-x", "y", "-y", "z", "-z"]


def _random_model(seed):
    """Two hinges (an elbow-like joint at (0, -0.1, 0)) and wrap objects round the joint."""
    rng = np.random.default_rng(seed)

    def rotation():
        a, b, c = rng.uniform(-math.pi, math.pi, 3)
        rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
        ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
        rx = np.array([[1, 0, 0], [0, math.cos(c), -math.sin(c)], [0, math.sin(c), math.cos(c)]])
        return tuple(map(tuple, rz @ ry @ rx))

    def near_joint(scale=0.006):
        return tuple(float(v) for v in np.array([0.0, -0.1, 0.0]) + rng.normal(0, scale, 3))

    objects = []
    for k in range(6):
        kind = k % 3
        common = dict(name=f"w{k}", segment="upper", rotation=rotation(), translation=near_joint(),
                      quadrant=str(rng.choice(QUADS)), active=bool(k != 5))
        if kind == 0:
            objects.append(WrapCylinderSpec(rule="opensim", radius=float(rng.uniform(0.01, 0.02)),
                                            length=float(rng.uniform(0.03, 0.1)), **common))
        elif kind == 1:
            objects.append(OsimWrapSphereSpec(radius=float(rng.uniform(0.01, 0.02)), **common))
        else:
            dims = tuple(map(float, rng.uniform(0.008, 0.025, 3)))
            objects.append(OsimWrapEllipsoidSpec(dimensions=dims, **common))
    # one far away (never wraps) and one big sphere round the origin point of muscle 0:
    # OpenSim's pass-1 swap (first wrap misses, second has an end inside) comes into play
    objects.append(WrapCylinderSpec(rule="opensim", name="far", segment="upper", radius=0.001,
                                    length=0.01, translation=(1.0, 1.0, 1.0)))
    objects.append(OsimWrapSphereSpec(name="around", segment="upper", radius=0.02,
                                      translation=(0.015, -0.04, 0.0)))
    muscles = []
    for m in range(8):
        pts = [PathPointSpec("upper", (float(rng.uniform(0.005, 0.025)) * rng.choice([-1, 1]),
                                       float(rng.uniform(-0.06, -0.02)),
                                       float(rng.normal(0, 0.01))))]
        if m % 3 == 1:  # a via point, conditional on the elbow
            pts.append(PathPointSpec("upper", near_joint(0.02),
                                     condition=PathCondition("elbow", (-0.5, 0.8))))
        pts.append(PathPointSpec("lower", (float(rng.normal(0, 0.015)),
                                           float(rng.uniform(-0.08, -0.03)),
                                           float(rng.normal(0, 0.01)))))
        if m % 2 == 0:
            pts.append(PathPointSpec("lower", (float(rng.normal(0, 0.01)), -0.12, 0.0)))
        names = list(rng.choice([o.name for o in objects[:6]], size=1 + m % 3, replace=False))
        if m == 0:  # one piece, from inside "around": pass 1 gives (no wrap, inside): swap
            names = ["far", "around", str(names[0])]
            pts = [PathPointSpec("upper", (0.015, -0.045, 0.0)), pts[-1]]
        if m == 5:  # one object in two path wraps (chaotic: a 1e-15 change of q can move
            names[2] = names[0]  # the length by 0.3 m; the two implementations still agree)
        wraps = [OsimPathWrapSpec(str(n), method=str(rng.choice(["hybrid", "midpoint", "axial"])))
                 for n in names]
        if m == 3:
            wraps[0] = OsimPathWrapSpec(wraps[0].object, range=(2, -1), method=wraps[0].method)
        if m == 7:  # a path wrap over the conditional point alone: no point when it is off
            wraps[0] = OsimPathWrapSpec(wraps[0].object, range=(2, 2), method=wraps[0].method)
        muscles.append(MuscleSpec(f"m{m}", PointPathSpec(pts, osim_wraps=wraps), 100.0, 0.05, 0.05))
    return ModelSpec(
        name=f"random{seed}",
        coordinates=[CoordinateSpec("shoulder", (-1.0, 1.0)), CoordinateSpec("elbow", (-1.2, 1.6))],
        segments=[SegmentSpec("upper", None, [HingeSpec("shoulder", (0.0, 0.0, 1.0))]),
                  SegmentSpec("lower", "upper", [HingeSpec("elbow", (0.3, 0.2, 1.0))],
                              offset=(0.0, -0.1, 0.0))],
        muscles=muscles,
        osim_wrap_objects=objects,
    )


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_models_compiled_match_the_reference(seed):
    model = carpus.compile(_random_model(seed))
    s = _wrap_set(model)
    assert sorted(set(s.object_kind.tolist())) == [K.CYLINDER, K.SPHERE, K.ELLIPSOID]
    q = _grid(model, 9)
    _compare(model, q, ("lower",))
    # the wraps do wrap: contact points come and go over the grid
    n_pts = [sum(len(p) for p in s.polylines(model, qq)) for qq in q[::4]]
    assert max(n_pts) > min(n_pts)

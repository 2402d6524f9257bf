"""The compiled ``WrapTorus`` kernel against its plain-Python reference (``osim_torus``).

The reference is written from OpenSim 4.6's WrapTorus.cpp and Lmdif.cpp in plain Python
(its tangent cylinder by the plain-Python cylinder rules); the kernel is numba. Both do
the same scalar arithmetic in the same order, so they agree bit for bit: the wrap rule
alone (code, tangent points, surface length) on segments of every kind (through the
ring, beside it, both ends on one side of its plane, through the hole, far away), every
quadrant, alone on its path or not; and whole paths (lengths, moment arms, lines of
action) over tori that are active or not, quadrant-limited, alone or with a cylinder (the
kernel's bound-ordered sliding of tori in multi-wrap paths). Measured: equal to the last
bit in every case (the bound, 0, is the measurement). The reference's agreement with
OpenSim itself is checked in ``tests/io/test_osim_constructs.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import carpus
from carpus.geometry import _osim_wrap_kernels as K
from carpus.geometry.osim_torus import wrap_torus
from carpus.geometry.osim_wrap import QUADRANTS, OsimWrappedPathSet
from carpus.spec import (
    CoordinateSpec,
    HingeSpec,
    ModelSpec,
    MuscleSpec,
    OsimPathWrapSpec,
    OsimWrapTorusSpec,
    PathPointSpec,
    PointPathSpec,
    SegmentSpec,
    WrapCylinderSpec,
)

TOL = 0.0  # m: compiled vs reference (measured: bit for bit)
INNER, OUTER = 0.01, 0.04  # m


def _segments(rng, n):
    """Segment ends near a torus (inner 1 cm, outer 4 cm) in its frame, of five kinds."""
    out = []
    for k in range(n):
        a, b = rng.uniform(-0.06, 0.06, 3), rng.uniform(-0.06, 0.06, 3)
        kind = k % 5
        if kind == 0:  # ends on either side of the ring's plane
            a[2], b[2] = abs(a[2]) + 0.002, -abs(b[2]) - 0.002
        elif kind == 1:  # both on one side
            a[2], b[2] = abs(a[2]) + 0.002, abs(b[2]) + 0.002
        elif kind == 2:  # through the hole, near the axis
            a[:2] *= 0.2
            b[:2] *= 0.2
            a[2], b[2] = abs(a[2]) + 0.01, -abs(b[2]) - 0.01
        elif kind == 3:  # far away
            a += 0.3
            b += 0.3
        out.append((tuple(map(float, a)), tuple(map(float, b))))
    return out


def _same(ref, got) -> bool:
    """The same code, tangent points and surface length, bit for bit (NaN as NaN)."""
    if ref[0] != got[0]:
        return False
    for x, y in zip(ref[1] + ref[2] + (ref[3],), got[1] + got[2] + (got[3],), strict=True):
        if not (x == y or (math.isnan(x) and math.isnan(y))):
            return False
    return True


@pytest.mark.parametrize("quadrant", ["all", "x", "-x", "y", "-y", "z", "-z"])
@pytest.mark.parametrize("single", [True, False])
def test_torus_kernel_is_the_reference(quadrant, single):
    axis, sign = QUADRANTS[quadrant]
    counts = {"contact": 0, "unset": 0, "none": 0}
    for a, b in _segments(np.random.default_rng(17), 250):
        ref = wrap_torus(a, b, INNER, OUTER, axis, sign, single)
        got = K.torus(a, b, INNER, OUTER, axis, sign, single)
        assert _same(ref, got), (a, b, ref, got)
        if ref[0] == K.NO_WRAP:
            counts["none"] += 1
        elif all(math.isfinite(v) for v in ref[1]):
            counts["contact"] += 1
            assert ref[3] > 0.0
        else:  # a circle point, but its tangent cylinder wraps nothing: OpenSim's unset result
            counts["unset"] += 1
    # each outcome is met (the far segments still find a circle point unless a quadrant
    # rules it out)
    assert counts["contact"] > 30 and counts["unset"] > 30
    if sign != 0:
        assert counts["none"] > 0


def _torus_model(seed: int) -> ModelSpec:
    """Two hinges; tori round the elbow (one inactive, some quadrant-limited) and a
    cylinder, paths wrapping one torus, a torus and the cylinder, or two tori."""
    rng = np.random.default_rng(seed)
    quads = ["all", "x", "-y", "z", "all", "-x"]
    objects = []
    for k in range(4):
        a = float(rng.uniform(-math.pi, math.pi))
        rot = ((1.0, 0.0, 0.0), (0.0, math.cos(a), -math.sin(a)), (0.0, math.sin(a), math.cos(a)))
        objects.append(OsimWrapTorusSpec(
            name=f"t{k}", segment="upper", rotation=rot,
            translation=tuple(float(v) for v in np.array([0.0, -0.1, 0.0]) + rng.normal(0, 0.004, 3)),
            quadrant=quads[k], active=k != 3,
            inner_radius=float(rng.uniform(0.006, 0.012)), outer_radius=float(rng.uniform(0.02, 0.035))))
    objects.append(WrapCylinderSpec(rule="opensim", name="c", segment="upper", radius=0.012,
                                    length=0.08, translation=(0.0, -0.1, 0.0), quadrant="x"))
    wrap_sets = [["t0"], ["t1"], ["t2", "c"], ["c", "t0"], ["t0", "t1"], ["t3"], ["t3", "t2"],
                 ["t1", "c"]]
    muscles = []
    for m, names in enumerate(wrap_sets):
        pts = [PathPointSpec("upper", (float(rng.normal(0, 0.01)), float(rng.uniform(-0.07, -0.05)),
                                       float(rng.normal(0, 0.01))))]
        if m % 2:
            pts.append(PathPointSpec("lower", (float(rng.normal(0, 0.01)), -0.03,
                                               float(rng.normal(0, 0.01)))))
        pts.append(PathPointSpec("lower", (float(rng.normal(0, 0.01)), float(rng.uniform(-0.08, -0.05)),
                                           float(rng.normal(0, 0.01)))))
        muscles.append(MuscleSpec(f"m{m}", PointPathSpec(
            pts, osim_wraps=[OsimPathWrapSpec(n) for n in names]), 100.0, 0.05, 0.05))
    return ModelSpec(
        name=f"tori{seed}",
        coordinates=[CoordinateSpec("shoulder", (-1.0, 1.0)), CoordinateSpec("elbow", (-1.2, 1.6))],
        segments=[SegmentSpec("upper", None, [HingeSpec("shoulder", (0.0, 0.0, 1.0))]),
                  SegmentSpec("lower", "upper", [HingeSpec("elbow", (1.0, 0.2, 0.1))],
                              offset=(0.0, -0.1, 0.0))],
        muscles=muscles,
        osim_wrap_objects=objects,
    )


@pytest.mark.parametrize("seed", [0, 1])
def test_torus_paths_compiled_match_the_reference(seed):
    model = carpus.compile(_torus_model(seed))
    (s,) = [p for p in model.paths if isinstance(p, OsimWrappedPathSet)]
    assert K.TORUS in s.object_kind.tolist() and not s.object_active.all()
    lo, hi = model.coordinate_range[:, 0], model.coordinate_range[:, 1]
    axes = np.meshgrid(*[np.linspace(a, b, 7) for a, b in zip(lo, hi, strict=True)], indexing="ij")
    q = np.stack([a.ravel() for a in axes], axis=-1)
    got = s.evaluate(model, q, None)
    ref = s.evaluate(model, q, None, backend="python")
    assert np.array_equal(np.isnan(got.length), np.isnan(ref.length))
    assert np.nanmax(np.abs(got.length - ref.length), initial=0.0) <= TOL
    assert np.nanmax(np.abs(got.moment_arms - ref.moment_arms), initial=0.0) <= TOL
    on = model.subtree("lower")
    f_got, f_ref = s.forces_on(model, q, on), s.forces_on(model, q, on, backend="python")
    assert np.array_equal(np.isnan(f_got), np.isnan(f_ref))
    assert np.nanmax(np.abs(f_got - f_ref), initial=0.0) <= TOL
    # the tori do wrap: poses where a path has contact points, per muscle (m0, m1: one
    # active torus; m5: the inactive one alone, never)
    touched = np.zeros(len(s.muscles), int)
    for qq in q:
        for m, p in enumerate(s.polylines(model, qq)):
            touched[m] += len(p) > len(s.points[m])
    assert touched[0] > 0 and touched[1] > 0 and touched[5] == 0
    assert np.any((touched > 0) & (touched < len(q)))  # contact comes and goes

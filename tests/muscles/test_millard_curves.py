"""Millard 2012 quintic Bezier curves: OpenSim's curve objects, defining points, contract."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from carpus.errors import SpecError
from carpus.muscles import (
    CurveSet,
    MillardActiveForceLength,
    MillardForceVelocity,
    MillardForceVelocityInverse,
    MillardPassiveForceLength,
    MillardTendonForceStrain,
    curve_set,
    millard2012_curves,
)

# (carpus curve, OpenSim class name, OpenSim constructor args or None for the default,
#  abscissa shift carpus -> OpenSim, sample range in carpus's abscissa)
CASES = [
    (MillardActiveForceLength(), "ActiveForceLengthCurve", None, 0.0, (0.2, 2.1)),
    (MillardActiveForceLength(min_norm_active_fiber_length=0.5, transition_norm_fiber_length=0.75,
                              max_norm_active_fiber_length=1.7, shallow_ascending_slope=0.6,
                              minimum_value=0.05),
     "ActiveForceLengthCurve", (0.5, 0.75, 1.7, 0.6, 0.05), 0.0, (0.2, 2.1)),
    (MillardPassiveForceLength(), "FiberForceLengthCurve", None, 0.0, (0.8, 2.0)),
    (MillardPassiveForceLength(strain_at_zero_force=0.05, strain_at_one_norm_force=0.6,
                               stiffness_at_low_force=0.3, stiffness_at_one_norm_force=4.0,
                               curviness=0.5),
     "FiberForceLengthCurve", (0.05, 0.6, 0.3, 4.0, 0.5), 0.0, (0.8, 2.0)),
    (MillardForceVelocity(), "ForceVelocityCurve", None, 0.0, (-1.3, 1.3)),
    (MillardForceVelocity(concentric_slope_at_vmax=0.05, concentric_slope_near_vmax=0.3,
                          isometric_slope=4.0, eccentric_slope_at_vmax=0.02,
                          eccentric_slope_near_vmax=0.2,
                          max_eccentric_velocity_force_multiplier=1.6,
                          concentric_curviness=0.4, eccentric_curviness=0.7),
     "ForceVelocityCurve", (0.05, 0.3, 4.0, 0.02, 0.2, 1.6, 0.4, 0.7), 0.0, (-1.3, 1.3)),
    (MillardForceVelocityInverse(), "ForceVelocityInverseCurve", None, 0.0, (-0.1, 1.5)),
    (MillardForceVelocityInverse(concentric_slope_at_vmax=0.05, concentric_slope_near_vmax=0.3,
                                 isometric_slope=4.0, eccentric_slope_at_vmax=0.02,
                                 eccentric_slope_near_vmax=0.2,
                                 max_eccentric_velocity_force_multiplier=1.6,
                                 concentric_curviness=0.4, eccentric_curviness=0.7),
     "ForceVelocityInverseCurve", (0.05, 0.3, 4.0, 0.02, 0.2, 1.6, 0.4, 0.7), 0.0, (-0.1, 1.7)),
    (MillardTendonForceStrain(), "TendonForceLengthCurve", None, 1.0, (-0.02, 0.1)),
    (MillardTendonForceStrain(strain_at_one_norm_force=0.06), "TendonForceLengthCurve",
     (0.06,), 1.0, (-0.02, 0.1)),
    (MillardTendonForceStrain(strain_at_one_norm_force=0.04, stiffness_at_one_norm_force=40.0,
                              norm_force_at_toe_end=0.5, curviness=0.7),
     "TendonForceLengthCurve", (0.04, 40.0, 0.5, 0.7), 1.0, (-0.02, 0.1)),
]
IDS = [f"{type(c[0]).__name__}-{'default' if c[2] is None else 'custom'}-{i}"
       for i, c in enumerate(CASES)]


@pytest.mark.parametrize(("curve", "cls", "args", "shift", "domain"), CASES, ids=IDS)
def test_matches_opensim_curve_objects(curve, cls, args, shift, domain):
    osim = pytest.importorskip("opensim", reason="opensim is not installed")
    ref = getattr(osim, cls)() if args is None else getattr(osim, cls)(*args)
    x = np.linspace(*domain, 601)
    v, d = curve.evaluate(x)
    rv = np.array([ref.calcValue(float(t + shift)) for t in x])
    rd = np.array([ref.calcDerivative(float(t + shift), 1) for t in x])
    np.testing.assert_allclose(v, rv, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d, rd, rtol=1e-9, atol=1e-11)


@pytest.mark.parametrize(("curve", "domain"), [(c[0], c[4]) for c in CASES], ids=IDS)
def test_derivative_matches_finite_differences(curve, domain):
    x = np.linspace(*domain, 211) + 1.234e-4
    h = 1e-6
    fd = (curve.value(x + h) - curve.value(x - h)) / (2 * h)
    d = curve.derivative(x)
    assert np.max(np.abs(fd - d) / np.maximum(1.0, np.abs(d))) < 1e-5


@pytest.mark.parametrize("curve", [c[0] for c in CASES], ids=IDS)
def test_passes_through_control_point_ends_c2(curve):
    """Every segment starts where the previous ends, with the same slope and curvature."""
    pts = curve.control_points
    assert pts.shape[1:] == (2, 6) and not pts.flags.writeable
    x_ends = pts[:, 0, -1]
    shift = 1.0 if isinstance(curve, MillardTendonForceStrain) else 0.0
    np.testing.assert_allclose(curve.value(pts[:, 0, 0] - shift), pts[:, 1, 0], atol=1e-14)
    np.testing.assert_allclose(curve.value(x_ends - shift), pts[:, 1, -1], atol=1e-14)
    np.testing.assert_array_equal(pts[1:, :, 0], pts[:-1, :, -1])
    # C1 at the joints, and C2: the doubled inner control points make d2y/dx2 = 0 at
    # both ends of every corner, so the slope changes sub-linearly next to a joint
    for xj in x_ends[:-1] - shift:
        d0 = curve.derivative(xj)
        assert curve.derivative(xj - 1e-9) == pytest.approx(d0, rel=1e-6, abs=1e-6)
        assert curve.derivative(xj + 1e-9) == pytest.approx(d0, rel=1e-6, abs=1e-6)
        for side in (-1.0, 1.0):
            rate = [abs(curve.derivative(xj + side * h) - d0) / h for h in (1e-4, 1e-6)]
            assert rate[1] <= 0.05 * rate[0] + 1e-5


def test_active_force_length_defining_points():
    fal = MillardActiveForceLength()
    assert fal.value(1.0) == pytest.approx(1.0, abs=1e-14)
    assert fal.derivative(1.0) == pytest.approx(0.0, abs=1e-12)
    for x in (0.4441, 1.8123, 0.1, 2.5):
        assert fal.value(x) == pytest.approx(0.1, abs=1e-14)
    assert fal.derivative(0.3) == 0.0 and fal.derivative(2.0) == 0.0
    # the shallow ascending limb has the given slope at its midpoint
    xs = 0.95
    assert fal.derivative(0.73 + 0.5 * (xs - 0.73)) == pytest.approx(0.8616, rel=1e-12)
    assert np.all(fal.value(np.linspace(0.0, 3.0, 301)) <= 1.0 + 1e-15)
    assert MillardActiveForceLength(minimum_value=0.0).value(0.3) == 0.0


def test_passive_force_length_defining_points():
    fpe = MillardPassiveForceLength()
    assert fpe.stiffness_at_one_norm_force_in_use == pytest.approx(2.0 / 0.7)
    assert fpe.stiffness_at_low_force_in_use == 0.2 and fpe.curviness_in_use == 0.75
    assert fpe.value(1.0) == 0.0 and fpe.value(0.7) == 0.0 and fpe.derivative(0.9) == 0.0
    assert fpe.value(1.7) == pytest.approx(1.0, abs=1e-14)
    assert fpe.derivative(1.7) == pytest.approx(2.0 / 0.7, rel=1e-12)
    assert fpe.value(1.9) == pytest.approx(1.0 + 0.2 * 2.0 / 0.7, abs=1e-12)  # linear beyond
    x_low = 1.0 + min(0.1 * 0.7 / 2.0, 0.07)
    assert fpe.derivative(x_low) == pytest.approx(0.2, rel=1e-12)


def test_force_velocity_defining_points_and_variants():
    fv = MillardForceVelocity()
    assert fv.value(-1.0) == pytest.approx(0.0, abs=1e-15)
    assert fv.value(0.0) == pytest.approx(1.0, abs=1e-14)
    assert fv.derivative(0.0) == pytest.approx(5.0, rel=1e-12)
    assert fv.value(1.0) == pytest.approx(1.4, abs=1e-14)
    assert fv.derivative(-0.9) == pytest.approx(0.25, rel=1e-12)
    assert fv.derivative(0.9) == pytest.approx(0.15, rel=1e-12)
    assert fv.value(-0.9) == pytest.approx(0.5 * 0.25 * 0.1, abs=1e-14)
    assert fv.value(-2.0) == 0.0 and fv.value(3.0) == pytest.approx(1.4)
    classic = millard2012_curves().force_velocity
    assert (classic.concentric_slope_at_vmax, classic.eccentric_slope_at_vmax) == (0.125, 0.075)
    assert classic.derivative(-1.0) == pytest.approx(0.125, rel=1e-12)
    assert classic.derivative(1.0) == pytest.approx(0.075, rel=1e-12)
    damped = millard2012_curves("damped")
    assert damped.force_velocity == fv
    assert damped.active_force_length.minimum_value == 0.0
    assert millard2012_curves().active_force_length.minimum_value == 0.1


def test_force_velocity_inverse_inverts():
    fv = millard2012_curves().force_velocity  # end slopes > 0: invertible everywhere
    inv = fv.inverse()
    assert isinstance(inv, MillardForceVelocityInverse)
    v = np.linspace(-1.5, 1.5, 301)
    np.testing.assert_allclose(inv.value(fv.value(v)), v, atol=1e-12)
    np.testing.assert_allclose(inv.derivative(fv.value(v)) * fv.derivative(v), 1.0, rtol=1e-10)
    assert np.array_equal(inv.control_points, fv.control_points[:, ::-1, :])
    with pytest.raises(SpecError, match="concentric_slope_at_vmax must be in \\(0, 1\\)"):
        MillardForceVelocity().inverse()


def test_tendon_defining_points():
    ft = MillardTendonForceStrain()
    k = 1.375 / 0.049
    assert ft.stiffness_at_one_norm_force_in_use == pytest.approx(k)
    assert ft.norm_force_at_toe_end_in_use == pytest.approx(2 / 3) and ft.curviness_in_use == 0.5
    assert ft.value(0.0) == 0.0 and ft.value(-0.01) == 0.0 and ft.derivative(-0.01) == 0.0
    assert ft.value(0.049) == pytest.approx(1.0, abs=1e-14)
    assert ft.derivative(0.049) == pytest.approx(k, rel=1e-12)
    assert ft.value(ft.toe_strain) == pytest.approx(2 / 3, abs=1e-14)
    assert ft.toe_strain == pytest.approx(0.049 - (1 / 3) / k)
    assert ft.derivative(ft.toe_strain - 1e-10) == pytest.approx(k, rel=1e-6)
    assert ft.value(0.08) == pytest.approx(1.0 + k * 0.031, rel=1e-12)
    cs = millard2012_curves(tendon_strain_at_one=0.033)
    assert cs.tendon_force_strain.value(0.033) == pytest.approx(1.0, abs=1e-14)


def test_curve_set_and_family():
    cs = curve_set("millard2012")
    assert isinstance(cs, CurveSet) and cs.family == "millard2012"
    assert cs == millard2012_curves("classic")
    assert cs.kernels[0][0] == cs.kernels[3][0]


def test_frozen_and_replace():
    fal = MillardActiveForceLength()
    with pytest.raises(dataclasses.FrozenInstanceError):
        fal.minimum_value = 0.2  # type: ignore[misc]
    other = dataclasses.replace(fal, minimum_value=0.05)
    assert other.value(0.3) == pytest.approx(0.05, abs=1e-15)
    assert fal.value(0.3) == pytest.approx(0.1, abs=1e-15)
    assert not fal.kernel[1].flags.writeable


def test_broadcasting_and_extremes():
    for curve in [c[0] for c in CASES]:
        x = np.linspace(-0.5, 1.7, 12).reshape(3, 1, 4)
        v, d = curve.evaluate(x)
        assert v.shape == x.shape == d.shape
        w = curve.value(np.array([-1e6, -50.0, 50.0, 1e6]))
        assert np.all(np.isfinite(w))
        assert np.shape(curve.value(0.5)) == ()


@pytest.mark.parametrize(("factory", "kwargs", "message"), [
    (MillardActiveForceLength, {"transition_norm_fiber_length": 0.3},
     "MillardActiveForceLength: need 0 <= min_norm_active_fiber_length"),
    (MillardActiveForceLength, {"max_norm_active_fiber_length": 0.9}, "< 1 < max_norm"),
    (MillardActiveForceLength, {"minimum_value": 1.0}, "minimum_value must be in \\[0, 1\\)"),
    (MillardActiveForceLength, {"shallow_ascending_slope": 5.0},
     "shallow_ascending_slope must be in \\[0, "),
    (MillardActiveForceLength, {"curviness": 1.5}, "curviness must be in \\[0, 1\\]; got 1.5"),
    (MillardActiveForceLength, {"min_norm_active_fiber_length": math.nan}, "must be finite"),
    (MillardPassiveForceLength, {"strain_at_one_norm_force": -0.1},
     "strain_at_one_norm_force must exceed strain_at_zero_force"),
    (MillardPassiveForceLength, {"stiffness_at_one_norm_force": 1.0},
     "stiffness_at_one_norm_force must be > 1/\\(e1 - e0\\)"),
    (MillardPassiveForceLength, {"stiffness_at_low_force": 0.0},
     "stiffness_at_low_force must be in \\(0, "),
    (MillardPassiveForceLength, {"curviness": -0.1}, "curviness must be in \\[0, 1\\]"),
    (MillardForceVelocity, {"max_eccentric_velocity_force_multiplier": 1.0},
     "MillardForceVelocity: max_eccentric_velocity_force_multiplier must be > 1; got 1.0"),
    (MillardForceVelocity, {"concentric_slope_at_vmax": -0.1},
     "concentric_slope_at_vmax must be in \\[0, 1\\)"),
    (MillardForceVelocity, {"concentric_slope_near_vmax": 0.0},
     "concentric_slope_near_vmax must be in"),
    (MillardForceVelocity, {"isometric_slope": 1.0}, "isometric_slope must be > 1"),
    (MillardForceVelocity, {"eccentric_slope_at_vmax": 0.5}, "eccentric_slope_at_vmax must be"),
    (MillardForceVelocity, {"eccentric_slope_near_vmax": 0.45},
     "eccentric_slope_near_vmax must be in"),
    (MillardForceVelocity, {"eccentric_curviness": 2.0}, "eccentric_curviness must be in"),
    (MillardForceVelocityInverse, {"eccentric_slope_at_vmax": 0.0},
     "MillardForceVelocityInverse: eccentric_slope_at_vmax must be in \\(0, "),
    (MillardForceVelocityInverse, {"concentric_slope_near_vmax": 1.0},
     "concentric_slope_near_vmax must be < 1"),
    (MillardTendonForceStrain, {"strain_at_one_norm_force": 0.0},
     "MillardTendonForceStrain: strain_at_one_norm_force must be > 0; got 0.0"),
    (MillardTendonForceStrain, {"norm_force_at_toe_end": 1.0},
     "norm_force_at_toe_end must be in \\(0, 1\\); got 1.0"),
    (MillardTendonForceStrain, {"stiffness_at_one_norm_force": 10.0},
     "stiffness_at_one_norm_force must be > 1/strain_at_one_norm_force"),
    (MillardTendonForceStrain, {"curviness": 1.01}, "curviness must be in \\[0, 1\\]"),
])
def test_bounds_validated(factory, kwargs, message):
    with pytest.raises(SpecError, match=message):
        factory(**kwargs)

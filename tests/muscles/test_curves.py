"""Muscle curves: defining points, published values, derivatives vs finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from carpus.errors import SpecError, UnknownNameError
from carpus.muscles import curves as C
from carpus.muscles import (
    CURVE_FAMILIES,
    ArctanForceVelocity,
    DeGrooteActiveForceLength,
    DeGrooteForceVelocity,
    DeGrootePassiveForceLength,
    DeGrooteTendonForceStrain,
    GaussianForceLength,
    NaturalSplineCurve,
    ThelenActiveForceLength,
    ThelenForceVelocity,
    ThelenPassiveForceLength,
    ThelenTendonForceStrain,
    ceinms_curves,
    curve_set,
    degroote2016_curves,
    millard2012_curves,
)

ALL_SETS = [curve_set(f) for f in CURVE_FAMILIES] + [
    ceinms_curves("ceinms2"), degroote2016_curves("opensim"), millard2012_curves("damped")]
DOMAINS = {"active_force_length": (0.3, 1.8), "passive_force_length": (0.5, 1.8),
           "force_velocity": (-0.99, 0.99), "tendon_force_strain": (-0.02, 0.08)}


def _all_curves():
    for cs in ALL_SETS:
        for name in DOMAINS:
            yield pytest.param(getattr(cs, name), DOMAINS[name],
                               id=f"{cs.family}-{type(getattr(cs, name)).__name__}-{name}")


@pytest.mark.parametrize(("curve", "domain"), list(_all_curves()))
def test_derivative_matches_finite_differences(curve, domain):
    x = np.linspace(*domain, 157) + 1.234e-4  # off the kinks at 0, 1 and the toe end
    h = 1e-6
    fd = (curve.value(x + h) - curve.value(x - h)) / (2 * h)
    d = curve.derivative(x)
    # kinks (Thelen tendon toe, FV at 0, passive at 1) are avoided by the grid spacing
    scale = np.maximum(1.0, np.abs(d))
    assert np.max(np.abs(fd - d) / scale) < 1e-5


def test_yao_points():
    fl = GaussianForceLength()
    assert fl.value(1.0) == 1.0
    assert fl.value(1.4) == pytest.approx(math.exp(-1.0))
    fv = ArctanForceVelocity()
    assert fv.value(0.0) == pytest.approx(0.9997, abs=1e-4)
    assert fv.value(-1.0) == pytest.approx(0.0, abs=2e-3)
    assert fv.value(1.0) == pytest.approx(1.51, abs=5e-3)


def test_thelen_points():
    assert ThelenActiveForceLength().value(1.0) == 1.0
    assert ThelenActiveForceLength().value(1.5) == pytest.approx(math.exp(-0.25 / 0.45))
    p = ThelenPassiveForceLength()
    assert p.value(1.6) == pytest.approx(1.0)
    assert p.value(0.9) == 0.0
    assert ThelenPassiveForceLength(zero_below_optimal=False).value(0.9) < 0
    t = ThelenTendonForceStrain()
    assert t.value(0.04) == pytest.approx(1.0)
    assert t.value(t.toe_strain) == pytest.approx(0.33)
    assert t.toe_strain / 0.04 == pytest.approx(0.609, abs=5e-4)
    assert t.linear_stiffness * 0.04 == pytest.approx(1.712, abs=5e-4)
    assert t.value(-0.01) == 0.0
    # general toe constants keep the curve C1 through (eps0, 1)
    g = ThelenTendonForceStrain(toe_shape=2.0, toe_force=0.2, strain_at_one=0.05)
    assert g.value(0.05) == pytest.approx(1.0)
    e = g.toe_strain
    assert g.derivative(e - 1e-12) == pytest.approx(g.derivative(e + 1e-12), rel=1e-6)
    # C1 at the end of the toe
    e = t.toe_strain
    assert t.derivative(e - 1e-12) == pytest.approx(t.derivative(e + 1e-12), rel=1e-6)
    fv = ThelenForceVelocity()
    assert fv.value(0.0) == 1.0
    assert fv.value(-1.0) == 0.0
    assert fv.value(1e6) == pytest.approx(1.4, rel=1e-4)
    # slope at 0: (1 + 1/Af) shortening, (2 + 2/Af) lengthening (Thelen eq. 7)
    assert fv.derivative(-1e-12) == pytest.approx(5.0, rel=1e-6)
    assert fv.derivative(1e-12) == pytest.approx(10.0, rel=1e-6)


def test_thelen_fv_inverts_thelen_eq6():
    """Thelen eq. 6: v = (F - a f_l)/b with b from eq. 7, normalised by v_max."""
    fv = ThelenForceVelocity()
    af, flen = 0.25, 1.4
    for f in (0.1, 0.5, 0.9, 1.1, 1.3):
        b = 1 + f / af if f <= 1 else (2 + 2 / af) * (flen - f) / (flen - 1)
        v = (f - 1) / b
        assert fv.value(v) == pytest.approx(f, rel=1e-12)


def test_degroote_points():
    osim = degroote2016_curves("opensim")
    assert osim.active_force_length.value(1.0) == pytest.approx(1.0, abs=1e-12)
    assert osim.force_velocity.value(0.0) == pytest.approx(1.0, abs=1e-12)
    assert osim.force_velocity.value(-1.0) == pytest.approx(0.0, abs=1e-12)
    assert osim.passive_force_length.value(0.2) == pytest.approx(0.0, abs=1e-15)
    assert osim.tendon_force_strain.value(0.0) == pytest.approx(0.0, abs=1e-15)
    assert osim.tendon_force_strain.value(math.log(6) / 35) == pytest.approx(1.0)
    paper = degroote2016_curves()
    assert paper.active_force_length.value(1.0) == pytest.approx(1.0, abs=5e-3)
    assert paper.force_velocity.value(0.0) == pytest.approx(1.0, abs=5e-3)
    assert paper.passive_force_length.value(1.0) == 0.0
    assert paper.passive_force_length.value(1.6) == pytest.approx(1.0)
    assert paper.tendon_force_strain.value(0.0) == pytest.approx(0.2 * math.exp(35 * 0.005) - 0.25)
    # the log form and the asinh evaluation agree
    v = np.linspace(-1, 1, 11)
    u = -8.149 * v - 0.374
    np.testing.assert_allclose(paper.force_velocity.value(v),
                               -0.318 * np.log(u + np.sqrt(u * u + 1)) + 0.886, rtol=1e-13)


@pytest.mark.parametrize("source", ["ceinms_manual", "ceinms2"])
def test_ceinms_splines_pass_through_points(source):
    cs = ceinms_curves(source)
    for name in DOMAINS:
        c = getattr(cs, name)
        x = np.array(c.x)
        y = np.array(c.y)
        keep = x > 0 if name == "tendon_force_strain" else np.ones(x.shape, bool)
        np.testing.assert_allclose(c.value(x[keep]), y[keep], atol=1e-12)
        # inside the knots the curve is scipy's natural spline
        xs = np.linspace(max(x[0], 1e-3) if name == "tendon_force_strain" else x[0], x[-1], 301)
        ref = CubicSpline(x, y, bc_type="natural")
        np.testing.assert_allclose(c.value(xs), ref(xs), atol=1e-9)
        np.testing.assert_allclose(c.derivative(xs), ref(xs, 1), atol=1e-7)


def test_ceinms_manual_key_values():
    cs = ceinms_curves()
    assert cs.active_force_length.value(1.045) == pytest.approx(0.993333)
    assert cs.passive_force_length.value(1.6) == pytest.approx(2.0)
    assert cs.force_velocity.value(0.0) == pytest.approx(1.0)
    assert cs.tendon_force_strain.value(-0.5) == 0.0
    assert cs.tendon_force_strain.value(0.0123) == pytest.approx(0.227)


def test_spline_extrapolates_linearly():
    c = NaturalSplineCurve(x=(0.0, 1.0, 2.0, 3.0), y=(0.0, 1.0, 0.0, 1.0))
    for x0, dx in ((0.0, -2.0), (3.0, 2.0)):
        assert c.value(x0 + dx) == pytest.approx(c.value(x0) + c.derivative(x0) * dx, abs=1e-12)
        assert c.derivative(x0 + dx) == pytest.approx(c.derivative(x0), abs=1e-12)


def test_curve_set_unknown_family_lists_valid():
    with pytest.raises(UnknownNameError, match="degroote2016.*millard2012.*thelen2003|ceinms"):
        curve_set("hawkins1990")
    with pytest.raises(UnknownNameError, match="ceinms_manual"):
        ceinms_curves("nope")
    with pytest.raises(UnknownNameError, match="opensim"):
        degroote2016_curves("nope")
    with pytest.raises(UnknownNameError, match="classic, damped"):
        millard2012_curves("nope")


@pytest.mark.parametrize(("factory", "kwargs", "message"), [
    (GaussianForceLength, {"width": -1.0}, "GaussianForceLength: width must be > 0; got -1"),
    (ThelenActiveForceLength, {"shape": 0.0}, "ThelenActiveForceLength: shape must be > 0"),
    (ThelenPassiveForceLength, {"strain_at_one": -0.6}, "strain_at_one must be > 0"),
    (ThelenTendonForceStrain, {"strain_at_one": 0.0}, "strain_at_one must be > 0"),
    (ThelenTendonForceStrain, {"toe_force": 1.2}, "toe_force must be in \\(0, 1\\); got 1.2"),
    (ThelenForceVelocity, {"flen": 0.9}, "ThelenForceVelocity: flen must be > 1; got 0.9"),
    (ArctanForceVelocity, {"gain": -0.54}, "gain must be > 0"),
    (DeGrooteActiveForceLength, {"b11": -1.0}, "b11 must be > 0"),
    (DeGrootePassiveForceLength, {"zero_length": 2.0}, "zero_length must be in"),
    (DeGrooteForceVelocity, {"d1": 0.3}, "d1 \\* d2 must be > 0"),
    (DeGrooteTendonForceStrain, {"stiffness": -35.0}, "stiffness must be > 0"),
    (NaturalSplineCurve, {"x": (0.0, 2.0, 1.0), "y": (0.0, 1.0, 2.0)}, "strictly increasing"),
    (NaturalSplineCurve, {"x": (0.0, 1.0), "y": (0.0, 1.0)}, "length >= 3"),
])
def test_bounds_validated(factory, kwargs, message):
    with pytest.raises(SpecError, match=message):
        factory(**kwargs)


def test_no_overflow_for_extreme_arguments():
    for cs in ALL_SETS:
        for name in DOMAINS:
            c = getattr(cs, name)
            v, d = c.evaluate(np.array([-1e6, -50.0, 50.0, 1e6]))
            assert np.all(np.isfinite(v)) and np.all(np.isfinite(d))


def test_kernel_kinds_are_distinct():
    kinds = {C.K.GAUSSIAN, C.K.ARCTAN, C.K.EXP_PASSIVE, C.K.THELEN_TENDON, C.K.THELEN_FV,
             C.K.DEGROOTE_ACTIVE, C.K.DEGROOTE_TENDON, C.K.DEGROOTE_FV, C.K.SPLINE, C.K.CONSTANT,
             C.K.BEZIER}
    assert len(kinds) == 11

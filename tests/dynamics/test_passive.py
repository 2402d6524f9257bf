"""Edrich/Riener passive moments of Yao 2012 (spec 1.4) beside Monsabert 2018 (spec 3.7)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import carpus
from carpus.activation import yao2012_value
from carpus.dynamics import EdrichPassiveMoment, MonsabertPassiveMoment, passive_moments
from carpus.errors import SpecError, UnknownNameError
from carpus.spec import CoordinateSpec, HingeSpec, ModelSpec, SegmentSpec


def edrich(k, theta_deg):
    k1, k2, k3, k4, k5 = k
    return np.exp(k1 + k2 * theta_deg) - np.exp(k3 + k4 * theta_deg) + k5


@pytest.mark.parametrize("dof, symbol",
                         [("FE", "k1..k5_FE"), ("RUD", "k1..k5_RUD"), ("PS", "k1..k5_PS")])
def test_constants_are_the_yao2012_table_defaults(dof, symbol):
    p = EdrichPassiveMoment.yao2012(dof)
    assert (p.k1, p.k2, p.k3, p.k4, p.k5) == yao2012_value(symbol)
    assert p.damping == yao2012_value("B")


def test_named_constructors_and_placeholder():
    assert EdrichPassiveMoment.flexion_extension().coordinate == "flexion"
    assert EdrichPassiveMoment.radial_ulnar_deviation().coordinate == "deviation"
    ps = EdrichPassiveMoment.pronation_supination(coordinate="pro_sup")
    fe = EdrichPassiveMoment.flexion_extension()
    assert ps.coordinate == "pro_sup"
    assert (ps.k1, ps.k2, ps.k3, ps.k4, ps.k5) == (fe.k1, fe.k2, fe.k3, fe.k4, fe.k5)
    with pytest.raises(UnknownNameError, match="FE, PS, RUD"):
        EdrichPassiveMoment.yao2012("elbow")


@pytest.mark.parametrize("deg", [-75.0, -30.0, 0.0, 12.5, 45.0, 75.0])
def test_formula_at_spot_values_with_theta_in_degrees(deg):
    k = (-15.47, -0.2212, -4.458, 0.065, -0.001075)
    p = EdrichPassiveMoment(coordinate="flexion", k1=k[0], k2=k[1], k3=k[2], k4=k[3], k5=k[4],
                            damping=0.5)
    theta = np.deg2rad(deg)
    assert p.moment(theta) == pytest.approx(edrich(k, deg), rel=1e-13, abs=1e-15)
    assert p.moment(theta, 2.0) == pytest.approx(edrich(k, deg) - 1.0, rel=1e-13)
    assert p.elastic(theta) == p.moment(theta)


def test_hand_computed_value():
    # FE at 60 deg: exp(-15.47 - 13.272) - exp(-4.458 + 3.9) - 0.001075
    expected = np.exp(-28.742) - np.exp(-0.558) - 0.001075
    value = EdrichPassiveMoment.flexion_extension().moment(np.pi / 3)
    assert value == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("dof, coord, lo, hi, rms_max", [
    ("FE", "flexion", -75.0, 75.0, 0.05),
    ("RUD", "deviation", -25.0, 35.0, 0.02),
])
def test_fits_the_monsabert_curves_within_the_spec_rms(monsabert, dof, coord, lo, hi, rms_max):
    deg = np.linspace(lo, hi, 301)
    q = np.zeros((deg.size, 2))
    j = monsabert.coordinate(coord)
    q[:, j] = np.deg2rad(deg)
    target = passive_moments(monsabert, q)[:, j]
    fit = EdrichPassiveMoment.yao2012(dof).moment(q[:, j])
    rms = float(np.sqrt(np.mean((fit - target) ** 2)))
    assert rms <= rms_max
    # both resist the motion at the ends of the range
    assert np.sign(fit[0]) == np.sign(target[0]) == 1
    assert np.sign(fit[-1]) == np.sign(target[-1]) == -1


def test_broadcasts_and_does_not_overflow():
    p = EdrichPassiveMoment.flexion_extension()
    theta = np.deg2rad(np.linspace(-80, 80, 24)).reshape(2, 3, 4)
    m = p.moment(theta, np.ones((4,)))
    assert m.shape == (2, 3, 4)
    np.testing.assert_allclose(m, p.moment(theta) - 0.03)
    huge = p.moment(np.array([-1e4, 1e4]))
    assert np.all(np.isfinite(huge)) and huge[0] > 0 > huge[1]


def test_validation_and_frozen():
    kw = dict(coordinate="flexion", k1=0.0, k2=0.0, k3=0.0, k4=0.0, k5=0.0)
    with pytest.raises(SpecError, match=r"EdrichPassiveMoment\.damping .*-0\.1"):
        EdrichPassiveMoment(**kw | {"damping": -0.1})
    with pytest.raises(SpecError, match=r"EdrichPassiveMoment\.k3"):
        EdrichPassiveMoment(**kw | {"k3": np.nan})
    with pytest.raises(SpecError, match="coordinate"):
        EdrichPassiveMoment(**kw | {"coordinate": ""})
    with pytest.raises(dataclasses.FrozenInstanceError):
        EdrichPassiveMoment.flexion_extension().k1 = 1.0  # type: ignore[misc]


def test_edrich_moments_plug_into_a_model():
    spec = ModelSpec(
        name="yao_like",
        coordinates=[CoordinateSpec("flexion"), CoordinateSpec("deviation")],
        segments=[SegmentSpec("forearm"),
                  SegmentSpec("hand", "forearm", [HingeSpec("flexion", (0, 0, 1)),
                                                  HingeSpec("deviation", (1, 0, 0))])],
        passive_moments=[EdrichPassiveMoment.flexion_extension(),
                         EdrichPassiveMoment.radial_ulnar_deviation()],
    )
    model = carpus.compile(spec)
    q = np.deg2rad([[30.0, -10.0], [-50.0, 20.0]])
    qdot = np.array([[1.0, -2.0], [0.0, 0.5]])
    m = passive_moments(model, q, qdot)
    fe, rud = EdrichPassiveMoment.flexion_extension(), EdrichPassiveMoment.radial_ulnar_deviation()
    np.testing.assert_allclose(m[:, 0], fe.moment(q[:, 0], qdot[:, 0]))
    np.testing.assert_allclose(m[:, 1], rud.moment(q[:, 1], qdot[:, 1]))


def test_monsabert_model_still_uses_its_own_law(monsabert):
    assert all(isinstance(p, MonsabertPassiveMoment) for p in monsabert.passive_moments)


def test_linear_spring_and_cosine_moments():
    import numpy as np
    import pytest

    from carpus.dynamics.passive import CosineMoment, LinearSpringMoment
    from carpus.errors import SpecError

    spring = LinearSpringMoment(coordinate="flexion", stiffness=2.0, damping=0.5, rest=0.1)
    assert spring.moment(np.array([0.3]), np.array([1.0]))[0] == pytest.approx(-0.9)
    cos = CosineMoment(coordinate="deviation", amplitude=0.4, phase=0.2)
    assert cos.moment(np.array([0.3]))[0] == pytest.approx(0.4 * np.cos(0.5))
    with pytest.raises(SpecError, match="stiffness must be >= 0"):
        LinearSpringMoment(coordinate="flexion", stiffness=-1.0)
    with pytest.raises(SpecError, match="amplitude must be a finite number"):
        CosineMoment(coordinate="deviation", amplitude=float("nan"))


def test_compiled_passive_moments_equal_the_classes():
    """The forward-dynamics kernel evaluates every passive class as its moment() does."""
    import numpy as np

    import carpus
    from carpus.dynamics import _forward_kernels as FK
    from carpus.dynamics.forward import _passive_arrays
    from carpus.dynamics.passive import CosineMoment, LinearSpringMoment

    spec = carpus.model_spec("yao2012")
    spec.passive_moments += [LinearSpringMoment(coordinate="flexion", stiffness=0.3, damping=0.1),
                             CosineMoment(coordinate="deviation", amplitude=0.37, phase=0.1)]
    model = carpus.compile(spec)
    codes, where, params = _passive_arrays(model, np.arange(model.n_dof))
    for th, om in ((0.4, -1.2), (-0.7, 2.0)):
        for k, pm in enumerate(model.passive_moments):
            got = FK.passive_moment(codes[k], params[k], th, om)
            assert got == pytest.approx(float(pm.moment(np.array(th), np.array(om))), rel=1e-12)

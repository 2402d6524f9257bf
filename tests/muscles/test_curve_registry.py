"""A curve family added from outside carpus: one class and one registration.

The toy family's active force-length curve is linear, ``f_A(l~) = 1 + s (l~ - 1)``; its
class packs itself into the compiled kernel's cubic-spline kind, so no other file
changes. The equilibrium solver and forward dynamics are checked against the closed
form, not against carpus's own curves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

import carpus
from carpus.errors import SpecError
from carpus.muscles import MuscleTendonParameters, equilibrium_elastic_tendon
from carpus.muscles import _kernels as K
from carpus.muscles.curves import (
    CURVE_FAMILIES,
    AbstractCurve,
    ConstantCurve,
    CurveSet,
    ThelenTendonForceStrain,
    curve_set,
    register_curve_family,
    unregister_curve_family,
)

SLOPE = 0.8


@dataclass(frozen=True, slots=True, kw_only=True)
class ToyLinearForceLength(AbstractCurve):
    """``f(l~) = 1 + slope (l~ - 1)``: one cubic-spline interval with zero cubic and
    quadratic terms, extended linearly on both sides by the kernel."""

    slope: float = SLOPE

    @property
    def kernel(self) -> tuple[int, np.ndarray]:
        x0, x1 = 0.0, 2.0
        return K.SPLINE, np.array([2.0, -1e300, x0, x1, 0.0, 0.0, self.slope, 1.0 - self.slope])


def toy_curves() -> CurveSet:
    return CurveSet(active_force_length=ToyLinearForceLength(),
                    passive_force_length=ConstantCurve(level=0.0),
                    force_velocity=ConstantCurve(level=1.0),
                    tendon_force_strain=ThelenTendonForceStrain(), family="toy_linear")


def f_active(l_norm):
    return 1.0 + SLOPE * (np.asarray(l_norm) - 1.0)


@pytest.fixture
def toy_family():
    register_curve_family("toy_linear", toy_curves)
    try:
        yield "toy_linear"
    finally:
        unregister_curve_family("toy_linear")
    assert "toy_linear" not in CURVE_FAMILIES


@pytest.fixture
def toy_model(monsabert, toy_family):
    return carpus.edit(monsabert, curve_family=(toy_family,) * monsabert.n_muscles)


def test_the_curve_is_its_closed_form():
    x = np.linspace(-0.5, 3.0, 15)  # inside and outside the two knots
    v, d = ToyLinearForceLength().evaluate(x)
    np.testing.assert_allclose(v, f_active(x), rtol=0, atol=1e-15)
    np.testing.assert_allclose(d, SLOPE, rtol=0, atol=1e-15)


def test_the_registered_family_is_everywhere(toy_family):
    assert toy_family in CURVE_FAMILIES
    assert isinstance(curve_set(toy_family).active_force_length, ToyLinearForceLength)
    with pytest.raises(SpecError, match="'toy_linear' is already registered"):
        register_curve_family(toy_family, toy_curves)
    with pytest.raises(SpecError, match="'thelen2003' is a built-in family"):
        unregister_curve_family("thelen2003")


def test_a_curve_the_kernel_cannot_evaluate_is_refused():
    @dataclass(frozen=True, slots=True)
    class Bogus(AbstractCurve):
        @property
        def kernel(self):
            return 99, np.zeros(1)

    bad = CurveSet(active_force_length=Bogus(), passive_force_length=ConstantCurve(level=0.0),
                   force_velocity=ConstantCurve(level=1.0), tendon_force_strain=ThelenTendonForceStrain())
    with pytest.raises(SpecError, match="unknown kernel kind 99; the compiled kernels evaluate gaussian=0"):
        register_curve_family("bogus", lambda: bad)
    assert "bogus" not in CURVE_FAMILIES


def test_the_equilibrium_solver_uses_the_registered_curve(toy_model):
    params = MuscleTendonParameters.from_model(toy_model)  # from the model's family tags
    q = np.deg2rad([[0.0, 0.0], [30.0, 5.0], [-40.0, -10.0]])
    l_mt = carpus.length(toy_model, q)
    a = np.full_like(l_mt, 0.4)
    st = equilibrium_elastic_tendon(params, l_mt, np.zeros_like(l_mt), a)
    assert np.all(st.converged)
    l_opt = np.asarray(toy_model.optimal_fiber_length)
    f_max = np.asarray(toy_model.max_isometric_force)
    closed = f_max * a * f_active(st.fiber_length / l_opt) * np.cos(st.pennation_angle)
    # the tendon carries what the linear fibre pulls; measured 5.3e-11 N
    np.testing.assert_allclose(st.tendon_force, closed, rtol=0, atol=5e-10)
    np.testing.assert_allclose(st.active_fiber_force, f_max * a * f_active(st.fiber_length / l_opt),
                               rtol=1e-12)


@pytest.mark.parametrize(("tendon", "bound"), [("rigid", 2e-13), ("equilibrium", 5e-9)])
def test_forward_dynamics_uses_the_registered_curve(toy_model, tendon, bound):
    sim = carpus.simulate(toy_model, {"FCU": 0.3, "ECRB": 0.3}, (0.0, 0.05), tendon=tendon)
    assert np.all(sim.status == 0)
    l_opt = np.asarray(toy_model.optimal_fiber_length)
    f_max = np.asarray(toy_model.max_isometric_force)
    lm = sim.fiber_length[0]
    phi = np.arcsin(l_opt * np.sin(np.asarray(toy_model.pennation_angle)) / lm)
    closed = f_max * sim.activation[0] * f_active(lm / l_opt) * np.cos(phi)
    # FV = 1 and no passive curve: F_T = F_max a f_A(l~) cos(phi) along the trajectory, with
    # the rigid-tendon fibre or the equilibrium one; measured 2.1e-14 N (rigid), 9.2e-10 N
    # (equilibrium: the root finder's force tolerance)
    np.testing.assert_allclose(sim.tendon_force[0], closed, rtol=0, atol=bound)
    assert not math.isclose(float(sim.q[0, -1, 0]), float(sim.q[0, 0, 0]))  # it moved

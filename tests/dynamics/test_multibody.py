"""Mass matrix and bias forces against inverse dynamics and closed forms."""

from __future__ import annotations

import numpy as np
import pytest

import carpus
from carpus.dynamics.inverse import inverse_dynamics
from carpus.dynamics.multibody import bias_forces, mass_matrix, skeleton
from carpus.errors import SpecError
from carpus.spec import CoordinateSpec, HingeSpec, ModelSpec, SegmentSpec


def _balance(model, n=6, seed=1):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-0.6, 0.6, (n, model.n_dof))
    qd = rng.uniform(-3, 3, (n, model.n_dof))
    qdd = rng.uniform(-30, 30, (n, model.n_dof))
    tau = np.einsum("...ij,...j->...i", mass_matrix(model, q), qdd) + bias_forces(model, q, qd)
    # inverse dynamics differentiates the Jacobians numerically (O(h^2)): an independent route
    ref = inverse_dynamics(model, q, qd, qdd, h=1e-5).generalized_forces
    return tau, ref


@pytest.mark.parametrize("name", ["monsabert2018", "yao2012"])
def test_equals_inverse_dynamics(name):
    tau, ref = _balance(carpus.load_model(name))
    # measured 4e-13 (monsabert2018) and 2e-11 (yao2012, finite-difference error) N m
    np.testing.assert_allclose(tau, ref, rtol=0, atol=2e-10 * max(1.0, np.abs(ref).max()))


def test_arm26_equals_inverse_dynamics(opensim_dir):
    tau, ref = _balance(carpus.load_model(str(opensim_dir / "arm26.osim")))
    np.testing.assert_allclose(tau, ref, rtol=0, atol=1e-9 * np.abs(ref).max())  # measured 7e-11


def test_mass_matrix_symmetric_positive(monsabert):
    q = np.deg2rad([[30.0, -10.0], [-60.0, 20.0]])
    mm = mass_matrix(monsabert, q)
    np.testing.assert_array_equal(mm, np.swapaxes(mm, -1, -2))
    assert np.all(np.linalg.eigvalsh(mm) > 0)


def _pendulum(mass=2.0, length=0.3, inertia=0.01, axis=(0.0, 0.0, 1.0)):
    spec = ModelSpec(
        name="pendulum",
        coordinates=[CoordinateSpec(name="theta", range=(-np.pi, np.pi))],
        segments=[SegmentSpec(name="bob", parent=None,
                              hinges=[HingeSpec(coordinate="theta", axis=axis, point=(0, 0, 0))],
                              mass=mass, com=(length, 0.0, 0.0),
                              inertia=((inertia, 0, 0), (0, inertia, 0), (0, 0, inertia)))],
        gravity=(0.0, -9.81, 0.0),
    )
    return carpus.compile(spec)


def test_pendulum_closed_form():
    m, l, i = 2.0, 0.3, 0.01
    model = _pendulum(m, l, i)
    th = np.linspace(-2, 2, 7)[:, None]
    mm = mass_matrix(model, th)[:, 0, 0]
    np.testing.assert_allclose(mm, m * l * l + i, rtol=1e-14)
    # h = -G: gravity moment m g l cos(theta) about +z (theta from the +x axis)
    h = bias_forces(model, th, np.full_like(th, 5.0))[:, 0]
    np.testing.assert_allclose(h, m * 9.81 * l * np.cos(th[:, 0]), rtol=1e-13)


def test_nonlinear_coupler_refused():
    from carpus.geometry.functions import SimmSpline
    spec = carpus.model_spec("monsabert2018")
    hinge = spec.segments[-1].hinges[0]
    hinge.function = SimmSpline(x=(-2.0, 0.0, 1.0, 2.0), y=(-1.0, 0.0, 2.0, 1.0))
    with pytest.raises(SpecError, match="not linear"):
        skeleton(carpus.compile(spec))

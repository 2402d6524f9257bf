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


def test_lumped_rigid_groups_give_the_same_dynamics(opensim_dir):
    """Segments that move rigidly with a parent (locked fingers, welded carpals) lumped
    into one body per moving group: the same mass matrix and bias forces."""
    import warnings

    from carpus.dynamics.multibody import lumped_mass_properties, pose_dynamics

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = carpus.load_model(str(opensim_dir / "wrist_hand_wrist6.osim"))
    sk = skeleton(model)
    free = sk.free
    locked = np.setdiff1d(np.arange(model.n_dof), free)
    q_fixed = np.asarray(model.coordinate_default, dtype=np.float64)
    hoff = sk.hinge_offset + sk.hinge_gradient[:, locked] @ q_fixed[locked]
    geo = (sk.parent, sk.hinge_first, sk.hinge_count, sk.hinge_axis, sk.hinge_point,
           sk.hinge_translation, sk.segment_rotation, sk.segment_offset, hoff,
           np.ascontiguousarray(sk.hinge_gradient[:, free]))
    lumped = lumped_mass_properties(*geo, sk.mass, sk.com, sk.inertia)
    assert (lumped[0] > 0).sum() < (sk.mass > 0).sum()  # 28 bodies -> 11 groups
    assert lumped[0].sum() == pytest.approx(sk.mass.sum(), rel=1e-15)
    n_f, n_seg, n_h = len(free), len(sk.parent), sk.hinge_axis.shape[0]

    def dynamics(mass, com, inertia, q, qd):
        mm, h = np.zeros((n_f, n_f)), np.zeros(n_f)
        pose_dynamics(*geo, mass, com, inertia, np.asarray(model.gravity, float), q, qd,
                      np.zeros(n_h), np.zeros((n_seg, 3, 3)), np.zeros((n_seg, 3)),
                      np.zeros((n_seg, 3, n_f)), np.zeros((n_seg, 3, n_f)), np.zeros((n_h, 3)),
                      np.zeros((n_h, 3)), mm, h)
        return mm, h

    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd = rng.uniform(-0.8, 0.8, n_f), rng.normal(size=n_f)
        (m0, h0), (m1, h1) = dynamics(sk.mass, sk.com, sk.inertia, q, qd), dynamics(*lumped, q, qd)
        # measured <= 6e-16 of the largest entry
        np.testing.assert_allclose(m1, m0, rtol=0, atol=6e-15 * np.abs(m0).max())
        np.testing.assert_allclose(h1, h0, rtol=0, atol=6e-15 * np.abs(h0).max())


def _geometry(model):
    from carpus.dynamics.multibody import lumped_mass_properties

    sk = skeleton(model)
    geo = (sk.parent, sk.hinge_first, sk.hinge_count, sk.hinge_axis, sk.hinge_point,
           sk.hinge_translation, sk.segment_rotation, sk.segment_offset, sk.hinge_offset,
           np.ascontiguousarray(sk.hinge_gradient))
    return geo, lumped_mass_properties(*geo, sk.mass, sk.com, sk.inertia)


def test_constant_mass_matrix_of_rotors_equals_every_pose():
    """Yao 2012's decoupled rotors: the matrix the forward core uses at every pose
    equals the general mass matrix at random poses, and the bias forces vanish."""
    from carpus.dynamics.multibody import constant_mass_matrix
    from carpus.models.yao2012 import Yao2012Parameters
    from carpus.models.yao2012_tremor import yao2012_tremor_model

    model = yao2012_tremor_model(Yao2012Parameters(), "constant")
    geo, lumped = _geometry(model)
    m0 = constant_mass_matrix(*geo, *lumped, np.asarray(model.gravity, float))
    assert m0 is not None
    rng = np.random.default_rng(5)
    q = rng.uniform(-1.5, 1.5, (20, model.n_dof))
    qd = rng.uniform(-20, 20, (20, model.n_dof))
    # measured: identical matrices (difference 0) and h = 0 exactly
    np.testing.assert_allclose(mass_matrix(model, q), np.broadcast_to(m0, (20, 3, 3)),
                               rtol=1e-12, atol=1e-18)
    assert np.abs(bias_forces(model, q, qd)).max() < 1e-15


def test_constant_mass_matrix_refuses_chains_and_off_axis_weight():
    from carpus.dynamics.multibody import constant_mass_matrix

    monsabert = carpus.load_model("monsabert2018")  # two hinges in series
    geo, lumped = _geometry(monsabert)
    assert constant_mass_matrix(*geo, *lumped, np.asarray(monsabert.gravity, float)) is None
    pendulum = _pendulum(2.0, 0.3, 0.01)  # centre of mass 0.3 m off its axis, under gravity
    geo, lumped = _geometry(pendulum)
    assert constant_mass_matrix(*geo, *lumped, np.asarray(pendulum.gravity, float)) is None
    # the same pendulum with gravity along its axis (z): constant, m l^2 + I
    m0 = constant_mass_matrix(*geo, *lumped, np.array([0.0, 0.0, -9.81]))
    assert m0 is not None and m0[0, 0] == pytest.approx(2.0 * 0.3 ** 2 + 0.01, rel=1e-14)

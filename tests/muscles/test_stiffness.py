"""Stiffness (spec 2.7) against finite differences of force."""

from __future__ import annotations

import numpy as np
import pytest
from muscle_helpers import FAMILIES, mtu_grid, wrist_params

import carpus
from carpus.errors import CarpusError
from carpus.muscles import (
    EquilibriumTendonSolver,
    MuscleTendonParameters,
    equilibrium_elastic_tendon,
    joint_stiffness,
    moment_arm_derivative,
    muscle_stiffness,
    rigid_tendon,
)

STATIC = EquilibriumTendonSolver(velocity="zero", force_tolerance=1e-11)


@pytest.mark.parametrize("family", FAMILIES)
def test_rigid_fiber_stiffness_matches_fd(family):
    p = wrist_params(family)
    lmt = mtu_grid(p, 9, 0.75, 1.35) + 1.1e-5
    a = 0.7
    d = 1e-7
    st = rigid_tendon(p, lmt, 0.0, a)
    k = muscle_stiffness(p, st, a, rigid_tendon=True)
    hi = rigid_tendon(p, lmt + d, 0.0, a)
    lo = rigid_tendon(p, lmt - d, 0.0, a)
    km_fd = (hi.fiber_force - lo.fiber_force) / (hi.fiber_length - lo.fiber_length)
    kpar_fd = (hi.tendon_force - lo.tendon_force) / (2 * d)
    scale = p.max_isometric_force / p.optimal_fiber_length
    np.testing.assert_allclose(k.fiber, km_fd, atol=1e-5 * scale.max())
    np.testing.assert_allclose(k.fiber_along_tendon, kpar_fd, atol=1e-5 * scale.max())
    np.testing.assert_array_equal(k.muscle_tendon, k.fiber_along_tendon)
    assert np.all(np.isinf(k.tendon))


@pytest.mark.parametrize("family", FAMILIES)
def test_elastic_mtu_stiffness_matches_fd(family):
    p = wrist_params(family, gamma=0.15)
    lmt = mtu_grid(p, 9, 0.8, 1.3) + 1.1e-5
    a = np.linspace(0.05, 1.0, 9)[:, None]
    d = 1e-6
    st = equilibrium_elastic_tendon(p, lmt, 0.0, a, solver=STATIC)
    k = muscle_stiffness(p, st, a)
    hi = equilibrium_elastic_tendon(p, lmt + d, 0.0, a, solver=STATIC)
    lo = equilibrium_elastic_tendon(p, lmt - d, 0.0, a, solver=STATIC)
    assert st.converged.all() and hi.converged.all() and lo.converged.all()
    kmtu_fd = (hi.tendon_force - lo.tendon_force) / (2 * d)
    kt_fd = (hi.tendon_force - lo.tendon_force) / (hi.tendon_length - lo.tendon_length)
    np.testing.assert_allclose(k.muscle_tendon, kmtu_fd, rtol=1e-4, atol=1e-2)
    np.testing.assert_allclose(k.tendon, kt_fd, rtol=1e-4, atol=1e-2)
    # series springs: the MTU is softer than either element (where both are positive)
    both = (k.tendon > 0) & (k.fiber_along_tendon > 0)
    assert np.all(k.muscle_tendon[both] <= np.minimum(k.tendon, k.fiber_along_tendon)[both])


def test_joint_stiffness_matches_fd(monsabert):
    p = MuscleTendonParameters.from_model(monsabert, curves="thelen2003")
    q0 = np.array([[0.3, 0.1], [-0.4, -0.15]])
    a = 0.3

    def torque(q):
        st = equilibrium_elastic_tendon(p, carpus.length(monsabert, q), 0.0, a, solver=STATIC)
        assert st.converged.all()
        return np.einsum("...ij,...i->...j", carpus.moment_arms(monsabert, q), st.tendon_force)

    st = equilibrium_elastic_tendon(p, carpus.length(monsabert, q0), 0.0, a, solver=STATIC)
    kmtu = muscle_stiffness(p, st, a).muscle_tendon
    r = carpus.moment_arms(monsabert, q0)
    drdq = moment_arm_derivative(monsabert, q0)
    kj = joint_stiffness(r, drdq, kmtu, st.tendon_force)
    assert kj.shape == (2, 2, 2)
    h = 1e-5
    fd = np.stack([-(torque(q0 + h * e) - torque(q0 - h * e)) / (2 * h) for e in np.eye(2)],
                  axis=-1)
    np.testing.assert_allclose(kj, fd, rtol=1e-4, atol=1e-4 * np.abs(fd).max())
    # without the moment-arm-derivative term the agreement is lost
    k0 = joint_stiffness(r, np.zeros_like(drdq), kmtu, st.tendon_force)
    assert np.abs(k0 - fd).max() > 1e-2 * np.abs(fd).max()


def test_moment_arm_derivative_shape_and_symmetry(monsabert):
    q = np.deg2rad([[20.0, 5.0]])
    d = moment_arm_derivative(monsabert, q)
    assert d.shape == (1, monsabert.n_muscles, 2, 2)
    # r = -dL/dq, so dr_j/dq_k = -d2L/dq_j dq_k is symmetric in (j, k)
    np.testing.assert_allclose(d, np.swapaxes(d, -1, -2), atol=1e-4)
    with pytest.raises(CarpusError, match="step must be > 0"):
        moment_arm_derivative(monsabert, q, step=0.0)


def test_joint_stiffness_shape_check():
    with pytest.raises(CarpusError, match="dr_dq must have shape"):
        joint_stiffness(np.zeros((3, 2)), np.zeros((3, 2)), np.zeros(3), np.zeros(3))

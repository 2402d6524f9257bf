"""Generalized gravity forces: potential-energy gradient, Yao's pendulum form and postures."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import two_link_spec

import carpus
from carpus.dynamics import POSTURES, gravity_moments, gravity_potential, gravity_vector
from carpus.errors import SpecError
from carpus.models.monsabert2018 import _landmarks, radius_frame
from carpus.spec import CoordinateSpec, HingeSpec, ModelSpec, SegmentSpec

M, D, G = 0.4453, 0.086, 9.81  # Yao 2012 Table 1


def pendulum():
    """Yao's hand as one pendulum: hinge about -z, CoM at d on +x, gravity along -y."""
    return carpus.compile(ModelSpec(
        name="pendulum",
        coordinates=[CoordinateSpec("deviation")],
        segments=[SegmentSpec("forearm"),
                  SegmentSpec("hand", "forearm", [HingeSpec("deviation", (0.0, 0.0, -1.0))],
                              mass=M, com=(D, 0.0, 0.0))],
        gravity=(0.0, -G, 0.0),
    ))


def test_one_hinge_pendulum_gives_yaos_m_g_d_cos_theta():
    model = pendulum()
    theta = np.deg2rad(np.linspace(-60, 60, 13))
    tau = gravity_moments(model, theta[:, None])
    np.testing.assert_allclose(tau[:, 0], M * G * D * np.cos(theta), rtol=1e-13)
    # "gravity produces a positive angle" at neutral
    assert tau[6, 0] == pytest.approx(M * G * D)


def fd_gradient(model, q, gravity, h=1e-6):
    grad = np.empty(q.shape)
    for j in range(q.shape[-1]):
        dq = np.zeros(q.shape[-1])
        dq[j] = h
        up = gravity_potential(model, q + dq, gravity)
        down = gravity_potential(model, q - dq, gravity)
        grad[..., j] = (up - down) / (2 * h)
    return grad


@pytest.mark.parametrize("posture", ["palm-down", "thumb-up", (1.0, -3.0, 2.0)])
def test_monsabert_moments_are_minus_the_potential_gradient(monsabert, posture):
    rng = np.random.default_rng(2)
    q = rng.uniform(-1.0, 1.0, (6, 2))
    np.testing.assert_allclose(gravity_moments(monsabert, q, posture),
                               -fd_gradient(monsabert, q, posture), atol=1e-9)


def test_chain_with_coupled_and_oblique_hinges_matches_the_potential_gradient():
    spec = two_link_spec()
    spec.segments[1].mass, spec.segments[1].com = 0.2, (0.003, -0.01, 0.004)
    spec.segments[2].mass, spec.segments[2].com = 0.5, (0.01, -0.06, -0.005)
    spec.gravity = (2.0, -9.0, 3.0)
    model = carpus.compile(spec)
    q = np.random.default_rng(4).uniform(-1, 1, (2, 3, 3))
    tau = gravity_moments(model, q)
    assert tau.shape == (2, 3, 3)
    np.testing.assert_allclose(tau, -fd_gradient(model, q, None), atol=1e-9)
    np.testing.assert_array_equal(tau[..., 2], 0.0)  # "extra" moves nothing


def test_postures_of_monsabert2018(monsabert):
    assert POSTURES == ("palm-down", "thumb-up")
    np.testing.assert_array_equal(gravity_vector(monsabert, "palm-down"), monsabert.gravity)
    np.testing.assert_array_equal(gravity_vector(monsabert), monsabert.gravity)
    z_r = radius_frame(_landmarks())[2]
    np.testing.assert_allclose(gravity_vector(monsabert, "thumb-up"), 9.81 * z_r, rtol=1e-14)
    zero = np.zeros(2)
    palm = gravity_moments(monsabert, zero, "palm-down")
    thumb = gravity_moments(monsabert, zero, "thumb-up")
    fe, rud = monsabert.coordinate("flexion"), monsabert.coordinate("deviation")
    assert palm[fe] > 0.3  # palm down: the hand falls into flexion
    assert thumb[rud] > 0.3  # thumb up: gravity deviates ulnarly (+), as in Yao 2012
    assert abs(thumb[fe]) < 0.1 * thumb[rud] and abs(palm[rud]) < 0.1 * palm[fe]


def test_moments_are_linear_in_gravity(monsabert):
    q = np.deg2rad([[20.0, -10.0], [0.0, 15.0]])
    g = np.array([0.3, -2.0, 5.0])
    np.testing.assert_allclose(gravity_moments(monsabert, q, 2 * g),
                               2 * gravity_moments(monsabert, q, g))
    np.testing.assert_array_equal(gravity_moments(monsabert, q, np.zeros(3)), 0.0)


def test_bad_gravity_input_raises(monsabert):
    with pytest.raises(SpecError, match="unknown posture 'upside-down'"):
        gravity_moments(monsabert, np.zeros(2), "upside-down")
    with pytest.raises(SpecError, match="unknown posture 'thumb-up' for model 'pendulum'; its "
                       r"postures: palm-down \(model.gravity\)"):
        gravity_vector(pendulum(), "thumb-up")
    with pytest.raises(SpecError, match="unknown posture 'upside-down' for model 'monsabert2018'; "
                       "its postures: palm-down, thumb-up, or give"):
        gravity_vector(monsabert, "upside-down")
    with pytest.raises(SpecError, match="3-vector"):
        gravity_vector(monsabert, (1.0, 2.0))
    with pytest.raises(SpecError, match="3-vector"):
        gravity_vector(monsabert, (np.nan, 0.0, 0.0))
    with pytest.raises(SpecError, match="shape"):
        gravity_moments(monsabert, np.zeros(3))

"""Inverse dynamics against the closed-form equations of a planar double pendulum."""

from __future__ import annotations

import numpy as np
import pytest

import carpus
from carpus.dynamics.inverse import inverse_dynamics
from carpus.spec import CoordinateSpec, HingeSpec, ModelSpec, SegmentSpec

L1, C1, C2, M1, M2, I1, I2, G = 0.3, 0.12, 0.1, 1.5, 0.8, 0.02, 0.01, 9.81


def pendulum():
    z = (0.0, 0.0, 1.0)
    inertia = lambda i: ((i, 0.0, 0.0), (0.0, i, 0.0), (0.0, 0.0, i))  # noqa: E731
    return carpus.compile(ModelSpec(
        name="double_pendulum",
        coordinates=[CoordinateSpec("q1"), CoordinateSpec("q2")],
        segments=[
            SegmentSpec("upper", None, [HingeSpec("q1", z)], mass=M1, com=(C1, 0.0, 0.0), inertia=inertia(I1)),
            SegmentSpec("lower", "upper", [HingeSpec("q2", z, (L1, 0.0, 0.0))], mass=M2,
                        com=(L1 + C2, 0.0, 0.0), inertia=inertia(I2)),
        ],
        gravity=(0.0, -G, 0.0),
    ))


def closed_form(q, qd, qdd):
    q1, q2 = q[..., 0], q[..., 1]
    c2, s2 = np.cos(q2), np.sin(q2)
    m11 = I1 + I2 + M1 * C1**2 + M2 * (L1**2 + C2**2 + 2 * L1 * C2 * c2)
    m12 = I2 + M2 * (C2**2 + L1 * C2 * c2)
    m22 = I2 + M2 * C2**2
    h = M2 * L1 * C2 * s2
    tau1 = m11 * qdd[..., 0] + m12 * qdd[..., 1] - h * (2 * qd[..., 0] * qd[..., 1] + qd[..., 1] ** 2)
    tau2 = m12 * qdd[..., 0] + m22 * qdd[..., 1] + h * qd[..., 0] ** 2
    g1 = (M1 * C1 + M2 * L1) * G * np.cos(q1) + M2 * C2 * G * np.cos(q1 + q2)
    g2 = M2 * C2 * G * np.cos(q1 + q2)
    return np.stack([tau1 + g1, tau2 + g2], axis=-1)


def test_matches_the_closed_form_mass_coriolis_and_gravity_terms():
    rng = np.random.default_rng(0)
    q, qd, qdd = (rng.uniform(-2, 2, (4, 5, 2)) for _ in range(3))
    tau = inverse_dynamics(pendulum(), q, qd, qdd).generalized_forces
    np.testing.assert_allclose(tau, closed_form(q, qd, qdd), rtol=0, atol=1e-8)


def test_non_finite_coordinates_are_refused():
    model = pendulum()
    with pytest.raises(carpus.SpecError, match=r"q\[1\] \(q2\) is not finite: nan"):
        carpus.kinematics(model, np.array([0.0, np.nan]))
    with pytest.raises(carpus.SpecError, match="q must be numeric"):
        carpus.kinematics(model, ["a", "b"])

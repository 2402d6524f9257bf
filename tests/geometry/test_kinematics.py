"""Segment poses against scipy rotations, and Jacobians against finite differences."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

import carpus
from carpus.geometry.kinematics import axis_rotation, kinematics, point_jacobians, point_positions

from helpers import random_poses, two_link


def rotate_about(x, axis, point, angle):
    axis = np.asarray(axis) / np.linalg.norm(axis)
    return Rotation.from_rotvec(angle * axis).apply(x - point) + point


def test_axis_rotation_matches_scipy():
    axis = np.array([0.3, -0.5, 0.81])
    axis /= np.linalg.norm(axis)
    angles = np.linspace(-3, 3, 13)
    expected = Rotation.from_rotvec(angles[:, None] * axis).as_matrix()
    np.testing.assert_allclose(axis_rotation(axis, angles), expected, atol=1e-14)


def test_monsabert_hand_points_follow_fe_then_rud_hinges(monsabert):
    spec = carpus.model_spec("monsabert2018")
    fe, rud = spec.segments[1].hinges
    x = monsabert.marker_position[monsabert.marker("MC3h")]
    for q in np.deg2rad([[40.0, 10.0], [-60.0, -20.0], [15.0, 30.0]]):
        # Product of exponentials: the distal (RUD) hinge acts first, in the reference frame.
        expected = rotate_about(rotate_about(x, rud.axis, rud.point, q[1]), fe.axis, fe.point, q[0])
        got = carpus.marker_positions(monsabert, q)[monsabert.marker("MC3h")]
        np.testing.assert_allclose(got, expected, atol=1e-14)


def test_fe_and_rud_axes_are_81_6_degrees_apart(monsabert):
    a, b = monsabert.hinge_axis
    angle = np.degrees(np.arccos(abs(a @ b)))
    assert abs(angle - 81.6) < 0.1


def test_hinge_order_is_configurable_and_matters():
    default = carpus.load_model("monsabert2018")
    swapped = carpus.load_model("monsabert2018", hinge_order=("deviation", "flexion"))
    q = np.deg2rad([50.0, 20.0])
    assert not np.allclose(carpus.length(default, q), carpus.length(swapped, q))
    q0 = np.deg2rad([50.0, 0.0])
    np.testing.assert_allclose(carpus.length(default, q0), carpus.length(swapped, q0), atol=1e-15)


def test_point_jacobians_match_finite_differences():
    model = two_link()
    q = random_poses(50, model.n_dof, seed=11)
    seg = np.array([1, 2, 2])
    local = np.array([[0.01, -0.02, 0.003], [0.0, -0.05, 0.01], [0.02, 0.01, -0.01]])
    kin = kinematics(model, q)
    jac = point_jacobians(kin, seg, point_positions(kin, seg, local))
    h = 1e-6
    for j in range(model.n_dof):
        dq = np.zeros(model.n_dof)
        dq[j] = h
        plus = point_positions(kinematics(model, q + dq), seg, local)
        minus = point_positions(kinematics(model, q - dq), seg, local)
        np.testing.assert_allclose(jac[..., j], (plus - minus) / (2 * h), atol=1e-10)


def test_rotations_stay_orthonormal_and_reference_pose_is_identity(monsabert):
    kin = kinematics(monsabert, np.zeros(2))
    np.testing.assert_allclose(kin.rotation, np.broadcast_to(np.eye(3), (2, 3, 3)), atol=1e-15)
    rot, _ = carpus.segment_poses(monsabert, random_poses(20, 2, seed=3))
    np.testing.assert_allclose(rot @ np.swapaxes(rot, -1, -2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-13)

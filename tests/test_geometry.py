"""Quaternion helpers of lfud.geometry (scalar-last): the one Hamilton product, conjugate, rotation vector."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from lfud.geometry import quat_conjugate, quat_multiply, quat_to_rotvec


def test_quaternion_product_broadcasts_and_composes_rotations():
    rng = np.random.default_rng(0)
    a = Rotation.random(random_state=rng).as_quat()
    b = Rotation.random(30, random_state=rng).as_quat()
    one_with_many = quat_multiply(a, b)  # (4,) with (N, 4), as replay maps plan quaternions out of a frame
    np.testing.assert_array_equal(one_with_many, quat_multiply(np.broadcast_to(a, b.shape), b))
    np.testing.assert_array_equal(one_with_many, np.array([quat_multiply(a, row) for row in b]))
    reference = (Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat()
    np.testing.assert_allclose(one_with_many * np.sign(np.sum(one_with_many * reference, axis=1))[:, None], reference, atol=1e-12)


def test_conjugate_inverts_and_rotation_vector_matches_scipy_for_both_signs():
    rng = np.random.default_rng(1)
    q = Rotation.random(20, random_state=rng).as_quat()
    np.testing.assert_allclose(quat_multiply(q, quat_conjugate(q)), np.tile([0.0, 0.0, 0.0, 1.0], (20, 1)), atol=1e-15)
    rotvec = Rotation.from_quat(q).as_rotvec()
    np.testing.assert_allclose(quat_to_rotvec(q), rotvec, atol=1e-12)
    np.testing.assert_allclose(quat_to_rotvec(-q), rotvec, atol=1e-12)  # q and -q: the same, shortest rotation
    np.testing.assert_array_equal(quat_to_rotvec(np.array([0.0, 0.0, 0.0, 1.0])), np.zeros(3))

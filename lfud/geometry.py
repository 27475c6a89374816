"""Pose and quaternion helpers shared by every stage.

Conventions: a pose is a 7-vector ``(x, y, z, qx, qy, qz, qw)`` (metres, unit quaternion in
scalar-last order, as scipy and ROS use); arrays of poses have shape ``(..., 7)``.
MuJoCo stores quaternions scalar-first ``(w, x, y, z)``: convert with :func:`wxyz_to_xyzw`
and :func:`xyzw_to_wxyz` at that boundary only.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """``(..., 4)`` scalar-first quaternions to scalar-last."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    """``(..., 4)`` scalar-last quaternions to scalar-first."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def normalize_quaternions(q: np.ndarray) -> np.ndarray:
    """``(..., 4)`` quaternions scaled to unit norm."""
    q = np.asarray(q, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def make_quaternions_continuous(q: np.ndarray) -> np.ndarray:
    """Flip signs along a ``(T, 4)`` quaternion series so neighbours never jump between q and -q.

    Each sample takes the sign that puts it closest (Euclidean) to the previous, already
    corrected, sample; the first sample keeps its sign.
    """
    q = np.array(q, dtype=np.float64, copy=True)
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f"expected (T, 4) quaternions, got shape {q.shape}")
    # Flip where the dot product with the predecessor is negative; a running parity makes the
    # flips cumulative without a Python loop.
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    flips = np.concatenate([[False], dots < 0])
    sign = np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)
    return q * sign[:, None]


def pose_to_matrix(pose: np.ndarray) -> np.ndarray:
    """``(..., 7)`` poses to ``(..., 4, 4)`` homogeneous transforms."""
    pose = np.asarray(pose, dtype=np.float64)
    out = np.zeros(pose.shape[:-1] + (4, 4))
    out[..., :3, :3] = Rotation.from_quat(pose[..., 3:].reshape(-1, 4)).as_matrix().reshape(pose.shape[:-1] + (3, 3))
    out[..., :3, 3] = pose[..., :3]
    out[..., 3, 3] = 1.0
    return out


def matrix_to_pose(matrix: np.ndarray) -> np.ndarray:
    """``(..., 4, 4)`` homogeneous transforms to ``(..., 7)`` poses (quaternion with w >= 0)."""
    matrix = np.asarray(matrix, dtype=np.float64)
    q = Rotation.from_matrix(matrix[..., :3, :3].reshape(-1, 3, 3)).as_quat(canonical=True)
    return np.concatenate([matrix[..., :3, 3], q.reshape(matrix.shape[:-2] + (4,))], axis=-1)


def compose_poses(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a ∘ b``: the pose ``b`` (given in frame ``a``) expressed in ``a``'s parent frame."""
    return matrix_to_pose(pose_to_matrix(a) @ pose_to_matrix(b))


def invert_pose(pose: np.ndarray) -> np.ndarray:
    """Inverse transform of ``(..., 7)`` poses."""
    return matrix_to_pose(np.linalg.inv(pose_to_matrix(pose)))


def relative_pose(frame: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """``pose`` (in the parent frame) expressed in ``frame``: ``frame⁻¹ ∘ pose``."""
    return compose_poses(invert_pose(frame), pose)


def transform_points(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply the pose ``(7,)`` to ``(N, 3)`` points: ``R p + t``."""
    m = pose_to_matrix(pose)
    return np.asarray(points, dtype=np.float64) @ m[:3, :3].T + m[:3, 3]


def quaternion_angle(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Rotation angle (rad) between ``(..., 4)`` quaternions, sign-invariant."""
    d = np.abs(np.sum(normalize_quaternions(q1) * normalize_quaternions(q2), axis=-1))
    return 2.0 * np.arccos(np.clip(d, 0.0, 1.0))


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ∗ b`` of ``(..., 4)`` scalar-last quaternions (or quaternion derivatives), broadcast
    against each other (e.g. one ``(4,)`` with ``(N, 4)``)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    return np.concatenate([aw * bv + bw * av + np.cross(av, bv), aw * bw - np.sum(av * bv, axis=-1, keepdims=True)], axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (inverse for unit quaternions) of ``(..., 4)`` scalar-last quaternions."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """``2 log(q)``: rotation vector (axis · angle, rad) of ``(..., 4)`` unit quaternions, shortest way."""
    q = np.asarray(q, dtype=np.float64)
    q = np.where(q[..., 3:] < 0, -q, q)
    vn = np.linalg.norm(q[..., :3], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(vn, q[..., 3:])
    # angle / sin(angle/2) → 2 as vn → 0; vn = sin(angle/2).
    scale = np.where(vn > 1e-12, angle / np.maximum(vn, 1e-300), 2.0)
    return q[..., :3] * scale

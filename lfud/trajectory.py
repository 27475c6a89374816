"""Pure trajectory functions of replay (:mod:`lfud.replay`): no robot, no library, only arrays.

* :func:`plan_in_torso`: a Cartesian plan made in an object's frame, expressed in the torso frame;
* :func:`failure_runs`, :func:`bridge_gaps`: runs of failed IK waypoints, and the short ones bridged
  by linear interpolation in joint space (Niekum's ``fillInIKMissGaps``);
* :func:`retime_for_velocity_limits`: knot times that keep every joint within its velocity limit
  (Niekum's ``modifyForJointLimits``);
* :func:`spline_trajectory`: a clamped cubic spline through the joint waypoints, sampled at the
  control rate within the velocity limits;
* :func:`fill_nan_forward`: a gripper command series without gaps.

Conventions: poses ``(x, y, z, qx, qy, qz, qw)``, metres, scalar-last quaternions; joint angles
(rad); time in seconds.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicSpline

from lfud.geometry import compose_poses, pose_to_matrix, quat_multiply
from lfud.policy import Plan


def plan_in_torso(local: Plan, frame: np.ndarray, start: np.ndarray) -> Plan:
    """A plan made in the coordinates of ``frame`` ``(7,)`` (torso-frame pose), expressed in the torso frame.

    Poses are composed with the frame; the quaternions are made sign-continuous, the first in the
    hemisphere of ``start`` ``(7,)`` (the torso-frame start pose the plan was made from).
    Velocities are mapped exactly (the frame is fixed): ``R v`` for positions, ``q_F ∗ q̇`` for
    the quaternion components.
    """
    poses = compose_poses(frame, local.poses)
    velocities = np.concatenate([local.velocities[:, :3] @ pose_to_matrix(frame)[:3, :3].T,
                                 quat_multiply(frame[3:], local.velocities[:, 3:])], axis=1)
    # compose_poses returns w >= 0; the exact image q_F ∗ q has a known sign, restore it.
    exact = quat_multiply(frame[3:], local.poses[:, 3:])
    flip = np.sum(exact * poses[:, 3:], axis=1) < 0
    poses[flip, 3:] *= -1
    if poses[0, 3:] @ np.asarray(start, dtype=np.float64)[3:] < 0:
        poses[:, 3:] *= -1
        velocities[:, 3:] *= -1
    return Plan(times=local.times.copy(), poses=poses, velocities=velocities, gripper=None if local.gripper is None else local.gripper.copy(),
                at_goal=local.at_goal)


def failure_runs(converged: np.ndarray) -> list[tuple[int, int]]:
    """``(first, last)`` index pairs (inclusive) of the maximal runs of ``False`` in ``(N,)`` bool."""
    bad = ~np.asarray(converged, dtype=bool)
    if not bad.any():
        return []
    edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), (np.flatnonzero(edges == -1) - 1).tolist()))


def bridge_gaps(q: np.ndarray, converged: np.ndarray, q_before: np.ndarray, max_gap: int) -> tuple[np.ndarray, int, tuple[int, int] | None]:
    """Fill short runs of failed IK waypoints by linear interpolation in joint space.

    Args:
        q: ``(N, 7)`` joint solutions (rows of failed waypoints are ignored).
        converged: ``(N,)`` bool.
        q_before: ``(7,)`` the solved configuration just before ``q[0]`` (the left neighbour of a
            run starting at 0).
        max_gap: longest run (waypoints) that may be bridged.
    Returns:
        ``(q_filled (N, 7), bridged count, first unbridgeable run or None)``. A run is
        unbridgeable if longer than ``max_gap`` or if it reaches the last waypoint (no right
        neighbour); rows of an unbridgeable run are left as given.
    """
    q = np.array(q, dtype=np.float64, copy=True)
    n = q.shape[0]
    bridged = 0
    for first, last in failure_runs(converged):
        length = last - first + 1
        if length > max_gap or last == n - 1:
            return q, bridged, (first, last)
        left = q_before if first == 0 else q[first - 1]
        right = q[last + 1]
        w = (np.arange(1, length + 1) / (length + 1))[:, None]
        q[first : last + 1] = (1.0 - w) * left + w * right
        bridged += length
    return q, bridged, None


def retime_for_velocity_limits(q: np.ndarray, dt: float | np.ndarray, velocity_limits: np.ndarray) -> np.ndarray:
    """Knot times ``(N,)`` for joint waypoints ``(N, 7)`` nominally ``dt`` apart, slowed where needed.

    Interval ``i`` lasts ``max(dt_i, max_j |q[i+1, j] - q[i, j]| / velocity_limits[j])``: no joint
    exceeds its limit on the straight line between waypoints, and intervals within the limits
    keep their nominal duration. ``dt`` is a scalar or ``(N - 1,)`` per interval (s);
    ``times[0] = 0``.
    """
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(velocity_limits, dtype=np.float64)
    if q.ndim != 2 or v.shape != (q.shape[1],) or not np.all(v > 0):
        raise ValueError(f"need q (N, J) and positive velocity_limits (J,), got {q.shape} and {v.shape}")
    dt = np.broadcast_to(np.asarray(dt, dtype=np.float64), (max(q.shape[0] - 1, 0),))
    if not np.all(dt > 0):
        raise ValueError(f"dt must be > 0 s, got {dt}")
    need = np.max(np.abs(np.diff(q, axis=0)) / v, axis=1) if q.shape[0] > 1 else np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(np.maximum(dt, need))])


def spline_trajectory(
    times: np.ndarray,
    q: np.ndarray,
    rate_hz: float,
    velocity_limits: np.ndarray,
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
    max_rounds: int = 20,
) -> tuple[np.ndarray, np.ndarray]:
    """Sample a clamped cubic spline through joint waypoints at ``rate_hz``, within velocity limits.

    Args:
        times: ``(N,)`` increasing knot times (s), ``times[0] = 0`` (the current state).
        q: ``(N, J)`` joint waypoints (rad); ``q[0]`` is where the robot is now.
        rate_hz: control rate (Hz).
        velocity_limits: ``(J,)`` rad/s the sampled commands must respect (step / period).
        lower, upper: ``(J,)`` joint limits the samples are clipped to (optional).
        max_rounds: stretching rounds before giving up.
    Returns:
        ``(samples (M, J), knot_times (N,))``: commands at ``1/rate_hz, 2/rate_hz, ...`` up to
        the last knot (the last sample is exactly ``q[-1]``; ``t = 0`` is not included), and the
        knot times after stretching.
    Raises:
        RuntimeError: the limits still failed after ``max_rounds`` (should not happen).
    """
    times = np.asarray(times, dtype=np.float64).copy()
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(velocity_limits, dtype=np.float64)
    period = 1.0 / rate_hz
    if q.shape[0] == 1:
        return q.copy(), times
    for _ in range(max_rounds):
        spline = CubicSpline(times, q, bc_type="clamped")
        n = int(math.ceil(times[-1] / period - 1e-9))
        t = np.minimum(np.arange(1, n + 1) * period, times[-1])
        samples = spline(t)
        samples[-1] = q[-1]
        if lower is not None:
            samples = np.clip(samples, lower, upper)
        steps = np.diff(np.vstack([q[:1], samples]), axis=0)
        dts = np.diff(np.concatenate([[0.0], t]))
        ratio = np.max(np.abs(steps) / (v * np.maximum(dts, 1e-12)[:, None]), axis=1)
        # Steps shorter than a period (the final one) are held to the limit over a full period.
        ratio = np.where(dts < period - 1e-9, np.max(np.abs(steps) / (v * period), axis=1), ratio)
        if np.all(ratio <= 1.0 + 1e-9):
            return samples, times
        # Stretch every knot interval that contains a violating sample by its worst ratio.
        stretch = np.ones(times.size - 1)
        interval = np.clip(np.searchsorted(times, t, side="left") - 1, 0, times.size - 2)
        np.maximum.at(stretch, interval[ratio > 1.0], ratio[ratio > 1.0] * 1.05)
        times = np.concatenate([[0.0], np.cumsum(np.diff(times) * stretch)])
    raise RuntimeError(f"could not time the trajectory within the velocity limits in {max_rounds} rounds")


def fill_nan_forward(values: np.ndarray) -> np.ndarray:
    """Replace NaN entries by the last finite value before them (the first finite one at the start; 1.0 if none)."""
    values = np.array(values, dtype=np.float64, copy=True)
    finite = np.isfinite(values)
    if not finite.any():
        return np.ones_like(values)
    idx = np.where(finite, np.arange(values.size), 0)
    np.maximum.accumulate(idx, out=idx)
    out = values[idx]
    first = int(np.argmax(finite))
    out[:first] = values[first]
    return out

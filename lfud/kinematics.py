"""Kinematics of a robot's arm, built from its description: forward kinematics, Jacobian and inverse kinematics.

The chain runs from the description's ``base_link`` (the frame every pose is expressed in) to its
``tool_link`` through its arm joints (:class:`lfud.robot.RobotDescription`), read from its URDF or MJCF.
Forward kinematics and the Jacobian come from pytorch-kinematics (float64); inverse kinematics is our own
damped least squares on that Jacobian (see :meth:`ArmKinematics.inverse` for why), the one IK solver of
the project, with a rotation weight for arms of fewer than 6 joints.

Every workaround pytorch-kinematics 0.10.0 needs lives here (environment.md §4.1): its URDF parser cannot
read some ``<transmission>`` elements (stripped), prints "Unknown tag" noise (silenced), reports continuous
joints' limits as ``(0, 0)`` (replaced by :data:`lfud.robot.CONTINUOUS_JOINT_LIMIT`), and cannot walk an
MJCF from the world past free joints (the chain is rooted at the base body).

Conventions: joint angles in rad in the description's joint order; poses are 7-vectors
``(x, y, z, qx, qy, qz, qw)`` in metres with a unit quaternion (scalar last, ``w >= 0``) in the base
frame; Jacobian rows are ``(vx, vy, vz, wx, wy, wz)``: linear velocity of the tool frame origin (m/rad)
and angular velocity (rad/rad), both in the base frame.
"""

from __future__ import annotations

import contextlib
import functools
import io
import math
import re
from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from lfud.geometry import matrix_to_pose, pose_to_matrix
from lfud.robot import CONTINUOUS_JOINT_LIMIT, RobotDescription, load_description


@dataclass(frozen=True)
class IKResult:
    """Outcome of one inverse-kinematics problem.

    Attributes:
        q: ``(7,)`` joint angles (rad); the best found, also when not converged.
        converged: whether both position and rotation errors are within tolerance.
        position_error: distance (m) between the reached and the target tool position.
        rotation_error: angle (rad) of the rotation between reached and target orientation.
        iterations: damped-least-squares iterations spent (over all attempts).
    """

    q: np.ndarray
    converged: bool
    position_error: float
    rotation_error: float
    iterations: int


@dataclass(frozen=True)
class IKPathResult:
    """Outcome of inverse kinematics along a path of ``N`` waypoints.

    Attributes:
        q: ``(N, 7)`` joint angles (rad); rows of unconverged waypoints hold the best attempt.
        converged: ``(N,)`` bool, per waypoint.
        position_error: ``(N,)`` m.
        rotation_error: ``(N,)`` rad.
        iterations: ``(N,)`` int.
    """

    q: np.ndarray
    converged: np.ndarray
    position_error: np.ndarray
    rotation_error: np.ndarray
    iterations: np.ndarray

    @property
    def all_converged(self) -> bool:
        return bool(np.all(self.converged))

    def max_joint_step(self) -> float:
        """Largest change (rad) of any joint between consecutive waypoints (0 for N < 2)."""
        if self.q.shape[0] < 2:
            return 0.0
        return float(np.max(np.abs(np.diff(self.q, axis=0))))


def _rotation_error_vectors(target_rot: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """``(B, 3)`` rotation vectors (rad, base frame) of ``target_rot · rotᵀ`` for ``(B, 3, 3)`` inputs.

    This is the angular displacement that turns ``rot`` into ``target_rot``, the quantity the
    angular rows of the Jacobian map joint steps to.
    """
    return Rotation.from_matrix(target_rot @ np.swapaxes(rot, -1, -2)).as_rotvec()


class ArmKinematics:
    """Forward kinematics, Jacobian and inverse kinematics of a robot's arm, built from its description.

    Building parses the kinematic source (about 0.1–0.3 s); use :func:`kinematics_of` for a shared instance.

    Args:
        robot: the :class:`~lfud.robot.RobotDescription` (or the name of a shipped one).
        pos_tolerance: IK position tolerance (m).
        rot_tolerance: IK rotation tolerance (rad).
        max_iterations: IK iterations per attempt.
        damping: constant part ``λ₀²`` of the damped-least-squares regulariser.
        error_damping: Levenberg–Marquardt part: ``λ² = λ₀² + error_damping · |e|²``, so large
            errors take short, stable steps and small ones converge fast.
        max_step: largest change (rad) of any joint in one iteration, keeping warm starts local.
        rotation_weight: weight (m/rad) of the rotation error against the position error in the least
            squares: 1 for an arm that can reach any pose; less for an arm with fewer than 6 joints, which
            cannot, so that IK reaches the position and comes as close to the orientation as it can.
        require_orientation: a solution must be within ``rot_tolerance`` of the target orientation too
            (``False`` for an arm with fewer than 6 joints: only the position must converge).
    """

    def __init__(
        self,
        robot: RobotDescription | str,
        *,
        pos_tolerance: float = 1e-4,
        rot_tolerance: float = 1e-3,
        max_iterations: int = 100,
        damping: float = 1e-6,
        error_damping: float = 0.1,
        max_step: float = 0.5,
        rotation_weight: float = 1.0,
        require_orientation: bool = True,
    ) -> None:
        for name, value in (("pos_tolerance", pos_tolerance), ("rot_tolerance", rot_tolerance), ("max_step", max_step)):
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value}")
        if max_iterations < 1:
            raise ValueError(f"max_iterations must be >= 1, got {max_iterations}")
        if not rotation_weight >= 0:
            raise ValueError(f"rotation_weight must be >= 0, got {rotation_weight}")
        if damping < 0 or error_damping < 0:
            raise ValueError(f"damping and error_damping must be >= 0, got {damping}, {error_damping}")
        self.pos_tolerance = float(pos_tolerance)
        self.rot_tolerance = float(rot_tolerance)
        self.max_iterations = int(max_iterations)
        self.damping = float(damping)
        self.error_damping = float(error_damping)
        self.max_step = float(max_step)

        self.rotation_weight = float(rotation_weight)
        self.require_orientation = bool(require_orientation)
        self.robot = robot if isinstance(robot, RobotDescription) else load_description(str(robot))
        self.joint_names = self.robot.joint_names
        self.chain = _serial_chain(self.robot).to(dtype=torch.float64)
        names = tuple(self.chain.get_joint_parameter_names())
        if names != self.joint_names:
            raise RuntimeError(f"robot {self.robot.name!r}: the chain {self.robot.base_link} -> {self.robot.tool_link} of "
                               f"{self.robot.source.name} has the joints {names}, but its description lists {self.joint_names}")
        limits = self.robot.joint_limits()
        self._lower = np.array([j.lower for j in limits])
        self._upper = np.array([j.upper for j in limits])
        self._velocity = np.array([j.velocity for j in limits])
        self._continuous = np.array([j.continuous for j in limits])
        # pytorch-kinematics reads (0, 0) for continuous joints; keep its copy consistent with ours
        # so nothing that reads chain.low/high (its own IK, clamp) pins those joints at 0.
        self.chain.low = torch.as_tensor(self._lower, dtype=torch.float64)
        self.chain.high = torch.as_tensor(self._upper, dtype=torch.float64)

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    # ------------------------------------------------------------------ limits
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower (7,), upper (7,))`` position limits (rad); continuous joints get ±:data:`CONTINUOUS_JOINT_LIMIT`."""
        return self._lower.copy(), self._upper.copy()

    def velocity_limits(self) -> np.ndarray:
        """``(7,)`` velocity limits (rad/s) from the URDF."""
        return self._velocity.copy()

    @property
    def continuous_joints(self) -> np.ndarray:
        """``(7,)`` bool: which joints are continuous (unbounded rotation)."""
        return self._continuous.copy()

    def within_limits(self, q: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
        """``(...,)`` bool: whether every joint of ``(..., 7)`` configurations is within its limits."""
        q = self._check_q(q)
        return np.all((q >= self._lower - tolerance) & (q <= self._upper + tolerance), axis=-1)

    def sample_configurations(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``(n, 7)`` configurations drawn uniformly within the limits (continuous joints in ±π)."""
        lower = np.where(self._continuous, -math.pi, self._lower)
        upper = np.where(self._continuous, math.pi, self._upper)
        return rng.uniform(lower, upper, size=(n, self.num_joints))

    # -------------------------------------------------------------- FK and J
    def forward(self, q: np.ndarray) -> np.ndarray:
        """Tool poses ``(..., 7)`` for configurations ``(..., 7)`` (rad)."""
        q = self._check_q(q)
        flat = q.reshape(-1, self.num_joints)
        with torch.no_grad():
            matrices = self.chain.forward_kinematics(torch.from_numpy(flat)).get_matrix().numpy()
        return matrix_to_pose(matrices).reshape(q.shape[:-1] + (7,))

    def forward_matrix(self, q: np.ndarray) -> np.ndarray:
        """Tool transforms ``(..., 4, 4)`` for configurations ``(..., 7)`` (rad)."""
        q = self._check_q(q)
        flat = q.reshape(-1, self.num_joints)
        with torch.no_grad():
            matrices = self.chain.forward_kinematics(torch.from_numpy(flat)).get_matrix().numpy()
        return matrices.reshape(q.shape[:-1] + (4, 4))

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobians ``(..., 6, 7)`` of the tool frame origin, in the base frame."""
        q = self._check_q(q)
        jac, _ = self._jacobian_and_pose(q.reshape(-1, self.num_joints))
        return jac.reshape(q.shape[:-1] + (6, self.num_joints))

    def _jacobian_and_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(B, 6, 7)`` Jacobians and ``(B, 4, 4)`` tool transforms of ``(B, 7)`` configurations."""
        with torch.no_grad():
            jac, matrices = self.chain.jacobian(torch.from_numpy(np.ascontiguousarray(q)), ret_eef_pose=True)
        return jac.numpy(), matrices.numpy()

    # --------------------------------------------------------------------- IK
    def inverse(
        self,
        target_pose: np.ndarray,
        seed_q: np.ndarray,
        *,
        num_restarts: int = 0,
        rng: np.random.Generator | None = None,
    ) -> IKResult:
        """Joint angles that put the tool at ``target_pose``, found from ``seed_q``.

        Damped least squares with Levenberg–Marquardt damping on the pytorch-kinematics
        Jacobian: ``Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e``, ``e`` = position error (m) and rotation vector
        (rad), both in the base frame. Bounded joints stay inside their limits (a joint at a
        limit that the step would push out is removed from that step, the rest is recomputed
        without it); continuous joints are wrapped by 2π into their window. We use this rather
        than pytorch-kinematics' ``PseudoInverseIK`` because that solver takes one seed set for
        a whole batch, applies its joint-limit handling only after the iterations (wrap to the
        limits' centre, then clamp), and so cannot keep a continuous joint near its seed —
        which path following needs.

        Args:
            target_pose: ``(7,)`` target tool pose.
            seed_q: ``(7,)`` start configuration (rad); clipped into the limits first.
            num_restarts: if the seeded attempt fails, this many more attempts from
                configurations drawn uniformly within the limits (all run as one batch); the
                converged one closest to the seed wins.
            rng: generator for the restarts (required when ``num_restarts > 0``).

        Returns:
            :class:`IKResult`; an unreachable target gives ``converged=False`` and the best attempt.
        """
        target = self._check_pose(target_pose)
        seed = self._prepare_seed(seed_q)
        q, pos_err, rot_err, iterations = self._solve(target, seed[None])
        if not self._converged(pos_err, rot_err)[0] and num_restarts > 0:
            if rng is None:
                raise ValueError("num_restarts > 0 needs rng (a numpy Generator) for the restart configurations")
            q_r, pos_r, rot_r, iterations_r = self._solve(target, self.sample_configurations(num_restarts, rng))
            q, pos_err, rot_err = np.vstack([q, q_r]), np.concatenate([pos_err, pos_r]), np.concatenate([rot_err, rot_r])
            iterations += iterations_r
        ok = self._converged(pos_err, rot_err)
        if ok.any():  # the converged attempt nearest the seed
            i = int(np.argmin(np.where(ok, np.linalg.norm(q - seed, axis=1), np.inf)))
        else:
            i = int(np.argmin(self._score(pos_err, rot_err)))
        return IKResult(
            q=q[i].copy(),
            converged=bool(ok[i]),
            position_error=float(pos_err[i]),
            rotation_error=float(rot_err[i]),
            iterations=int(iterations),
        )

    def inverse_path(
        self,
        target_poses: np.ndarray,
        seed_q: np.ndarray,
        *,
        num_restarts: int = 0,
        rng: np.random.Generator | None = None,
    ) -> IKPathResult:
        """IK along a path, each waypoint seeded with the previous waypoint's solution.

        The sequential warm start keeps the joint trajectory continuous (simulation.md §5, as
        Niekum's replay does). A waypoint that fails is reported and the next one is seeded
        with the last converged solution (``seed_q`` until one converges).

        Args:
            target_poses: ``(N, 7)`` tool poses.
            seed_q: ``(7,)`` configuration the path starts from (rad).
            num_restarts, rng: random restarts for waypoints whose warm start fails (see
                :meth:`inverse`); a restart may land in another IK branch, i.e. a joint jump.

        Returns:
            :class:`IKPathResult` with per-waypoint solutions, flags and errors.
        """
        targets = np.asarray(target_poses, dtype=np.float64)
        if targets.ndim != 2 or targets.shape[1] != 7:
            raise ValueError(f"target_poses must have shape (N, 7), got {targets.shape}")
        n = targets.shape[0]
        q_out = np.zeros((n, self.num_joints))
        converged = np.zeros(n, dtype=bool)
        pos_err = np.zeros(n)
        rot_err = np.zeros(n)
        iterations = np.zeros(n, dtype=np.int64)
        seed = self._prepare_seed(seed_q)
        for i in range(n):
            result = self.inverse(targets[i], seed, num_restarts=num_restarts, rng=rng)
            q_out[i] = result.q
            converged[i] = result.converged
            pos_err[i] = result.position_error
            rot_err[i] = result.rotation_error
            iterations[i] = result.iterations
            if result.converged:
                seed = result.q
        return IKPathResult(q=q_out, converged=converged, position_error=pos_err, rotation_error=rot_err, iterations=iterations)

    def _solve(self, target: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Run damped least squares from each of ``starts`` ``(B, 7)`` towards one ``(4, 4)`` target.

        Returns ``(q (B, 7), position_error (B,), rotation_error (B,), iterations)``; each
        attempt keeps its best iterate and stops once converged or no longer improving.
        """
        q = starts.copy()
        b = q.shape[0]
        best_q = q.copy()
        best_pos = np.full(b, np.inf)
        best_rot = np.full(b, np.inf)
        best_score = np.full(b, np.inf)
        stalled = np.zeros(b, dtype=np.int64)
        active = np.ones(b, dtype=bool)
        iterations = 0
        for _ in range(self.max_iterations + 1):
            jac, pose = self._jacobian_and_pose(q)
            error = np.concatenate([target[:3, 3] - pose[:, :3, 3], _rotation_error_vectors(target[:3, :3], pose[:, :3, :3])], axis=1)
            pos = np.linalg.norm(error[:, :3], axis=1)
            rot = np.linalg.norm(error[:, 3:], axis=1)
            if self.rotation_weight != 1.0 and self.require_orientation:  # weighted least squares: rotation rows scaled
                error[:, 3:] *= self.rotation_weight
                jac = jac.copy()
                jac[:, 3:] *= self.rotation_weight
            score = self._score(pos, rot)
            improved = active & (score < best_score * (1.0 - 1e-3))
            better = active & (score < best_score)
            best_q[better], best_pos[better], best_rot[better], best_score[better] = q[better], pos[better], rot[better], score[better]
            stalled = np.where(improved, 0, stalled + 1)
            active &= (best_score > 1.0) & (stalled < 5)
            if not active.any() or iterations == self.max_iterations:
                break
            iterations += 1
            dq = self._dls_step(jac[active], error[active], q[active])
            q[active] = self._apply_limits(q[active] + dq)
        return best_q, best_pos, best_rot, iterations

    def _dls_step(self, jac: np.ndarray, error: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``(B, J)`` damped-least-squares step, with joints blocked at a limit taken out.

        Without ``require_orientation`` the position is the task and the orientation a secondary one in
        its null space (``Δq = J_p⁺ e_p + (I - J_p⁺ J_p) J_r⁺ w e_r``), so an arm that cannot reach the
        full pose still reaches the position exactly and turns as near the orientation as it can.
        """
        primary = error if self.require_orientation else error[:, :3]
        lam2 = self.damping + self.error_damping * np.einsum("bi,bi->b", primary, primary)
        free = np.ones(q.shape, dtype=bool)
        bounded = ~self._continuous
        for _ in range(self.num_joints):
            jac_free = jac * free[:, None, :]
            if self.require_orientation:
                dq = np.einsum("bij,bj->bi", _damped_pseudo_inverse(jac_free, lam2), error)
            else:
                inv_p = _damped_pseudo_inverse(jac_free[:, :3], lam2)
                dq = np.einsum("bij,bj->bi", inv_p, error[:, :3])
                null = np.eye(q.shape[1]) - inv_p @ jac_free[:, :3]
                secondary = np.einsum("bij,bj->bi", _damped_pseudo_inverse(jac_free[:, 3:], lam2), self.rotation_weight * error[:, 3:])
                dq = dq + np.einsum("bij,bj->bi", null, secondary)
            blocked = bounded & free & (((q <= self._lower) & (dq < 0)) | ((q >= self._upper) & (dq > 0)))
            if not blocked.any():
                break
            free &= ~blocked
        # Scale the whole step down if one joint would move more than max_step.
        largest = np.max(np.abs(dq), axis=1, keepdims=True)
        return dq * np.minimum(1.0, self.max_step / np.maximum(largest, 1e-300))

    def _apply_limits(self, q: np.ndarray) -> np.ndarray:
        """Clamp bounded joints; bring continuous ones back into their window by whole turns.

        A continuous joint past ``±CONTINUOUS_JOINT_LIMIT`` is shifted by the fewest turns (2π)
        towards zero, which leaves the pose unchanged; inside the window it is left untouched.
        """
        excess = np.abs(q) - CONTINUOUS_JOINT_LIMIT
        turns = np.where(self._continuous & (excess > 0), np.ceil(excess / (2.0 * math.pi)), 0.0)
        q = q - np.sign(q) * turns * 2.0 * math.pi
        return np.clip(q, self._lower, self._upper)

    def _converged(self, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        return self._score(pos, rot) <= 1.0

    def _score(self, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """Pose error in units of the tolerances (<= 1: converged); position only without ``require_orientation``."""
        if not self.require_orientation:
            return pos / self.pos_tolerance
        return np.maximum(pos / self.pos_tolerance, rot / self.rot_tolerance)

    # ------------------------------------------------------------- checking
    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        if q.ndim < 1 or q.shape[-1] != self.num_joints:
            raise ValueError(f"joint configurations must have shape (..., {self.num_joints}) in the robot's joint order, got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError("joint configurations contain NaN or inf")
        return q

    def _prepare_seed(self, seed_q: np.ndarray) -> np.ndarray:
        seed = self._check_q(seed_q)
        if seed.shape != (self.num_joints,):
            raise ValueError(f"seed_q must have shape ({self.num_joints},), got {seed.shape}")
        return self._apply_limits(seed[None])[0]

    @staticmethod
    def _check_pose(pose: np.ndarray) -> np.ndarray:
        pose = np.asarray(pose, dtype=np.float64)
        if pose.shape != (7,):
            raise ValueError(f"target_pose must have shape (7,) = (x, y, z, qx, qy, qz, qw), got {pose.shape}")
        if not np.all(np.isfinite(pose)):
            raise ValueError("target_pose contains NaN or inf")
        norm = np.linalg.norm(pose[3:])
        if not 0.5 < norm < 2.0:
            raise ValueError(f"target_pose quaternion (x, y, z, w) must be (close to) unit length, got norm {norm:.3g}")
        return pose_to_matrix(pose)


def _damped_pseudo_inverse(jac: np.ndarray, lam2: np.ndarray) -> np.ndarray:
    """``(B, n, m)`` damped pseudo-inverses ``Jᵀ (J Jᵀ + λ² I)⁻¹`` of ``(B, m, n)`` Jacobians."""
    m = jac.shape[1]
    jjt = jac @ np.swapaxes(jac, 1, 2) + lam2[:, None, None] * np.eye(m)
    return np.swapaxes(np.linalg.solve(jjt, jac), 1, 2)


def _serial_chain(robot: RobotDescription):
    """The pytorch-kinematics serial chain ``base_link -> tool_link`` of the robot's kinematic source.

    URDF: ``<transmission>`` elements are stripped (the bundled urdf_parser_py raises ``ParseError`` on some,
    e.g. the PR2's) and its "Unknown tag" noise silenced. MJCF: the chain is rooted at ``base_link``, not the
    world (walking from the world meets the objects' free joints, which pytorch-kinematics cannot map).
    """
    import pytorch_kinematics as pk  # heavy import, only needed here

    from lfud.robot import RobotDescriptionError

    noise = io.StringIO()
    try:
        with contextlib.redirect_stdout(noise), contextlib.redirect_stderr(noise):
            return _build_chain(pk, robot)
    except (KeyError, ValueError) as err:  # pytorch-kinematics names a missing link as a bare KeyError
        raise RobotDescriptionError(f"robot description {robot.description_file or robot.name}: no chain {robot.base_link} -> "
                                    f"{robot.tool_link} in {robot.source} ({type(err).__name__}: {err}); check base_link and tool_link") from None


def _build_chain(pk, robot: RobotDescription):
    if robot.source_format == "urdf":
        text = re.sub(r"<transmission\b.*?</transmission>", "", robot.source_text(), flags=re.DOTALL)
        return pk.build_serial_chain_from_urdf(text.encode(), robot.tool_link, robot.base_link)
    return pk.SerialChain(pk.build_chain_from_mjcf(robot.source_text(), body=robot.base_link), robot.tool_link)


@functools.cache
def _kinematics(robot: RobotDescription) -> ArmKinematics:
    return ArmKinematics(robot)


def kinematics_of(robot: RobotDescription | str) -> ArmKinematics:
    """A shared :class:`ArmKinematics` with default settings for ``robot`` (a description or a shipped
    description's name), built on first use."""
    return _kinematics(robot if isinstance(robot, RobotDescription) else load_description(str(robot)))

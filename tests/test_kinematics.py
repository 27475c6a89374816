"""The PR2's left-arm kinematics (built from its description) against MuJoCo's independent parse of the same
URDF (as the whiteboard scene loads it), and IK behaviour."""

import math

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lfud.geometry import matrix_to_pose, pose_to_matrix, quaternion_angle, relative_pose, wxyz_to_xyzw
from lfud.kinematics import CONTINUOUS_JOINT_LIMIT, ArmKinematics, IKPathResult, kinematics_of
from lfud.plugins.tasks.whiteboard_survey.scene import mujoco_urdf_text
from lfud.robot import RobotDescription

PR2 = RobotDescription.load("pr2")
ARM_JOINTS, TOOL_FRAME = PR2.joint_names, PR2.tool_link


@pytest.fixture(scope="module")
def arm() -> ArmKinematics:
    return kinematics_of(PR2)


@pytest.fixture(scope="module")
def mj():
    model = mujoco.MjModel.from_xml_string(mujoco_urdf_text(PR2))
    return model, mujoco.MjData(model)


def _body_id(model, name: str) -> int:
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    assert body >= 0, f"MuJoCo model has no body {name!r}"
    return body


def _mujoco_set_arm(model, data, q: np.ndarray) -> None:
    """All joints at 0 except the seven arm joints, then kinematics only."""
    data.qpos[:] = 0.0
    for name, value in zip(ARM_JOINTS, q):
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        data.qpos[model.jnt_qposadr[joint]] = value
    mujoco.mj_kinematics(model, data)


def _mujoco_body_pose(data, body: int) -> np.ndarray:
    return np.concatenate([data.xpos[body], wxyz_to_xyzw(data.xquat[body])])


def _mujoco_tool_in_torso(model, data, q: np.ndarray) -> np.ndarray:
    _mujoco_set_arm(model, data, q)
    torso = _mujoco_body_pose(data, _body_id(model, PR2.base_link))
    tool = _mujoco_body_pose(data, _body_id(model, TOOL_FRAME))
    return relative_pose(torso, tool)


# ----------------------------------------------------------------------------- model facts
def test_limits_match_urdf_as_mujoco_reads_it(arm, mj):
    model, _ = mj
    lower, upper = arm.joint_limits()
    for i, name in enumerate(ARM_JOINTS):
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if model.jnt_limited[joint]:
            np.testing.assert_allclose([lower[i], upper[i]], model.jnt_range[joint], atol=1e-12, err_msg=name)
            assert not arm.continuous_joints[i]
        else:  # continuous joints are unlimited hinges in MuJoCo
            assert arm.continuous_joints[i], name
            assert (lower[i], upper[i]) == (-CONTINUOUS_JOINT_LIMIT, CONTINUOUS_JOINT_LIMIT)
    assert [ARM_JOINTS[i] for i in np.flatnonzero(arm.continuous_joints)] == ["l_forearm_roll_joint", "l_wrist_roll_joint"]
    # Values copied from the URDF's <limit velocity=...>.
    np.testing.assert_allclose(arm.velocity_limits(), [2.088, 2.082, 3.27, 3.3, 3.6, 3.078, 3.6])
    # Joint limits are returned as copies, so callers cannot corrupt the solver's bounds.
    lower[:] = 0
    assert arm.joint_limits()[0][0] < 0


def test_forward_matches_mujoco(arm, mj):
    model, data = mj
    rng = np.random.default_rng(0)
    q = arm.sample_configurations(20, rng)
    ours = arm.forward(q)
    assert ours.shape == (20, 7)
    np.testing.assert_allclose(np.linalg.norm(ours[:, 3:], axis=1), 1.0, atol=1e-12)
    for qi, pose in zip(q, ours):
        theirs = _mujoco_tool_in_torso(model, data, qi)
        assert np.linalg.norm(pose[:3] - theirs[:3]) < 1e-6
        assert quaternion_angle(pose[3:], theirs[3:]) < 1e-6
    # The zero configuration is a genuine pose, not a degenerate one (guards against comparing zeros).
    assert np.linalg.norm(arm.forward(np.zeros(7))[:3]) > 0.5


def test_forward_is_batched_over_leading_axes(arm):
    q = arm.sample_configurations(6, np.random.default_rng(1)).reshape(2, 3, 7)
    poses = arm.forward(q)
    assert poses.shape == (2, 3, 7)
    np.testing.assert_allclose(poses[1, 2], arm.forward(q[1, 2]), atol=1e-12)
    np.testing.assert_allclose(arm.forward_matrix(q)[0, 1], pose_to_matrix(poses[0, 1]), atol=1e-12)


def test_jacobian_matches_mujoco(arm, mj):
    model, data = mj
    torso, tool = _body_id(model, PR2.base_link), _body_id(model, TOOL_FRAME)
    dofs = [model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in ARM_JOINTS]
    q = arm.sample_configurations(5, np.random.default_rng(2))
    ours = arm.jacobian(q)
    assert ours.shape == (5, 6, 7)
    for qi, jac in zip(q, ours):
        _mujoco_set_arm(model, data, qi)
        mujoco.mj_comPos(model, data)  # the Jacobian needs cdof, which mj_kinematics leaves stale
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacBody(model, data, jacp, jacr, tool)
        to_torso = data.xmat[torso].reshape(3, 3).T  # world -> torso_lift_link
        np.testing.assert_allclose(jac[:3], to_torso @ jacp[:, dofs], atol=1e-7)
        np.testing.assert_allclose(jac[3:], to_torso @ jacr[:, dofs], atol=1e-7)


def test_jacobian_matches_finite_differences_of_forward(arm):
    q = np.array([0.3, 0.2, 1.0, -1.2, 0.5, -0.8, 0.4])
    eps = 1e-6
    base = arm.forward_matrix(q)
    numeric = np.zeros((6, 7))
    for j in range(7):
        shifted = arm.forward_matrix(q + eps * np.eye(7)[j])
        numeric[:3, j] = (shifted[:3, 3] - base[:3, 3]) / eps
        # Angular velocity from dR Rᵀ ≈ [ω]× (skew-symmetric part).
        skew = (shifted[:3, :3] @ base[:3, :3].T - np.eye(3)) / eps
        numeric[3:, j] = [skew[2, 1], skew[0, 2], skew[1, 0]]
    np.testing.assert_allclose(arm.jacobian(q), numeric, atol=1e-5)


# ---------------------------------------------------------------------------------- IK
def _pose_errors(arm, q, target):
    reached = arm.forward(q)
    return np.linalg.norm(reached[..., :3] - target[..., :3], axis=-1), quaternion_angle(reached[..., 3:], target[..., 3:])


def test_inverse_reaches_sampled_poses_from_nearby_seeds(arm):
    rng = np.random.default_rng(3)
    q_true = arm.sample_configurations(20, rng)
    targets = arm.forward(q_true)
    for q, target in zip(q_true, targets):
        result = arm.inverse(target, q + rng.normal(0.0, 0.2, 7))
        assert result.converged
        pos, rot = _pose_errors(arm, result.q, target)  # checked by FK, not by the solver's own report
        assert pos < 1e-3 and rot < 2e-3
        assert abs(pos - result.position_error) < 1e-9 and abs(rot - result.rotation_error) < 1e-6
        assert arm.within_limits(result.q)


def test_inverse_with_restarts_from_a_far_seed(arm):
    rng = np.random.default_rng(4)
    q_true = arm.sample_configurations(5, rng)
    for q, target in zip(q_true, arm.forward(q_true)):
        result = arm.inverse(target, np.zeros(7), num_restarts=20, rng=np.random.default_rng(5))
        assert result.converged and arm.within_limits(result.q)
        assert _pose_errors(arm, result.q, target)[0] < 1e-3
    with pytest.raises(ValueError, match="rng"):
        arm.inverse(np.array([3.0, 0, 0, 0, 0, 0, 1]), np.zeros(7), num_restarts=2)


def test_inverse_respects_limits_when_the_solution_touches_one(arm):
    # Elbow flex fully extended (its upper limit 0): the seed and the DLS steps push past it.
    q = np.array([0.5, 0.3, 1.2, 0.0, 0.3, -0.5, 0.2])
    target = arm.forward(q)
    result = arm.inverse(target, q + np.array([0.1, -0.1, 0.1, 0.3, -0.1, 0.1, 0.1]))
    assert result.converged
    assert arm.within_limits(result.q)
    assert result.q[3] <= 0.0


def test_unreachable_target_is_reported_not_raised(arm):
    far = np.array([3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    result = arm.inverse(far, np.zeros(7))
    assert not result.converged
    assert result.position_error > 1.5  # the arm is < 1.2 m long
    assert arm.within_limits(result.q)


def _cartesian_path(start: np.ndarray, n: int) -> np.ndarray:
    """``n`` poses from ``start``: a 15 cm straight line (base frame) while turning 0.6 rad about the tool's x axis."""
    s = np.linspace(0.0, 1.0, n)
    positions = start[:3] + s[:, None] * np.array([0.05, -0.1, 0.1])
    turns = Rotation.from_rotvec(s[:, None] * np.array([0.6, 0.0, 0.0]))
    quaternions = (Rotation.from_quat(start[3:]) * turns).as_quat()
    return np.column_stack([positions, quaternions])


def test_inverse_path_follows_a_smooth_cartesian_path_without_jumps(arm):
    q0 = np.array([0.6, 0.2, 1.5, -1.4, 0.4, -0.9, 0.3])
    start = arm.forward(q0)
    path = _cartesian_path(start, 60)
    # Consecutive targets are 2.6 mm and 0.01 rad apart.
    assert np.max(np.linalg.norm(np.diff(path[:, :3], axis=0), axis=1)) < 3e-3
    result = arm.inverse_path(path, q0)
    assert isinstance(result, IKPathResult) and result.q.shape == (60, 7)
    assert result.all_converged
    pos, rot = _pose_errors(arm, result.q, path)
    assert pos.max() < 1e-3 and rot.max() < 2e-3
    assert arm.within_limits(result.q).all()
    # Warm start keeps the branch: joint steps are of the order of the Cartesian steps.
    assert result.max_joint_step() < 0.05
    assert np.max(np.abs(result.q[0] - q0)) < 0.01


def test_inverse_path_crosses_pi_on_a_continuous_joint_without_wrapping(arm):
    q = np.tile(np.array([0.4, 0.1, 1.3, -1.0, 0.2, -0.7, 0.0]), (40, 1))
    q[:, 6] = np.linspace(2.6, 3.8, 40)  # wrist roll passes π
    result = arm.inverse_path(arm.forward(q), q[0])
    assert result.all_converged
    assert result.max_joint_step() < 0.1
    assert result.q[-1, 6] > math.pi  # continued past π instead of jumping to -π


def test_inverse_path_reports_an_unreachable_waypoint_and_continues(arm):
    q = np.linspace([0.5, 0.2, 1.4, -1.2, 0.3, -0.8, 0.2], [0.7, 0.3, 1.2, -1.0, 0.5, -0.6, 0.4], 20)
    path = arm.forward(q)
    path[10, :3] = [3.0, 0.0, 0.0]
    result = arm.inverse_path(path, q[0])
    assert not result.converged[10]
    assert result.converged[np.arange(20) != 10].all()
    assert result.position_error[10] > 1.5
    # The waypoint after the miss is seeded with the last good solution, so it stays close.
    assert np.max(np.abs(result.q[11] - result.q[9])) < 0.1


def test_bad_input_names_the_problem(arm):
    with pytest.raises(ValueError, match=r"\(\.\.\., 7\)"):
        arm.forward(np.zeros(6))
    with pytest.raises(ValueError, match="NaN"):
        arm.forward(np.full(7, np.nan))
    with pytest.raises(ValueError, match="target_pose must have shape"):
        arm.inverse(np.zeros(6), np.zeros(7))
    with pytest.raises(ValueError, match="unit length"):
        arm.inverse(np.zeros(7), np.zeros(7))
    with pytest.raises(ValueError, match=r"\(N, 7\)"):
        arm.inverse_path(np.zeros(7), np.zeros(7))
    with pytest.raises(ValueError, match="pos_tolerance"):
        ArmKinematics(PR2, pos_tolerance=0.0)


def test_matrix_round_trip_of_forward(arm):
    q = arm.sample_configurations(3, np.random.default_rng(6))
    np.testing.assert_allclose(matrix_to_pose(arm.forward_matrix(q)), arm.forward(q), atol=1e-12)


def test_the_scene_loads_the_descriptions_urdf_with_the_compiler_block():
    from lfud.plugins.tasks.whiteboard_survey.scene import MUJOCO_COMPILER_BLOCK

    text = mujoco_urdf_text(PR2)
    assert MUJOCO_COMPILER_BLOCK in text and "package://" not in text
    assert text.replace(MUJOCO_COMPILER_BLOCK, "", 1) == PR2.source_text()  # the block is the one change
    with pytest.raises(ValueError, match="from a URDF; robot 'sawyer' has a mjcf source"):
        mujoco_urdf_text(RobotDescription.load("sawyer"))

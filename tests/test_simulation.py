"""The MuJoCo scene and backend: tag poses, camera, controller, grasping, reachability."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import numpy as np
import pytest

from scipy.spatial.transform import Rotation, Slerp

from lfud.geometry import compose_poses, invert_pose, quaternion_angle, transform_points
from lfud.kinematics import kinematics_of
from lfud.perception import Perception, observed_poses
from lfud.plugins.perception.ground_truth import GroundTruthPerception
from lfud.plugins.robots.mujoco_backend import MujocoBackend
from lfud.plugins.tasks.whiteboard_survey import WhiteboardSurvey
from lfud.plugins.tasks.whiteboard_survey.demonstrator import PEN_DOWN_QUAT
from lfud.plugins.tasks.whiteboard_survey.scene import MARKER_GRASP_BELOW_TOP, MARKER_LENGTH, marker_grasp_point_in_holder
from lfud.plugins.tasks.whiteboard_survey.task import OBJECT_NAMES, SIGNALS, TAGS, named_configurations, sample_configuration
from lfud.robot import RobotBackend, RobotDescription

TASK = WhiteboardSurvey()


@pytest.fixture(scope="module")
def backend():
    be = MujocoBackend(task=TASK)
    be.reset(named_configurations()["config_a"])
    yield be
    be.close()


def test_backend_implements_the_protocols(backend):
    assert isinstance(backend, RobotBackend)
    assert isinstance(GroundTruthPerception(), Perception)
    pr2 = RobotDescription.load("pr2")
    assert backend.description is pr2 and backend.task is TASK
    names = [*pr2.joint_names, "gripper"]
    assert backend.action_features == {"action": {"dtype": "float32", "shape": (8,), "names": names}}
    features = backend.observation_features
    assert features["observation.state"]["names"] == names and features["observation.ee_pose"]["shape"] == (7,)
    assert features["observation.images.head"]["shape"] == (480, 640, 3) and features["observation.depth.head"]["shape"] == (480, 640)
    np.testing.assert_allclose(backend.joint_state()[0], pr2.home, atol=1e-12)  # starts at the description's home
    np.testing.assert_allclose(backend.tool_pose(), kinematics_of(pr2).forward(pr2.home), atol=1e-9)


class _OtherTask:
    name = "pick-place-v3"


def test_a_task_it_cannot_simulate_is_refused_by_name():
    with pytest.raises(TypeError, match=r"whiteboard survey only.*'pick-place-v3' \(test_simulation._OtherTask\)"):
        MujocoBackend(task=_OtherTask())
    with pytest.raises(TypeError, match="task"):
        MujocoBackend()  # the task is required: the app passes it
    with pytest.raises(ValueError, match="robot.description: the MuJoCo whiteboard scene is built around the PR2.*'sawyer'"):
        MujocoBackend(task=TASK, description="sawyer")


def test_object_poses_match_the_configuration(backend):
    for name in ("config_b", "config_c"):
        cfg = named_configurations()[name]
        backend.reset(cfg)
        poses, expected = backend.object_poses(), cfg.tag_poses()
        assert set(poses) == set(OBJECT_NAMES)
        for obj in OBJECT_NAMES:
            np.testing.assert_allclose(poses[obj][:3], expected[obj][:3], atol=1e-9)
            assert quaternion_angle(poses[obj][3:], expected[obj][3:]) < 1e-7
    obs = GroundTruthPerception().perceive(backend)
    assert all(o.method == "ground_truth" and o.quality == 1.0 for o in obs.values())
    assert set(observed_poses(obs)) == set(OBJECT_NAMES)


def test_head_camera_sees_all_four_tags_where_the_poses_say(backend):
    """Render, detect with cv2.aruco, and compare each detected quad with the ground-truth tag
    corners projected through the reported intrinsics and camera pose (checks all three)."""
    cfg = named_configurations()["config_a"]
    backend.reset(cfg)
    frame = backend.camera_frame()
    assert frame.rgb.shape == (480, 640, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth.shape == (480, 640) and frame.depth.dtype == np.float32
    assert frame.intrinsics[0, 0] == pytest.approx(525.0, rel=1e-3)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), params)
    corners, ids, _ = detector.detectMarkers(cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY))
    assert ids is not None and sorted(ids.ravel().tolist()) == sorted(row["id"] for row in TAGS.values())
    cam_from_torso = invert_pose(frame.pose)
    poses = backend.object_poses()
    by_id = {int(i): c.reshape(4, 2) for i, c in zip(ids.ravel(), corners)}
    for obj, pose in poses.items():
        s = TAGS[obj]["size"] / 2
        # OpenCV corner order TL, TR, BR, BL in the marker frame (x right, y up)
        local = np.array([[-s, s, 0], [s, s, 0], [s, -s, 0], [-s, -s, 0]])
        pts_cam = transform_points(compose_poses(cam_from_torso, pose), local)
        uv = (frame.intrinsics @ pts_cam.T).T
        uv = uv[:, :2] / uv[:, 2:]
        # detected corners sit ~0.5 px inside the outline (simulation.md §6); the holder's small
        # tag is seen at ~50° and its corners are rougher. A wrong axis, offset (1 cm ≈ 5 px
        # here) or intrinsics error fails either bound.
        tolerance = 1.5 if obj.endswith("_box") else 2.5
        assert np.max(np.linalg.norm(uv - by_id[TAGS[obj]["id"]], axis=1)) < tolerance, obj
        # depth at the tag centre = the tag centre's z in the camera frame
        centre = transform_points(compose_poses(cam_from_torso, pose), np.zeros((1, 3)))[0]
        u, v = (frame.intrinsics @ centre)[:2] / centre[2]
        assert frame.depth[int(round(v)), int(round(u))] == pytest.approx(centre[2], abs=2e-3), obj


def test_camera_pose_is_the_optical_frame(backend):
    d = backend.data
    body = d.body("wide_stereo_optical_frame")
    optical = np.concatenate([body.xpos, body.xquat[[1, 2, 3, 0]]])
    optical_in_torso = compose_poses(invert_pose(backend.index.torso_in_world), optical)
    cam = backend.camera_pose()
    assert quaternion_angle(cam[3:], optical_in_torso[3:]) < 1e-7  # same axes (z forward, y down)
    offset = transform_points(invert_pose(optical_in_torso), cam[None, :3])[0]
    np.testing.assert_allclose(offset[:2], 0.0, atol=1e-9)  # only moved along the optical axis
    assert offset[2] > 0


def test_holding_still_keeps_everything_still_and_rejects_bad_input(backend):
    cfg = named_configurations()["config_a"]
    backend.reset(cfg)
    q0, g0 = backend.joint_state()
    marker0 = backend.marker_pose()
    log = backend.execute(np.tile(np.append(q0, 1.0), (50, 1)))
    assert g0 == pytest.approx(1.0)
    assert log.max_tracking_error < 1e-4
    np.testing.assert_allclose(backend.marker_pose()[:3], marker0[:3], atol=5e-4)  # held by its holder under gravity
    assert set(log.signals) == set(SIGNALS)
    assert log.signals["grasp_step"] == -1 and log.signals["pen_contact_steps"].size == 0 and not log.signals["marker_attached"].any()
    assert log.signals["pen_contact_points"].shape == (0, 3) and log.signals["release_steps"] == []
    assert log.joint_positions.shape == (50, 7) and log.commanded.shape == (50, 8) and log.tool_poses.shape == (50, 7)
    with pytest.raises(ValueError, match=r"\(N, 8\) joint positions \(l_shoulder_pan_joint"):
        backend.execute(np.zeros((5, 7)))
    with pytest.raises(ValueError, match="control rate"):
        backend.execute(np.tile(np.append(q0, 1.0), (2, 1)), rate_hz=50.0)
    with pytest.raises(TypeError, match="TaskConfiguration"):
        backend.reset("config_a")


def test_closing_the_gripper_away_from_the_marker_grasps_nothing(backend):
    backend.reset(named_configurations()["config_a"])
    q0, _ = backend.joint_state()
    traj = np.tile(np.append(q0, 1.0), (80, 1))
    traj[:50, 7] = np.linspace(1.0, 0.0, 50)
    traj[50:, 7] = 0.0
    log = backend.execute(traj)
    assert log.gripper[-1] < 0.05  # really closed, nothing in between
    assert log.signals["grasp_step"] == -1 and not backend.marker_attached


def test_sampled_configurations_are_reachable():
    """IK converges (0.1 mm, 0.01 rad) with the pen-down orientation at the marker's grasp point
    and with the pen tip over every checkbox, for sampled configurations, each reached along a
    straight line (and slerp) from the previous one, as the demonstrator's paths are."""
    tip_below_tool = MARKER_LENGTH - MARKER_GRASP_BELOW_TOP
    pr2 = RobotDescription.load("pr2")
    kinematics = kinematics_of(pr2)
    for seed in range(4):
        cfg = sample_configuration(seed)
        q = pr2.home
        grasp = transform_points(cfg.holder_pose, marker_grasp_point_in_holder()[None])[0]
        targets = [grasp + [0, 0, 0.1], grasp]
        targets += [box[:3] + [0, 0, tip_below_tool] for box in cfg.checkbox_poses.values()]
        for target in targets:
            start = kinematics.forward(q)
            s = np.linspace(0, 1, 51)[1:]
            quats = Slerp([0.0, 1.0], Rotation.from_quat([start[3:], PEN_DOWN_QUAT]))(s).as_quat()
            path = kinematics.inverse_path(np.column_stack([start[:3] + s[:, None] * (target - start[:3]), quats]), q)
            q = path.q[-1]
            assert path.converged[-1] and path.position_error[-1] < 1e-4 and path.rotation_error[-1] < 1e-2, (seed, target)
            np.testing.assert_allclose(kinematics.forward(q)[:3], target, atol=1e-4)


def test_configs_instantiate_the_plugins():
    from pathlib import Path

    import hydra.utils
    from omegaconf import OmegaConf

    conf = Path(__file__).resolve().parents[1] / "conf"
    task = hydra.utils.instantiate(OmegaConf.load(conf / "task" / "whiteboard_survey.yaml"))
    robot = hydra.utils.instantiate(OmegaConf.load(conf / "robot" / "mujoco.yaml"), task=task)  # as the apps build it
    assert isinstance(robot, MujocoBackend) and robot.control_rate_hz == 100.0 and robot.width == 640 and robot.task is task
    assert robot.description is RobotDescription.load("pr2")
    perception = hydra.utils.instantiate(OmegaConf.load(conf / "perception" / "ground_truth.yaml"), seed=0)
    assert isinstance(perception, GroundTruthPerception) and perception.position_noise == 0.0
    robot.reset(named_configurations()["config_c"])
    noisy = GroundTruthPerception(position_noise=0.01, seed=5)
    a, b = noisy.perceive(robot), noisy.perceive(robot)
    truth = robot.object_poses()
    np.testing.assert_array_equal(a["robot_box"].pose, b["robot_box"].pose)  # seeded
    err = np.linalg.norm(a["robot_box"].pose[:3] - truth["robot_box"][:3])
    assert 0 < err < 0.06
    with pytest.raises(ValueError, match="position_noise"):
        GroundTruthPerception(position_noise=-1.0).perceive(robot)
    robot.close()


def test_mujoco_gl_is_set_in_one_place_that_every_mujoco_import_passes(tmp_path):
    """``MUJOCO_GL`` defaults to egl once, in :mod:`lfud` (every lfud path to mujoco imports it first); a user's value wins."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    setters = [str(p.relative_to(root)) for p in sorted((root / "lfud").rglob("*.py")) if 'setdefault("MUJOCO_GL"' in p.read_text()]
    assert setters == ["lfud/__init__.py"]
    code = "import lfud.plugins.robots.mujoco_backend, os, sys; sys.stdout.write(os.environ['MUJOCO_GL'])"
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    for given, expected in ((None, "egl"), ("osmesa", "osmesa")):
        run_env = env if given is None else {**env, "MUJOCO_GL": given}
        done = subprocess.run([sys.executable, "-c", code], env=run_env, cwd=tmp_path, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0 and done.stdout == expected, done.stderr[-500:]

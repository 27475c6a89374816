"""ArUco perception with depth-plane refinement, and the simulated RGB-D sensor's imperfections.

Two kinds of frames: exact synthetic ones (a marker warped onto a plane seen by a pinhole camera,
depth from ray-plane intersection), where the true pose is known to float precision, and frames
of the real MuJoCo scene through the configured sensor noise, checked against its ground truth.
"""

import logging
import os
import zlib
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import numpy as np
import pytest
from omegaconf import OmegaConf
from scipy.spatial.transform import Rotation

from lfud.geometry import compose_poses, invert_pose, matrix_to_pose, quaternion_angle, transform_points
from lfud.perception import Perception, observed_poses
from lfud.plugins.perception.aruco import ArucoPerception, fit_plane_robust, quad_mask
from lfud.robot import CameraFrame
from lfud.plugins.tasks.whiteboard_survey import WhiteboardSurvey
from lfud.plugins.tasks.whiteboard_survey.sensing import SensorNoise, kinect_depth_sigma
from lfud.plugins.tasks.whiteboard_survey.task import OBJECT_NAMES, named_configurations

#: The task whose tag table perception is given, as the apps give it (``tags=task.tags``).
TASK = WhiteboardSurvey()

CONF = Path(__file__).resolve().parents[1] / "conf"
K = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])
W, H = 640, 480
#: An arbitrary, non-trivial camera pose in the torso frame (checks the frame change).
CAMERA_POSE = np.array([0.15, 0.1, 0.38, *Rotation.from_euler("xyz", [-120.0, 5.0, -60.0], degrees=True).as_quat()])


def aruco_config() -> dict:
    return OmegaConf.to_container(OmegaConf.load(CONF / "perception" / "aruco.yaml"))


def make_perception(**overrides) -> ArucoPerception:
    """``conf/perception/aruco.yaml`` with the task's tag table filled in (``tags: ???`` there), as the apps build it."""
    import hydra.utils

    cfg = OmegaConf.load(CONF / "perception" / "aruco.yaml")
    for key, value in overrides.items():
        cfg[key] = value
    return hydra.utils.instantiate(cfg, tags=TASK.tags)


def normal_angle_deg(q1: np.ndarray, q2: np.ndarray) -> float:
    z1, z2 = Rotation.from_quat(q1).apply([0, 0, 1]), Rotation.from_quat(q2).apply([0, 0, 1])
    return float(np.degrees(np.arccos(np.clip(z1 @ z2, -1.0, 1.0))))


# ---------------------------------------------------------------------------------------------
# Exact synthetic frames
# ---------------------------------------------------------------------------------------------
def marker_face(tag_id: int) -> np.ndarray:
    """Printed face: 400 px black square + 100 px white quiet zone (as the scene's textures)."""
    img = cv2.aruco.generateImageMarker(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), tag_id, 400, borderBits=1)
    return cv2.copyMakeBorder(img, 100, 100, 100, 100, cv2.BORDER_CONSTANT, value=255)


def synthetic_frame(tags: list[tuple[int, float, np.ndarray]], supersample: int = 4) -> CameraFrame:
    """An exact frame of tags ``(id, black-square side m, (4, 4) tag-in-camera)`` on one plane
    (the first tag's), background grey; depth = that plane everywhere."""
    s = supersample
    k_hi = np.diag([s, s, 1.0]) @ K
    k_hi[:2, 2] += (s - 1) / 2  # pixel-centre convention at the finer resolution
    image = np.full((H * s, W * s), 150, np.uint8)
    for tag_id, size, tag_in_cam in tags:
        face = marker_face(tag_id)
        # texture pixel index (i, j) -> continuous (i + 0.5, j + 0.5) -> marker-frame (x, y) -> image
        to_marker = np.array([[size / 400, 0, -300 * size / 400], [0, -size / 400, 300 * size / 400], [0, 0, 1]])
        to_marker = to_marker @ np.array([[1, 0, 0.5], [0, 1, 0.5], [0, 0, 1]])
        homography = k_hi @ tag_in_cam[:3, [0, 1, 3]] @ to_marker
        mask = cv2.warpPerspective(np.full_like(face, 255), homography, (W * s, H * s), flags=cv2.INTER_NEAREST)
        warped = cv2.warpPerspective(face, homography, (W * s, H * s), flags=cv2.INTER_LINEAR)
        image = np.where(mask > 0, warped, image)
    gray = cv2.resize(image, (W, H), interpolation=cv2.INTER_AREA)
    normal, point = tags[0][2][:3, 2], tags[0][2][:3, 3]
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    depth = (normal @ point) / (rays @ normal)  # z-depth of the ray-plane intersection (ray z = 1)
    return CameraFrame(rgb=np.repeat(gray[..., None], 3, axis=2), depth=depth.astype(np.float32), intrinsics=K.copy(),
                       pose=CAMERA_POSE.copy())


def tag_in_camera(distance: float, tilt_deg: float, spin_deg: float, offset=(0.0, 0.0)) -> np.ndarray:
    """``(4, 4)`` tag facing the camera (z towards it), tilted about x, spun about its normal."""
    facing = Rotation.from_euler("x", 180, degrees=True)  # tag z towards the camera (camera looks along +z)
    rot = facing * Rotation.from_euler("x", tilt_deg, degrees=True) * Rotation.from_euler("z", spin_deg, degrees=True)
    m = np.eye(4)
    m[:3, :3] = rot.as_matrix()
    m[:3, 3] = [offset[0], offset[1], distance]
    return m


def expected_in_torso(tag_cam: np.ndarray) -> np.ndarray:
    return compose_poses(CAMERA_POSE, matrix_to_pose(tag_cam))


@pytest.mark.parametrize("tilt, spin", [(0.0, 0.0), (35.0, 90.0), (20.0, 180.0), (45.0, 270.0), (10.0, 33.0)])
def test_exact_synthetic_tag_is_recovered_in_the_torso_frame(tilt, spin):
    """Pose (incl. in-plane rotation, from the corner order) and torso-frame change on an exact frame."""
    tag_cam = tag_in_camera(0.9, tilt, spin, offset=(0.05, -0.03))
    frame = synthetic_frame([(0, 0.05, tag_cam)])
    obs = make_perception().perceive(None, frame)
    assert set(obs) == set(OBJECT_NAMES)
    box = obs["robot_box"]
    truth = expected_in_torso(tag_cam)
    assert box.method == "aruco_depth" and box.details["depth_refinement"] == "ok"
    assert np.linalg.norm(box.pose[:3] - truth[:3]) < 1e-3  # corners are good to ~0.5 px (1 px = 1.7 mm here)
    assert normal_angle_deg(box.pose[3:], truth[3:]) < 0.1
    assert np.degrees(quaternion_angle(box.pose[3:], truth[3:])) < 1.5
    assert 0.8 < box.quality <= 1.0
    assert box.details["corners"].shape == (4, 2) and box.details["plane_rms_m"] < 1e-5
    # Not in the image: missing, never invented.
    for name in ("male_box", "female_box", "marker_holder"):
        assert obs[name].pose is None and obs[name].quality == 0.0 and not obs[name].found


def test_pnp_only_when_depth_is_disabled_or_missing():
    tag_cam = tag_in_camera(0.8, 25.0, 10.0)
    frame = synthetic_frame([(3, 0.04, tag_cam)])
    truth = expected_in_torso(tag_cam)
    disabled = make_perception(refine_with_depth=False).perceive(None, frame)["marker_holder"]
    assert disabled.method == "aruco_pnp" and disabled.details["depth_refinement"] == "disabled"
    assert np.linalg.norm(disabled.pose[:3] - truth[:3]) < 0.03  # PnP alone: cm-level range bias allowed
    assert 0 < disabled.quality <= 0.5
    frame.depth[:] = np.nan  # no depth (e.g. render_depth=False)
    no_depth = make_perception().perceive(None, frame)["marker_holder"]
    assert no_depth.method == "aruco_pnp" and "too few depth points" in no_depth.details["depth_refinement"]
    np.testing.assert_allclose(no_depth.pose, disabled.pose)


def test_plane_fit_rejects_a_step_edge_that_a_plain_fit_does_not():
    rng = np.random.default_rng(0)
    normal = np.array([0.1, -0.3, -1.0])
    normal /= np.linalg.norm(normal)
    basis = np.linalg.svd(normal[None])[2][1:]  # two in-plane directions
    centre = np.array([0.05, -0.02, 0.9])
    uv = rng.uniform(-0.02, 0.02, (400, 2))
    points = centre + uv @ basis + rng.normal(0, 0.0015, (400, 1)) * normal
    # 25 % of the points (a band at one side) are the background 4 cm behind: a step edge.
    step = uv[:, 0] > 0.01
    points[step] -= 0.04 * normal
    robust = fit_plane_robust(points, outlier_sigma=2.5, initial=np.all(np.abs(uv) < 0.01, axis=1))  # start in the middle
    plain = fit_plane_robust(points, max_iterations=0)
    angle = lambda n: np.degrees(np.arccos(abs(n @ normal)))  # noqa: E731
    assert angle(plain.normal) > 5.0  # the step really tilts a plain fit
    assert angle(robust.normal) < 0.5
    assert abs((robust.centroid - centre) @ normal) < 3e-4
    assert not robust.inliers[step].any() and robust.inliers[~step].mean() > 0.95
    assert robust.normal @ centre < 0  # turned towards the camera
    assert robust.rms == pytest.approx(0.0015, rel=0.15)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        fit_plane_robust(points[:2])
    with pytest.raises(ValueError, match="initial"):
        fit_plane_robust(points, initial=np.zeros(len(points), bool))


def test_wrong_depths_at_the_tag_border_leave_the_pose_unchanged():
    tag_cam = tag_in_camera(1.0, 30.0, 15.0)
    frame = synthetic_frame([(1, 0.05, tag_cam)])
    perception = make_perception()
    clean = perception.perceive(None, frame)["male_box"]
    # Background depth (a step of +6 cm) in the outer ring of the mask on two sides, as a
    # misregistered depth image or a tag on a box edge would give.
    rows, cols = quad_mask(clean.details["corners"], (H, W), perception.mask_shrink)
    inner_r, inner_c = quad_mask(clean.details["corners"], (H, W), 0.6)
    inner = set(zip(inner_r.tolist(), inner_c.tolist()))
    centre = clean.details["corners"].mean(axis=0)
    ring = np.array([(r, c) for r, c in zip(rows.tolist(), cols.tolist()) if (r, c) not in inner and (c < centre[0] or r < centre[1])])
    frame.depth[ring[:, 0], ring[:, 1]] += 0.06
    assert len(ring) > 0.2 * len(rows)
    hit = perception.perceive(None, frame)["male_box"]
    assert hit.method == "aruco_depth"
    assert hit.details["plane_inliers"] <= hit.details["depth_points"] - len(ring)
    assert np.linalg.norm(hit.pose[:3] - clean.pose[:3]) < 2e-4
    assert normal_angle_deg(hit.pose[3:], clean.pose[3:]) < 0.1


def test_unknown_tag_id_is_ignored_with_one_warning_per_call(caplog):
    known = tag_in_camera(0.9, 10.0, 0.0, offset=(-0.08, 0.0))
    stranger = tag_in_camera(0.9, 10.0, 0.0, offset=(0.08, 0.0))
    stranger2 = tag_in_camera(0.9, 10.0, 0.0, offset=(0.08, 0.1))
    frame = synthetic_frame([(2, 0.05, known), (7, 0.05, stranger), (7, 0.05, stranger2)])
    perception = make_perception()
    for _ in range(2):
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="lfud.plugins.perception.aruco"):
            obs = perception.perceive(None, frame)
        unknown = [r for r in caplog.records if "id 7" in r.getMessage()]
        assert len(unknown) == 1  # two copies of id 7 in the image, one warning, at every call
    assert set(obs) == set(OBJECT_NAMES)
    assert obs["female_box"].found and np.linalg.norm(obs["female_box"].pose[:3] - expected_in_torso(known)[:3]) < 5e-4
    assert [n for n, o in obs.items() if o.found] == ["female_box"]


def test_a_known_tag_seen_twice_gives_one_observation_and_a_warning(caplog):
    first = tag_in_camera(0.9, 10.0, 0.0, offset=(-0.08, 0.0))
    second = tag_in_camera(0.9, 10.0, 0.0, offset=(0.08, 0.0))
    frame = synthetic_frame([(0, 0.05, first), (0, 0.05, second)])
    with caplog.at_level(logging.WARNING, logger="lfud.plugins.perception.aruco"):
        obs = make_perception().perceive(None, frame)
    assert any("more than once" in r.getMessage() for r in caplog.records)
    position = obs["robot_box"].pose[:3]
    distances = [np.linalg.norm(position - expected_in_torso(t)[:3]) for t in (first, second)]
    assert min(distances) < 1e-3  # one of the two, not a blend


def test_bad_settings_and_frames_give_clear_errors():
    frame = synthetic_frame([(0, 0.05, tag_in_camera(0.9, 0.0, 0.0))])
    with pytest.raises(ValueError, match="corner_refinement"):
        make_perception(corner_refinement="BEST").perceive(None, frame)
    with pytest.raises(ValueError, match="dictionary"):
        make_perception(dictionary="DICT_9X9_1").perceive(None, frame)
    with pytest.raises(ValueError, match=r"\['size'\] must be the black square's side in metres"):
        ArucoPerception(tags={"robot_box": {"id": 0, "size": 50}}).perceive(None, frame)
    with pytest.raises(ValueError, match="exactly the keys 'id' and 'size'"):
        ArucoPerception(tags={"robot_box": {"id": 0, "size_m": 0.05}}).perceive(None, frame)
    with pytest.raises(ValueError, match="both"):
        ArucoPerception(tags={"a": {"id": 0, "size": 0.05}, "b": {"id": 0, "size": 0.05}}).perceive(None, frame)
    with pytest.raises(ValueError, match="task's tag table"):
        ArucoPerception(tags={}).perceive(None, frame)
    with pytest.raises(ValueError, match="no field 'bogus'"):
        make_perception(detector_parameters={"bogus": 1}).perceive(None, frame)
    with pytest.raises(ValueError, match="corner_refinement, not"):
        make_perception(detector_parameters={"cornerRefinementMethod": 1}).perceive(None, frame)
    with pytest.raises(ValueError, match="mask_shrink"):
        make_perception(mask_shrink=1.5).perceive(None, frame)
    with pytest.raises(ValueError, match="depth"):
        make_perception().perceive(None, CameraFrame(frame.rgb, frame.depth[:10], K, CAMERA_POSE))
    with pytest.raises(ValueError, match="rgb"):
        make_perception().perceive(None, CameraFrame(frame.rgb[..., 0], frame.depth, K, CAMERA_POSE))


def test_the_tag_table_is_the_tasks():
    """The config leaves the table to the app (``tags: ???``); perception looks for the task's tags, at its sizes."""
    cfg = aruco_config()
    assert cfg["_target_"] == "lfud.plugins.perception.aruco.ArucoPerception"
    assert cfg["tags"] == "???"
    perception = make_perception()
    assert isinstance(perception, Perception) and perception.refine_with_depth
    table = perception.tag_table()
    assert {s.name: (s.tag_id, s.size_m) for s in table.values()} == {n: (row["id"], row["size"]) for n, row in TASK.tags.items()}
    # another table (other ids, another size) is what it then looks for: the ids and the size come from it alone
    frame = synthetic_frame([(5, 0.03, tag_in_camera(0.6, 10.0, 20.0))])
    obs = ArucoPerception(tags={"cup": {"id": 5, "size": 0.03}}).perceive(None, frame)
    assert set(obs) == {"cup"} and obs["cup"].found and obs["cup"].details["size_m"] == 0.03
    assert np.linalg.norm(obs["cup"].pose[:3] - expected_in_torso(tag_in_camera(0.6, 10.0, 20.0))[:3]) < 1e-3
    assert not any(o.found for o in make_perception().perceive(None, frame).values())  # id 5 is not the task's


# ---------------------------------------------------------------------------------------------
# Sensor noise
# ---------------------------------------------------------------------------------------------
def flat_frame(depth_m: float, grey: int = 128) -> CameraFrame:
    return CameraFrame(rgb=np.full((H, W, 3), grey, np.uint8), depth=np.full((H, W), depth_m, np.float32),
                       intrinsics=K.copy(), pose=CAMERA_POSE.copy())


def test_depth_noise_follows_the_kinect_model_and_is_quantised():
    noise = SensorNoise(misregistration_px=(0.0, 0.0), rgb_noise_std=3.0, seed=1)
    for z in (0.7, 1.5):
        out = noise.apply(flat_frame(z))
        err = out.depth.astype(np.float64) - z
        expected = np.sqrt(kinect_depth_sigma(z) ** 2 + 0.001**2 / 12)  # noise + 1 mm quantisation
        assert err.std() == pytest.approx(expected, rel=0.03)
        assert abs(err.mean()) < 3e-4
        np.testing.assert_allclose(out.depth * 1000, np.round(out.depth * 1000), atol=2e-3)  # whole millimetres
    assert kinect_depth_sigma(0.4) == pytest.approx(0.0012) and kinect_depth_sigma(1.4) == pytest.approx(0.0031)
    rgb_err = out.rgb.astype(np.float64) - 128
    assert rgb_err.std() == pytest.approx(3.0, rel=0.03) and out.rgb.dtype == np.uint8


def test_misregistration_shifts_depth_and_ranges_and_edges_drop_out():
    frame = flat_frame(1.0)
    frame.depth[:, 300:] = 2.0  # a step edge at column 300
    noise = SensorNoise(depth_noise=False, misregistration_px=(2.0, 0.0), rgb_noise_std=0.0, depth_range_m=(0.4, 1.8))
    out = noise.apply(frame)
    assert np.all(np.isnan(out.depth[:, :2]))  # shifted in from outside the image
    np.testing.assert_array_equal(out.depth[:, 2:302], 1.0)  # the edge moved 2 px right
    assert np.all(np.isnan(out.depth[:, 302:]))  # 2 m is beyond the far limit
    np.testing.assert_array_equal(out.rgb, frame.rgb)
    assert np.isfinite(frame.depth).all()  # input untouched
    edges = SensorNoise(depth_noise=False, misregistration_px=(0.0, 0.0), rgb_noise_std=0.0, edge_dropout_m=0.03).apply(frame)
    assert np.all(np.isnan(edges.depth[:, 299:301])) and np.isfinite(edges.depth[:, :299]).all() and np.isfinite(edges.depth[:, 301:]).all()
    with pytest.raises(ValueError, match="misregistration_px"):
        SensorNoise(misregistration_px=1.0).apply(frame)
    with pytest.raises(ValueError, match="depth_range_m"):
        SensorNoise(depth_range_m=(2.0, 1.0)).apply(frame)


def test_sensor_noise_is_seeded():
    a, b, c = (SensorNoise(seed=s) for s in (3, 3, 4))
    for n in (a, b, c):
        n.reset(key=11)
    fa, fb, fc = (n.apply(flat_frame(1.0)) for n in (a, b, c))
    np.testing.assert_array_equal(fa.depth, fb.depth)
    np.testing.assert_array_equal(fa.rgb, fb.rgb)
    assert not np.array_equal(fa.rgb, fc.rgb)
    a.reset(key=11)
    np.testing.assert_array_equal(a.apply(flat_frame(1.0)).rgb, fa.rgb)  # reset restarts the stream
    assert not np.array_equal(a.apply(flat_frame(1.0)).rgb, fa.rgb)  # the next frame has fresh noise


# ---------------------------------------------------------------------------------------------
# The MuJoCo scene through the configured sensor
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def scene():
    """The configured backend (sensor noise on), config_a: its noisy frame, its perfect frame, truth."""
    import hydra.utils

    from lfud.plugins.robots.mujoco_backend import MujocoBackend

    backend = hydra.utils.instantiate(OmegaConf.load(CONF / "robot" / "mujoco.yaml"), task=TASK)
    assert isinstance(backend, MujocoBackend) and backend.sensor_noise is not None
    config = named_configurations()["config_a"]
    noise_cfg = backend.sensor_noise
    backend.sensor_noise = None
    backend.reset(config)
    perfect = backend.camera_frame()
    backend.sensor_noise = noise_cfg
    backend.reset(config)
    noisy = backend.camera_frame()
    yield {"backend": backend, "config": config, "noisy": noisy, "perfect": perfect, "truth": backend.object_poses()}
    backend.close()


def test_backend_applies_the_configured_seeded_sensor_noise(scene):
    noisy, perfect = scene["noisy"], scene["perfect"]
    backend = scene["backend"]
    noise = SensorNoise(**dict(backend.sensor_noise))
    noise.reset(key=zlib.crc32(scene["config"].name.encode()))
    expected = noise.apply(perfect)
    np.testing.assert_array_equal(noisy.rgb, expected.rgb)
    np.testing.assert_array_equal(noisy.depth, expected.depth)
    np.testing.assert_array_equal(noisy.pose, perfect.pose)
    assert not np.array_equal(noisy.rgb, perfect.rgb)
    backend.reset(scene["config"])  # same configuration, same frame
    np.testing.assert_array_equal(backend.camera_frame().depth, noisy.depth)
    # depth at (u, v) is the scene's at (u - 1, v), plus noise of the Kinect model
    du = int(backend.sensor_noise["misregistration_px"][0])
    shifted = perfect.depth[:, :-du].astype(np.float64)
    err = noisy.depth[:, du:] - shifted
    ok = np.isfinite(err)
    assert ok.mean() > 0.95
    assert np.std(err[ok] / kinect_depth_sigma(shifted[ok])) == pytest.approx(1.0, abs=0.05)


def test_scene_frame_gives_all_four_tags_within_tolerance(scene):
    obs = make_perception().perceive(scene["backend"], scene["noisy"])
    truth = scene["truth"]
    assert set(obs) == set(OBJECT_NAMES)
    for name in OBJECT_NAMES:
        o = obs[name]
        assert o.method == "aruco_depth", (name, o.details)
        assert np.linalg.norm(o.pose[:3] - truth[name][:3]) < 0.005, name
        assert normal_angle_deg(o.pose[3:], truth[name][3:]) < 2.0, name
        assert np.degrees(quaternion_angle(o.pose[3:], truth[name][3:])) < 4.0, name  # in-plane axis right too
        assert 0.5 < o.quality <= 1.0
    # perceive(backend) without a frame renders one itself (the same, seeded, after a reset)
    scene["backend"].reset(scene["config"])
    again = make_perception().perceive(scene["backend"])
    np.testing.assert_allclose(again["robot_box"].pose, obs["robot_box"].pose)


def test_covered_tag_is_reported_missing_not_invented(scene):
    frame = scene["noisy"]
    rgb = frame.rgb.copy()
    # A sheet of paper over the robot box's tag: its printed face (1.5x the black square) goes white.
    tag = scene["truth"]["robot_box"]
    h = 0.75 * TASK.tags["robot_box"]["size"]
    face = transform_points(compose_poses(invert_pose(frame.pose), tag), np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]]))
    uv = (K @ face.T).T
    cv2.fillConvexPoly(rgb, np.round(uv[:, :2] / uv[:, 2:]).astype(np.int32), (250, 250, 250))
    covered = CameraFrame(rgb=rgb, depth=frame.depth, intrinsics=frame.intrinsics, pose=frame.pose)
    obs = make_perception().perceive(scene["backend"], covered)
    assert obs["robot_box"].pose is None and obs["robot_box"].quality == 0.0
    assert set(observed_poses(obs)) == set(OBJECT_NAMES) - {"robot_box"}


class _OtherRobot:
    """A backend with other objects than the whiteboard's."""

    def object_poses(self):
        return {"cup": np.array([0.5, 0.1, 0.0, 0.0, 0.0, 0.0, 1.0]), "goal": np.array([0.6, -0.1, 0.1, 0.0, 0.0, 0.0, 1.0])}


def test_ground_truth_reports_whatever_the_backend_has():
    from lfud.plugins.perception.ground_truth import GroundTruthPerception

    obs = GroundTruthPerception().perceive(_OtherRobot())
    assert list(obs) == ["cup", "goal"] and all(o.method == "ground_truth" for o in obs.values())
    np.testing.assert_array_equal(obs["goal"].pose, _OtherRobot().object_poses()["goal"])
    noisy = GroundTruthPerception(position_noise=0.01, seed=2).perceive(_OtherRobot())
    assert 0 < np.linalg.norm(noisy["cup"].pose[:3] - obs["cup"].pose[:3]) < 0.06

"""MetaWorld's Sawyer backend and the MetaWorld task plugin (fast: a few hundred MetaWorld steps per test)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("metaworld")

from scipy.spatial.transform import Rotation  # noqa: E402

from lfud.errors import ConfigError, InputError  # noqa: E402
from lfud.geometry import quaternion_angle, wxyz_to_xyzw  # noqa: E402
from lfud.kinematics import kinematics_of  # noqa: E402
from lfud.plugins.robots.metaworld_backend import MetaWorldBackend, task_names  # noqa: E402
from lfud.plugins.tasks.metaworld import (  # noqa: E402
    DEMONSTRATION_SEED_BASE,
    DemonstratorSettings,
    ExpertDemonstrator,
    MetaWorldConfiguration,
    MetaWorldTask,
)
from lfud.robot import ExecutionLog, RobotBackend  # noqa: E402
from lfud.task import DemonstrationFailed, DemonstrationRequest, Task, novel_configurations  # noqa: E402


@pytest.fixture(scope="module")
def task():
    return MetaWorldTask("pick-place-v3")


@pytest.fixture(scope="module")
def backend(task):
    b = MetaWorldBackend(task)
    yield b
    b.close()


@pytest.fixture(scope="module")
def demo_request(task):
    return next(iter(task.demonstration_plan(0)))


@pytest.fixture(scope="module")
def demo(task, backend, demo_request):
    return task.demonstrate(backend, demo_request)


def hold(pose: np.ndarray, opening: float, n: int) -> np.ndarray:
    """``(n, 8)``: ``pose`` (7,) and ``opening`` repeated."""
    return np.tile(np.concatenate([pose, [opening]]), (n, 1))


# --------------------------------------------------------------------------- protocols, names
def test_backend_and_task_implement_the_protocols(task, backend):
    assert isinstance(backend, RobotBackend)
    assert isinstance(task, Task)
    assert backend.description.name == "sawyer" and backend.control_rate_hz == pytest.approx(80.0)
    assert backend.observation_features["observation.state"]["names"] == [*backend.description.joint_names, "gripper"]
    assert backend.observation_features["observation.object_poses"]["shape"] == (14,)
    assert backend.action_features["action"]["shape"] == (8,)
    assert task.object_names == backend.object_names == ("object", "goal")
    assert task.description == "Pick place (MetaWorld pick-place-v3)."


def test_unknown_task_name_lists_the_available_ones():
    with pytest.raises(ConfigError, match="did you mean 'pick-place-v3'") as err:
        MetaWorldTask("pick-plcae-v3")
    for name in ("assembly-v3", "bin-picking-v3", "hammer-v3", "window-close-v3"):
        assert name in str(err.value)
    assert len(task_names()) == 50


def test_missing_metaworld_says_how_to_install_it(monkeypatch):
    import sys

    from lfud.plugins.robots.metaworld_backend import import_metaworld

    monkeypatch.setitem(sys.modules, "metaworld", None)  # as if not installed
    with pytest.raises(ImportError, match=r'pip install -e "\.\[metaworld\]"'):
        import_metaworld()


def test_demonstrator_settings_are_checked():
    with pytest.raises(ConfigError, match="did you mean task.demonstrator.speed"):
        MetaWorldTask("reach-v3", demonstrator={"sped": [0.2, 0.3]})
    with pytest.raises(ConfigError, match="speed must be"):
        DemonstratorSettings(speed=(0.5, 1.5))
    with pytest.raises(ConfigError, match="paces must be a list of some of slowed, grasps, expert"):
        DemonstratorSettings(paces=["slowed", "fast"])
    assert DemonstratorSettings(paces="grasps").paces == ("grasps",)
    assert DemonstratorSettings.from_options({"noise": 0.0}).noise == 0.0
    with pytest.raises(ConfigError, match="finish_after_success must be >= 0 s"):
        DemonstratorSettings(finish_after_success=-1.0)
    with pytest.raises(ConfigError, match="robot.lead must be a whole number of steps >= 0"):
        MetaWorldBackend(MetaWorldTask("pick-place-v3"), lead=-1)


def test_the_expert_finishes_past_the_success_threshold(task, backend, demo_request):
    """The demonstration goes on ``finish_after_success`` s after MetaWorld's first success (the experts stop at
    the region's edge); without it, it rests as soon as success fires."""
    finishing = task.demonstrate(backend, demo_request)
    hasty = MetaWorldTask("pick-place-v3", demonstrator={"finish_after_success": 0.0}).demonstrate(backend, demo_request)
    rest = task.demonstrator.rest_after_success[1] * 80
    first = len(hasty.gripper) - rest  # at the latest
    assert len(finishing.gripper) >= first + 0.9 * task.demonstrator.finish_after_success * 80


# --------------------------------------------------------------------------- reset, poses
def test_reset_is_reproducible_from_the_seed_and_differs_across_seeds(task, backend):
    backend.reset(task.sample_configuration(1000))
    first = backend.object_poses()
    backend.reset(task.sample_configuration(1001))
    other = backend.object_poses()
    backend.reset(task.sample_configuration(1000))
    again = backend.object_poses()
    for name in ("object", "goal"):
        np.testing.assert_array_equal(first[name], again[name])
    assert np.linalg.norm(first["object"][:3] - other["object"][:3]) > 1e-3
    assert np.linalg.norm(first["goal"][:3] - other["goal"][:3]) > 1e-3
    with pytest.raises(InputError, match="not of the task"):
        backend.reset(MetaWorldConfiguration("reach-v3/seed_1", 1))


@pytest.mark.parametrize("name", ["pick-place-v3", "assembly-v3", "hammer-v3", "drawer-close-v3", "drawer-open-v3"])
def test_object_poses_are_the_env_objects_in_the_base_frame(name):
    """Each quaternion order MetaWorld uses (scipy's, MuJoCo's, none), one and two objects, a task whose reset
    observation is stale (drawer-open), with the robot's base moved and turned in the world so that the base
    frame is not the world frame."""
    import mujoco

    b = MetaWorldBackend(MetaWorldTask(name))
    try:
        env = b.env
        base = env.model.body("base").id
        env.model.body_pos[base] += [0.03, -0.02, 0.01]
        turn = Rotation.from_euler("z", 5, degrees=True)
        env.model.body_quat[base] = np.roll((turn * Rotation.from_quat(wxyz_to_xyzw(env.model.body_quat[base]))).as_quat(), 1)
        b.reset(MetaWorldTask(name).sample_configuration(3))
        R, p = env.data.xmat[base].reshape(3, 3), env.data.xpos[base]
        assert np.linalg.norm(p) > 0.03 and not np.allclose(R, np.eye(3))
        poses = b.object_poses()
        mujoco.mj_forward(env.model, env.data)  # the scene as it is (reset()'s own observation is stale in some tasks)
        world = np.asarray(env._get_pos_objects()).reshape(-1, 3)
        quats = np.asarray(env._get_quat_objects()).reshape(-1, 4)
        assert list(poses) == [*["object", "object2"][: len(world)], "goal"]
        for k, name_k in enumerate(list(poses)[:-1]):
            np.testing.assert_allclose(poses[name_k][:3], R.T @ (world[k] - p), atol=1e-12)
            # the env's quaternion, in whichever order it uses, rotated into the base frame
            candidates = [wxyz_to_xyzw(quats[k]), quats[k]] if np.any(quats[k]) else [np.array([0.0, 0.0, 0.0, 1.0])]
            expected = [(Rotation.from_matrix(R).inv() * Rotation.from_quat(c)).as_quat() for c in candidates]
            order = b._quat_orders[k]
            wanted = expected[0] if order in ("wxyz", "none") else expected[1]
            assert quaternion_angle(poses[name_k][3:], wanted) < 1e-9
        np.testing.assert_allclose(poses["goal"][:3], R.T @ (env._target_pos - p), atol=1e-12)
        # tool pose: the hand in the base frame, and the description's kinematics agree from the measured joints
        hand = env.data.body("hand")
        np.testing.assert_allclose(b.tool_pose()[:3], R.T @ (hand.xpos - p), atol=1e-12)
        q, _ = b.joint_state()
        np.testing.assert_allclose(kinematics_of("sawyer").forward(q)[:3], b.tool_pose()[:3], atol=1e-5)
    finally:
        b.close()


def test_quaternion_orders_found_match_metaworld_sources():
    expected = {"pick-place-v3": ["xyzw"], "assembly-v3": ["wxyz"], "hammer-v3": ["wxyz", "wxyz"],
                "drawer-close-v3": ["none"], "stick-push-v3": ["xyzw", "none"]}
    for name, orders in expected.items():
        b = MetaWorldBackend(MetaWorldTask(name))
        try:
            b.reset(MetaWorldTask(name).sample_configuration(0))
            assert b._quat_orders == orders, name
        finally:
            b.close()


# --------------------------------------------------------------------------- execute
def test_execute_tracks_a_tool_target_and_works_the_gripper(task, backend):
    backend.reset(task.sample_configuration(1002))
    start = backend.tool_pose()
    target = start.copy()
    target[:3] += [0.05, 0.03, -0.04]
    log = backend.execute(hold(target, 1.0, 100))
    assert isinstance(log, ExecutionLog) and log.num_steps == 100 and log.rate_hz == pytest.approx(80.0)
    assert log.tracking_error[0] > 0.03  # it starts 7 cm away
    assert log.tracking_error[-1] < 1e-3  # the gravity sag is compensated (the mocap alone leaves 4-5 mm)
    np.testing.assert_allclose(log.tracking_error[-1], np.linalg.norm(backend.tool_pose()[:3] - target[:3]), rtol=1e-9)
    np.testing.assert_allclose(log.tool_poses[-1], backend.tool_pose())
    assert np.all(log.gripper == 1.0) and log.signals["finger_gap"][-1] > 0.95
    closed = backend.execute(hold(target, 0.0, 40))
    assert backend.joint_state()[1] == 0.0 and np.all(closed.gripper == 0.0)
    assert closed.signals["finger_gap"][-1] < 0.35  # closed on nothing: 0.26-0.30
    opened = backend.execute(hold(target, 1.0, 40))
    assert opened.signals["finger_gap"][-1] > 0.95
    for key in ("success", "finger_gap", "reward", "grasp_success", "obj_to_target"):
        assert opened.signals[key].shape == (40,)
    assert opened.signals["object_poses"].shape == (40, 2, 7)


def test_execute_refuses_another_rate_and_malformed_trajectories(task, backend):
    backend.reset(task.sample_configuration(1003))
    row = hold(backend.tool_pose(), 1.0, 3)
    with pytest.raises(ValueError, match="80 Hz"):
        backend.execute(row, rate_hz=100.0)
    with pytest.raises(ValueError, match=r"\(N, 8\)"):
        backend.execute(row[:, :7])
    bad = row.copy()
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        backend.execute(bad)
    assert backend.execute(row, rate_hz=80.0).num_steps == 3
    far = row.copy()
    far[:, 2] = 2.0  # 2 m up: above MetaWorld's hand box
    log = backend.execute(far)
    assert log.events[0][0] == 0 and "3 targets outside MetaWorld's hand box" in log.events[0][1]


def test_kinematics_match_the_backend_tool_pose_along_a_motion(task, backend):
    backend.reset(task.sample_configuration(1004))
    start = backend.tool_pose()
    path = np.linspace(start[:3], start[:3] + [-0.08, 0.06, 0.05], 60)
    traj = np.column_stack([path, np.tile(start[3:], (60, 1)), np.ones(60)])
    log = backend.execute(traj)
    fk = kinematics_of("sawyer").forward(log.joint_positions[::6])
    np.testing.assert_allclose(fk[:, :3], log.tool_poses[::6, :3], atol=1e-5)
    assert np.max(quaternion_angle(fk[:, 3:], log.tool_poses[::6, 3:])) < 1e-4


def test_success_signal_is_metaworlds_info(task, backend, demo, demo_request):
    backend.reset(demo_request.config)
    seen = []
    step = backend.env.step

    def recording_step(action):
        out = step(action)
        seen.append(bool(out[4]["success"]))
        return out

    backend.env.step = recording_step
    try:
        log = backend.execute(demo.action)
    finally:
        del backend.env.step
    np.testing.assert_array_equal(log.signals["success"], seen)
    report = task.check_success(log, demo_request.config)
    assert report.success and report.details["first_success_step"] == int(np.argmax(seen))
    assert "first true at step" in report.reason
    summary = task.execution_summary(log)
    assert summary["first_success_step"] == report.details["first_success_step"] and summary["success_steps"] >= 1


def test_check_success_reads_the_success_signal_only(task, demo_request):
    def log_with(success):
        n = len(success)
        return ExecutionLog(rate_hz=80.0, commanded=np.zeros((n, 8)), joint_positions=np.zeros((n, 7)), gripper=np.ones(n),
                            tool_poses=np.zeros((n, 7)), signals={"success": np.asarray(success, dtype=bool)})

    momentary = task.check_success(log_with([False, False, True, False]), demo_request.config)
    assert momentary.success and momentary.details == {"first_success_step": 2, "success_steps": 1, "success_at_end": False}
    never = task.check_success(log_with([False] * 5), demo_request.config)
    assert not never.success and "never true in 5 steps" in never.reason
    with pytest.raises(InputError, match="no 'success' signal"):
        task.check_success(ExecutionLog(80.0, np.zeros((1, 8)), np.zeros((1, 7)), np.ones(1), np.zeros((1, 7))), demo_request.config)
    with pytest.raises(InputError, match="not a configuration of the MetaWorld task"):
        task.check_success(log_with([True]), MetaWorldConfiguration("hammer-v3/seed_0", 0))


# --------------------------------------------------------------------------- demonstrations
def test_demonstration_plan_is_seeded_apart_from_replay_configurations(task):
    plan = task.demonstration_plan(0)
    requests = [next(plan) for _ in range(3)]
    assert [r.config.seed for r in requests] == [DEMONSTRATION_SEED_BASE + i for i in range(3)]
    assert requests[0].config.name == f"pick-place-v3/seed_{DEMONSTRATION_SEED_BASE}"
    other = next(iter(task.demonstration_plan(1)))
    assert other.config.seed not in [r.config.seed for r in requests]
    replay_seeds = {c.seed for c in novel_configurations(task, 100, 1000)}
    assert replay_seeds == set(range(1000, 1100)) and not replay_seeds & {r.config.seed for r in requests}


def test_a_demonstration_records_what_the_robot_did(task, backend, demo, demo_request):
    T = demo.num_steps
    assert demo.fps == pytest.approx(80.0) and 1.0 < demo.duration < 8.0
    assert demo.joint_positions.shape == (T, 7) and demo.ee_pose.shape == (T, 7) and demo.action.shape == (T, 8)
    assert set(np.unique(demo.gripper)) <= {0.0, 0.5, 1.0} and demo.gripper.min() == 0.0  # the expert grasped
    assert demo.config_name == demo_request.config.name and demo.task == task.description
    np.testing.assert_allclose(kinematics_of("sawyer").forward(demo.joint_positions[::10])[:, :3], demo.ee_pose[::10, :3], atol=1e-5)
    backend.reset(demo_request.config)
    start = backend.object_poses()
    assert list(demo.object_poses) == ["object", "goal"]
    for name in start:
        np.testing.assert_array_equal(demo.object_poses[name], start[name])
        np.testing.assert_array_equal(demo.true_object_poses[name], start[name])
    # the recorded action is what execute() needs to do it again: same path, success
    log = backend.execute(demo.action)
    error = np.linalg.norm(log.tool_poses[:, :3] - demo.ee_pose[:, :3], axis=1)
    assert error[: -backend.lead].max() < 1e-6  # exactly; the last `lead` steps aim at the last row (held)
    assert error.max() < 1e-4
    assert task.check_success(log, demo_request.config).success


def test_demonstrations_are_reproducible_and_differ_across_seeds(task, backend, demo, demo_request):
    again = task.demonstrate(backend, demo_request)
    np.testing.assert_array_equal(again.ee_pose, demo.ee_pose)
    np.testing.assert_array_equal(again.gripper, demo.gripper)
    other = task.demonstrate(backend, DemonstrationRequest(config=demo_request.config, seed=demo_request.seed + 1))
    assert other.num_steps != demo.num_steps or np.max(np.abs(other.ee_pose - demo.ee_pose)) > 5e-3
    n = min(other.num_steps, demo.num_steps)
    assert np.mean(np.linalg.norm(other.ee_pose[:n, :3] - demo.ee_pose[:n, :3], axis=1)) > 2e-3


def test_a_failed_expert_is_a_failed_demonstration(backend, demo_request):
    hurried = MetaWorldTask("pick-place-v3", demonstrator={"max_duration": 0.2})
    with pytest.raises(DemonstrationFailed, match=r"did not succeed .* within 0.2 s .*pace expert\); at the paces slowed, grasps too"):
        hurried.demonstrate(backend, demo_request)
    # a pause may start at the very first step (before any gripper command was in force)
    paused = MetaWorldTask("pick-place-v3", demonstrator={"pause_rate": 80.0, "max_duration": 0.5})
    with pytest.raises(DemonstrationFailed, match="within 0.5 s"):
        paused.demonstrate(backend, demo_request)
    with pytest.raises(InputError, match="needs a MetaWorld backend of that task"):
        MetaWorldTask("reach-v3").demonstrate(backend, next(iter(MetaWorldTask("reach-v3").demonstration_plan(0))))


def test_paces_fall_back_to_the_experts_pace_through_grasps_where_slowing_fails():
    """assembly's expert closes while still descending: slowed through the grasp it misses the nut."""
    name = "assembly-v3"
    slowed = MetaWorldTask(name, demonstrator={"paces": ["slowed"], "max_duration": 6.0})
    default = MetaWorldTask(name, demonstrator={"max_duration": 6.0})
    b = MetaWorldBackend(default)
    try:
        request = next(iter(default.demonstration_plan(0)))
        with pytest.raises(DemonstrationFailed, match="pace slowed"):
            slowed.demonstrate(b, request)
        record = ExpertDemonstrator(name, default.demonstrator).run(b, request)
        assert record["pace"] == "grasps" and record["gripper"].min() < 0.5 and len(record["gripper"]) > 80
        demo = default.demonstrate(b, request)
        np.testing.assert_array_equal(demo.ee_pose, record["ee_pose"])
    finally:
        b.close()


def test_camera_frame_is_consistent_with_its_pose_and_intrinsics(task, backend):
    backend.reset(task.sample_configuration(1005))
    frame = backend.camera_frame()
    assert frame.rgb.shape == (480, 480, 3) and frame.rgb.dtype == np.uint8 and frame.depth.shape == (480, 480)
    # the object (a red puck on the table) projects where the depth image sees a surface at its distance
    obj = backend.object_poses()["object"][:3]
    cam = Rotation.from_quat(frame.pose[3:])
    p = cam.inv().apply(obj - frame.pose[:3])
    u, v, _ = frame.intrinsics @ (p / p[2])
    assert 0 <= u < 480 and 0 <= v < 480
    assert abs(frame.depth[int(round(v)), int(round(u))] - p[2]) < 0.03
    r, g, b = frame.rgb[int(round(v)), int(round(u))].astype(int)
    assert r > g + 40 and r > b + 40  # the puck is red

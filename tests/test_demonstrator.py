"""Scripted demonstrations: content, determinism, and open-loop replay judged by the success check."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from lfud.plugins.tasks.whiteboard_survey.demonstrator import PHASE_NAMES, ScriptedDemonstrator, minimum_jerk
from lfud.geometry import quaternion_angle
from lfud.kinematics import kinematics_of
from lfud.plugins.robots.mujoco_backend import MujocoBackend
from lfud.plugins.tasks.whiteboard_survey import WhiteboardSurvey
from lfud.plugins.tasks.whiteboard_survey.task import OBJECT_NAMES, TASK_DESCRIPTION, named_configurations
from lfud.task import DemonstrationFailed, DemonstrationRequest

FAST = WhiteboardSurvey(demonstrator={"time_scale": 0.5})  # half the durations: same plan shape, quicker tests
SEED = 3


def _runs(phase: np.ndarray) -> list[str]:
    cuts = np.flatnonzero(np.diff(phase)) + 1
    return [PHASE_NAMES[phase[i]] for i in np.concatenate([[0], cuts])]


@pytest.fixture(scope="module")
def recorded():
    backend = MujocoBackend(task=FAST, render_depth=True)
    cfg = named_configurations()["config_a"]
    demo = FAST.demonstrate(backend, DemonstrationRequest(cfg, SEED, {"twitch": True}))
    yield backend, cfg, demo, FAST.scripted_demonstrator().last_log_
    backend.close()


def test_demonstration_content(recorded):
    backend, cfg, demo, log = recorded
    assert demo.fps == 100.0 and demo.task == TASK_DESCRIPTION and demo.config_name == "config_a"
    assert demo.robot == "pr2" and demo.joint_names == backend.description.joint_names
    assert demo.action_names == (*backend.description.joint_names, "gripper")
    assert demo.joint_positions.shape == (demo.num_steps, 7) and demo.action.shape == (demo.num_steps, 8)
    assert 5.0 < demo.duration < 10.0  # half of the 10-20 s of a full-speed demonstration
    assert _runs(demo.true_phase) == ["twitch", "reach", "grasp", "lift", "move_to_box", "draw", "retract"]
    assert demo.phase_names == list(PHASE_NAMES)
    for name in OBJECT_NAMES:
        np.testing.assert_allclose(demo.object_poses[name], cfg.tag_poses()[name], atol=1e-9)
        np.testing.assert_array_equal(demo.object_poses[name], demo.true_object_poses[name])
    assert demo.camera["rgb"].shape == (480, 640, 3) and demo.camera["depth"].shape == (480, 640)
    assert demo.camera["intrinsics"].shape == (3, 3) and demo.camera["pose"].shape == (7,)
    # recorded = measured state: follows the command closely but is not a copy of it
    assert 0 < np.max(np.abs(demo.joint_positions - demo.action[:, :7])) < 0.03
    # the twitch moves the shoulder and comes back before the reach starts
    twitch = demo.true_phase == PHASE_NAMES.index("twitch")
    assert np.ptp(demo.joint_positions[twitch, 0]) > 0.02 and np.ptp(demo.joint_positions[twitch, 4]) < 0.01  # tremor only
    # gripper: open, closes onto the marker (stops at its width), stays closed while drawing
    grasp_end = np.flatnonzero(demo.true_phase == PHASE_NAMES.index("grasp"))[-1]
    assert demo.gripper[0] == pytest.approx(1.0, abs=1e-3) and 0.1 < demo.gripper[grasp_end] < 0.3
    # pauses: the hand rests (near-zero joint speed) for a while during grasping
    speed = np.linalg.norm(np.diff(demo.joint_positions, axis=0), axis=1) * demo.fps
    assert np.sum(speed[demo.true_phase[1:] == PHASE_NAMES.index("grasp")] < 0.01) > 10


def test_commands_come_from_the_projects_ik(recorded):
    """The commanded joints reach the planned tool poses through lfud.kinematics (the one IK solver), to its
    tolerance, at every Cartesian waypoint."""
    backend, _, demo, _ = recorded
    demonstrator = FAST.scripted_demonstrator()
    plan, info = demonstrator.last_plan_, demonstrator.last_ik_info_
    assert info["ik_unconverged"] == 0 and info["ik_max_position_error"] <= demonstrator.ik_tolerance
    kinematics = demonstrator.kinematics(backend.description)
    assert kinematics.joint_names == backend.description.joint_names and kinematics.damping == pytest.approx(1e-6)
    reached = kinematics.forward(demo.action[:, :7] - plan.joint_offsets)  # the twitch is added after the IK
    assert np.max(np.linalg.norm(reached[:, :3] - plan.positions, axis=1)) < 2e-5
    assert np.max(quaternion_angle(reached[:, 3:], plan.quats)) < 2e-5


def test_ee_pose_is_the_tool_frame_pose_at_the_recorded_joints(recorded):
    backend, _, demo, _ = recorded
    kinematics = kinematics_of(backend.description)
    for t in range(0, demo.num_steps, 97):
        fk = kinematics.forward(demo.joint_positions[t])
        # FK holds the torso at the start pose; in the simulation the torso lift yields by up
        # to ~50 µm to the arm's reaction forces during fast moves (0 when still)
        np.testing.assert_allclose(fk[:3], demo.ee_pose[t, :3], atol=1e-4)
        assert quaternion_angle(fk[3:], demo.ee_pose[t, 3:]) < 1e-4


def test_recording_and_open_loop_replay_pass_the_success_check(recorded):
    backend, cfg, demo, log = recorded
    own = FAST.check_success(log, cfg)
    assert own.success, own.reason
    fresh = MujocoBackend(task=FAST, render_depth=False)
    fresh.reset(cfg)
    replay = fresh.execute(demo.state, 100.0)
    report = FAST.check_success(replay, cfg)
    assert report.success, report.reason
    assert [s["box"] for s in report.details["strokes"]] == ["robot", "robot"]
    assert replay.signals["grasp_step"] < report.details["first_contact_step"]
    summary = FAST.execution_summary(replay)
    assert summary["grasp_step"] == replay.signals["grasp_step"] and summary["releases"] == 0 and summary["contacts"] > 50
    assert summary["lift_height"] > 0.1
    # the X drawn in config_a's robot box is in config_c's female box (same row): must fail there
    wrong = FAST.check_success(replay, named_configurations()["config_c"])
    assert not wrong.success and "female" in wrong.reason
    fresh.close()


def test_without_picking_up_the_marker_the_task_fails(recorded):
    _, cfg, demo, _ = recorded
    open_hand = demo.state.copy()
    open_hand[:, 7] = 1.0  # the same arm motion, but the gripper never closes
    backend = MujocoBackend(task=FAST, render_depth=False)
    backend.reset(cfg)
    log = backend.execute(open_hand)
    report = FAST.check_success(log, cfg)
    assert not report.success and "never grasped" in report.reason
    assert log.signals["pen_contact_steps"].size == 0  # the marker stayed in its holder
    backend.close()


def test_same_seed_same_demonstration_bit_identical(recorded):
    _, cfg, demo, _ = recorded
    backend = MujocoBackend(task=FAST, render_depth=False)
    again = FAST.demonstrate(backend, DemonstrationRequest(cfg, SEED, {"twitch": True}))
    np.testing.assert_array_equal(again.joint_positions, demo.joint_positions)
    np.testing.assert_array_equal(again.gripper, demo.gripper)
    np.testing.assert_array_equal(again.true_phase, demo.true_phase)
    demonstrator = FAST.scripted_demonstrator()
    other = demonstrator.plan(backend, cfg, np.random.default_rng(SEED + 1), twitch=True)
    assert other.positions.shape != demonstrator.last_plan_.positions.shape or not np.array_equal(other.positions, demonstrator.last_plan_.positions)
    backend.close()


def test_lift_overhead_variant_draws_nothing():
    backend = MujocoBackend(task=FAST, render_depth=False)
    cfg = named_configurations()["config_b"]
    demo = FAST.demonstrate(backend, DemonstrationRequest(cfg, 11, {"variant": "lift_overhead"}))  # picked up: not a failure
    log = FAST.scripted_demonstrator().last_log_
    assert _runs(demo.true_phase) == ["reach", "grasp", "lift", "lift_overhead"]
    assert log.signals["grasp_step"] >= 0 and log.signals["marker_attached"][-1]
    assert log.signals["pen_contact_steps"].size == 0 and log.signals["marker_lift_height"] > 0.4
    assert demo.ee_pose[-1, 2] > 0.45  # tool above the head (torso frame z)
    report = FAST.check_success(log, cfg)
    assert not report.success and "never touched" in report.reason
    with pytest.raises(ValueError, match="variant"):
        FAST.scripted_demonstrator().plan(backend, cfg, np.random.default_rng(0), variant="juggle")
    backend.close()


def test_a_demonstration_that_fails_the_task_is_refused_not_returned():
    # the pen is planned 2 cm above the board: it never touches it
    hovering = WhiteboardSurvey(demonstrator={"time_scale": 0.5, "pen_press_depth": -0.02})
    backend = MujocoBackend(task=hovering, render_depth=False)
    with pytest.raises(DemonstrationFailed, match=r"config_c \(seed 4\) failed: the pen never touched the board"):
        hovering.demonstrate(backend, DemonstrationRequest(named_configurations()["config_c"], 4))
    backend.close()


def test_minimum_jerk_and_tremor_statistics():
    s = np.linspace(0, 1, 101)
    mj = minimum_jerk(s)
    assert mj[0] == 0 and mj[-1] == 1 and mj[50] == pytest.approx(0.5)
    np.testing.assert_allclose(mj + minimum_jerk(1 - s), 1.0, atol=1e-12)  # symmetric
    demonstrator = ScriptedDemonstrator(tremor_amplitude=0.001, tremor_cutoff_hz=2.0)
    tremor = demonstrator._tremor(200_000, 100.0, np.random.default_rng(0))
    assert np.std(tremor[1000:], axis=0) == pytest.approx([0.001] * 3, rel=0.05)
    spectrum = np.abs(np.fft.rfft(tremor[:, 0])) ** 2
    freqs = np.fft.rfftfreq(len(tremor), 1 / 100.0)
    low, high = spectrum[(freqs > 0.1) & (freqs < 0.5)].mean(), spectrum[(freqs > 20) & (freqs < 40)].mean()
    assert low / high > 50  # low-frequency: ~ (20/2)^2 = 100 for a first-order 2 Hz low-pass


def test_the_scene_is_built_from_the_robot_description(recorded):
    backend = recorded[0]
    pr2, model = backend.description, backend.model
    assert kinematics_of(pr2).joint_names == pr2.joint_names
    np.testing.assert_array_equal(backend.index.arm_qpos, [model.joint(n).qposadr[0] for n in pr2.joint_names])
    assert model.body(pr2.tool_link).id == backend.index.tool_body and model.body(pr2.base_link).id == backend.index.torso_body


@pytest.mark.slow
def test_default_demonstrations_replay_successfully():
    task = WhiteboardSurvey()
    backend = MujocoBackend(task=task, render_depth=False)
    plan = task.demonstration_plan(0)
    for request in plan:
        demo = task.demonstrate(backend, request)
        assert 10.0 <= demo.duration <= 20.0, (request, demo.duration)
        backend.reset(request.config)
        report = task.check_success(backend.execute(demo.state), request.config)
        assert report.success == (request.options["variant"] == "draw"), (request, report.reason)
        if request.options["twitch"]:
            assert demo.true_phase[0] == PHASE_NAMES.index("twitch")
    backend.close()

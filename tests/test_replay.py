"""Task replay: demonstration choice, goal re-targeting, IK failures, velocity re-timing, end to end."""

from __future__ import annotations

import copy
import functools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lfud.demonstration import Demonstration
from lfud.frames import FrameAssignment, transfer_pose
from lfud.geometry import quaternion_angle, relative_pose
from lfud.kinematics import kinematics_of
from lfud.perception import ObjectObservation
from lfud.plugins.policies.dmp import DMPPolicy
from lfud.preprocess import DIMENSION_NAMES, PreprocessedDemos
from lfud.replay import Replayer, summarize_trials
from lfud.robot import ExecutionLog
from lfud.segmentation import Segmentation
from lfud.skills import LibraryDemo, LibrarySegment, SkillLibrary, build_library
from lfud.trajectory import bridge_gaps, failure_runs, retime_for_velocity_limits, spline_trajectory
from lfud.frames import Skill

RATE = 10.0
#: Arm start configuration of the simulated PR2 and one near the marker holder (rad).
Q_START = np.array([1.7, -0.2, 1.2, -1.9, 0.3, -1.0, 0.0])
Q_REACH = np.array([0.9, -0.25, 1.5, -1.8, 0.8, -1.1, -1.0])
TAG_DEMO = np.array([0.48, 0.04, -0.29, 0.5, -0.5, -0.5, 0.5])


# --------------------------------------------------------------------------------------------
# Fakes and builders
# --------------------------------------------------------------------------------------------


class FakeBackend:
    """Records what it is asked to do; executes nothing physically."""

    control_rate_hz = 100.0

    def __init__(self, tag_pose: np.ndarray) -> None:
        self.tag_pose = tag_pose
        self.executed: list[np.ndarray] = []

    def reset(self, config) -> None:
        self.config = config

    def joint_state(self):
        return Q_START.copy(), 1.0

    def object_poses(self):
        return {"tag": self.tag_pose.copy()}

    def execute(self, trajectory, rate_hz=None):
        self.executed.append(np.asarray(trajectory))
        n = len(trajectory)
        return ExecutionLog(rate_hz=self.control_rate_hz, commanded=np.asarray(trajectory), joint_positions=np.asarray(trajectory)[:, :7],
                            gripper=np.asarray(trajectory)[:, 7], tool_poses=np.zeros((n, 7)))


class FakeTask:
    """Judges nothing: a trial that executes is not a success (the replay tests look at the plans)."""

    name = "fake"

    def check_success(self, log, config):
        from lfud.task import SuccessReport

        return SuccessReport(False, "the fake task is never done", {"steps": log.num_steps})

    def execution_summary(self, log):
        return {"fake_steps": log.num_steps}


FAKE_TASK = FakeTask()


class FakePerception:
    def perceive(self, backend, frame=None):
        return {name: ObjectObservation(name, pose, "ground_truth") for name, pose in backend.object_poses().items()}


class Config:
    name = "fake_config"


def arm_demo_library(policy=DMPPolicy, policies_in_skill_frames: bool = True) -> SkillLibrary:
    """One demonstration, two segments: reach from the start to a pose near ``tag`` (frame "tag"),
    then back part of the way (frame "torso"). Poses by FK of a joint-space path (reachable)."""
    arm = kinematics_of("pr2")
    s = np.linspace(0.0, 1.0, 31)
    smooth = s**3 * (10 - 15 * s + 6 * s**2)
    q_out = Q_START + smooth[:, None] * (Q_REACH - Q_START)
    q_back = Q_REACH + smooth[1:, None] * 0.5 * (Q_START - Q_REACH)
    q = np.vstack([q_out, q_back])
    poses = arm.forward(q)
    T = len(q)
    raw = np.column_stack([poses, np.r_[np.ones(31), np.zeros(T - 31)]])
    ts = np.arange(T) / RATE
    pre = PreprocessedDemos([ts], [raw], [raw], np.zeros(8), np.ones(8), [ts], DIMENSION_NAMES)
    demo = Demonstration(robot="pr2", joint_positions=q, gripper=raw[:, 7], fps=RATE, object_poses={"tag": TAG_DEMO}, config_name="demo_config")
    seg = Segmentation(labels=[np.r_[np.zeros(30, int), np.ones(T - 30, int)]])
    fa = FrameAssignment.from_frames(seg.segments, ["tag", "torso"])
    return build_library([demo], pre, seg, fa, policy, policies_in_skill_frames=policies_in_skill_frames)


def moved_tag(dx=(0.03, -0.02, 0.01), yaw_deg=10.0) -> np.ndarray:
    """The demo tag moved by ``dx`` (m) and turned by ``yaw_deg`` about the torso z axis."""
    rot = Rotation.from_euler("z", yaw_deg, degrees=True) * Rotation.from_quat(TAG_DEMO[3:])
    return np.r_[TAG_DEMO[:3] + np.asarray(dx), rot.as_quat()]


@pytest.fixture(scope="module")
def library():
    return arm_demo_library()


# --------------------------------------------------------------------------------------------
# Choosing the demonstration
# --------------------------------------------------------------------------------------------


def constructed_library(frames_per_demo, positions_per_demo) -> SkillLibrary:
    """A library with hand-made demos: only frames and object positions matter for the choice."""
    demos, segments = [], []
    for d, (frames, positions) in enumerate(zip(frames_per_demo, positions_per_demo)):
        poses = {name: np.r_[p, 0, 0, 0, 1.0] for name, p in positions.items()}
        demo = LibraryDemo(episode_index=d, config_name=f"c{d}", num_steps=10, object_poses=poses)
        for k, frame in enumerate(frames):
            demo.segments.append(len(segments))
            segments.append(LibrarySegment(d, k, 3 * k, 3 * k + 3, k, 0, frame, np.zeros(4), np.zeros((4, 7)), None, policy=object()))
        demos.append(demo)
    return SkillLibrary([Skill(0, 0, None)], demos, segments, [np.zeros(10, int)] * len(demos), RATE, {"_target_": "x.Y"})


def test_nearest_demo_is_chosen_among_those_with_every_frame():
    observed = {"cup": np.r_[0.5, 0.0, 0.0, 0, 0, 0, 1.0], "box": np.r_[0.6, 0.3, 0.0, 0, 0, 0, 1.0]}
    lib = constructed_library(
        [["cup", None], ["cup", "box"], ["cup", "torso"], ["cup", "lamp"], ["box", "cup"]],
        [
            {"cup": [0.5, 0.0, 0.0], "box": [0.6, 0.3, 0.0]},  # identical scene, but segment 1 has no frame
            {"cup": [0.55, 0.0, 0.0], "box": [0.6, 0.32, 0.0]},  # 0.05 + 0.02
            {"cup": [0.5, 0.03, 0.0], "box": [0.6, 0.3, 0.05]},  # 0.03 + 0.05
            {"cup": [0.5, 0.0, 0.0], "lamp": [0.0, 0.0, 0.0]},  # frame "lamp" is not seen now
            {"cup": [0.55, 0.0, 0.0], "box": [0.6, 0.32, 0.0]},  # same as demo 1: a tie, the earlier wins
        ],
    )
    choice = Replayer(lib).choose_demo(observed)
    assert choice.demo == 1 and choice.distance == pytest.approx(0.07)
    assert choice.ranked == [1, 4, 2]  # nearest first, the tie in dataset order; unqualified demos left out
    np.testing.assert_allclose(choice.distances[[1, 2, 4]], [0.07, 0.08, 0.07])
    assert np.isinf(choice.distances[[0, 3]]).all()
    assert "segment(s) [1] have no frame" in choice.excluded[0]
    assert "['lamp'] are not observed now" in choice.excluded[3]
    # Moving the box up by 5 cm makes demo 2 the nearest (0.03 + 0.0 vs 0.05 + 0.054).
    observed["box"] = np.r_[0.6, 0.3, 0.05, 0, 0, 0, 1.0]
    assert Replayer(lib).choose_demo(observed).demo == 2


def test_no_qualifying_demo_fails_the_trial_without_executing():
    lib = constructed_library([["tag", None]], [{"tag": TAG_DEMO[:3]}])
    backend = FakeBackend(TAG_DEMO)
    result = Replayer(lib, task=FAKE_TASK).replay_trial(backend, FakePerception(), Config())
    assert not result.success and result.chosen_demo is None
    assert result.reason == "no demonstration qualifies for replay (demo 0: segment(s) [1] have no frame)"
    assert backend.executed == []


# --------------------------------------------------------------------------------------------
# Goal re-targeting through the planning code
# --------------------------------------------------------------------------------------------


def test_goal_keeps_its_pose_relative_to_the_moved_tag(library):
    tag_now = moved_tag()
    task = Replayer(library).plan_task(0, {"tag": tag_now}, Q_START)
    assert task.ok, task.reason
    reach, back = library.replayed_segments(0)
    # The re-targeted goal sits where the demonstrated goal sat relative to the tag.
    np.testing.assert_allclose(relative_pose(tag_now, task.reports[0].goal), relative_pose(TAG_DEMO, reach.goal), atol=1e-12)
    # The tag turned by 10 degrees about z, so the goal turned with it (and swung about the tag,
    # away from a pure shift by the tag's displacement).
    assert np.degrees(quaternion_angle(task.reports[0].goal[3:], reach.goal[3:])) == pytest.approx(10.0)
    assert np.linalg.norm(task.reports[0].goal[:3] - (reach.goal[:3] + tag_now[:3] - TAG_DEMO[:3])) > 0.01
    # The plan ends at that goal (within the DMP's goal threshold), and IK put the tool there.
    plan0, plan1 = task.plans
    np.testing.assert_allclose(plan0.poses[-1], task.reports[0].goal, atol=0.01)
    end_of_reach = task.joint_waypoints[task.segment_of_waypoint == 0][-1]
    np.testing.assert_allclose(kinematics_of("pr2").forward(end_of_reach)[:3], plan0.poses[-1, :3], atol=2e-4)
    # The torso-frame goal stays; the second plan starts where the first ended.
    np.testing.assert_array_equal(task.reports[1].goal, back.goal)
    np.testing.assert_allclose(plan1.poses[0], plan0.poses[-1], atol=1e-12)
    # The first plan starts at the tool pose of the start configuration.
    np.testing.assert_allclose(plan0.poses[0], kinematics_of("pr2").forward(Q_START), atol=1e-12)


def test_the_whole_motion_moves_and_turns_with_its_frame(library):
    """Planned from the demonstrated start carried along with the tag, a skill-frame policy repeats
    the demonstrated path rigidly attached to the tag; a torso-frame policy only shifts its goal."""
    tag_now = moved_tag(yaw_deg=15.0)
    reach = library.replayed_segments(0)[0]
    assert reach.policy_frame == "tag"
    replayer = Replayer(library)
    start_now = transfer_pose(reach.poses[0], TAG_DEMO, tag_now)
    goal_now = replayer.retarget_goal(reach, {"tag": tag_now})
    plan = replayer.plan_segment(reach, start_now, goal_now, {"tag": tag_now})
    demo_path_now = transfer_pose(reach.poses, TAG_DEMO, tag_now)
    np.testing.assert_allclose(plan.poses[: len(demo_path_now)], demo_path_now, atol=1e-9)
    # Velocities are the mapped ones: they integrate to the path.
    np.testing.assert_allclose(np.diff(plan.poses[:, :3], axis=0) / replayer.plan_dt, plan.velocities[1:, :3], atol=1e-9)
    torso_library = arm_demo_library(policies_in_skill_frames=False)
    torso_reach = torso_library.replayed_segments(0)[0]
    assert torso_reach.policy_frame == "torso"
    torso_plan = Replayer(torso_library).plan_segment(torso_reach, start_now, goal_now, {"tag": tag_now})
    np.testing.assert_allclose(torso_plan.poses[-1], plan.poses[-1], atol=0.01)
    assert np.max(np.linalg.norm(torso_plan.poses[: len(demo_path_now), :3] - demo_path_now[:, :3], axis=1)) > 0.005


def test_translation_only_shifts_the_goal_and_keeps_its_orientation(library):
    tag_now = moved_tag()
    task = Replayer(library, translation_only=True).plan_task(0, {"tag": tag_now}, Q_START)
    assert task.ok, task.reason
    goal_demo = library.replayed_segments(0)[0].goal
    np.testing.assert_allclose(task.reports[0].goal[:3], goal_demo[:3] + (tag_now[:3] - TAG_DEMO[:3]), atol=1e-12)
    np.testing.assert_array_equal(task.reports[0].goal[3:], goal_demo[3:])


# --------------------------------------------------------------------------------------------
# IK failures
# --------------------------------------------------------------------------------------------


def test_unreachable_goal_is_reported_per_segment_and_nothing_runs(library):
    far = moved_tag(dx=(3.0, 0.0, 0.0), yaw_deg=0.0)
    backend = FakeBackend(far)
    result = Replayer(library, task=FAKE_TASK).replay_trial(backend, FakePerception(), Config())
    assert not result.success and backend.executed == []
    first, second = result.segments
    assert not first.ok and first.reason.startswith("goal unreachable")
    assert first.frame == "tag" and first.goal[0] > 3.0
    assert second.reason == "not attempted: an earlier segment failed"
    assert result.reason.startswith(f"segment 0 (skill {first.skill}, label 0, frame tag): goal unreachable")
    summary = summarize_trials([result])
    assert summary["successes"] == 0 and sum(summary["failure_reasons"].values()) == 1


def library_with_an_unreachable_twin(library: SkillLibrary) -> SkillLibrary:
    """Demo 0 of ``library`` twice, same scene; the first copy's first goal is moved 3 m away."""
    lib = copy.deepcopy(library)
    twin = copy.deepcopy(lib.demos[0])
    twin.segments = []
    for seg in [copy.deepcopy(s) for s in lib.demo_segments(0)]:
        seg.demo = 1
        twin.segments.append(len(lib.segments))
        lib.segments.append(seg)
    lib.demos.append(twin)
    lib.labels.append(lib.labels[0].copy())
    lib.segments[lib.demos[0].segments[0]].poses[-1, 0] += 3.0
    return lib


def test_a_failed_plan_moves_on_to_the_next_nearest_demo(library):
    lib = library_with_an_unreachable_twin(library)
    nearest_only = Replayer(lib, demo_attempts=1, task=FAKE_TASK).replay_trial(FakeBackend(TAG_DEMO), FakePerception(), Config())
    assert nearest_only.chosen_demo == 0 and nearest_only.reason.startswith("segment 0") and "goal unreachable" in nearest_only.reason
    backend = FakeBackend(TAG_DEMO)
    result = Replayer(lib, demo_attempts=2, task=FAKE_TASK).replay_trial(backend, FakePerception(), Config())
    # Demo 0 (the tie goes to the earlier) fails to plan, demo 1 plans and runs; nothing ran before.
    assert result.chosen_demo == 1 and len(backend.executed) == 1
    assert len(result.failed_plans) == 1 and result.failed_plans[0].startswith("demo 0: segment 0") and "goal unreachable" in result.failed_plans[0]
    assert all(rep.ok for rep in result.segments)
    # Both unreachable: the reason lists every attempt and nothing runs.
    both = copy.deepcopy(lib)
    both.segments[both.demos[1].segments[0]].poses[-1, 0] += 3.0
    backend = FakeBackend(TAG_DEMO)
    failed = Replayer(both, demo_attempts=5, task=FAKE_TASK).replay_trial(backend, FakePerception(), Config())
    assert not failed.success and backend.executed == [] and failed.failed_plans[0].startswith("demo 0")
    assert failed.reason.startswith("every plan failed (demo 0: segment 0") and "; demo 1: segment 0" in failed.reason
    with pytest.raises(ValueError, match="demo_attempts must be an integer >= 1"):
        Replayer(lib, demo_attempts=0)


def test_hold_failed_goals_keeps_an_unreachable_object_frame_goal_where_it_was_demonstrated(library):
    far = moved_tag(dx=(3.0, 0.0, 0.0), yaw_deg=0.0)  # segment 0 (frame "tag") moved out of reach
    backend = FakeBackend(far)
    result = Replayer(library, hold_failed_goals=True, task=FAKE_TASK).replay_trial(backend, FakePerception(), Config())
    first, second = result.segments
    assert first.ok and first.goal_held and not second.goal_held and second.ok
    np.testing.assert_array_equal(first.goal, library.replayed_segments(0)[0].goal)
    assert len(backend.executed) == 1  # planned with the held goal, then executed
    assert len(result.failed_plans) == 1 and result.failed_plans[0].startswith("demo 0: segment 0") and "goal unreachable" in result.failed_plans[0]
    assert summarize_trials([result])["successes_with_held_goals"] == 0  # the fake configuration's check fails
    result.success = True
    assert summarize_trials([result])["successes_with_held_goals"] == 1
    # The held segment is planned as at the demonstration: the same plan as with the tag where it was then.
    held = Replayer(library).plan_task(0, {"tag": far}, Q_START, held_goals=frozenset({0}))
    at_demo = Replayer(library).plan_task(0, {"tag": TAG_DEMO}, Q_START)
    np.testing.assert_allclose(held.plans[0].poses, at_demo.plans[0].poses, atol=1e-12)
    # Off (the constructor default): nothing is held and nothing runs.
    off = Replayer(library, task=FAKE_TASK).replay_trial(FakeBackend(far), FakePerception(), Config())
    assert not off.segments[0].ok and not off.segments[0].goal_held


def test_hold_failed_goals_never_holds_a_torso_frame_goal(library):
    lib = copy.deepcopy(library)
    torso_segment = lib.segments[lib.demos[0].segments[1]]
    assert torso_segment.frame == "torso"
    torso_segment.poses[-1, 0] += 3.0  # its goal is out of reach wherever the tag is
    backend = FakeBackend(TAG_DEMO)
    result = Replayer(lib, hold_failed_goals=True, task=FAKE_TASK).replay_trial(backend, FakePerception(), Config())
    assert not result.success and backend.executed == []
    assert result.reason.startswith("segment 1 (skill") and not any(s.goal_held for s in result.segments)
    with pytest.raises(ValueError, match="unknown replay settings"):
        Replayer.from_config(lib, {"hold_failed_goal": True})
    assert Replayer.from_config(lib, {"hold_failed_goals": True}).hold_failed_goals


def test_failure_runs_and_gap_bridging():
    ok = np.array([True, False, False, True, True, False, True])
    assert failure_runs(ok) == [(1, 2), (5, 5)]
    q = np.arange(7, dtype=float)[:, None] * np.ones((1, 7))
    q[[1, 2, 5]] = 99.0
    filled, bridged, bad = bridge_gaps(q, ok, q_before=np.full(7, -1.0), max_gap=2)
    assert bridged == 3 and bad is None
    np.testing.assert_allclose(filled[:, 0], [0, 1, 2, 3, 4, 5, 6])  # linear between neighbours
    # A run at the start uses the configuration before the path as its left neighbour.
    filled, bridged, bad = bridge_gaps(np.array([[9.0], [2.0]]), np.array([False, True]), np.array([0.0]), max_gap=1)
    assert bad is None and filled[0, 0] == pytest.approx(1.0)
    # Too long, or reaching the end: not bridged.
    assert bridge_gaps(q, ok, np.zeros(7), max_gap=1)[2] == (1, 2)
    assert bridge_gaps(q[:3], ok[:3], np.zeros(7), max_gap=5)[2] == (1, 2)


# --------------------------------------------------------------------------------------------
# Velocity re-timing and the spline
# --------------------------------------------------------------------------------------------


def test_retiming_slows_only_the_intervals_that_need_it():
    q = np.array([[0.0, 0.0], [0.05, 0.0], [0.65, 0.1], [0.65, 0.1]])
    times = retime_for_velocity_limits(q, dt=0.1, velocity_limits=np.array([1.0, 2.0]))
    # 0.05 rad in 0.1 s is fine; 0.6 rad at 1 rad/s needs 0.6 s; the hold keeps 0.1 s.
    np.testing.assert_allclose(times, [0.0, 0.1, 0.7, 0.8])


def test_spline_respects_velocity_limits_and_reaches_every_waypoint():
    rng = np.random.default_rng(3)
    q = np.cumsum(rng.normal(0.0, 0.005, size=(40, 3)), axis=0)
    q[20:] += np.array([0.8, -0.5, 0.0])  # a jump the limits must absorb
    vmax = np.array([0.5, 1.0, 2.0])
    times = retime_for_velocity_limits(q, 0.1, 0.8 * vmax)
    samples, knots = spline_trajectory(times, q, 100.0, vmax)
    steps = np.diff(np.vstack([q[:1], samples]), axis=0)
    assert np.all(np.abs(steps) <= vmax / 100.0 + 1e-12)
    np.testing.assert_array_equal(samples[-1], q[-1])
    # Knots on the control grid are hit exactly by the spline (it interpolates).
    on_grid = np.flatnonzero(np.abs(knots * 100 - np.round(knots * 100)) < 1e-9)[1:]
    np.testing.assert_allclose(samples[np.round(knots[on_grid] * 100).astype(int) - 1], q[on_grid], atol=1e-9)
    # Slow waypoints keep their nominal 0.1 s; only the jump takes longer, at least its re-timed
    # duration at 80 % of the limit (the spline may stretch it further: a cubic peaks above its chord).
    intervals = np.diff(knots)
    np.testing.assert_allclose(np.delete(intervals, 19), 0.1)
    assert intervals[19] >= abs(q[20, 0] - q[19, 0]) / (0.8 * 0.5) - 1e-9


def test_replayed_joint_commands_stay_within_velocity_limits(library):
    """A 10x faster replay than demonstrated must be slowed down to the arm's velocity limits."""
    arm = kinematics_of("pr2")
    fast = Replayer(library, {"time_scale": 0.1}, settle_time=0.0)
    task = fast.plan_task(0, {"tag": moved_tag()}, Q_START)
    assert task.ok, task.reason
    traj, knots = fast.joint_trajectory(task, 100.0)
    steps = np.diff(np.vstack([Q_START, traj[:, :7]]), axis=0)
    assert np.max(np.abs(steps) / (arm.velocity_limits() / 100.0)) <= 1.0 + 1e-9
    # The plan as timed by the DMPs would have exceeded the limits by far: it was slowed down.
    nominal_speed = np.abs(np.diff(task.joint_waypoints, axis=0)) / fast.plan_dt / arm.velocity_limits()
    assert nominal_speed.max() > 1.5
    assert knots[-1] > (task.joint_waypoints.shape[0] - 1) * fast.plan_dt + 0.1
    lower, upper = arm.joint_limits()
    assert np.all((traj[:, :7] >= lower) & (traj[:, :7] <= upper))
    assert np.all((traj[:, 7] >= 0.0) & (traj[:, 7] <= 1.0))
    assert sum(r.duration for r in task.reports) == pytest.approx(knots[-1])


def test_bad_settings_are_rejected(library):
    with pytest.raises(ValueError, match="unknown policy_settings"):
        Replayer(library, {"speed": 2.0})
    with pytest.raises(ValueError, match="velocity_limit_scale must be in"):
        Replayer(library, velocity_limit_scale=1.5)
    with pytest.raises(TypeError, match="SkillLibrary"):
        Replayer("library.json")


def test_one_broken_trial_does_not_stop_the_others(library):
    class Broken(FakeBackend):
        def reset(self, config):
            if config.name == "bad":
                raise RuntimeError("scene failed to build")

    good, bad = Config(), Config()
    bad.name = "bad"
    backend = Broken(moved_tag(dx=(3.0, 0.0, 0.0)))
    results = Replayer(library, task=FAKE_TASK).replay_trials(backend, FakePerception(), [bad, good], progress=False)
    assert results[0].reason == "RuntimeError: scene failed to build"
    assert results[1].reason.startswith("segment 0")


# --------------------------------------------------------------------------------------------
# End to end in simulation
# --------------------------------------------------------------------------------------------


def test_learned_library_draws_the_x_in_a_novel_configuration(tmp_path):
    """Record two fast demonstrations, learn (true phases as the segmentation: an oracle, so this
    tests replay, not the segmenters), infer frames, build and save the library, replay the loaded
    library in a configuration not demonstrated, and pass the success check."""
    from lfud.plugins.frames.endpoint_cluster import EndpointClusterFrames
    from lfud.plugins.perception.ground_truth import GroundTruthPerception
    from lfud.plugins.robots.mujoco_backend import MujocoBackend
    from lfud.plugins.tasks.whiteboard_survey import WhiteboardSurvey
    from lfud.preprocess import Preprocessor
    from lfud.segmentation import true_phase_segmentation
    from lfud.task import DemonstrationRequest

    task = WhiteboardSurvey(demonstrator={"time_scale": 0.6})
    backend = MujocoBackend(task=task, width=160, height=120, render_depth=False)
    named = task.named_configurations()
    demos = []
    for k, (name, seed) in enumerate((("config_a", 11), ("config_c", 12))):
        demos.append(task.demonstrate(backend, DemonstrationRequest(named[name], seed)))
        demos[-1].episode_index = k
    pre = Preprocessor().transform(demos)
    unsmoothed = Preprocessor(smoothing_radius=0).transform(demos)  # examples and endpoints where they really were
    segmentation = true_phase_segmentation(demos, pre)
    frames = EndpointClusterFrames().infer(segmentation, [r[:, :7] for r in unsmoothed.raw], [d.object_poses for d in demos])
    library = build_library(demos, pre, segmentation, frames, DMPPolicy, examples=unsmoothed)
    phase_of_label = segmentation.diagnostics["phase_of_label"]
    by_phase = {demos[0].phase_names[phase_of_label[s.label]]: s.frame for s in library.demo_segments(0)}
    assert by_phase == {"reach": "marker_holder", "grasp": "marker_holder", "lift": "marker_holder",
                        "move_to_box": "robot_box", "draw": "robot_box", "retract": "robot_box"}
    loaded = SkillLibrary.load(library.save(tmp_path / "library"))
    config = task.sample_configuration(4242)
    result = Replayer(loaded, task=task).replay_trial(backend, GroundTruthPerception(), config)
    assert result.success, (result.reason, [s.as_dict() for s in result.segments])
    assert result.execution["grasp_step"] >= 0 and result.execution["contacts"] > 0

    # in two worker processes, each with its own simulator: the same trials, in the same order
    configs = [task.sample_configuration(seed) for seed in (4242, 7, 99)]
    serial = Replayer(loaded, task=task).replay_trials(backend, GroundTruthPerception(), configs, progress=False)
    backend.close()
    make_backend = functools.partial(MujocoBackend, task=task, width=160, height=120, render_depth=False)
    parallel = Replayer(loaded, task=task).replay_trials_in_workers(make_backend, GroundTruthPerception, configs, n_jobs=2, progress=False)

    def comparable(r):
        return {k: v for k, v in r.as_dict().items() if k != "seconds"}

    assert [comparable(r) for r in parallel] == [comparable(r) for r in serial]


def test_replayer_builds_from_its_yaml(library):
    from pathlib import Path

    import yaml

    from lfud.plugins.tasks.whiteboard_survey import WhiteboardSurvey
    from lfud.task import novel_configurations

    settings = yaml.safe_load((Path(__file__).resolve().parents[1] / "conf" / "replay" / "default.yaml").read_text())
    replayer = Replayer.from_config(library, {**settings, "translation_only": True, "time_scale": 2.0})
    assert replayer.translation_only and replayer.time_scale == 2.0 and replayer.plan_dt == pytest.approx(0.1)
    assert replayer.velocity_limit_scale == settings["velocity_limit_scale"]
    with pytest.raises(ValueError, match=r"unknown replay settings \['speed'\]"):
        Replayer.from_config(library, {**settings, "speed": 1.0})
    task = WhiteboardSurvey()
    configs = novel_configurations(task, 3, settings["config_seed"])
    assert [c.name for c in configs] == [f"sampled_{settings['config_seed'] + i}" for i in range(3)]
    assert not {c.name for c in configs} & set(task.named_configurations())


# --------------------------------------------------------------------------------------------
# End-effector control: the plans go to the backend as tool poses, no IK
# --------------------------------------------------------------------------------------------


class FakeToolBackend(FakeBackend):
    """A backend that takes tool-pose targets (``control: ee``), like MetaWorld's mocap-driven Sawyer."""

    def __init__(self, tag_pose: np.ndarray) -> None:
        import dataclasses

        from lfud.robot import RobotDescription

        super().__init__(tag_pose)
        self.description = dataclasses.replace(RobotDescription.load("pr2"), control="ee")
        self.start_pose = kinematics_of("pr2").forward(Q_START)

    def tool_pose(self):
        return self.start_pose.copy()

    def execute(self, trajectory, rate_hz=None):
        self.executed.append(np.asarray(trajectory))
        n = len(trajectory)
        return ExecutionLog(rate_hz=self.control_rate_hz, commanded=np.asarray(trajectory), joint_positions=np.zeros((n, 7)),
                            gripper=np.asarray(trajectory)[:, 7], tool_poses=np.asarray(trajectory)[:, :7])


class NoKinematics:
    def __getattr__(self, name):
        raise AssertionError(f"end-effector control must not use kinematics (asked for {name})")


def test_end_effector_control_sends_the_plans_as_tool_poses_at_the_control_rate(library):
    tag_now = moved_tag()
    backend = FakeToolBackend(tag_now)
    replayer = Replayer(library, task=FAKE_TASK, kinematics=NoKinematics(), settle_time=0.2)
    result = replayer.replay_trial(backend, FakePerception(), Config())
    assert result.reason == "the fake task is never done" and result.execution["fake_steps"] == len(backend.executed[0])
    traj = backend.executed[0]
    assert traj.shape[1] == 8  # tool pose + gripper
    np.testing.assert_allclose(np.linalg.norm(traj[:, 3:7], axis=1), 1.0, atol=1e-9)
    planned = sum(s.duration for s in result.segments)
    assert len(traj) == pytest.approx(planned * backend.control_rate_hz + 0.2 * backend.control_rate_hz, abs=2)
    # the first segment (frame "tag") ends at its goal moved with the tag; the path starts at the measured tool pose
    reach = result.segments[0]
    end_of_reach = traj[int(round(reach.duration * backend.control_rate_hz)) - 1]
    np.testing.assert_allclose(end_of_reach[:3], reach.goal[:3], atol=0.01)
    assert np.linalg.norm(traj[0, :3] - backend.start_pose[:3]) < 0.02
    np.testing.assert_allclose(traj[-1], traj[-2])  # settling: the last command held

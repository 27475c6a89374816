"""The whiteboard survey: configurations, tag geometry, the success check on exact, hand-made logs, and the
task plugin behind :class:`lfud.task.Task`."""

import numpy as np
import pytest

from lfud.geometry import relative_pose, transform_points
from lfud.robot import ExecutionLog
from lfud.task import DemonstrationRequest, SuccessReport, Task
from lfud.plugins.tasks.whiteboard_survey import WhiteboardSurvey
from lfud.plugins.tasks.whiteboard_survey.task import (
    CHECKBOX_SIDE,
    CHECKBOX_TAG_SIZE,
    HOLDER_TAG_SIZE,
    INCH,
    OBJECT_NAMES,
    SIGNALS,
    TAGS,
    TASK_DESCRIPTION,
    TaskConfiguration,
    check_success,
    extract_strokes,
    make_configuration,
    named_configurations,
    sample_configuration,
    validate_configuration,
)


def test_named_configurations_are_valid_and_move_the_robot_box():
    configs = named_configurations()
    assert sorted(configs) == ["config_a", "config_b", "config_c"]
    for c in configs.values():
        assert validate_configuration(c) == [], c.name
    assert sorted(c.robot_slot() for c in configs.values()) == [0, 1, 2]
    robot_xy = np.array([c.checkbox_poses["robot"][:2] for c in configs.values()])
    assert np.min([np.linalg.norm(a - b) for i, a in enumerate(robot_xy) for b in robot_xy[i + 1:]]) > 0.06
    boards = np.array([c.board_pose for c in configs.values()])
    holders = np.array([c.holder_pose for c in configs.values()])
    assert np.ptp(boards[:, :2], axis=0).min() > 0.01 and np.ptp(holders[:, :2], axis=0).min() > 0.01


def test_sampler_is_seeded_and_valid():
    a, b = sample_configuration(7), sample_configuration(7)
    np.testing.assert_array_equal(a.board_pose, b.board_pose)
    assert all(np.array_equal(a.checkbox_poses[k], b.checkbox_poses[k]) for k in a.checkbox_poses)
    assert not np.array_equal(sample_configuration(8).board_pose, a.board_pose)
    slots = set()
    for seed in range(40):
        c = sample_configuration(seed)
        assert validate_configuration(c) == [], (seed, validate_configuration(c))
        slots.add(c.robot_slot())
    assert slots == {0, 1, 2}  # the robot box really goes to every row


def test_validation_catches_overlap_and_off_board_boxes():
    base = named_configurations()["config_a"]
    # Shift the male box onto the robot box's row: overlap.
    bad = make_configuration("bad", (0.62, 0.31, -0.0873), {"robot": 0, "male": 1, "female": 2}, (0.52, 0.04, 0.0),
                             box_offsets={"male": (-0.09, 0.0)})
    assert any("overlap" in p for p in validate_configuration(bad))
    off = make_configuration("off", (0.62, 0.31, 0.0), {"robot": 0, "male": 1, "female": 2}, (0.52, 0.04, 0.0),
                             box_offsets={"female": (0.06, 0.0)})
    assert any("sticks out" in p for p in validate_configuration(off))
    on_board = make_configuration("hb", (0.62, 0.31, 0.0), {"robot": 0, "male": 1, "female": 2}, (0.62, 0.31, 0.0))
    assert any("holder" in p for p in validate_configuration(on_board))
    with pytest.raises(ValueError, match="labels"):
        TaskConfiguration("x", base.board_pose, {"robot": base.board_pose}, base.holder_pose)
    with pytest.raises(ValueError, match="unit norm"):
        TaskConfiguration("x", np.array([0, 0, 0, 0, 0, 0, 2.0]), base.checkbox_poses, base.holder_pose)


def test_tag_poses_sit_one_inch_left_of_each_box():
    c = named_configurations()["config_b"]
    tags = c.tag_poses()
    assert set(tags) == set(OBJECT_NAMES) == set(TAGS) and len({row["id"] for row in TAGS.values()}) == 4
    for label in ("robot", "male", "female"):
        local = relative_pose(c.checkbox_poses[label], tags[f"{label}_box"])
        # black-square edge to box edge = one inch, on the robot's left (+y), flat, facing up
        assert local[1] - CHECKBOX_TAG_SIZE / 2 - CHECKBOX_SIDE / 2 == pytest.approx(INCH, abs=1e-12)
        assert abs(local[0]) < 1e-12
        tag_z = transform_points(np.r_[0, 0, 0, tags[f"{label}_box"][3:]], np.array([[0, 0, 1.0]]))[0]
        np.testing.assert_allclose(tag_z, [0, 0, 1], atol=1e-12)
        # marker-frame x points to the robot's right (-y of the box)
        tag_x = transform_points(np.r_[0, 0, 0, local[3:]], np.array([[1.0, 0, 0]]))[0]
        np.testing.assert_allclose(tag_x, [0, -1, 0], atol=1e-12)
    holder_tag_z = transform_points(np.r_[0, 0, 0, relative_pose(c.holder_pose, tags["marker_holder"])[3:]], np.array([[0, 0, 1.0]]))[0]
    np.testing.assert_allclose(holder_tag_z, [-1, 0, 0], atol=1e-12)  # faces the robot


def test_extract_strokes_bridges_short_gaps_only():
    steps = np.array([10, 11, 12, 15, 16, 30, 31])
    assert extract_strokes(steps, max_gap_steps=3) == [(0, 4), (5, 6)]
    assert extract_strokes(steps, max_gap_steps=1) == [(0, 2), (3, 4), (5, 6)]
    assert extract_strokes(np.array([], dtype=int)) == []


def _log_with_strokes(config, strokes_board_xy, grasp_step=5, n=200, attached_from=None):
    """An ExecutionLog whose pen contacts trace the given board-frame line segments."""
    steps, points = [], []
    k = 50
    for p0, p1 in strokes_board_xy:
        for s in np.linspace(0, 1, 20):
            xy = np.asarray(p0) + s * (np.asarray(p1) - np.asarray(p0))
            points.append(transform_points(config.board_pose, np.array([[xy[0], xy[1], 0.0]]))[0])
            steps.append(k)
            k += 1
        k += 20
    attached = np.zeros(n, bool)
    attached[(grasp_step if attached_from is None else attached_from):] = grasp_step >= 0
    z = np.zeros((n, 8))
    return ExecutionLog(rate_hz=100.0, commanded=z, joint_positions=z[:, :7], gripper=z[:, 7], tool_poses=np.zeros((n, 7)),
                        signals={"pen_contact_steps": np.array(steps), "pen_contact_points": np.array(points), "marker_attached": attached,
                                 "grasp_step": grasp_step, "release_steps": [], "marker_lift_height": 0.15})


def _x_in(config, label, half=0.02):
    c = relative_pose(config.board_pose, config.checkbox_poses[label])[:2]
    return [(c + [-half, -half], c + [half, half]), (c + [-half, half], c + [half, -half])]


def test_success_check_on_exact_logs():
    cfg = named_configurations()["config_a"]
    ok = check_success(_log_with_strokes(cfg, _x_in(cfg, "robot")), cfg)
    assert ok.success, ok.reason
    assert [s["box"] for s in ok.details["strokes"]] == ["robot", "robot"]
    assert ok.details["strokes"][0]["length"] == pytest.approx(0.04 * np.sqrt(2), rel=1e-9)
    # X in the male box
    r = check_success(_log_with_strokes(cfg, _x_in(cfg, "male")), cfg)
    assert not r.success and "male" in r.reason
    # two parallel strokes: not an X
    c = relative_pose(cfg.board_pose, cfg.checkbox_poses["robot"])[:2]
    r = check_success(_log_with_strokes(cfg, [(c + [-0.02, -0.01], c + [0.02, -0.01]), (c + [-0.02, 0.01], c + [0.02, 0.01])]), cfg)
    assert not r.success and "cross" in r.reason
    # a stroke running out of the box does not count
    r = check_success(_log_with_strokes(cfg, [(c + [-0.02, -0.02], c + [0.02, 0.02]), (c + [-0.02, 0.02], c + [0.05, -0.05])]), cfg)
    assert not r.success and "1 stroke" in r.reason
    # never grasped / grasped after drawing / not held while drawing
    assert "never grasped" in check_success(_log_with_strokes(cfg, _x_in(cfg, "robot"), grasp_step=-1), cfg).reason
    assert "before" in check_success(_log_with_strokes(cfg, _x_in(cfg, "robot"), grasp_step=60), cfg).reason
    assert "not held" in check_success(_log_with_strokes(cfg, _x_in(cfg, "robot"), attached_from=100), cfg).reason


# ---------------------------------------------------------------------------------------------
# The task plugin
# ---------------------------------------------------------------------------------------------
def test_the_plugin_is_a_task_with_the_whiteboard_objects_and_one_tag_table():
    task = WhiteboardSurvey()
    assert isinstance(task, Task)
    assert task.name == "whiteboard_survey" and task.description == TASK_DESCRIPTION
    assert task.object_names == OBJECT_NAMES
    assert task.tags == {"robot_box": {"id": 0, "size": CHECKBOX_TAG_SIZE}, "male_box": {"id": 1, "size": CHECKBOX_TAG_SIZE},
                         "female_box": {"id": 2, "size": CHECKBOX_TAG_SIZE}, "marker_holder": {"id": 3, "size": HOLDER_TAG_SIZE}}
    task.tags["robot_box"]["id"] = 9  # a copy: the table cannot be changed from outside
    assert task.tags["robot_box"]["id"] == 0
    a, b = task.sample_configuration(7), sample_configuration(7)
    assert a.name == "sampled_7" and np.array_equal(a.board_pose, b.board_pose)
    assert sorted(task.named_configurations()) == ["config_a", "config_b", "config_c"]


def test_the_plugin_judges_from_the_signals():
    task = WhiteboardSurvey()
    cfg = named_configurations()["config_a"]
    log = _log_with_strokes(cfg, _x_in(cfg, "robot"))
    report = task.check_success(log, cfg)
    assert isinstance(report, SuccessReport) and report.success, report.reason
    assert report.details == check_success(log, cfg).details
    assert task.execution_summary(log) == {"grasp_step": 5, "releases": 0, "contacts": 40, "lift_height": 0.15}
    # the same log with the marker lifted too little: read from the signals, not from anywhere else
    low = ExecutionLog(**{**log.__dict__, "signals": {**log.signals, "marker_lift_height": 0.01}})
    assert "lifted only 0.010 m" in task.check_success(low, cfg).reason
    # a longer minimum stroke than the strokes drawn (0.057 m): the X no longer counts
    assert not WhiteboardSurvey(min_stroke_length=0.06).check_success(log, cfg).success
    # a log of a backend that does not simulate the whiteboard survey is named so
    bare = ExecutionLog(**{**log.__dict__, "signals": {"success": True}})
    with pytest.raises(ValueError, match="lack.*pen_contact_steps.*robot=mujoco"):
        task.check_success(bare, cfg)
    with pytest.raises(TypeError, match="TaskConfiguration"):
        task.check_success(log, "config_a")
    assert set(SIGNALS) == set(log.signals)


def test_demonstration_plan_is_the_papers_seven_requests():
    plan = WhiteboardSurvey().demonstration_plan(2)
    assert len(plan) == 7 and all(isinstance(r, DemonstrationRequest) for r in plan)
    assert [r.config.name for r in plan] == ["config_a", "config_a", "config_b", "config_b", "config_c", "config_c", "config_b"]
    assert [r.seed for r in plan] == [2000 + i for i in range(7)]
    assert [r.options["variant"] for r in plan] == ["draw"] * 6 + ["lift_overhead"]
    assert [r.options["twitch"] for r in plan] == [True, False, False, True, False, True, False]
    configs = named_configurations()
    assert all(np.array_equal(r.config.board_pose, configs[r.config.name].board_pose) for r in plan)


def test_demonstrator_settings_come_from_the_task():
    task = WhiteboardSurvey(demonstrator={"time_scale": 0.8, "ik_iterations": 40})
    demonstrator = task.scripted_demonstrator()
    assert demonstrator.time_scale == 0.8 and demonstrator.ik_iterations == 40 and demonstrator.x_half_length == 0.022
    assert task.scripted_demonstrator() is demonstrator  # built once
    task.demonstrator = {"time_scale": 0.5}
    assert task.scripted_demonstrator().time_scale == 0.5  # rebuilt after a change
    with pytest.raises(ValueError, match="task.demonstrator.time_scal is not an option.*did you mean task.demonstrator.time_scale"):
        WhiteboardSurvey(demonstrator={"time_scal": 0.8}).scripted_demonstrator()
    with pytest.raises(ValueError, match="task.demonstrator.ik_iterations must be"):
        WhiteboardSurvey(demonstrator={"ik_iterations": "many"}).scripted_demonstrator()
    with pytest.raises(ValueError, match="twitch, variant"):
        WhiteboardSurvey().demonstrate(None, DemonstrationRequest(named_configurations()["config_a"], 0, {"twich": True}))


def test_task_yaml_builds_the_plugin_and_its_demonstrator(tmp_path):
    from pathlib import Path

    import hydra.utils
    from omegaconf import OmegaConf

    cfg = OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "task" / "whiteboard_survey.yaml")
    cfg.demonstrator.time_scale = 0.8  # what task.demonstrator.time_scale=0.8 on the command line sets
    task = hydra.utils.instantiate(cfg)
    assert isinstance(task, WhiteboardSurvey) and task.min_stroke_length == 0.015 and task.name == cfg.name == "whiteboard_survey"
    with pytest.raises(ValueError, match="task.name of the whiteboard survey is 'whiteboard_survey', got 'pick-place-v3'.*task=metaworld"):
        WhiteboardSurvey(name="pick-place-v3")  # task.name=pick-place-v3 without task=metaworld
    demonstrator = task.scripted_demonstrator()
    assert demonstrator.time_scale == 0.8 and list(demonstrator.duration_jitter) == [0.8, 1.25]
    # the YAML states every demonstrator setting, at the constructor's defaults
    import inspect

    from lfud.plugins.tasks.whiteboard_survey.demonstrator import ScriptedDemonstrator

    defaults = {n: p.default for n, p in inspect.signature(ScriptedDemonstrator).parameters.items()}
    stated = OmegaConf.to_container(OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "task" / "whiteboard_survey.yaml"))
    assert set(stated["demonstrator"]) == set(defaults)
    assert {k: list(v) if isinstance(v, tuple) else v for k, v in defaults.items()} == stated["demonstrator"]


def test_scene_geometry_draws_the_checkboxes_and_the_contacts():
    from lfud.viz import Drawing

    task = WhiteboardSurvey()
    cfg = named_configurations()["config_a"]
    (boxes,) = task.scene_geometry(cfg)
    assert isinstance(boxes, Drawing) and boxes.name == "checkboxes" and boxes.kind == "lines"
    assert boxes.labels == ["robot", "male", "female"]
    assert boxes.colors.tolist() == [[0, 170, 0], [120, 120, 120], [120, 120, 120]]
    for label, outline in zip(boxes.labels, boxes.positions):  # each outline is its box's square, closed
        local = transform_points(np.r_[-cfg.checkbox_poses[label][:3], 0, 0, 0, 1], outline)
        np.testing.assert_allclose(outline[0], outline[-1])
        assert np.max(np.linalg.norm(local[:, :2], axis=1)) == pytest.approx(CHECKBOX_SIDE / np.sqrt(2), rel=1e-9)
    robot, male = cfg.checkbox_poses["robot"][:3], cfg.checkbox_poses["male"][:3]
    log = _log_with_strokes(cfg, [])
    log.signals.update(pen_contact_steps=np.array([6, 7, 8]), pen_contact_points=np.vstack([robot, robot + [0.01, 0, 0], male]))
    _, contacts = task.scene_geometry(cfg, log)
    assert contacts.name == "contacts" and contacts.kind == "points" and contacts.positions.shape == (3, 3)
    assert contacts.colors.tolist() == [[0, 170, 0], [0, 170, 0], [220, 0, 0]]
    (unknown,) = task.scene_geometry(None, log)
    assert unknown.colors.tolist() == [[255, 140, 0]] * 3

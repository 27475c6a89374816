"""Task configurations, tag geometry and the success check on exact, hand-made logs."""

import numpy as np
import pytest

from lfud.geometry import relative_pose, transform_points
from lfud.robot import ExecutionLog
from lfud.plugins.tasks.whiteboard_survey.task import (
    CHECKBOX_SIDE,
    CHECKBOX_TAG_SIZE,
    INCH,
    OBJECT_NAMES,
    TAG_IDS,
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
    assert set(tags) == set(OBJECT_NAMES) and len(set(TAG_IDS.values())) == 4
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
                        pen_contact_steps=np.array(steps), pen_contact_points=np.array(points), marker_attached=attached,
                        grasp_step=grasp_step, marker_lift_height=0.15)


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

"""Skill examples at a finer rate than the segmentation (``Preprocessor.examples_rate_hz``)."""

from __future__ import annotations

import numpy as np
import pytest

from lfud.demonstration import Demonstration
from lfud.errors import ConfigError
from lfud.frames import FrameAssignment
from lfud.pipeline import examples_at_their_rate
from lfud.plugins.policies.dmp import DMPPolicy
from lfud.preprocess import Preprocessor, labels_at_steps
from lfud.segmentation import Segmentation
from lfud.skills import build_library

FPS = 50.0


def _demos() -> list[Demonstration]:
    """Two 2-second demonstrations of no known robot (tool pose recorded) at 50 Hz: a reach, a quick dip, a carry."""
    demos = []
    for i in range(2):
        t = np.arange(int(2 * FPS) + 1) / FPS
        xyz = np.column_stack([0.3 * t + 0.02 * i, 0.05 * np.sin(3 * t), 0.2 - 0.05 * np.exp(-((t - 0.75) / 0.05) ** 2)])
        pose = np.column_stack([xyz, np.zeros((t.size, 3)), np.ones(t.size)])
        demos.append(Demonstration(joint_positions=np.zeros((t.size, 0)), gripper=np.where(t < 0.75, 1.0, 0.0), fps=FPS,
                                   object_poses={"cup": np.array([0.5 + 0.1 * i, 0.0, 0.0, 0, 0, 0, 1.0])}, ee_pose=pose,
                                   config_name=f"config_{i}", episode_index=i))
    return demos


def _learned(preprocessor: Preprocessor):
    demos = _demos()
    unsmoothed = Preprocessor(rate_hz=preprocessor.rate_hz, smoothing_radius=0).transform(demos)
    steps = [ts.size for ts in unsmoothed.timestamps]
    labels = [np.r_[[0] * 7, [1], [2] * (n - 8)] for n in steps]  # a one-step dip at 0.7 s
    segmentation = Segmentation(labels, -1.0)
    assignment = FrameAssignment.from_frames(segmentation.segments, ["torso", None, "cup"] * 2)
    return demos, unsmoothed, segmentation, assignment


def test_examples_at_a_finer_rate_keep_every_segment_and_its_frame():
    preprocessor = Preprocessor(rate_hz=10.0, examples_rate_hz=40.0)
    demos, unsmoothed, segmentation, assignment = _learned(preprocessor)
    examples, moved, moved_assignment = examples_at_their_rate(preprocessor, demos, unsmoothed, segmentation, assignment)
    assert np.allclose(np.diff(examples.timestamps[0]), 0.025)
    assert [(s.sequence, s.label) for s in moved.segments] == [(s.sequence, s.label) for s in segmentation.segments]
    assert moved_assignment.frames == assignment.frames and moved_assignment.skills == assignment.skills
    for coarse, fine in zip(segmentation.segments, moved.segments):  # each segment spans the same time, +- half a coarse step
        t10, t40 = unsmoothed.timestamps[coarse.sequence], examples.timestamps[fine.sequence]
        assert abs(t40[fine.start] - t10[coarse.start]) <= 0.05 + 1e-9 and abs(t40[fine.end - 1] - t10[coarse.end - 1]) <= 0.05 + 1e-9
    dip = moved.segments[1]
    assert 4 <= dip.end - dip.start <= 5  # one 10 Hz step is four 40 Hz samples (five where a tie rounds its way)
    library = build_library(demos, examples, moved, moved_assignment, lambda: DMPPolicy(), examples=examples)
    assert library.rate_hz == pytest.approx(40.0)
    assert library.segments[1].policy is not None  # at 10 Hz the dip has 2 samples, too few for a policy
    coarse_library = build_library(demos, unsmoothed, segmentation, assignment, lambda: DMPPolicy(), examples=unsmoothed)
    assert coarse_library.segments[1].policy is None


@pytest.mark.parametrize("examples_rate_hz", [None, 10.0, 5.0])
def test_examples_at_the_segmentation_rate_are_the_segmentation_steps(examples_rate_hz):
    preprocessor = Preprocessor(rate_hz=10.0, examples_rate_hz=examples_rate_hz)
    assert preprocessor.examples_preprocessor().rate_hz == 10.0
    demos, unsmoothed, segmentation, assignment = _learned(preprocessor)
    out = examples_at_their_rate(preprocessor, demos, unsmoothed, segmentation, assignment)
    assert out[0] is unsmoothed and out[1] is segmentation and out[2] is assignment


def test_examples_preprocessor_is_unsmoothed_and_keeps_the_rest():
    preprocessor = Preprocessor(rate_hz=10.0, smoothing_radius=3, include_gripper=False, examples_rate_hz=40.0)
    finer = preprocessor.examples_preprocessor()
    assert (finer.rate_hz, finer.smoothing_radius, finer.include_gripper) == (40.0, 0, False)
    assert Preprocessor(rate_hz=None, examples_rate_hz=40.0).examples_preprocessor().rate_hz is None  # own samples already


def test_labels_at_steps_moves_labels_to_the_nearest_step_in_time():
    demos = _demos()
    coarse = Preprocessor(rate_hz=10.0, smoothing_radius=0).transform(demos)
    fine = Preprocessor(rate_hz=40.0, smoothing_radius=0).transform(demos)
    labels = [np.arange(ts.size) for ts in coarse.timestamps]
    moved = labels_at_steps(labels, coarse, fine)
    assert np.array_equal(moved[0][:6], [0, 0, 0, 1, 1, 1])  # 0.05 s ties go to the earlier step
    with pytest.raises(ValueError, match="labels\\[0\\]"):
        labels_at_steps([labels[0][:-1], labels[1]], coarse, fine)


def test_bad_examples_rate_is_a_config_error():
    with pytest.raises(ConfigError, match="examples_rate_hz must be > 0"):
        Preprocessor(examples_rate_hz=-1.0).check_params()

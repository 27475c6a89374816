"""The shipped default dataset: lerobot and lfud both read it, and its object poses match the scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lfud.dataset import load_demonstrations, open_lerobot_dataset
from lfud.plugins.tasks.whiteboard_survey import WhiteboardSurvey

TASK = WhiteboardSurvey()

ROOT = Path(__file__).resolve().parents[1] / "datasets" / "whiteboard_survey"


@pytest.fixture(scope="module")
def demos():
    return load_demonstrations(ROOT)


def test_lerobot_and_lfud_read_the_embedded_dataset(demos):
    ds = open_lerobot_dataset(ROOT)
    assert ds.num_episodes == 7 == len(demos)
    assert ds.num_frames == sum(d.num_steps for d in demos)
    assert ds.fps == 100 and ds.meta.info.codebase_version == "v3.0"
    assert [d.config_name for d in demos] == ["config_a", "config_a", "config_b", "config_b", "config_c", "config_c", "config_b"]
    assert [d.phase_names[d.true_phase[0]] for d in demos] == ["twitch", "reach", "reach", "twitch", "reach", "twitch", "reach"]
    assert "lift_overhead" in {demos[6].phase_names[p] for p in demos[6].true_phase}


def test_object_poses_match_the_scene(demos):
    configs = TASK.named_configurations()
    for d in demos:
        tags = configs[d.config_name].tag_poses()
        assert list(d.object_poses) == list(TASK.object_names)
        for name in TASK.object_names:
            np.testing.assert_allclose(d.true_object_poses[name], tags[name], atol=1e-6)  # float32 storage
            # perceived (ArUco + depth, with sensor noise) within a few millimetres of the truth
            assert np.linalg.norm(d.object_poses[name][:3] - tags[name][:3]) < 0.005, (d.episode_index, name)

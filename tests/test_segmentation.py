"""Segmentation results: gripper events made segment boundaries."""

import numpy as np
import pytest

from lfud.segmentation import Segmentation, split_at_gripper_events


def test_split_at_gripper_events_cuts_a_segment_through_a_grasp_and_shares_the_new_label():
    # Demo 0: label 5 runs through the grasp (opening 1 -> 0 at step 3); demo 1: label 5 ends where it closes,
    # then label 2 runs through the release (0 -> 1 at step 6). Demo 2's gripper hardly moves: no events.
    labels = [np.array([5, 5, 5, 5, 5, 2, 2]), np.array([5, 5, 5, 2, 2, 2, 2, 2]), np.array([2, 2, 5, 5])]
    gripper = [np.array([1, 1, 1, 0, 0, 0, 0.0]), np.array([1, 1, 1, 0, 0, 0, 1, 1.0]), np.array([1, 1, 0.95, 0.95])]
    seg = Segmentation(labels, -3.0, {"chosen_chain": 1})
    out = split_at_gripper_events(seg, gripper)
    # old labels 2, 5 -> 0, 1; "5 after an event" -> 2, "2 after an event" -> 3
    assert [lab.tolist() for lab in out.labels] == [[1, 1, 1, 2, 2, 0, 0], [1, 1, 1, 0, 0, 0, 3, 3], [0, 0, 1, 1]]
    assert out.diagnostics == {"chosen_chain": 1, "gripper_splits": 2} and out.log_likelihood == -3.0
    assert [lab.tolist() for lab in seg.labels][0] == [5, 5, 5, 5, 5, 2, 2]  # the input is not changed
    with pytest.raises(ValueError, match="gripper\\[1\\]"):
        split_at_gripper_events(seg, [gripper[0], gripper[1][:-1], gripper[2]])

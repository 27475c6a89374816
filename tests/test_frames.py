"""Frame inference (Niekum's endpoint clustering, endpoint spread) and the goal transfer."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lfud.frames import (
    TORSO_FRAME,
    FrameAssignment,
    FrameInferer,
    endpoints_in_frames,
    transfer_pose,
)
from lfud.geometry import compose_poses, quaternion_angle, relative_pose
from lfud.plugins.frames import EndpointClusterFrames, EndpointVarianceFrames
from lfud.segmentation import Segmentation

CONF = Path(__file__).resolve().parents[1] / "conf"
SEG_LEN = 4  # samples per constructed segment


def pose(xyz, rotvec=(0.0, 0.0, 0.0)):
    return np.concatenate([np.asarray(xyz, float), Rotation.from_rotvec(rotvec).as_quat()])


def build(demos):
    """Segmentation + ee poses from ``demos``: per demo a list of (label, endpoint pose (7,)).

    Every segment is SEG_LEN samples long; only its last sample (the endpoint) matters, the
    other samples are set far away so that using any other sample would break the tests.
    """
    labels, poses = [], []
    for segs in demos:
        labels.append(np.repeat([lab for lab, _ in segs], SEG_LEN))
        rows = []
        for _, end in segs:
            rows += [pose([9.0, 9.0, 9.0])] * (SEG_LEN - 1) + [end]
        poses.append(np.array(rows))
    return Segmentation(labels), poses


# Object placements: the cup and the board move (and turn) a lot between demonstrations.
CUPS = [pose([0.5, 0.1, -0.2], [0, 0, 0.3]), pose([0.6, -0.2, -0.2], [0, 0, -0.9]),
        pose([0.4, 0.3, -0.25], [0.1, 0, 1.6]), pose([0.7, 0.0, -0.1], [0, 0.2, 2.5])]
BOARDS = [pose([0.3, -0.5, 0.1], [0, 0, 1.0]), pose([0.2, 0.5, 0.0], [0, 0, -2.0]),
          pose([0.5, -0.6, 0.2], [0.3, 0, 0.2]), pose([0.1, 0.6, -0.1], [0, 0, 2.9])]
REACH = pose([0.0, 0.0, 0.08], [np.pi, 0, 0])  # 8 cm above the cup, pointing down
DRAW = pose([0.05, 0.1, 0.02])  # a point on the board
HOME = pose([0.3, 0.0, 0.1])  # a fixed point in the torso frame


def frames_of(n):
    return [{"cup": CUPS[i], "board": BOARDS[i]} for i in range(n)]


def noisy(p, rng, sigma=0.003):
    q = p.copy()
    q[:3] += rng.normal(0, sigma, 3)
    return q


def test_unambiguous_frames_and_clusters():
    rng = np.random.default_rng(0)
    demos = [[(0, noisy(compose_poses(CUPS[i], REACH), rng)), (1, noisy(HOME, rng))] for i in range(4)]
    seg, poses = build(demos)
    out = EndpointClusterFrames(distance_threshold=0.03).infer(seg, poses, frames_of(4))
    assert out.frames == ["cup", TORSO_FRAME] * 4
    assert [(s.label, s.frame) for s in out.skills] == [(0, "cup"), (1, TORSO_FRAME)]
    assert out.segment_skill.tolist() == [0, 1] * 4
    assert out.skill_of(2, 1).frame == TORSO_FRAME and out.skill_of(3, 0).frame == "cup"
    cup_cluster = [c for c in out.diagnostics["clusters"] if c.label == 0 and c.frame == "cup"]
    assert len(cup_cluster) == 1 and cup_cluster[0].members == (0, 2, 4, 6)
    np.testing.assert_allclose(cup_cluster[0].centroid, REACH[:3], atol=0.005)
    # No other frame explains label 0: its endpoints are far apart in torso and board frames.
    assert all(c.frame == "cup" for c in out.diagnostics["clusters"] if c.label == 0)
    assert isinstance(EndpointClusterFrames(), FrameInferer)


def test_ambiguous_goes_to_largest_cluster_and_singleton_is_unassigned():
    cups = [CUPS[0], CUPS[0], CUPS[2], CUPS[3]]  # demos 0 and 1: same cup placement
    frames = [{"cup": cups[i], "board": BOARDS[i]} for i in range(4)]
    demos = [
        # label 0: at the cup in demos 0-2 (cup cluster of 3; torso cluster of 2 from demos 0, 1),
        # somewhere unrelated in demo 3 (a singleton in every frame).
        # label 1: at HOME in demos 0-2 (torso cluster of 3; cup cluster of 2 from demos 0, 1).
        [(0, compose_poses(cups[0], REACH)), (1, HOME)],
        [(0, compose_poses(cups[1], REACH)), (1, HOME)],
        [(0, compose_poses(cups[2], REACH)), (1, HOME)],
        [(0, pose([-0.4, 0.9, 0.6])), (1, pose([0.9, -0.9, -0.6]))],
    ]
    seg, poses = build(demos)
    out = EndpointClusterFrames(distance_threshold=0.02).infer(seg, poses, frames)
    assert out.frames == ["cup", TORSO_FRAME] * 3 + [None, None]
    clusters = {(c.label, c.frame): c.members for c in out.diagnostics["clusters"]}
    assert clusters[(0, "cup")] == (0, 2, 4) and clusters[(0, TORSO_FRAME)] == (0, 2)
    assert clusters[(1, TORSO_FRAME)] == (1, 3, 5) and clusters[(1, "cup")] == (1, 3)
    assert [(s.label, s.frame) for s in out.skills] == [(0, "cup"), (0, None), (1, TORSO_FRAME), (1, None)]
    assert out.skill_of(3, 0) == out.skills[1]


def test_shared_label_reach_and_draw_become_two_skills():
    rng = np.random.default_rng(1)
    # Each demo: reach the cup (label 0), carry (label 1, ends at HOME), draw on the board (label 0 again).
    demos = [
        [(0, noisy(compose_poses(CUPS[i], REACH), rng)), (1, noisy(HOME, rng)), (0, noisy(compose_poses(BOARDS[i], DRAW), rng))]
        for i in range(3)
    ]
    seg, poses = build(demos)
    out = EndpointClusterFrames(distance_threshold=0.03).infer(seg, poses, frames_of(3))
    assert [(s.label, s.frame) for s in out.skills] == [(0, "board"), (0, "cup"), (1, TORSO_FRAME)]
    assert out.num_skills == 3
    for i in range(3):
        assert [s.frame for s in out.skill_sequence(i)] == ["cup", TORSO_FRAME, "board"]
        assert out.skill_of(i, 0).index == 1 and out.skill_of(i, 2).index == 0
    assert len(out.segments_of(0)) == 3 and all(s.label == 0 and s.start == 2 * SEG_LEN for s in out.segments_of(0))
    # The spread rule assigns one frame per label: it cannot split reach from draw.
    var = EndpointVarianceFrames(max_spread=0.05).infer(seg, poses, frames_of(3))
    assert var.frames[0] is None and var.frames[1] == TORSO_FRAME


def test_orientation_weight_separates_endpoints_that_differ_only_in_rotation():
    # Same positions relative to the cup, but the hand turned by 90 degrees in demo 1.
    demos = [[(0, compose_poses(CUPS[0], REACH))], [(0, compose_poses(CUPS[1], compose_poses(REACH, pose([0, 0, 0], [0, 0, np.pi / 2]))))]]
    seg, poses = build(demos)
    assert EndpointClusterFrames(0.02).infer(seg, poses, frames_of(2)).frames == ["cup", "cup"]
    assert EndpointClusterFrames(0.02, orientation_weight=0.1).infer(seg, poses, frames_of(2)).frames == [None, None]


def test_variance_picks_lowest_spread_and_rejects_above_threshold():
    rng = np.random.default_rng(2)
    # The cup moves by only ~2 cm: every frame's endpoints lie within a 5 cm threshold, but the
    # cup frame is the most consistent one.
    cups = [compose_poses(CUPS[0], pose(rng.normal(0, 0.01, 3), [0, 0, rng.normal(0, 0.05)])) for _ in range(4)]
    frames = [{"cup": c, "board": BOARDS[i]} for i, c in enumerate(cups)]
    demos = [[(0, noisy(compose_poses(c, REACH), rng, 0.001)), (1, pose(rng.uniform(-0.5, 0.5, 3)))] for c in cups]
    seg, poses = build(demos)
    out = EndpointVarianceFrames(max_spread=0.05).infer(seg, poses, frames)
    spreads = out.diagnostics["spreads"]
    names = out.diagnostics["frame_names"]
    assert names == [TORSO_FRAME, "board", "cup"]
    assert spreads[0][2] < 0.003 and spreads[0][0] > 0.005
    assert out.frames == ["cup", None] * 4  # label 1 ends at random places: no frame explains it
    # Exact spread: RMS distance to the mean, checked on the torso frame by hand.
    ends = np.array([p[SEG_LEN - 1, :3] for p in poses])  # label 0 ends at its last sample
    assert spreads[0][0] == pytest.approx(np.sqrt(np.mean(np.sum((ends - ends.mean(0)) ** 2, axis=1))))
    # Clustering ties here (all 4 cluster in every frame); the tighter cluster wins.
    assert EndpointClusterFrames(0.2).infer(seg, poses, frames).frames[0::2] == ["cup"] * 4
    assert EndpointVarianceFrames(max_spread=0.0005).infer(seg, poses, frames).frames == [None] * 8


def test_missing_object_is_not_evaluated_for_that_demo():
    demos = [[(0, compose_poses(CUPS[i], REACH))] for i in range(3)]
    seg, poses = build(demos)
    frames = [{"cup": CUPS[0]}, {"cup": CUPS[1]}, {}]
    table = endpoints_in_frames(seg, poses, frames)
    assert table.frame_names == [TORSO_FRAME, "cup"]
    assert table.available().tolist() == [[True, True], [True, True], [True, False]]
    np.testing.assert_allclose(table.endpoints[1, 1, :3], REACH[:3], atol=1e-12)
    out = EndpointClusterFrames(0.02).infer(seg, poses, frames)
    assert out.frames == ["cup", "cup", None]


def test_bad_input_is_rejected_with_clear_errors():
    seg, poses = build([[(0, HOME)]])
    with pytest.raises(ValueError, match="torso"):
        EndpointClusterFrames().infer(seg, poses, [{TORSO_FRAME: HOME}])
    with pytest.raises(ValueError, match=r"ee_poses\[0\].*\(4, 7\)"):
        EndpointClusterFrames().infer(seg, [poses[0][:3]], [{}])
    with pytest.raises(ValueError, match="one dict per sequence"):
        EndpointClusterFrames().infer(seg, poses, [])
    with pytest.raises(ValueError, match="distance_threshold"):
        EndpointClusterFrames(distance_threshold=-1).infer(seg, poses, [{}])
    with pytest.raises(ValueError, match="candidate_frames"):
        EndpointVarianceFrames().infer(seg, poses, [{"cup": np.zeros(3)}])


def test_plugins_build_from_their_yaml():
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    cluster = instantiate(OmegaConf.load(CONF / "frames" / "endpoint_cluster.yaml"))
    variance = instantiate(OmegaConf.load(CONF / "frames" / "endpoint_variance.yaml"))
    assert isinstance(cluster, EndpointClusterFrames) and cluster.distance_threshold == 0.05
    assert isinstance(variance, EndpointVarianceFrames) and variance.max_spread == 0.05


# ---------------------------------------------------------------------------------- transfer_pose


def test_transfer_pose_by_hand():
    tag_then = pose([0.0, 0.0, 0.0])
    goal = pose([0.1, 0.0, 0.0])
    tag_now = pose([1.0, 0.0, 0.0], [0, 0, np.pi / 2])  # moved 1 m along x and turned 90° about z
    out = transfer_pose(goal, tag_then, tag_now)
    np.testing.assert_allclose(out[:3], [1.0, 0.1, 0.0], atol=1e-12)
    assert quaternion_angle(out[3:], tag_now[3:]) < 1e-9
    out_t = transfer_pose(goal, tag_then, tag_now, translation_only=True)
    np.testing.assert_allclose(out_t, pose([1.1, 0.0, 0.0]), atol=1e-12)


def test_transfer_pose_keeps_the_pose_relative_to_a_moved_and_rotated_tag():
    rng = np.random.default_rng(3)
    for _ in range(5):
        tag_then = pose(rng.normal(0, 0.3, 3), rng.normal(0, 1.0, 3))
        tag_now = pose(rng.normal(0, 0.3, 3), rng.normal(0, 1.0, 3))
        offset = pose(rng.normal(0, 0.1, 3), rng.normal(0, 1.0, 3))
        goal = compose_poses(tag_then, offset)
        out = transfer_pose(goal, tag_then, tag_now)
        rel = relative_pose(tag_now, out)
        np.testing.assert_allclose(rel[:3], offset[:3], atol=1e-10)
        assert quaternion_angle(rel[3:], offset[3:]) < 1e-7
        # Translation only: displacement equals the tag's, orientation untouched.
        out_t = transfer_pose(goal, tag_then, tag_now, translation_only=True)
        np.testing.assert_allclose(out_t[:3] - goal[:3], tag_now[:3] - tag_then[:3], atol=1e-12)
        np.testing.assert_array_equal(out_t[3:], goal[3:])
    # A batch of poses (a whole trajectory) transfers row by row.
    batch = np.stack([compose_poses(tag_then, pose(rng.normal(0, 0.1, 3))) for _ in range(3)])
    np.testing.assert_allclose(transfer_pose(batch, tag_then, tag_now), np.stack([transfer_pose(b, tag_then, tag_now) for b in batch]))


def test_transfer_pose_torso_goal_stays_and_sign_is_kept():
    identity = np.array([0, 0, 0, 0, 0, 0, 1.0])
    goal = pose([0.4, -0.1, 0.2], [0.3, -0.2, 2.0])
    goal[3:] = -goal[3:] if goal[6] > 0 else goal[3:]  # a w < 0 quaternion must come back as it is
    np.testing.assert_allclose(transfer_pose(goal, identity, identity), goal, atol=1e-12)
    with pytest.raises(ValueError, match="frame_now"):
        transfer_pose(goal, identity, identity[:3])


def test_assignment_validates_lengths():
    seg, _ = build([[(0, HOME), (1, HOME)]])
    with pytest.raises(ValueError, match="one frame per segment"):
        FrameAssignment.from_frames(seg.segments, ["cup"])


def test_clusters_from_one_arrangement_are_uninformative():
    """Two demonstrations in the same arrangement agree in every frame; only a third, in another
    arrangement, can say which frame a skill is about."""
    from lfud.plugins.frames.endpoint_cluster import EndpointClusterFrames, arrangement_ids
    from lfud.segmentation import Segmentation

    cup_a = np.array([0.5, 0.0, 0.0, 0, 0, 0, 1.0])
    cup_b = np.array([0.5, 0.3, 0.0, 0, 0, 0, 1.0])
    box_a = np.array([0.3, -0.2, 0.0, 0, 0, 0, 1.0])
    box_b = np.array([0.2, -0.3, 0.0, 0, 0, 0, 1.0])
    frames = [{"cup": cup_a, "box": box_a}, {"cup": cup_a, "box": box_a}, {"cup": cup_b, "box": box_b}]
    assert arrangement_ids(frames, 0.01).tolist() == [0, 0, 1]
    assert arrangement_ids(frames, 0.0).tolist() == [0, 1, 2]
    offset = np.array([0.0, 0.05, 0.1])  # the skill ends 10 cm above the cup (plus a little sideways)

    def demo_path(cup):
        end = cup[:3] + offset
        return np.column_stack([np.linspace([0.1, 0.1, 0.3], end, 10), np.tile([0, 0, 0, 1.0], (10, 1))])

    seg = Segmentation([np.zeros(10, int)] * 3)
    paths = [demo_path(f["cup"]) for f in frames]
    result = EndpointClusterFrames(distance_threshold=0.02).infer(seg, paths, frames)
    assert result.frames == ["cup", "cup", "cup"]
    # Only the two same-arrangement demonstrations: they agree in the cup, box AND torso frames.
    plain = EndpointClusterFrames(distance_threshold=0.02, arrangement_tolerance=0.0).infer(Segmentation([np.zeros(10, int)] * 2), paths[:2], frames[:2])
    assert plain.frames[0] is not None  # the plain rule picks a frame by a tie-break it cannot justify
    informed = EndpointClusterFrames(distance_threshold=0.02).infer(Segmentation([np.zeros(10, int)] * 2), paths[:2], frames[:2])
    assert informed.frames == [None, None] and informed.diagnostics["num_uninformative"] == 3


def test_pooled_clusters_give_a_frame_to_a_label_seen_once():
    """A reach the segmenter labelled differently in one demonstration (label 2, one example) ends at the cup like
    every other reach (label 0): with ``pool_unclustered`` it takes the cup frame from the pooled endpoints; without, none.
    A segment that ends nowhere consistent (label 3) stays unassigned either way; assigned frames never change."""
    rng = np.random.default_rng(1)
    demos = [[(0, noisy(compose_poses(CUPS[i], REACH), rng)), (1, noisy(HOME, rng))] for i in range(3)]
    demos.append([(2, noisy(compose_poses(CUPS[3], REACH), rng)), (1, noisy(HOME, rng)), (3, pose([-0.4, 0.9, 0.6]))])
    seg, poses = build(demos)
    plain = EndpointClusterFrames(distance_threshold=0.03).infer(seg, poses, frames_of(4))
    pooled = EndpointClusterFrames(distance_threshold=0.03, pool_unclustered=True).infer(seg, poses, frames_of(4))
    assert plain.frames == ["cup", TORSO_FRAME] * 3 + [None, TORSO_FRAME, None]
    assert pooled.frames == ["cup", TORSO_FRAME] * 3 + ["cup", TORSO_FRAME, None]
    assert pooled.diagnostics["num_pooled"] == 1 and plain.diagnostics["num_pooled"] == 0
    assert [(s.label, s.frame) for s in pooled.skills] == [(0, "cup"), (1, TORSO_FRAME), (2, "cup"), (3, None)]


def test_pooled_vote_breaks_a_tie_between_frames_that_two_close_arrangements_leave_open():
    """Label 5 is seen twice, in two demonstrations whose cups stood 1.5 cm apart, ending 1 mm apart: its
    endpoints cluster in the torso frame as well as in the cup's, two members from two arrangements each, and
    the tighter torso cluster wins the paper's ranking. Every other demonstration's grasp (label 0) ends at its cup:
    the pooled vote of all labels' endpoints sides with the cup."""
    rng = np.random.default_rng(2)
    cups = CUPS[:3] + [CUPS[3], pose(CUPS[3][:3] + [0.015, 0.0, 0.0], [0, 0.2, 2.5])]
    frames = [{"cup": c, "board": BOARDS[i % 4]} for i, c in enumerate(cups)]
    demos = [[(0, noisy(compose_poses(cups[i], REACH), rng)), (1, noisy(HOME, rng))] for i in range(3)]
    at_cup = compose_poses(cups[3], REACH)  # demo 4 ends where demo 3 did, 1 mm on: 1.5 cm off its own cup
    demos += [[(5, at_cup), (1, noisy(HOME, rng))], [(5, pose(at_cup[:3] + [0.001, 0, 0], [np.pi, 0, 0])), (1, noisy(HOME, rng))]]
    seg, poses = build(demos)
    plain = EndpointClusterFrames(distance_threshold=0.03).infer(seg, poses, frames)
    voted = EndpointClusterFrames(distance_threshold=0.03, pool_unclustered=True).infer(seg, poses, frames)
    clusters = {(c.label, c.frame) for c in plain.diagnostics["clusters"]}
    assert {(5, "cup"), (5, TORSO_FRAME)} <= clusters
    assert plain.frames[6] == plain.frames[8] == TORSO_FRAME
    assert voted.frames[6] == voted.frames[8] == "cup"
    assert voted.frames[:6] == plain.frames[:6] == ["cup", TORSO_FRAME] * 3

"""Coordinate-frame inference: which object (or the robot itself) each skill's goal is about.

After segmentation every segment has a segmenter label, but a label alone is not yet a skill:
the same motion ("move the hand down and close") can end at the cup in one place and at the
board in another. Frame inference expresses each segment's final end-effector pose in every
candidate frame (every tagged object, plus the robot's torso frame) and picks the frame in which
segments of the same kind consistently end. A *skill* is then a pair (segmenter label, frame);
one label can yield several skills (Niekum et al., IROS 2012: reaching and drawing sharing a label
but ending in different frames).

Inputs shared by every :class:`FrameInferer`:

* the :class:`~lfud.segmentation.Segmentation` (segments are consumed in the order of
  ``Segmentation.segments``: by sequence, then time);
* per demonstration the end-effector pose series ``(T_i, 7)`` at the segmentation's rate (row ``t``
  belongs to ``labels[i][t]``);
* per demonstration the candidate frames ``dict[name, (7,) pose]``: every tagged object's pose at
  the episode start. The torso frame is added here as :data:`TORSO_FRAME` with the identity pose;
  callers must not pass it. An object missing from a demonstration is simply absent from that
  demonstration's dict: its frame is then not evaluated for that demonstration's segments.

Conventions: poses ``(x, y, z, qx, qy, qz, qw)``, metres, scalar-last quaternions, everything
expressed in the PR2's ``torso_lift_link`` frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

from lfud.geometry import (
    compose_poses,
    invert_pose,
    normalize_quaternions,
    quaternion_angle,
    relative_pose,
)
from lfud.segmentation import Segment, Segmentation

TORSO_FRAME = "torso"
"""Name of the robot's own frame (``torso_lift_link``) among the candidate frames."""

IDENTITY_POSE = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


# --------------------------------------------------------------------------------------------
# Output type
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Skill:
    """One skill: a segmenter label grounded in one frame.

    Attributes:
        index: position in :attr:`FrameAssignment.skills` (stable: skills are sorted by label,
            then by frame name, the unassigned frame ``None`` last).
        label: the segmenter label.
        frame: candidate frame name, or ``None`` when no frame explained the segments' endpoints
            (replay then leaves the goal where it was demonstrated, like the torso frame).
    """

    index: int
    label: int
    frame: str | None


@dataclass
class FrameAssignment:
    """Result of frame inference.

    Attributes:
        segments: the segments, in ``Segmentation.segments`` order.
        frames: per segment the inferred frame name or ``None`` (unassigned).
        skills: the distinct (label, frame) pairs, ``skills[k].index == k``.
        segment_skill: ``(n_segments,)`` int, the skill index of every segment.
        diagnostics: extras documented by each plugin (e.g. ``"clusters"``, ``"spreads"``,
            ``"frame_names"``).
    """

    segments: list[Segment]
    frames: list[str | None]
    skills: list[Skill]
    segment_skill: np.ndarray
    diagnostics: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_frames(
        cls, segments: Sequence[Segment], frames: Sequence[str | None], diagnostics: dict[str, Any] | None = None
    ) -> "FrameAssignment":
        """Build the assignment (skills and their indices) from one frame (or ``None``) per segment."""
        segments, frames = list(segments), list(frames)
        if len(segments) != len(frames):
            raise ValueError(f"need one frame per segment, got {len(frames)} frames for {len(segments)} segments")
        pairs = sorted({(s.label, f) for s, f in zip(segments, frames)}, key=lambda p: (p[0], p[1] is None, p[1] or ""))
        skills = [Skill(k, label, frame) for k, (label, frame) in enumerate(pairs)]
        index = {(sk.label, sk.frame): sk.index for sk in skills}
        segment_skill = np.array([index[(s.label, f)] for s, f in zip(segments, frames)], dtype=np.int64)
        return cls(segments, frames, skills, segment_skill, dict(diagnostics or {}))

    @property
    def num_skills(self) -> int:
        return len(self.skills)

    def skill_of(self, sequence: int, segment: int) -> Skill:
        """The skill of the ``segment``-th segment (0-based, in time order) of demonstration ``sequence``."""
        positions = [k for k, s in enumerate(self.segments) if s.sequence == sequence]
        if not positions:
            raise KeyError(f"no segments in sequence {sequence}")
        if not 0 <= segment < len(positions):
            raise IndexError(f"sequence {sequence} has {len(positions)} segments, asked for segment {segment}")
        return self.skills[int(self.segment_skill[positions[segment]])]

    def skill_sequence(self, sequence: int) -> list[Skill]:
        """The skills of demonstration ``sequence`` in the order they were performed."""
        return [self.skills[int(k)] for s, k in zip(self.segments, self.segment_skill) if s.sequence == sequence]

    def segments_of(self, skill: int) -> list[Segment]:
        """All segments (examples) of skill index ``skill``."""
        return [s for s, k in zip(self.segments, self.segment_skill) if k == skill]


@runtime_checkable
class FrameInferer(Protocol):
    """A frame-inference plugin (``conf/frames/<name>.yaml``)."""

    def infer(
        self,
        segmentation: Segmentation,
        ee_poses: Sequence[np.ndarray],
        candidate_frames: Sequence[Mapping[str, np.ndarray]],
    ) -> FrameAssignment:
        """Assign a frame (or ``None``) to every segment of ``segmentation``.

        Args:
            segmentation: the segmenter's result.
            ee_poses: per demonstration ``(T_i, 7)`` end-effector poses, ``T_i == len(labels[i])``.
            candidate_frames: per demonstration the object poses ``(7,)`` at the episode start,
                by name (without :data:`TORSO_FRAME`, which is added).
        """
        ...


# --------------------------------------------------------------------------------------------
# Shared machinery: endpoints expressed in every candidate frame
# --------------------------------------------------------------------------------------------


@dataclass
class EndpointTable:
    """Every segment's final end-effector pose expressed in every candidate frame.

    Attributes:
        segments: the segments, in ``Segmentation.segments`` order.
        frame_names: candidate frames, :data:`TORSO_FRAME` first, then objects sorted by name.
        endpoints: ``(n_segments, n_frames, 7)`` pose of the segment's last sample in each frame
            (NaN where that frame is absent from the segment's demonstration).
    """

    segments: list[Segment]
    frame_names: list[str]
    endpoints: np.ndarray

    @property
    def labels(self) -> np.ndarray:
        """``(n_segments,)`` segmenter label of every segment."""
        return np.array([s.label for s in self.segments], dtype=np.int64)

    def available(self) -> np.ndarray:
        """``(n_segments, n_frames)`` bool: is the frame present in the segment's demonstration."""
        return ~np.isnan(self.endpoints[..., 0])


def endpoints_in_frames(
    segmentation: Segmentation,
    ee_poses: Sequence[np.ndarray],
    candidate_frames: Sequence[Mapping[str, np.ndarray]],
) -> EndpointTable:
    """Validate the inputs of a :class:`FrameInferer` and express every segment endpoint in every frame.

    A segment's endpoint is its last labelled sample, ``ee_poses[i][segment.end - 1]``.

    Raises:
        ValueError: on a count or shape mismatch, a non-finite pose, or a frame named
            :data:`TORSO_FRAME` passed by the caller.
    """
    n_seq = segmentation.num_sequences
    if len(ee_poses) != n_seq:
        raise ValueError(f"ee_poses: expected one (T_i, 7) array per sequence ({n_seq}), got {len(ee_poses)}")
    if len(candidate_frames) != n_seq:
        raise ValueError(f"candidate_frames: expected one dict per sequence ({n_seq}), got {len(candidate_frames)}")
    poses = []
    for i, (p, lab) in enumerate(zip(ee_poses, segmentation.labels)):
        p = np.asarray(p, dtype=np.float64)
        if p.shape != (lab.size, 7):
            raise ValueError(f"ee_poses[{i}]: expected shape ({lab.size}, 7) to match labels[{i}], got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError(f"ee_poses[{i}] contains non-finite values")
        poses.append(p)
    frames_per_seq: list[dict[str, np.ndarray]] = []
    for i, frames in enumerate(candidate_frames):
        if TORSO_FRAME in frames:
            raise ValueError(f"candidate_frames[{i}] must not contain {TORSO_FRAME!r}: the torso frame is added by frame inference")
        checked = {}
        for name, pose in frames.items():
            pose = np.asarray(pose, dtype=np.float64)
            if pose.shape != (7,) or not np.all(np.isfinite(pose)):
                raise ValueError(f"candidate_frames[{i}][{name!r}]: expected a finite (7,) pose, got {pose!r}")
            checked[name] = pose
        frames_per_seq.append(checked)

    frame_names = [TORSO_FRAME] + sorted(set().union(*[f.keys() for f in frames_per_seq]) if frames_per_seq else [])
    segments = segmentation.segments
    endpoints = np.full((len(segments), len(frame_names), 7), np.nan)
    seq_of = np.array([seg.sequence for seg in segments], dtype=np.int64)
    end_poses = np.array([poses[seg.sequence][seg.end - 1] for seg in segments]).reshape(-1, 7)
    endpoints[:, 0, :3] = end_poses[:, :3]
    endpoints[:, 0, 3:] = normalize_quaternions(end_poses[:, 3:])
    for i, frames in enumerate(frames_per_seq):
        rows = np.flatnonzero(seq_of == i)
        if rows.size == 0:
            continue
        for j, name in enumerate(frame_names[1:], start=1):
            if name in frames:
                endpoints[rows, j] = relative_pose(frames[name], end_poses[rows])
    return EndpointTable(segments, frame_names, endpoints)


def pairwise_pose_distances(poses: np.ndarray, orientation_weight: float = 0.0) -> np.ndarray:
    """Distances between ``(N, 7)`` poses: ``sqrt(|Δp|² + (w · angle)²)``.

    Args:
        poses: ``(N, 7)`` poses in one frame.
        orientation_weight: metres per radian of rotation angle; 0 compares positions only.
    Returns:
        ``(N, N)`` symmetric distances in metres.
    """
    diff = poses[:, None, :3] - poses[None, :, :3]
    d2 = np.einsum("ijk,ijk->ij", diff, diff)
    if orientation_weight > 0.0:
        angles = quaternion_angle(poses[:, None, 3:], poses[None, :, 3:])
        d2 = d2 + (orientation_weight * angles) ** 2
    return np.sqrt(d2)


# --------------------------------------------------------------------------------------------
# Goal transfer used by replay
# --------------------------------------------------------------------------------------------


def transfer_pose(
    pose_demo: np.ndarray, frame_demo: np.ndarray, frame_now: np.ndarray, translation_only: bool = False
) -> np.ndarray:
    """Move a demonstrated pose along with its frame, from where the frame was then to where it is now.

    Full transfer (``pr2_lfd_utils`` ``modifyGoalWithMarker``): the demonstrated pose is expressed
    in the frame's demonstration pose and re-attached to its current pose,
    ``frame_now ∘ frame_demo⁻¹ ∘ pose_demo``: a goal 5 cm in front of a tag stays 5 cm in front of
    the tag, facing it the same way, after the tag moved and turned. Translation only (the
    paper's text, ``modifyGoalWithMarkerNoOrientation``): the pose is shifted by the frame's
    displacement and keeps its orientation. For the torso frame (both frames the identity) the pose
    is returned unchanged.

    Args:
        pose_demo: ``(..., 7)`` demonstrated pose(s) in the torso frame.
        frame_demo: ``(7,)`` pose of the frame during the demonstration.
        frame_now: ``(7,)`` pose of the frame now.
        translation_only: shift by the frame's translation only.
    Returns:
        ``(..., 7)`` transferred pose(s); each quaternion keeps the sign hemisphere of the
        corresponding ``pose_demo`` quaternion (so a DMP on quaternion components sees no flip).
    """
    pose_demo = np.asarray(pose_demo, dtype=np.float64)
    frame_demo = np.asarray(frame_demo, dtype=np.float64)
    frame_now = np.asarray(frame_now, dtype=np.float64)
    if pose_demo.shape[-1:] != (7,):
        raise ValueError(f"pose_demo: expected shape (..., 7), got {pose_demo.shape}")
    for name, f in (("frame_demo", frame_demo), ("frame_now", frame_now)):
        if f.shape != (7,):
            raise ValueError(f"{name}: expected a (7,) pose, got shape {f.shape}")
    if translation_only:
        out = pose_demo.copy()
        out[..., :3] += frame_now[:3] - frame_demo[:3]
        return out
    out = compose_poses(compose_poses(frame_now, invert_pose(frame_demo)), pose_demo)
    # matrix_to_pose returns w >= 0; restore the caller's hemisphere.
    flip = np.sum(out[..., 3:] * pose_demo[..., 3:], axis=-1) < 0
    out[..., 3:] = np.where(flip[..., None], -out[..., 3:], out[..., 3:])
    return out

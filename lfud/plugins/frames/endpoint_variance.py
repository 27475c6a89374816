"""Frame inference by endpoint spread: the frame in which a label's endpoints agree best.

For every segmenter label and every candidate frame, the spread of the label's segment endpoints
expressed in that frame is their RMS distance to their mean (metres; rigid transforms preserve
distances, so spreads in different frames compare fairly). The frame of lowest spread wins; if
even that spread exceeds ``max_spread``, no frame explains the endpoints and the label's segments
stay unassigned. This is the hard, endpoint-only special case of task-parameterised frame
weighting (TP-GMM gives each frame a weight by the inverse of its covariance; here the weight is
1 for the least-variance frame and 0 for the others).

When to use which (for the README):

* :class:`~lfud.plugins.frames.endpoint_cluster.EndpointClusterFrames` (Niekum's rule) is the
  choice when one segmenter label mixes goals in different frames (it splits the label into
  several skills) and when some segments are outliers (mis-segmented ends are dropped as
  singletons instead of spoiling the frame). It needs a link threshold in metres and decides ties
  by cluster size, which is arbitrary when objects moved little between demonstrations.
* :class:`EndpointVarianceFrames` is the choice when each label is one skill and the demonstrations
  are few and clean: it ranks frames by consistency, so it picks the right frame even when every
  frame's endpoints fall inside a clustering threshold (small object displacements), and its
  threshold only rejects, it does not shape clusters. It assigns one frame per label (it cannot
  split reaching from drawing) and one bad endpoint inflates every frame's spread.

Orientation: ``orientation_weight`` (metres per radian) adds the RMS rotation angle of the
endpoints' orientations around their mean orientation in that frame; 0 (default) uses positions.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from lfud.errors import ConfigError
from lfud.frames import FrameAssignment, endpoints_in_frames
from lfud.geometry import quaternion_angle
from lfud.segmentation import Segmentation


class EndpointVarianceFrames:
    """Lowest-endpoint-spread frame per segmenter label.

    Args:
        max_spread: largest RMS endpoint spread (m) a frame may have and still explain a label.
        orientation_weight: metres per radian of orientation spread added to the position spread
            (``spread = sqrt(pos_ms + (w · angle_rms)²)``); 0 uses positions only.
        min_segments: fewest segments of a label (with the frame visible) needed to score a frame;
            a label with fewer is unassigned (one endpoint has no spread).

    Diagnostics of the result: ``"frame_names"``, ``"spreads"`` (dict label → ``(n_frames,)``
    spreads in metres, NaN where fewer than ``min_segments`` endpoints were available).
    """

    def __init__(self, max_spread: float = 0.05, orientation_weight: float = 0.0, min_segments: int = 2):
        self.max_spread = max_spread
        self.orientation_weight = orientation_weight
        self.min_segments = min_segments

    def check_params(self) -> None:
        if not (np.isfinite(self.max_spread) and self.max_spread > 0):
            raise ConfigError(f"max_spread must be a positive distance in metres, got {self.max_spread!r}")
        if not (np.isfinite(self.orientation_weight) and self.orientation_weight >= 0):
            raise ConfigError(f"orientation_weight must be >= 0 (metres per radian), got {self.orientation_weight!r}")
        if int(self.min_segments) != self.min_segments or self.min_segments < 2:
            raise ConfigError(f"min_segments must be an integer >= 2, got {self.min_segments!r}")

    def _spread(self, poses: np.ndarray) -> float:
        """RMS spread (m) of ``(N, 7)`` endpoint poses about their mean."""
        xyz = poses[:, :3]
        ms = float(np.mean(np.sum((xyz - xyz.mean(axis=0)) ** 2, axis=1)))
        if self.orientation_weight > 0:
            mean_q = Rotation.from_quat(poses[:, 3:]).mean().as_quat()
            ang = quaternion_angle(poses[:, 3:], mean_q[None, :])
            ms += (self.orientation_weight**2) * float(np.mean(ang**2))
        return float(np.sqrt(ms))

    def infer(
        self,
        segmentation: Segmentation,
        ee_poses: Sequence[np.ndarray],
        candidate_frames: Sequence[Mapping[str, np.ndarray]],
    ) -> FrameAssignment:
        """Assign each label's segments the frame of lowest endpoint spread (or ``None``)."""
        self.check_params()
        table = endpoints_in_frames(segmentation, ee_poses, candidate_frames)
        labels, available = table.labels, table.available()
        frames: list[str | None] = [None] * len(table.segments)
        spreads: dict[int, np.ndarray] = {}
        for label in np.unique(labels):
            spread = np.full(len(table.frame_names), np.nan)
            for j in range(len(table.frame_names)):
                idx = np.flatnonzero((labels == label) & available[:, j])
                if idx.size >= self.min_segments:
                    spread[j] = self._spread(table.endpoints[idx, j])
            spreads[int(label)] = spread
            if np.all(np.isnan(spread)):
                continue
            best = int(np.nanargmin(spread))  # first minimum: torso, then objects by name
            if spread[best] <= self.max_spread:
                for k in np.flatnonzero((labels == label) & available[:, best]):
                    frames[k] = table.frame_names[best]
        return FrameAssignment.from_frames(
            table.segments, frames, {"frame_names": table.frame_names, "spreads": spreads}
        )

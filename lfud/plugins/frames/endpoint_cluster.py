"""Niekum's frame rule: cluster segment endpoints in every candidate frame.

Rule (Niekum et al., IROS 2012, as summarised in ``reference/dmp_and_replay.md`` §6, which marks
the paper's details as unverified; the released ``pr2_lfd_utils`` code does not contain it, and the
paper text was not available to check here):

1. Express each segment's final pose in every candidate frame (objects + torso).
2. Per segmenter label and per frame, link endpoints closer than ``distance_threshold``; the
   connected components (single linkage) are the clusters. Singletons are discarded.
3. A segment whose endpoint lies in a cluster of exactly one frame gets that frame; one in
   clusters of several frames gets the frame of the largest of them; one in no cluster is
   unassigned (``None``).
4. A skill is the pair (label, frame), so one label whose segments end in different frames
   becomes several skills.

Choices (documented for the README):

* **Per label, not over all segments.** Clustering runs over the segments of one label at a
  time, across demonstrations (the reference's "per skill class"): a frame has to explain *this*
  motion's endpoints, and endpoints of unrelated skills that happen to end near one another must
  not vote for each other's frame.
  Clustering per label still splits a label by frame (rule 4): reaching and drawing sharing one
  label form separate clusters in separate frames.
* **Position only by default.** The paper compares end points with a Euclidean distance, i.e.
  positions. ``orientation_weight`` (metres per radian) adds the rotation angle between the
  endpoints' orientations in that frame, ``d = sqrt(|Δp|² + (w·Δθ)²)``, for skills whose goal is an
  orientation relative to an object (e.g. a tool aligned with a slot).
* **Only clusters that span several object arrangements count.** Demonstrations given in the same
  arrangement of the objects (the paper gave two per configuration) have the same endpoint in
  *every* frame, so a cluster made of them alone says nothing about which frame the skill is
  about, yet by the plain rule it would tie with the right frame or beat it. Such a cluster is
  discarded like a singleton, and clusters are ranked first by the number of distinct
  arrangements among their members, then by size. Two demonstrations share an arrangement when
  every object they both observed is within ``arrangement_tolerance`` of its position in the other.
  ``arrangement_tolerance=0`` restores the plain rule (every demonstration its own arrangement).
* **A pooled vote for what no cluster of its label explains** (``pool_unclustered``; on in
  ``conf/frames/endpoint_cluster.yaml``, off in the class, the paper's rule). On short demonstrations the
  segmenter often gives one occurrence of a skill a label of its own (a reach labelled 7 once and 0
  elsewhere); such a segment is a singleton in every frame and stays unassigned, and replay cannot use its
  demonstration. With the option, such a segment takes the frame in which the most other arrangements have
  a segment, of any label, ending within ``distance_threshold`` of its endpoint (ties: the nearer
  neighbours, then the earlier frame): a reach that ends at the cup like the other reaches gets the cup's
  frame. A vote of neighbours rather than single-linkage clusters over all labels: those chain across the
  workspace in the robot's frame (a grasp at the puck then joined a chain of 5 arrangements in the torso
  frame and lost the puck's). The same vote breaks ties between a label's clusters that span as many
  arrangements and are as large (before their tightness): two demonstrations whose objects stood 2-3 cm
  apart agree in every frame, and the tighter cluster, often the robot's, would otherwise win by chance
  (pick-place: the descent to the puck of two demonstrations went to the robot's frame). Otherwise it
  never changes a frame that its own label's clusters gave. Chosen on
  MetaWorld validation configurations (4 tasks x 3 segmenter seeds x 20 configurations, seeds
  5000-5019, with ``preprocess.examples_rate_hz=40`` and ``preprocess.gripper_boundaries=true``): 236 of 240
  replays succeeded with the vote for both, 228 with the vote for unassigned segments only; without gripper
  boundaries, 222 with the vote for unassigned segments, 217 with pooled single-linkage clusters, 186
  without pooling (``tools/results/metaworld_examples_rate_pooled_frames.md``).
* **Ties** between equally large clusters in different frames go to the tighter cluster (smaller
  RMS distance of its members to their centroid), then to the earlier frame (torso first, then
  objects by name). Ties are the norm when the objects hardly moved between demonstrations:
  then every frame explains the endpoints and the data cannot decide.

Measured on synthetic tasks (3 objects placed uniformly within ±0.25 m and ±90° yaw per demo;
three labels ending at a cup offset, a board offset and a fixed torso point; isotropic endpoint
noise σ; 50-200 trials): with 3 demonstrations, σ = 10 mm, a 3 cm threshold assigns 93 % of
segments correctly (7 % unassigned) and a 5 cm threshold 100 %; at σ = 20 mm, 39 % / 83 %
(:class:`~lfud.plugins.frames.endpoint_variance.EndpointVarianceFrames` with a 5 cm rejection
threshold: 99.7 %). The threshold should be ≥ 3-5 σ.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from scipy.sparse.csgraph import connected_components

from lfud.errors import ConfigError
from lfud.frames import FrameAssignment, endpoints_in_frames, pairwise_pose_distances
from lfud.segmentation import Segmentation


@dataclass(frozen=True)
class EndpointCluster:
    """A cluster of segment endpoints in one frame.

    Attributes:
        label: segmenter label of the member segments.
        frame: candidate frame the endpoints were clustered in.
        members: indices into ``FrameAssignment.segments``.
        centroid: ``(3,)`` mean endpoint position in that frame (m).
        radius: RMS distance of the members' positions to the centroid (m).
    """

    label: int
    frame: str
    members: tuple[int, ...]
    centroid: np.ndarray
    radius: float

    @property
    def size(self) -> int:
        return len(self.members)


class EndpointClusterFrames:
    """Niekum's endpoint clustering frame inference.

    Args:
        distance_threshold: link distance (m) below which two endpoints belong to one cluster
            (single linkage). Set it above the endpoint scatter of a repeated skill (perception
            noise + demonstrator variation, a few cm) and below the distance objects move between
            configurations.
        orientation_weight: metres per radian of endpoint rotation added to the distance; 0
            (default, the paper) clusters positions only.
        min_cluster_size: smallest cluster that counts (2: only singletons are discarded).
        arrangement_tolerance: object-position distance (m) below which two demonstrations count
            as given in the same arrangement of the objects; a cluster must span at least two
            arrangements to count. 0 treats every demonstration as its own arrangement.
        pool_unclustered: let the endpoints of all labels vote (:func:`neighbour_votes`, module docstring): a
            segment that no cluster of its own label contains takes the frame of the most votes, and the votes
            break ties between its label's clusters before their tightness; ``False``: the paper's rule.

    Diagnostics of the result: ``"frame_names"`` (candidate frames), ``"clusters"`` (every
    :class:`EndpointCluster` kept, ordered by label, frame, first member), ``"num_singletons"``
    (endpoint-frame pairs discarded as singletons), ``"arrangements"`` (per demonstration, the
    index of its object arrangement), ``"num_uninformative"`` (clusters discarded because all their
    members come from one arrangement), ``"num_pooled"`` (segments given a frame by the pooled vote).
    """

    def __init__(self, distance_threshold: float = 0.05, orientation_weight: float = 0.0, min_cluster_size: int = 2,
                 arrangement_tolerance: float = 0.01, pool_unclustered: bool = False):
        self.distance_threshold = distance_threshold
        self.orientation_weight = orientation_weight
        self.min_cluster_size = min_cluster_size
        self.arrangement_tolerance = arrangement_tolerance
        self.pool_unclustered = pool_unclustered

    def check_params(self) -> None:
        if not (np.isfinite(self.distance_threshold) and self.distance_threshold > 0):
            raise ConfigError(f"distance_threshold must be a positive distance in metres, got {self.distance_threshold!r}")
        if not (np.isfinite(self.orientation_weight) and self.orientation_weight >= 0):
            raise ConfigError(f"orientation_weight must be >= 0 (metres per radian), got {self.orientation_weight!r}")
        if int(self.min_cluster_size) != self.min_cluster_size or self.min_cluster_size < 2:
            raise ConfigError(f"min_cluster_size must be an integer >= 2, got {self.min_cluster_size!r}")
        if not (np.isfinite(self.arrangement_tolerance) and self.arrangement_tolerance >= 0):
            raise ConfigError(f"arrangement_tolerance must be >= 0 (metres), got {self.arrangement_tolerance!r}")

    def infer(
        self,
        segmentation: Segmentation,
        ee_poses: Sequence[np.ndarray],
        candidate_frames: Sequence[Mapping[str, np.ndarray]],
    ) -> FrameAssignment:
        """Assign frames by endpoint clustering; see the module docstring for the rule."""
        self.check_params()
        table = endpoints_in_frames(segmentation, ee_poses, candidate_frames)
        labels, available = table.labels, table.available()
        arrangement = arrangement_ids(candidate_frames, self.arrangement_tolerance)
        segment_arrangement = np.array([arrangement[s.sequence] for s in table.segments], dtype=np.int64)
        clusters: list[EndpointCluster] = []
        num_singletons = num_uninformative = 0
        for label in np.unique(labels):
            for j, frame in enumerate(table.frame_names):
                idx = np.flatnonzero((labels == label) & available[:, j])
                if idx.size == 0:
                    continue
                pts = table.endpoints[idx, j]
                linked = pairwise_pose_distances(pts, self.orientation_weight) < self.distance_threshold
                _, comp = connected_components(linked, directed=False)
                for c in np.unique(comp):
                    members = idx[comp == c]
                    if members.size < self.min_cluster_size:
                        num_singletons += members.size
                        continue
                    if np.unique(segment_arrangement[members]).size < 2:
                        num_uninformative += 1
                        continue
                    xyz = table.endpoints[members, j, :3]
                    centroid = xyz.mean(axis=0)
                    radius = float(np.sqrt(np.mean(np.sum((xyz - centroid) ** 2, axis=1))))
                    clusters.append(EndpointCluster(int(label), frame, tuple(int(m) for m in members), centroid, radius))

        frame_order = {name: j for j, name in enumerate(table.frame_names)}
        votes: dict[int, dict[str, tuple[int, float]]] = {}  # per segment, per frame: the pooled vote (pool_unclustered)

        def votes_of(m: int) -> dict[str, tuple[int, float]]:
            if m not in votes:
                votes[m] = neighbour_votes(table, available, segment_arrangement, m, self.distance_threshold, self.orientation_weight)
            return votes[m]

        # Per segment, the best cluster containing it: most arrangements, largest, (most pooled votes), tightest, earliest frame.
        def rank(cl: EndpointCluster, m: int) -> tuple:
            spread = np.unique(segment_arrangement[list(cl.members)]).size
            pooled_votes = votes_of(m).get(cl.frame, (0, 0.0))[0] if self.pool_unclustered else 0
            return (-spread, -cl.size, -pooled_votes, cl.radius, frame_order[cl.frame])

        best: dict[int, EndpointCluster] = {}
        for cl in clusters:
            for m in cl.members:
                cur = best.get(m)
                if cur is None or rank(cl, m) < rank(cur, m):
                    best[m] = cl
        pooled: dict[int, str] = {}
        if self.pool_unclustered:  # what no cluster of its label explains: the frame of the most votes (ties: nearer, earlier)
            for k in range(len(table.segments)):
                if k not in best:
                    candidates = [(-n, mean, frame_order[f], f) for f, (n, mean) in votes_of(k).items()]
                    if candidates:
                        pooled[k] = min(candidates)[3]
        frames = [best[k].frame if k in best else pooled.get(k) for k in range(len(table.segments))]
        return FrameAssignment.from_frames(
            table.segments,
            frames,
            {"frame_names": table.frame_names, "clusters": clusters, "num_singletons": num_singletons,
             "arrangements": arrangement.tolist(), "num_uninformative": num_uninformative, "num_pooled": len(pooled)},
        )


def neighbour_votes(table: Any, available: np.ndarray, segment_arrangement: np.ndarray, k: int, distance_threshold: float,
                    orientation_weight: float) -> dict[str, tuple[int, float]]:
    """The pooled vote for segment ``k`` (an index into ``table.segments``): per frame, how many other arrangements
    have a segment, of any label, ending within ``distance_threshold`` of its endpoint, and the mean distance of
    those neighbours (m); frames without a neighbour are left out.

    A vote of neighbours, not single-linkage clusters: pooled over every label, endpoints in the robot's frame
    chain across the whole workspace, and a chain's size says nothing about this endpoint.
    """
    out: dict[str, tuple[int, float]] = {}
    for j, frame in enumerate(table.frame_names):
        if not available[k, j]:
            continue
        others = np.flatnonzero(available[:, j] & (segment_arrangement != segment_arrangement[k]))
        if others.size == 0:
            continue
        d = pairwise_pose_distances(table.endpoints[np.r_[k, others], j], orientation_weight)[0, 1:]
        near = d < distance_threshold
        if near.any():
            out[frame] = (int(np.unique(segment_arrangement[others[near]]).size), float(d[near].mean()))
    return out


def arrangement_ids(candidate_frames: Sequence[Mapping[str, np.ndarray]], tolerance: float) -> np.ndarray:
    """Group demonstrations by the arrangement of their objects.

    Args:
        candidate_frames: per demonstration, object name -> pose ``(7,)``.
        tolerance: two demonstrations share an arrangement when every object both observed is
            within this distance (m) of its position in the other; 0 gives each its own.
    Returns:
        ``(N,)`` int: per demonstration the index of its arrangement (the first member's order).
    """
    ids = np.full(len(candidate_frames), -1, dtype=np.int64)
    representatives: list[int] = []
    for i, frames in enumerate(candidate_frames):
        for group, r in enumerate(representatives):
            common = set(frames) & set(candidate_frames[r])
            if tolerance > 0 and common and all(
                np.linalg.norm(np.asarray(frames[o])[:3] - np.asarray(candidate_frames[r][o])[:3]) <= tolerance for o in common
            ):
                ids[i] = group
                break
        else:
            ids[i] = len(representatives)
            representatives.append(i)
    return ids

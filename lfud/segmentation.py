"""Segmentation: the one result type every segmenter returns, the segmenter interface, and the
ground-truth oracle (:func:`true_phase_segmentation`, for debugging and tests).

A segmenter takes a list of ``(T_i, D)`` float arrays (one per demonstration, already
preprocessed) and returns a :class:`Segmentation`. Labels are shared across sequences:
label ``k`` means the same skill in every demonstration. Later stages (frame inference,
skill library, replay) consume nothing else from the segmenter.

The oracle is no segmenter plugin: it reads the demonstrations' ground-truth phases (evaluation
data), not the preprocessed sequences a segmenter is given, and learning proper never calls it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, Sequence, runtime_checkable

import numpy as np

from lfud.demonstration import Demonstration
from lfud.errors import InputError
from lfud.preprocess import PreprocessedDemos


class SequenceError(InputError):
    """One input sequence of a segmenter cannot be segmented (too short, non-finite, wrong shape).

    ``sequence`` is its index in the list given to ``segment``; ``problem`` the rest of the message
    (``str(err)`` is ``"sequence <i> <problem>"``), so a caller that knows which episode the
    sequence came from can name that instead (:func:`lfud.pipeline.learn` does).
    """

    def __init__(self, sequence: int, problem: str) -> None:
        super().__init__(f"sequence {sequence} {problem}")
        self.sequence, self.problem = int(sequence), problem


@dataclass(frozen=True)
class Segment:
    """One maximal run of a single label in one sequence.

    ``start`` is inclusive, ``end`` exclusive, both in time steps of that sequence, so the
    segment covers ``labels[sequence][start:end]``.
    """

    sequence: int
    start: int
    end: int
    label: int

    @property
    def length(self) -> int:
        return self.end - self.start


def segments_from_labels(labels: Sequence[np.ndarray]) -> list[Segment]:
    """Cut each label sequence at its label changes.

    Args:
        labels: per sequence an int array of shape ``(T_i,)``.
    Returns:
        All segments, ordered by sequence then time.
    """
    segments: list[Segment] = []
    for i, lab in enumerate(labels):
        lab = np.asarray(lab)
        if lab.size == 0:
            continue
        cuts = np.flatnonzero(np.diff(lab)) + 1
        starts = np.concatenate([[0], cuts])
        ends = np.concatenate([cuts, [lab.size]])
        segments.extend(Segment(i, int(s), int(e), int(lab[s])) for s, e in zip(starts, ends))
    return segments


@dataclass
class Segmentation:
    """Result of segmenting a set of sequences.

    Attributes:
        labels: per sequence an int64 array of shape ``(T_i,)``: the skill label of every time
            step. Labels are shared across sequences and compact (``0 .. num_labels-1``).
        log_likelihood: the model's own log-likelihood of the data under the chosen sample
            (nats). This, never a score against ground truth, is how chains are chosen.
        diagnostics: free-form extras (per-chain traces, the feature matrix, timings, the
            chosen chain's index, hyperparameter values ...). Keys are documented by each
            segmenter.
    """

    labels: list[np.ndarray]
    log_likelihood: float = float("nan")
    diagnostics: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.labels = [np.asarray(lab, dtype=np.int64) for lab in self.labels]
        for i, lab in enumerate(self.labels):
            if lab.ndim != 1:
                raise ValueError(f"labels[{i}] must be 1-D, got shape {lab.shape}")

    @property
    def num_sequences(self) -> int:
        return len(self.labels)

    @property
    def label_set(self) -> np.ndarray:
        """Sorted array of the distinct labels used anywhere."""
        if not self.labels:
            return np.zeros(0, dtype=np.int64)
        return np.unique(np.concatenate(self.labels))

    @property
    def num_labels(self) -> int:
        return int(self.label_set.size)

    @property
    def segments(self) -> list[Segment]:
        """Maximal constant-label runs, ordered by sequence then time."""
        return segments_from_labels(self.labels)

    def labels_used(self) -> list[np.ndarray]:
        """Per sequence, the sorted distinct labels it uses (its row of the feature matrix)."""
        return [np.unique(lab) for lab in self.labels]

    def usage_matrix(self) -> np.ndarray:
        """Binary ``(num_sequences, num_labels)`` matrix: does sequence i use label k."""
        label_set = self.label_set
        out = np.zeros((self.num_sequences, label_set.size), dtype=bool)
        for i, lab in enumerate(self.labels):
            out[i, np.searchsorted(label_set, np.unique(lab))] = True
        return out


@runtime_checkable
class Segmenter(Protocol):
    """A segmenter plugin (``conf/segmenter/<name>.yaml``).

    Constructor arguments are hyperparameters only (``seed``, ``num_chains``,
    ``num_iterations``, ...); ``segment`` does the work and is deterministic for a given seed.
    Optionally, ``check_params()`` raises a :class:`lfud.errors.ConfigError` for a bad option
    without any data; the apps call it (on every plugin that has it) before loading the dataset.
    """

    def segment(self, sequences: Sequence[np.ndarray]) -> Segmentation:
        """Segment ``sequences`` (each ``(T_i, D)`` float) into shared skill labels."""
        ...


def true_phase_segmentation(demos: Sequence[Demonstration], preprocessed: PreprocessedDemos) -> Segmentation:
    """The demonstrations' ground-truth phases as a segmentation at the preprocessed rate.

    An **oracle for debugging and tests** (evaluation-only data; learning proper never reads it):
    each preprocessed step takes the true phase of the demonstration sample nearest in time, and
    the phase indices are renumbered compactly (``0 .. K-1`` over the phases that occur, in
    increasing phase-index order).

    Raises:
        ValueError: a demonstration has no ``true_phase``, or the counts do not match.
    """
    if len(demos) != len(preprocessed):
        raise ValueError(f"got {len(demos)} demonstrations but {len(preprocessed)} preprocessed series")
    per_demo = []
    for i, demo in enumerate(demos):
        if demo.true_phase is None:
            raise ValueError(f"demonstration {i} has no true_phase; the oracle segmentation needs ground-truth phases")
        per_demo.append(demo.true_phase[preprocessed.nearest_original_samples(i)])
    used, inverse = np.unique(np.concatenate(per_demo), return_inverse=True)
    cuts = np.cumsum([p.size for p in per_demo])[:-1]
    return Segmentation(labels=np.split(inverse.astype(np.int64), cuts),
                        diagnostics={"oracle": True, "phase_of_label": used.tolist()})


def split_at_gripper_events(segmentation: Segmentation, gripper: Sequence[np.ndarray], min_range: float = 0.1) -> Segmentation:
    """Make every grasp and release a segment boundary.

    A grasp or a release changes what the motion is about: before it the hand goes to the object,
    after it the object goes with the hand. A segment through which the gripper closes (a reach,
    the grasp and half the lift under one label) has one frame for both, taken where it ends, and the
    reach is not moved with the object. Here each demonstration's gripper events are where its
    opening crosses the middle of its own range (demonstrations whose gripper moves less than
    ``min_range`` have none); a segment that runs through an event is cut there, and its part after
    the event takes a new label, shared by every part after an event of the same label, so the parts
    still cluster across demonstrations. Labels are then renumbered ``0 ..`` by value (the old labels
    keep their order, the new ones follow).

    Args:
        segmentation: the segmenter's result.
        gripper: per sequence ``(T_i,)`` gripper opening (``[0, 1]``) at the segmentation's steps.
        min_range: smallest opening range (max - min) of a demonstration that has events.
    Returns:
        A new :class:`Segmentation` (same log-likelihood; ``diagnostics`` gains ``"gripper_splits"``, the
        number of segments cut).
    """
    if len(gripper) != segmentation.num_sequences:
        raise ValueError(f"gripper: expected one (T_i,) series per sequence ({segmentation.num_sequences}), got {len(gripper)}")
    labels = [lab.copy() for lab in segmentation.labels]
    next_label = max((int(lab.max()) for lab in labels if lab.size), default=-1) + 1
    after: dict[int, int] = {}
    splits = 0
    for i, (lab, g) in enumerate(zip(labels, gripper)):
        g = np.asarray(g, dtype=np.float64)
        if g.shape != lab.shape:
            raise ValueError(f"gripper[{i}] has shape {g.shape}, expected {lab.shape} (one value per labelled step)")
        if g.size < 2 or g.max() - g.min() < min_range:
            continue
        closed = g < 0.5 * (g.max() + g.min())
        for event in np.flatnonzero(closed[1:] != closed[:-1]) + 1:
            label = int(lab[event])
            if lab[event - 1] != label:
                continue  # already a boundary
            end = event
            while end < lab.size and lab[end] == label:
                end += 1
            if label not in after:
                after[label] = next_label
                next_label += 1
            lab[event:end] = after[label]
            splits += 1
    used = np.unique(np.concatenate(labels)) if labels else np.zeros(0, dtype=np.int64)
    compact = [np.searchsorted(used, lab) for lab in labels]
    return Segmentation(compact, segmentation.log_likelihood, {**segmentation.diagnostics, "gripper_splits": splits})

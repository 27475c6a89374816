"""The skill library: what learning produces and replay consumes.

A skill is a (segmenter label, coordinate frame) pair (:class:`lfud.frames.Skill`). The library
keeps, besides the skills, everything replay needs to perform a demonstrated task again without
re-learning:

* per demonstration: its configuration name, the object (tag) poses at its start (the candidate
  frames, torso frame), and its segments in the order they were performed;
* per segment: start/end step at the segmentation rate, segmenter label, skill index, frame name
  (or ``None``), the **example** it was cut from (times, poses ``(T, 7)``, gripper ``(T,)`` in
  physical units from :attr:`lfud.preprocess.PreprocessedDemos.raw`, always torso frame) and the
  policy (DMP) fitted to that example, by default in the coordinates of the segment's frame;
* the segmentation labels themselves.

Segment examples share their boundary sample with the next segment (as in Niekum's
``pr2_lfd_utils``): the example of a segment covering steps ``[start, end)`` is the raw series at
steps ``start .. end`` inclusive (``end - 1`` for the last segment of a demonstration), so each
example ends exactly where the next begins and the chained plans of replay have no gaps. A
segment whose example has fewer than :data:`MIN_EXAMPLE_SAMPLES` samples (a one-step segment at
a demonstration's end) gets no policy; replay passes over it (the next plan starts where the
previous one ended).

A library is saved as a folder (``library.json`` + ``arrays.npz``, versioned, never a pickle) by
:meth:`SkillLibrary.save` and read back, bit-identically, by :meth:`SkillLibrary.load`; the format
and its checks are in :mod:`lfud.skill_library_file`.

Conventions: poses ``(x, y, z, qx, qy, qz, qw)``, metres, scalar-last quaternions, torso frame;
time in seconds; gripper opening in ``[0, 1]``.
"""

from __future__ import annotations

import inspect
import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lfud.demonstration import Demonstration
from lfud.frames import TORSO_FRAME, FrameAssignment, Skill
from lfud.geometry import relative_pose
from lfud.policy import Policy
from lfud.preprocess import DIMENSION_NAMES, PreprocessedDemos
from lfud.segmentation import Segmentation

#: Fewest samples a segment example needs for a policy to be fitted (a DMP needs velocity and
#: acceleration, so three).
MIN_EXAMPLE_SAMPLES = 3


@dataclass
class LibrarySegment:
    """One demonstrated segment and the policy fitted to it.

    Attributes:
        demo: index of its demonstration in :attr:`SkillLibrary.demos`.
        order: its position (0-based) among that demonstration's segments, in time order.
        start, end: steps ``[start, end)`` at the segmentation rate.
        label: segmenter label.
        skill: index into :attr:`SkillLibrary.skills`.
        frame: the skill's frame name (an object, :data:`lfud.frames.TORSO_FRAME`), or ``None``.
        times: ``(n,)`` seconds from the demonstration start of the example's samples.
        poses: ``(n, 7)`` end-effector poses of the example (torso frame).
        gripper: ``(n,)`` gripper opening, or ``None`` if the data had no gripper dimension.
        policy: the policy fitted to the example, or ``None`` if the example is shorter than
            :data:`MIN_EXAMPLE_SAMPLES`.
        policy_frame: the frame whose coordinates the policy was fitted (and plans) in: the
            skill's object frame (the example expressed relative to that object's pose at the
            demonstration's start), or :data:`lfud.frames.TORSO_FRAME`. See :func:`build_library`.
    """

    demo: int
    order: int
    start: int
    end: int
    label: int
    skill: int
    frame: str | None
    times: np.ndarray
    poses: np.ndarray
    gripper: np.ndarray | None
    policy: Policy | None
    policy_frame: str = TORSO_FRAME

    @property
    def duration(self) -> float:
        """Seconds from the example's first to its last sample."""
        return float(self.times[-1] - self.times[0])

    @property
    def goal(self) -> np.ndarray:
        """``(7,)`` the demonstrated final pose (the DMP goal before re-targeting)."""
        return self.poses[-1].copy()


@dataclass
class LibraryDemo:
    """What the library keeps of one demonstration.

    Attributes:
        episode_index: its index in the source dataset (-1 if unknown).
        config_name: name of the task configuration it was recorded in ("" if unknown).
        num_steps: its length at the segmentation rate.
        object_poses: ``(7,)`` perceived tag pose of every object at its start, by name (the
            candidate frames, without the torso frame).
        segments: indices into :attr:`SkillLibrary.segments`, in time order.
    """

    episode_index: int
    config_name: str
    num_steps: int
    object_poses: dict[str, np.ndarray]
    segments: list[int] = field(default_factory=list)


@dataclass
class SkillLibrary:
    """Skills, demonstrations, segments with their fitted policies, and the segmentation labels.

    Attributes:
        skills: the (label, frame) skills, ``skills[k].index == k``.
        demos: one :class:`LibraryDemo` per demonstration, in dataset order.
        segments: every :class:`LibrarySegment`, by demonstration then time.
        labels: per demonstration ``(T_i,)`` int64 labels at the segmentation rate.
        rate_hz: the segmentation rate (Hz) that ``start``/``end`` steps count in.
        policy_config: ``_target_`` and constructor arguments of the policies (Hydra form).
        dimension_names: names of the preprocessed dimensions the examples came from.
        robot: the robot description the demonstrations were recorded with ("" if unknown); replay
            refuses a backend of another robot.
    """

    skills: list[Skill]
    demos: list[LibraryDemo]
    segments: list[LibrarySegment]
    labels: list[np.ndarray]
    rate_hz: float
    policy_config: dict[str, Any]
    dimension_names: tuple[str, ...] = DIMENSION_NAMES
    robot: str = ""

    # ------------------------------------------------------------------ queries
    @property
    def num_skills(self) -> int:
        return len(self.skills)

    def demo_segments(self, demo: int) -> list[LibrarySegment]:
        """The segments of demonstration ``demo`` in the order they were performed."""
        if not 0 <= demo < len(self.demos):
            raise IndexError(f"demo {demo} out of range for a library of {len(self.demos)} demonstrations")
        return [self.segments[i] for i in self.demos[demo].segments]

    def replayed_segments(self, demo: int) -> list[LibrarySegment]:
        """The segments replay performs for ``demo``: those with a fitted policy, in order."""
        return [s for s in self.demo_segments(demo) if s.policy is not None]

    def missing_frames(self, demo: int) -> list[LibrarySegment]:
        """Replayed segments of ``demo`` that have no frame (``frame is None``)."""
        return [s for s in self.replayed_segments(demo) if s.frame is None]

    def summary(self) -> str:
        """A few human-readable lines: skills and each demonstration's skill sequence."""
        lines = [f"{self.num_skills} skills from {len(self.demos)} demonstrations ({len(self.segments)} segments):"]
        for sk in self.skills:
            n = sum(1 for s in self.segments if s.skill == sk.index)
            lines.append(f"  skill {sk.index}: label {sk.label}, frame {sk.frame}, {n} examples")
        for d, demo in enumerate(self.demos):
            seq = " ".join(f"{s.skill}({s.frame or '-'})" for s in self.demo_segments(d))
            lines.append(f"  demo {d} ({demo.config_name or '-'}): {seq}")
        return "\n".join(lines)

    # ------------------------------------------------------------------ save
    def save(self, path: str | os.PathLike, *, overwrite: bool = False) -> Path:
        """Write the library folder at ``path`` atomically (the format: :mod:`lfud.skill_library_file`).

        Args:
            path: the folder to create.
            overwrite: replace an existing skill library that lfud wrote (``written_by`` in its
                ``library.json``) and that holds nothing else, or an empty folder; otherwise an
                existing ``path`` is an error. Anything else is refused even with it
                (:func:`lfud.files.check_replaceable`).
        Returns:
            ``path`` as a :class:`~pathlib.Path`.
        Raises:
            OutputExistsError (a ``FileExistsError``): ``path`` exists and ``overwrite`` is False, or it is not
                only a skill library lfud wrote; OutputError: ``path`` cannot be written there.
        """
        from lfud.skill_library_file import save_library  # the format module builds on this one

        return save_library(self, path, overwrite=overwrite)

    # ------------------------------------------------------------------ load
    @classmethod
    def load(cls, path: str | os.PathLike) -> "SkillLibrary":
        """Read a library folder written by :meth:`save`; policies are rebuilt, not re-fitted.

        Raises:
            FileNotFoundError: no folder, or it lacks ``library.json`` / ``arrays.npz``.
            lfud.skill_library_file.SkillLibraryFormatError: an unknown format version or a malformed field (the message
                names the file and the field).
        """
        from lfud.skill_library_file import load_library

        return load_library(path, cls)


# --------------------------------------------------------------------------------------------
# Policy config: the constructor arguments of a plain (scikit-learn style) class
# --------------------------------------------------------------------------------------------


def policy_config(policy: Any) -> dict[str, Any]:
    """``{"_target_": "module.Class", <constructor argument>: value, ...}`` of a policy instance.

    Relies on the plugin convention that the constructor stores each argument under its own name.

    Raises:
        TypeError: a constructor argument is not stored as an attribute, or is not plain JSON
            (numbers, strings, booleans, None, lists of those).
    """
    cls = type(policy)
    config: dict[str, Any] = {"_target_": f"{cls.__module__}.{cls.__qualname__}"}
    for name, param in inspect.signature(cls.__init__).parameters.items():
        if name == "self" or param.kind in (param.VAR_POSITIONAL, param.VAR_KEYWORD):
            continue
        if not hasattr(policy, name):
            raise TypeError(f"{cls.__name__} does not store its constructor argument {name!r} as an attribute; cannot save its config")
        value = getattr(policy, name)
        if isinstance(value, tuple):
            value = list(value)
        try:
            json.dumps(value, allow_nan=False)
        except (TypeError, ValueError):
            raise TypeError(f"{cls.__name__}.{name} = {value!r} is not plain JSON; cannot save the policy config") from None
        config[name] = value
    return config


# --------------------------------------------------------------------------------------------
# Building
# --------------------------------------------------------------------------------------------


def build_library(
    demos: Sequence[Demonstration],
    preprocessed: PreprocessedDemos,
    segmentation: Segmentation,
    assignment: FrameAssignment,
    policy_factory: Callable[[], Policy],
    *,
    examples: PreprocessedDemos | None = None,
    policies_in_skill_frames: bool = True,
) -> SkillLibrary:
    """Assemble the skill library: cut segment examples, fit one policy per segment.

    Args:
        demos: the demonstrations (for their start object poses, configuration names, episode indices).
        preprocessed: their preprocessing; ``raw`` gives the examples (``x y z qx qy qz qw
            [gripper]`` in physical units), ``timestamps`` their times.
        segmentation: labels at the preprocessed rate, ``labels[i].shape == timestamps[i].shape``.
        assignment: frame inference on ``segmentation`` (same segments, same order).
        policy_factory: zero-argument callable returning a fresh, unfitted policy.
        examples: optional second preprocessing of the same demonstrations on the same time
            steps to cut the examples from, typically without smoothing
            (``Preprocessor(smoothing_radius=0)``). Smoothing helps segmentation but pulls a
            skill's end away from where it really ended: the default 1 s moving average lifts
            the demonstrated grasp point by almost 3 cm (measured on the demonstrator's data),
            enough to miss the marker. Niekum's replay code also took its skill examples
            unsmoothed (only the gripper was smoothed). Default: ``preprocessed``.
        policies_in_skill_frames: fit each policy on its example expressed in the skill's object
            frame (that object's pose at the demonstration's start); segments in the torso frame
            or without a frame are fitted in torso coordinates. Replay then plans in the frame's
            current coordinates, so the whole motion, not only its goal, moves and turns with the
            object (an X drawn in a box turned by 10° turns with it; a torso-frame DMP only
            shifts its goal, and the X's strokes keep their demonstrated directions, which put
            up to 4 mm of ink outside the box in our trials). ``False``: Niekum's torso-frame
            DMPs, goals moved by :func:`lfud.frames.transfer_pose` only.
    Returns:
        The :class:`SkillLibrary`.
    Raises:
        ValueError: when the inputs do not belong together (counts, lengths, segments), naming which.
    """
    n = len(demos)
    if len(preprocessed) != n or segmentation.num_sequences != n:
        raise ValueError(f"need one preprocessed series and one label sequence per demonstration: got {n} demos, "
                         f"{len(preprocessed)} preprocessed, {segmentation.num_sequences} label sequences")
    names = tuple(preprocessed.dimension_names)
    if names[:7] != DIMENSION_NAMES[:7]:
        raise ValueError(f"preprocessed dimensions must start with {DIMENSION_NAMES[:7]}, got {names}")
    has_gripper = len(names) > 7 and names[7] == "gripper"
    for i, (lab, ts) in enumerate(zip(segmentation.labels, preprocessed.timestamps)):
        if lab.shape != ts.shape:
            raise ValueError(f"labels[{i}] has shape {lab.shape} but demo {i} has {ts.shape[0]} preprocessed steps")
    source = preprocessed if examples is None else examples
    if source is not preprocessed:
        if len(source) != n:
            raise ValueError(f"examples has {len(source)} series, expected one per demonstration ({n})")
        if tuple(source.dimension_names) != names:
            raise ValueError(f"examples has dimensions {source.dimension_names}, preprocessed has {names}")
        for i, (a, b) in enumerate(zip(source.timestamps, preprocessed.timestamps)):
            if a.shape != b.shape or not np.allclose(a, b, rtol=0.0, atol=1e-9):
                raise ValueError(f"examples timestamps of demo {i} differ from preprocessed (must be the same steps)")
    segments = segmentation.segments
    if list(assignment.segments) != segments:
        raise ValueError("the frame assignment was not computed on this segmentation (its segments differ)")
    dts = np.concatenate([np.diff(ts) for ts in preprocessed.timestamps if ts.size > 1])
    if dts.size == 0:
        raise ValueError("every demonstration has a single preprocessed step; nothing to learn from")
    rate_hz = float(1.0 / np.median(dts))

    config: dict[str, Any] | None = None
    lib_demos = [
        LibraryDemo(episode_index=int(d.episode_index), config_name=str(d.config_name), num_steps=int(preprocessed.timestamps[i].size),
                    object_poses={k: np.asarray(v, dtype=np.float64).copy() for k, v in d.object_poses.items() if k != TORSO_FRAME})
        for i, d in enumerate(demos)
    ]
    lib_segments: list[LibrarySegment] = []
    for k, seg in enumerate(segments):
        raw = source.raw[seg.sequence]
        last = min(seg.end, raw.shape[0] - 1)  # shared boundary sample with the next segment
        rows = slice(seg.start, last + 1)
        times = source.timestamps[seg.sequence][rows].copy()
        poses = raw[rows, :7].copy()
        gripper = raw[rows, 7].copy() if has_gripper else None
        frame = assignment.frames[k]
        policy_frame = TORSO_FRAME
        if policies_in_skill_frames and frame is not None and frame != TORSO_FRAME:
            if frame not in lib_demos[seg.sequence].object_poses:
                raise ValueError(f"segment {k} has frame {frame!r}, but demonstration {seg.sequence} has no pose for it")
            policy_frame = frame
        policy = None
        if times.size >= MIN_EXAMPLE_SAMPLES:
            policy = policy_factory()
            fit_poses = poses if policy_frame == TORSO_FRAME else relative_pose(lib_demos[seg.sequence].object_poses[policy_frame], poses)
            policy.fit(times, fit_poses, gripper)
            if config is None:
                config = policy_config(policy)
        demo = lib_demos[seg.sequence]
        demo.segments.append(len(lib_segments))
        lib_segments.append(LibrarySegment(
            demo=seg.sequence, order=len(demo.segments) - 1, start=seg.start, end=seg.end, label=seg.label,
            skill=int(assignment.segment_skill[k]), frame=frame, times=times, poses=poses, gripper=gripper, policy=policy,
            policy_frame=policy_frame,
        ))
    if config is None:
        config = policy_config(policy_factory())
    return SkillLibrary(skills=list(assignment.skills), demos=lib_demos, segments=lib_segments,
                        labels=[lab.copy() for lab in segmentation.labels], rate_hz=rate_hz, policy_config=config,
                        dimension_names=names, robot=next((d.robot for d in demos if d.robot), ""))

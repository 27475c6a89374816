"""``lfud-export-skills``: a segmented dataset -> one LeRobot dataset per skill, one episode per segment,
for training a per-skill policy elsewhere (:func:`export_skill_datasets`; the labels file:
:mod:`lfud.segmentation_file`). The source is never modified, and no partial output is left behind.
"""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lfud.convert.common import ConversionError, refuse_output_over, run_cli
from lfud.convert.segmented import check_labels, copy_with_frame_features, labels_parser, read_dataset_labels
from lfud.dataset import DEFAULT_REPO_ID, check_output, install_dataset, load_demonstrations, mark_dataset, mark_export, save_demonstrations
from lfud.demonstration import Demonstration
from lfud.files import staging_folder
from lfud.segmentation import segments_from_labels

#: Per-frame features of every skill dataset: where its episode came from.
SOURCE_EPISODE_FEATURE = "segment.source_episode"
SOURCE_START_FEATURE = "segment.source_start_frame"


def _slug(name: str) -> str:
    """A folder name for a skill: runs of anything but letters, digits, ``-`` and ``_`` become ``_``."""
    slug = re.sub(r"[^A-Za-z0-9_-]+", "_", name).strip("_")
    return slug or "skill"


def _slice_demo(demo: Demonstration, start: int, end: int, task: str) -> Demonstration:
    """Frames ``[start, end)`` of ``demo`` as a demonstration of its own, of the same robot, joints and actions
    (first-frame camera dropped: it shows the source's start)."""
    return Demonstration(
        joint_positions=demo.joint_positions[start:end],
        gripper=demo.gripper[start:end],
        fps=demo.fps,
        object_poses=demo.object_poses,
        ee_pose=demo.ee_pose[start:end] if demo.ee_pose is not None else None,
        action=demo.action[start:end] if demo.action is not None else None,
        task=task,
        config_name=demo.config_name,
        true_phase=demo.true_phase[start:end] if demo.true_phase is not None else None,
        phase_names=demo.phase_names,
        true_object_poses=demo.true_object_poses,
        robot=demo.robot,
        joint_names=demo.joint_names,
        action_names=demo.action_names,
    )


def export_skill_datasets(
    dataset_root: str | os.PathLike,
    labels: Sequence[np.ndarray],
    output_dir: str | os.PathLike,
    *,
    skill_names: Sequence[str] | None = None,
    overwrite: bool = False,
    min_segment_frames: int = 1,
) -> list[Path]:
    """Export a segmented dataset as one LeRobot dataset per skill, one episode per segment.

    Every skill dataset has the source's features for the segment's frames (so
    :func:`lfud.dataset.load_demonstrations` reads it) plus two per-frame int64 features,
    constant within an episode: ``segment.source_episode`` (the source episode) and
    ``segment.source_start_frame`` (the source frame of the episode's first frame; frame ``f``
    came from source frame ``start + f``). The episodes' task string is the skill's name; the
    first-frame camera images of the source are not carried over (they show the source's start).
    The skill datasets are of the source's robot: its ``robot_type`` and its joint and action names.

    Args:
        dataset_root: the segmented lfud dataset (read only).
        labels: one ``(T_i,)`` integer label array per episode at the dataset's rate.
        output_dir: the folder to create, holding one dataset folder per skill, named after the
            skill (``skill_<k>`` by default; other characters than letters, digits, ``-``, ``_``
            become ``_``), and ``lfud_export.json`` (:data:`lfud.dataset.EXPORT_MARKER`: lfud's
            mark, listing the files it wrote, so that ``overwrite`` may replace the folder later).
        skill_names: names of labels ``0 .. S-1``; default ``skill_<k>``.
        overwrite: replace an existing ``output_dir`` that lfud wrote (removed only once the new one
            is complete; see :func:`lfud.dataset.check_output`).
        min_segment_frames: segments shorter than this many frames are left out.
    Returns:
        The skill dataset paths, in label order (labels with no kept segment get none).
    Raises:
        ConversionError: bad labels or names, or a source that does not name its robot and joints;
            DatasetError: bad source; FileExistsError.
    """
    dataset_root, output_dir = Path(dataset_root).absolute(), Path(output_dir).absolute()
    refuse_output_over(output_dir, [dataset_root], "source dataset")
    check_output(output_dir, overwrite, "overwrite=True / --overwrite")
    if min_segment_frames < 1:
        raise ValueError(f"min_segment_frames must be >= 1, got {min_segment_frames}")
    demos = load_demonstrations(dataset_root)
    unnamed = [what for what, missing in (("its robot (info.json robot_type)", not demos[0].robot),
                                          ("its joints (observation.state names: the joints, then gripper)", not demos[0].joint_names)) if missing]
    if unnamed:  # the skill datasets' schema follows the robot (lfud.dataset.save_demonstrations)
        raise ConversionError([f"source dataset {dataset_root} does not name {' or '.join(unnamed)}, which the skill datasets' schema follows"])
    labels, names = check_labels(labels, [d.num_steps for d in demos], skill_names)
    folders = [_slug(n) for n in names]
    clashes = sorted({f for f in folders if folders.count(f) > 1})
    if clashes:
        raise ConversionError([f"skill names {names} give clashing folder names {clashes}; rename the skills"])
    segments = [s for s in segments_from_labels(labels) if s.length >= min_segment_frames]
    if not segments:
        raise ConversionError([f"no segment has at least {min_segment_frames} frames; nothing to export"])
    written: list[Path] = []
    with staging_folder(output_dir) as staging:
        built = staging / "out"
        built.mkdir()
        for label in sorted({s.label for s in segments}):
            mine = [s for s in segments if s.label == label]
            plain = save_demonstrations(
                [_slice_demo(demos[s.sequence], s.start, s.end, names[label]) for s in mine],
                staging / "plain" / folders[label],
            )
            copy_with_frame_features(
                plain, built / folders[label],
                {
                    SOURCE_EPISODE_FEATURE: [np.full(s.length, s.sequence) for s in mine],
                    SOURCE_START_FEATURE: [np.full(s.length, s.start) for s in mine],
                },
                repo_id=f"{DEFAULT_REPO_ID}_{folders[label]}",
            )
            shutil.rmtree(plain)
            mark_dataset(built / folders[label], "lfud.convert.export.export_skill_datasets")  # the copied sidecar's mark listed plain's files
            written.append(output_dir / folders[label])
        mark_export(built, "lfud.convert.export.export_skill_datasets")
        install_dataset(built, output_dir, overwrite)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """``lfud-export-skills``: segmented dataset -> one LeRobot dataset per skill. Returns the exit status."""
    parser = labels_parser("lfud-export-skills", "Export a segmented lfud dataset as one LeRobot dataset per skill (one episode per segment).")
    parser.add_argument("--min-segment-frames", type=int, default=1, help="leave out segments shorter than this")
    args = parser.parse_args(argv)

    def body():
        labels, names = read_dataset_labels(args.dataset, args.labels)
        paths = export_skill_datasets(args.dataset, labels, args.output, skill_names=names, overwrite=args.overwrite, min_segment_frames=args.min_segment_frames)
        for p in paths:
            print(f"wrote {p}")

    return run_cli("lfud-export-skills", body)

"""``lfud-viz``: look at a dataset, and at a learned segmentation, in rerun.

    lfud-viz                                          # the embedded dataset -> <output dir>/lfud.rrd
    lfud-viz learn_dir=outputs/2026-12-13/10-00-00    # + the segments of an lfud-learn run, by skill
    lfud-viz spawn=true                               # stream to a live rerun viewer
    lfud-viz dataset.root=/path/to/dataset output=/tmp/demos.rrd

The demonstrations are loaded and preprocessed as ``lfud-learn`` does (same ``preprocess``
options), then logged with :class:`lfud.viz.RerunVisualizer`: the 8-D series, the 3-D tool paths,
the candidate frames and the first head-camera frame of every demonstration. With ``learn_dir``
(an ``lfud-learn`` output folder) the labels of ``segmentation.npz`` and the segments, frames and
skills of ``learn.json`` colour everything by skill, without running the sampler again; sampler
traces are shown when ``segmentation.npz`` holds ``log_likelihood_traces``.
"""

from __future__ import annotations

import lfud.apps  # noqa: F401  (process environment first)

import json
from collections.abc import Sequence
from pathlib import Path

import hydra
import numpy as np
from omegaconf import DictConfig

from lfud.apps.common import CONFIG_DIR, check_overrides, flag


def load_learned(learn_dir: str | Path, demos: Sequence, preprocessed, inputs: dict[str, dict] | None = None) -> tuple:
    """The segmentation and frame assignment an ``lfud-learn`` run wrote, for ``demos``.

    Args:
        learn_dir: folder with ``segmentation.npz`` (:mod:`lfud.segmentation_file`: the
            ``episode_<episode_index>_resampled`` ``(T'_e,)`` labels at the preprocessed rate and the
            optional ``log_likelihood_traces`` ``(C, I)`` and ``chosen_chain`` are read) and
            ``learn.json`` (``segments`` with ``episode``, ``start``, ``end``, ``label``, ``frame``,
            ``skill``; ``skills`` with ``index``, ``label``, ``frame``; ``log_likelihood``).
        demos: the demonstrations to show (their ``episode_index`` selects the labels).
        preprocessed: their :class:`~lfud.preprocess.PreprocessedDemos` (lengths are checked).
        inputs: the ``dataset`` and ``preprocess`` plugin configs ``demos`` and ``preprocessed``
            came from (:func:`lfud.pipeline.plugin_config`); if given, they must be those the run
            recorded in ``learn.json`` (runs older than that record are not checked).
    Returns:
        ``(Segmentation, FrameAssignment)``, the assignment keeping the run's skill indices (so
        colours match the run's reports).
    Raises:
        InputNotFoundError / InputError: a file is missing, or does not fit the demonstrations.
    """
    from lfud.errors import InputError, InputNotFoundError
    from lfud.files import read_json
    from lfud.frames import FrameAssignment, Skill
    from lfud.outputs import LEARN_JSON, SEGMENTATION_NPZ
    from lfud.segmentation import Segment, Segmentation
    from lfud.segmentation_file import load_segmentation_labels

    learn_dir = Path(learn_dir)
    npz_path, json_path = learn_dir / SEGMENTATION_NPZ, learn_dir / LEARN_JSON
    if not learn_dir.exists():
        raise InputNotFoundError(f"learn_dir {learn_dir} does not exist")
    for path in (npz_path, json_path):
        if not path.is_file():
            hint = f"; did you mean {learn_dir.parent} (the run that holds it)?" if (learn_dir.parent / path.name).is_file() else ""
            raise InputNotFoundError(f"learn_dir {learn_dir} has no {path.name}: expected the output folder of an lfud-learn run{hint}")
    try:
        learned = read_json(json_path, str(json_path))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"{json_path}: not valid JSON ({e})") from None
    if inputs is not None and isinstance(learned, dict):
        _check_same_inputs(learned, inputs, learn_dir)
    # only the labels shown are decompressed, each after its header's shape is checked
    read = load_segmentation_labels(npz_path, [d.episode_index for d in demos], resampled=True,
                                    lengths=[raw.shape[0] for raw in preprocessed.raw], diagnostics=True)
    labels, diagnostics = read.labels, read.diagnostics
    segmentation = Segmentation(labels, float(learned.get("log_likelihood", float("nan"))), diagnostics)
    try:
        position = {d.episode_index: i for i, d in enumerate(demos)}
        rows = [r for r in learned["segments"] if r["episode"] in position]
        segments = [Segment(position[r["episode"]], int(r["start"]), int(r["end"]), int(r["label"])) for r in rows]
        skills = [Skill(int(s["index"]), int(s["label"]), s["frame"]) for s in learned["skills"]]
        frames = [r["frame"] for r in rows]
        segment_skill = np.array([int(r["skill"]) for r in rows], dtype=np.int64)
    except (KeyError, TypeError) as e:
        raise InputError(f"{json_path} is not an lfud-learn learn.json (missing or bad field {e})") from e
    segments_sorted = sorted(range(len(segments)), key=lambda j: (segments[j].sequence, segments[j].start))
    segments = [segments[j] for j in segments_sorted]
    frames = [frames[j] for j in segments_sorted]
    segment_skill = segment_skill[segments_sorted]
    if segments != segmentation.segments:
        raise InputError(f"the segments of {json_path} do not match the labels of {npz_path}")
    if any(not 0 <= k < len(skills) or skills[k].index != k for k in range(len(skills))) or (segment_skill.size and segment_skill.max() >= len(skills)):
        raise InputError(f"{json_path} skills must be indexed 0..{len(skills) - 1} and every segment's skill one of them")
    return segmentation, FrameAssignment(segments, frames, skills, segment_skill)


def _check_same_inputs(learned: dict, inputs: dict[str, dict], learn_dir: Path) -> None:
    """The dataset and preprocess options ``learn.json`` recorded must be ``inputs``: other data or another
    resampling would not fit the labels (and would fail later with a less telling message)."""
    from lfud.errors import InputError

    differences = []
    for group, now in inputs.items():
        then = learned.get(group)
        if not isinstance(then, dict):
            continue  # written before lfud recorded it
        # options both record (one written by another lfud version may lack some); a subset of the run's episodes is fine
        for key in sorted((set(then) & set(now)) - {"episodes"}):
            same = _same_dataset_root(then[key], now[key]) if key == "root" else then[key] == now[key]
            if not same:
                differences.append(f"{group}.{key}={then[key]!r} (here {now[key]!r})")
    if differences:
        raise InputError(f"learn_dir {learn_dir} was learned with {', '.join(differences)}: pass the same to show its segments")


def _same_dataset_root(then: object, now: object) -> bool:
    """The same folder, or (a run from another clone or machine) a dataset with the same ``meta/info.json``;
    a learned root that is not here cannot be compared and passes (the label lengths are still checked)."""
    from lfud.files import read_json, user_path

    if not (isinstance(then, str) and isinstance(now, str)):
        return then == now
    then_path, now_path = user_path(then), user_path(now)
    if then_path == now_path or not (then_path / "meta" / "info.json").is_file():
        return True
    try:
        return read_json(then_path / "meta" / "info.json", "info.json") == read_json(now_path / "meta" / "info.json", "info.json")
    except (OSError, ValueError):
        return False


def visualize(cfg: DictConfig, default_output: Path | None) -> Path | None:
    """Load, preprocess, (read the learned segmentation), log; returns the ``.rrd`` written, if any."""
    from lfud.files import check_writable, user_path
    from lfud.errors import InputError
    from hydra.utils import instantiate

    from lfud.pipeline import build_task, plugin_config
    from lfud.viz import RerunVisualizer, check_recording_output

    if cfg.output:
        path = user_path(cfg.output)
    else:
        path = None if flag(cfg, "spawn") else default_output
    if path is not None:
        check_writable(path, "output")  # before loading and preprocessing, not after
        check_recording_output(path, flag(cfg, "overwrite"))
    inputs = {group: plugin_config(cfg, group) for group in ("dataset", "preprocess")}
    demos = instantiate(inputs["dataset"]).load()
    if not demos:
        raise InputError("the dataset has no demonstrations")
    preprocessed = instantiate(inputs["preprocess"]).transform(demos)
    segmentation = assignment = None
    if cfg.learn_dir:
        segmentation, assignment = load_learned(user_path(cfg.learn_dir), demos, preprocessed, inputs)
    with RerunVisualizer(path=path, spawn=flag(cfg, "spawn"), application_id="lfud", overwrite=flag(cfg, "overwrite")) as viz:
        task = build_task(cfg) if "task" in cfg else None
        viz.log_demonstrations(demos, preprocessed, segmentation, assignment, cameras=flag(cfg, "cameras"), task=task)
        if segmentation is not None:
            viz.log_sampler_traces(segmentation)
    return path


@lfud.apps.safe_children
@check_overrides("viz_app")
@hydra.main(version_base="1.3", config_path=CONFIG_DIR, config_name="viz_app")
def main(cfg: DictConfig) -> None:
    from lfud.apps.common import output_dir, user_errors_reported
    from lfud.outputs import RERUN_RECORDING

    with user_errors_reported(cfg):
        path = visualize(cfg, output_dir() / RERUN_RECORDING)
        if path is not None and path.is_file():
            from lfud.viz import rerun_viewer

            print(f"recording written to {path}  (open it with: {rerun_viewer()} {path})")
        elif path is not None:
            print(f"nothing recorded to {path}: rerun logging is disabled (RERUN=off)")


if __name__ == "__main__":
    main()

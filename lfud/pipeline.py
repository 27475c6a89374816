"""The pipeline's stages wired together from a Hydra config (the apps are thin shells over this).

    demonstrations --preprocess--> 8-D series --segment--> Segmentation --infer frames--> skill library
    skill library + robot + perception + task --replay--> trials --task's success check--> metrics.json

Every stage's plugin is built with ``hydra.utils.instantiate`` from its config group; the one
``seed`` of the config seeds every plugin that takes one (``seed: ${seed}`` in its config, or
``???`` filled in by :func:`plugin_config`), so ``seed=S`` reproduces a run; ``segmenter.seed=5``
seeds that plugin alone.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from hydra.utils import get_object, instantiate
from omegaconf import DictConfig, OmegaConf

from lfud.demonstration import Demonstration
from lfud.errors import ConfigError, InputError, OutputExistsError, check_option_types, check_params
from lfud.files import (StageTimer, atomic_output, check_writable, foreign_entries, listed, read_manifest, record_in_manifest,
                        staging_folder, user_path, write_json_atomic, write_manifest)
from lfud.frames import TORSO_FRAME, FrameAssignment
from lfud.outputs import LEARN_JSON, LIBRARY_DIR, METRICS_JSON, RUN_MANIFEST, SEGMENTATION_NPZ, SUMMARY_TXT
from lfud.preprocess import PreprocessedDemos, labels_at_steps
from lfud.segmentation import Segmentation, SequenceError, split_at_gripper_events
from lfud.segmentation_file import DIAGNOSTICS as SEGMENTATION_DIAGNOSTICS, save_segmentation_labels
from lfud.skills import SkillLibrary, build_library

log = logging.getLogger("lfud.pipeline")


def build(cfg: DictConfig, group: str, **runtime: Any) -> Any:
    """Instantiate the plugin configured at ``cfg.<group>`` (see :func:`plugin_config`)."""
    return instantiate(plugin_config(cfg, group, **runtime))


def plugin_config(cfg: DictConfig, group: str, **runtime: Any) -> dict[str, Any]:
    """``cfg.<group>`` as a plain dict for ``hydra.utils.instantiate``, interpolations resolved, with the
    runtime arguments (e.g. ``seed=cfg.seed``) filled in where the plugin's config leaves them to the run.

    A plugin's own value wins: the shipped configs say ``seed: ${seed}`` (the run's seed), so
    ``segmenter.seed=5`` seeds the segmenter alone and a sweep over it gives different jobs. A
    runtime argument fills only an option given as ``???``; the value used is logged when it is not
    the runtime one. The options' types are checked against the plugin's constructor, so
    ``segmenter.kappa=foo`` is refused by name (:func:`lfud.errors.check_option_types`) instead of
    failing later inside it.
    """
    node = OmegaConf.to_container(cfg[group], resolve=True)
    for key, value in runtime.items():
        if key not in node:  # the plugin does not take it
            continue
        if OmegaConf.is_missing(cfg[group], key):
            node[key] = value
        elif node[key] != value:
            log.info("%s.%s=%r is used (set for this plugin), not the run's %s=%r", group, key, node[key], key, value)
    if "_target_" in node:
        try:
            target = get_object(node["_target_"])
        except Exception as err:  # e.g. an optional dependency of the plugin is missing
            raise ConfigError(f"{group}: cannot import {node['_target_']} ({type(err).__name__}: {err})") from None
        check_option_types(target, {k: v for k, v in node.items() if not k.startswith("_")}, group)
    return node


def build_task(cfg: DictConfig) -> Any:
    """The task plugin of ``cfg.task`` (:class:`lfud.task.Task`)."""
    return build(cfg, "task")


def robot_factory(cfg: DictConfig, task: Any) -> Callable[[], Any]:
    """A picklable ``() -> backend``: the robot plugin of ``cfg.robot``, built for ``task`` (``task=`` keyword)."""
    return partial(instantiate, plugin_config(cfg, "robot"), task=task)


def perception_config(cfg: DictConfig, task: Any) -> dict[str, Any]:
    """``cfg.perception`` for instantiate, with the run's seed and the task's tag table (``tags``, for a
    plugin that leaves them to the run) filled in."""
    return plugin_config(cfg, "perception", seed=cfg.seed, tags=getattr(task, "tags", None))


def _configured_robot(cfg: DictConfig) -> str | None:
    """The name of the robot description ``cfg.robot`` names (``description``), or None."""
    robot = cfg.get("robot")
    expected = robot.get("description") if robot is not None else None
    if not expected:
        return None
    from lfud.robot import load_description

    return load_description(str(expected)).name


def check_library_robot(cfg: DictConfig, library: SkillLibrary) -> None:
    """Refuse, before any trial, a library learnt on another robot than the one ``cfg.robot`` describes."""
    from lfud.robot import check_dataset_robot as check

    name = _configured_robot(cfg)
    if name is not None:
        check(library.robot, name, "the skill library (its demonstrations)")


def check_dataset_robot(cfg: DictConfig, demos: list[Demonstration]) -> None:
    """Refuse demonstrations recorded with another robot than the one ``cfg.robot`` describes (``description``),
    before minutes of learning on them."""
    from lfud.robot import check_dataset_robot as check

    name = _configured_robot(cfg)
    if name is None:
        return
    for demo in demos:
        check(demo.robot, name, f"the dataset's episode {demo.episode_index}")


@dataclass
class LearnResult:
    """What learning produced, stage by stage."""

    demos: list[Demonstration]
    preprocessed: PreprocessedDemos
    segmentation: Segmentation
    #: per demonstration, ``(T_i,)`` labels at the demonstration's own rate
    labels_original: list[np.ndarray]
    #: the frame of every segment, and the skills (label, frame)
    assignment: FrameAssignment
    #: skills with their examples and fitted policies: what replay needs
    library: SkillLibrary
    seconds: dict[str, float] = field(default_factory=dict)
    #: evaluation against the true phases (only if the dataset has them; never used to choose)
    evaluation: dict[str, float] = field(default_factory=dict)
    #: per skill, ``{phase name: steps}`` of the true phases its examples cover (evaluation only; empty without true phases)
    skill_phases: list[dict[str, int]] = field(default_factory=list)
    #: ``(episode index, frames)`` of the dataset's episodes left out as too short to segment (:func:`drop_short_episodes`)
    skipped: list[tuple[int, int]] = field(default_factory=list)

    @property
    def has_object_frames(self) -> bool:
        """Whether any demonstration had an object pose, i.e. a candidate frame besides the robot's base."""
        return any(d.object_poses for d in self.demos)

    def summary(self, times: bool = True) -> str:
        seg = self.segmentation
        lines = [f"segmented {len(self.demos)} demonstrations into {seg.num_labels} skill labels (log-likelihood {seg.log_likelihood:.1f})"]
        if self.skipped:
            lines.append("left out as too short to segment: " + ", ".join(f"episode {e} ({n} frames)" for e, n in self.skipped))
        if not self.has_object_frames:
            lines.append(f"no object frames were available (the dataset has no object poses): every skill's frame is the robot's base "
                         f"({TORSO_FRAME!r}) or none")
        for i, (demo, labels) in enumerate(zip(self.demos, seg.labels)):
            runs = [s for s in seg.segments if s.sequence == i]
            order = " ".join(str(s.label) for s in runs)
            lines.append(f"  episode {demo.episode_index:>3} ({demo.config_name or '-'}): {len(runs):>2} segment{'s' if len(runs) != 1 else ''}: {order}")
        lines.append(f"{self.assignment.num_skills} skills (label, frame):")
        for skill in self.assignment.skills:
            examples = self.assignment.segments_of(skill.index)
            mean_s = np.mean([self.preprocessed.timestamps[e.sequence][e.end - 1] - self.preprocessed.timestamps[e.sequence][e.start] for e in examples])
            line = f"  skill {skill.index:>2}: label {skill.label:>2}, frame {skill.frame or 'unassigned':<14} {len(examples):>2} {'example, ' if len(examples) == 1 else 'examples,'} mean {mean_s:4.1f} s"
            if self.skill_phases:
                phases = self.skill_phases[skill.index]
                total = max(sum(phases.values()), 1)
                line += "  (true phases: " + ", ".join(f"{name} {100 * n / total:.0f} %" for name, n in list(phases.items())[:3]) + ")"
            lines.append(line)
        if self.evaluation:
            ev = ", ".join(f"{k} {v:.3f}" for k, v in self.evaluation.items())
            lines.append(f"against the true phases (evaluation only): {ev}")
        if times:
            lines.append("times: " + ", ".join(f"{k} {v:.1f} s" for k, v in self.seconds.items()))
        return "\n".join(lines)


def evaluate_against_phases(demos: list[Demonstration], labels: list[np.ndarray]) -> dict[str, float]:
    """Hamming distance / NMI / ARI of labels (at the demonstrations' rate) against true phases."""
    from lfud.metrics import ari, hamming_distance, nmi

    if not demos or any(d.true_phase is None for d in demos):
        return {}
    truth = [d.true_phase for d in demos]
    return {"hamming": hamming_distance(truth, labels), "nmi": nmi(truth, labels), "ari": ari(truth, labels)}


def skill_phase_steps(demos: list[Demonstration], pre: PreprocessedDemos, assignment: FrameAssignment) -> list[dict[str, int]]:
    """Per skill, how many preprocessed steps of its examples fall in each true phase.

    Evaluation only (it reads the demonstrations' true phases, which learning never does); a
    ``{phase name: steps}`` dict per skill, largest first; ``[]`` when a demonstration has none.
    """
    if not demos or any(d.true_phase is None for d in demos):
        return []
    report: list[dict[str, int]] = []
    for skill in assignment.skills:
        counts: dict[str, int] = {}
        for seg in assignment.segments_of(skill.index):
            demo = demos[seg.sequence]
            steps = pre.nearest_original_samples(seg.sequence)[seg.start : seg.end]
            for phase in demo.true_phase[steps]:
                name = demo.phase_names[phase] if phase < len(demo.phase_names) else str(phase)
                counts[name] = counts.get(name, 0) + 1
        report.append(dict(sorted(counts.items(), key=lambda kv: -kv[1])))
    return report


def drop_short_episodes(demos: list[Demonstration], preprocessor: Any, segmenter: Any) -> tuple[list[Demonstration], list[tuple[int, int]]]:
    """Leave out, with a warning naming each, the demonstrations too short to segment; refuse if none is left.

    Too short: fewer steps after preprocessing (:meth:`lfud.preprocess.Preprocessor.num_steps`) than the
    segmenter's autoregressive order + 1 (``ar_order``; 1 for a segmenter without one), and never fewer than 2.
    Returns the demonstrations kept and ``(episode index, frames)`` of those left out.

    Raises:
        InputError: every demonstration is too short, naming each with its length.
    """
    from lfud.preprocess import episode_name

    order = getattr(segmenter, "ar_order", 1)
    needed = max(2, int(order) + 1) if isinstance(order, (int, np.integer)) else 2
    steps = [preprocessor.num_steps(d) for d in demos]
    short = [(i, n) for i, n in enumerate(steps) if n < needed]
    if not short:
        return demos, []
    rate = f"at {preprocessor.rate_hz:g} Hz" if getattr(preprocessor, "rate_hz", None) else "at the dataset's rate"
    described = [f"episode {episode_name(demos[i], i)} ({demos[i].num_steps} frames, {n} step{'s' * (n != 1)} {rate})" for i, n in short]
    why = f"the segmenter needs at least {needed} steps (ar_order {order} + 1)" if needed == int(order) + 1 else f"at least {needed} steps are needed"
    if len(short) == len(demos):
        raise InputError(f"every episode is too short to segment: {', '.join(described)}; {why}"
                         + (" (a higher preprocess.rate_hz, or preprocess.rate_hz=null, gives more steps)" if getattr(preprocessor, "rate_hz", None) else ""))
    import warnings

    warnings.warn(f"left out as too short to segment ({why}): {', '.join(described)}", UserWarning, stacklevel=2)
    left_out = {i for i, _ in short}
    return [d for i, d in enumerate(demos) if i not in left_out], [(int(demos[i].episode_index), demos[i].num_steps) for i, _ in short]


def examples_at_their_rate(preprocessor: Any, demos: list[Demonstration], unsmoothed: PreprocessedDemos, segmentation: Segmentation,
                           assignment: FrameAssignment) -> tuple[PreprocessedDemos, Segmentation, FrameAssignment]:
    """The skill examples at the preprocessor's examples rate (``Preprocessor.examples_rate_hz``), unsmoothed, with the
    segmentation and the frames moved onto their steps: the same segments in the same order, each keeping its frame.

    ``unsmoothed``, ``segmentation`` and ``assignment`` come back unchanged when the examples rate is the segmentation's.
    """
    make = getattr(preprocessor, "examples_preprocessor", None)
    finer = make() if make is not None else None
    if finer is None or finer.rate_hz == getattr(preprocessor, "rate_hz", None):
        return unsmoothed, segmentation, assignment
    examples = finer.transform(demos)
    moved = Segmentation(labels_at_steps(segmentation.labels, unsmoothed, examples), segmentation.log_likelihood, segmentation.diagnostics)
    segments = moved.segments
    if [(s.sequence, s.label) for s in segments] != [(s.sequence, s.label) for s in assignment.segments]:
        raise RuntimeError("moving the segmentation onto the examples' steps changed its segments")  # a finer grid keeps every run
    return examples, moved, FrameAssignment.from_frames(segments, assignment.frames, assignment.diagnostics)


#: ``segment(demos, preprocessed) -> Segmentation``: replaces the configured segmenter in :func:`learn`
SegmentFunction = Callable[[list[Demonstration], PreprocessedDemos], Segmentation]


def learn(cfg: DictConfig, out_dir: Path | None = None, viz: Any = None, segment: SegmentFunction | None = None) -> LearnResult:
    """Load the dataset, preprocess, segment, infer frames; write the results into ``out_dir``.

    ``viz`` (an open :class:`lfud.viz.RerunVisualizer`, or ``None``) receives every stage.
    ``segment`` replaces ``cfg.segmenter`` (e.g. :func:`lfud.segmentation.true_phase_segmentation`, the
    oracle that benchmarks use to test replay on its own).
    """
    check_seed(cfg.seed, "seed")
    # Every plugin is built, and its options checked, before any data is read: a bad value fails at once.
    preprocessor = build(cfg, "preprocess")
    segmenter = build(cfg, "segmenter", seed=cfg.seed) if segment is None else None
    frame_inferer = build(cfg, "frames")
    for plugin in (preprocessor, segmenter, frame_inferer, build(cfg, "policy")):
        check_params(plugin)
    timer = StageTimer()
    with timer("load"):
        demos = build(cfg, "dataset").load()
    if not demos:
        raise InputError("the dataset has no demonstrations")
    check_dataset_robot(cfg, demos)
    demos, skipped = drop_short_episodes(demos, preprocessor, segmenter)
    with timer("preprocess"):
        pre = preprocessor.transform(demos)
        # Smoothing helps the segmenter but moves where a skill really ends (the default 1 s
        # window lifts the grasp point by ~3 cm): frame endpoints and skill examples are cut
        # from the same steps without smoothing.
        unsmoothed = instantiate({**plugin_config(cfg, "preprocess"), "smoothing_radius": 0}).transform(demos)
    with timer("segment"):
        try:
            segmentation = segmenter.segment(pre.segmenter_input) if segment is None else segment(demos, pre)
        except SequenceError as err:  # the segmenter knows sequence i; the user knows episodes
            demo, steps = demos[err.sequence], len(pre.timestamps[err.sequence])
            raise InputError(f"episode {demo.episode_index} ({demo.num_steps} frames, {steps} step{'s' * (steps != 1)} after "
                             f"preprocessing) {err.problem}; leave it out (dataset.episodes=[...])") from err
    if getattr(preprocessor, "gripper_boundaries", False) and "gripper" in unsmoothed.dimension_names:
        column = list(unsmoothed.dimension_names).index("gripper")
        segmentation = split_at_gripper_events(segmentation, [series[:, column] for series in unsmoothed.raw])
    with timer("frames"):
        ee_poses = [series[:, :7] for series in unsmoothed.raw]
        assignment = frame_inferer.infer(segmentation, ee_poses, [d.object_poses for d in demos])
    with timer("skills"):
        examples, example_segmentation, example_assignment = examples_at_their_rate(preprocessor, demos, unsmoothed, segmentation, assignment)
        library = build_library(demos, examples, example_segmentation, example_assignment, lambda: build(cfg, "policy"), examples=examples)
    labels_original = [pre.labels_to_original(lab, i) for i, lab in enumerate(segmentation.labels)]
    result = LearnResult(demos, pre, segmentation, labels_original, assignment, library, timer.seconds,
                         evaluate_against_phases(demos, labels_original), skill_phase_steps(demos, pre, assignment), skipped)
    if viz is not None:
        viz.log_demonstrations(demos, pre, segmentation, assignment, task=build_task(cfg) if "task" in cfg else None)
        viz.log_sampler_traces(segmentation)
    if out_dir is not None:
        save_learn_outputs(result, Path(out_dir), cfg)
    return result


#: What ``lfud-learn`` writes into a run folder, in the order they are put in place: the manifest (what
#: ``overwrite`` may replace) first, ``learn.json``, the record that the folder holds one complete run, last.
LEARN_OUTPUTS = (RUN_MANIFEST, SEGMENTATION_NPZ, LIBRARY_DIR, LEARN_JSON)
#: Every output of a run in its folder (``lfud-run`` adds metrics and summary); an earlier run's are replaced
#: together, set aside in this order (``learn.json`` first, the manifest last).
RUN_OUTPUTS = (LEARN_JSON, SEGMENTATION_NPZ, LIBRARY_DIR, METRICS_JSON, SUMMARY_TXT, RUN_MANIFEST)


def check_run_folder(out_dir: Path, overwrite: bool) -> None:
    """Before any work: the run folder ``out_dir`` can be written and holds no earlier run's outputs
    (``hydra.run.dir=`` an existing run), unless ``overwrite``; they are then replaced together (see
    :func:`save_learn_outputs`), but only if they are lfud's: every file and folder under the names of
    :data:`RUN_OUTPUTS` must be recorded, as what it is, in the folder's :data:`RUN_MANIFEST`
    (:func:`lfud.files.foreign_entries`), so a user's ``library/my_code.py`` or ``summary.txt`` there is
    never deleted. Everything else in the folder (``.hydra/``, the app's log) is left alone.

    Raises:
        OutputExistsError: naming the folder and the outputs found, or what is not lfud's;
        OutputError: it cannot be written.
    """
    out_dir = Path(out_dir)
    check_writable(out_dir / LEARN_OUTPUTS[-1], "the run's output")
    earlier = [name for name in RUN_OUTPUTS if (out_dir / name).exists() or (out_dir / name).is_symlink()]
    if not earlier:
        return
    if not overwrite:
        raise OutputExistsError(f"run folder {out_dir} already holds an earlier run's {', '.join(earlier)}; refusing to mix two runs' "
                                "outputs there (pass overwrite=true to replace them all together, or choose another hydra.run.dir)")
    known = read_manifest(out_dir, RUN_MANIFEST)
    foreign = earlier if known is None else foreign_entries(out_dir, known, earlier)
    if foreign:
        why = f"no {RUN_MANIFEST} of lfud's records them" if known is None else f"its {RUN_MANIFEST} does not record them as lfud's"
        raise OutputExistsError(f"run folder {out_dir} holds {listed(foreign)}, which lfud did not write there as a run's outputs ({why}): "
                                "refusing to replace them even with overwrite, which would delete them; move them out of it or choose "
                                "another hydra.run.dir")


def save_learn_outputs(result: LearnResult, out_dir: Path, cfg: DictConfig) -> None:
    """``segmentation.npz`` (labels), ``learn.json`` (segments, usage, likelihood, times), ``library/`` and the
    run's manifest (:data:`lfud.outputs.RUN_MANIFEST`: what they are), written together.

    An earlier run's outputs in ``out_dir`` are refused unless ``cfg.overwrite`` (:func:`check_run_folder`).
    All are built in a temporary folder inside ``out_dir`` and then renamed into place; an earlier run's
    outputs (:data:`RUN_OUTPUTS`, checked as lfud's) are first set aside, ``learn.json`` first, and the new
    ones put in place with ``learn.json`` last. So a kill while learning or writing leaves the earlier run's outputs untouched
    (the temporary folder is removed by the next write there), a failure while renaming puts them back, and
    a kill in the instant of the renames leaves a folder without ``learn.json``: never two runs' files
    beside a ``learn.json``. ``lfud-run``'s ``metrics.json`` of an earlier run goes with the rest.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    check_run_folder(out_dir, cfg.get("overwrite", False) is True)  # only a real true replaces (overwrite=no is a string)
    seg = result.segmentation
    payload = {
        "num_labels": seg.num_labels,
        "log_likelihood": seg.log_likelihood,
        "segments": [
            {"episode": result.demos[s.sequence].episode_index, "start": s.start, "end": s.end, "label": s.label,
             "frame": frame, "skill": int(skill),
             "start_time": float(result.preprocessed.timestamps[s.sequence][s.start]),
             "end_time": float(result.preprocessed.timestamps[s.sequence][s.end - 1])}
            for s, frame, skill in zip(result.assignment.segments, result.assignment.frames, result.assignment.segment_skill)
        ],
        "skills": [{"index": k.index, "label": k.label, "frame": k.frame} for k in result.assignment.skills],
        "labels_used": {str(d.episode_index): u.tolist() for d, u in zip(result.demos, seg.labels_used())},
        "seconds": result.seconds,
        "evaluation": result.evaluation,
        "skipped_episodes": [e for e, _ in result.skipped],
        "segmenter": plugin_config(cfg, "segmenter", seed=cfg.seed),  # as built: the seed it used
        "seed": cfg.seed,
    }
    for group in ("dataset", "preprocess", "frames"):  # lfud-viz checks the first two before it shows these segments on a dataset
        if group in cfg:
            payload[group] = plugin_config(cfg, group)
    if isinstance(payload.get("dataset", {}).get("root"), str):
        payload["dataset"]["root"] = str(user_path(payload["dataset"]["root"]))
    with staging_folder(out_dir / "learn") as staging:
        save_segmentation_labels(  # keyed by the dataset's episode index; the diagnostics for lfud-viz learn_dir=...
            staging / SEGMENTATION_NPZ, {d.episode_index: lab for d, lab in zip(result.demos, result.labels_original)},
            resampled={d.episode_index: lab for d, lab in zip(result.demos, seg.labels)}, skipped_episodes=[e for e, _ in result.skipped],
            diagnostics={key: seg.diagnostics[key] for key in SEGMENTATION_DIAGNOSTICS if key in seg.diagnostics})
        result.library.save(staging / LIBRARY_DIR)
        write_json_atomic(staging / LEARN_JSON, payload)
        write_manifest(staging, RUN_MANIFEST, "lfud.pipeline.save_learn_outputs")  # lists what is in staging: the outputs
        _replace_run_outputs(staging, out_dir)


def _replace_run_outputs(staging: Path, out_dir: Path) -> None:
    """Rename the :data:`LEARN_OUTPUTS` built in ``staging`` into ``out_dir``, an earlier run's :data:`RUN_OUTPUTS`
    set aside into ``staging`` first (deleted with it); on a failure, everything is renamed back."""
    aside = staging / "earlier"
    aside.mkdir()
    moved, placed = [], []
    try:
        for name in RUN_OUTPUTS:  # learn.json first: from here on the folder shows no complete run; the manifest last
            if (out_dir / name).exists() or (out_dir / name).is_symlink():
                os.rename(out_dir / name, aside / name)
                moved.append(name)
        for name in LEARN_OUTPUTS:  # the manifest first, learn.json last
            os.rename(staging / name, out_dir / name)
            placed.append(name)
    except BaseException:
        for name in reversed(placed):
            os.rename(out_dir / name, staging / name)
        for name in reversed(moved):
            os.rename(aside / name, out_dir / name)
        raise


def check_seed(value: Any, name: str, minimum: int = 0) -> int:
    """``value`` if it is a whole number >= ``minimum`` (a seed: numpy's own message, "expected non-negative
    integer", names no option; also a count such as ``replay.n_jobs``)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def replay_jobs(cfg: DictConfig) -> int:
    """``cfg.replay.n_jobs``, the number of worker processes replaying trials (1: in this process; absent: 1)."""
    return check_seed(cfg.replay.get("n_jobs", 1), "replay.n_jobs", minimum=1)


def check_replay_config(cfg: DictConfig) -> tuple[dict[str, Any], dict[str, Any]]:
    """Raise the error :func:`replay` would raise for a bad ``cfg.replay`` setting, seed or robot/perception
    option type, without a library; return the ``Replayer``'s ``(policy_settings, keyword arguments)``."""
    from lfud.replay import Replayer
    from lfud.replay_options import check_num_configs

    arguments = Replayer.arguments_from_config(OmegaConf.to_container(cfg.replay, resolve=True))
    check_num_configs(cfg.replay.num_configs)
    replay_jobs(cfg)
    check_seed(cfg.replay.config_seed, "replay.config_seed")
    check_seed(cfg.seed, "seed")
    plugin_config(cfg, "robot")  # the option types of the plugins replay builds, before any learning
    plugin_config(cfg, "perception", seed=cfg.seed)
    plugin_config(cfg, "task")
    return arguments


def replay(cfg: DictConfig, library: SkillLibrary, viz: Any = None) -> list:
    """Replay ``library`` in ``cfg.replay.num_configs`` novel configurations (seeded by ``cfg.replay.config_seed``).

    With ``cfg.replay.n_jobs > 1`` the trials run in that many worker processes
    (:meth:`lfud.replay.Replayer.replay_trials_in_workers`), each building the robot and perception
    plugins from their configs: their ``_target_`` classes must then be importable in a fresh
    interpreter (not defined in ``__main__``), and what they log goes to the workers' stderr, not
    to the app's log file. ``replay.n_jobs=1`` replays in this process.
    """
    from lfud.replay import Replayer
    from lfud.task import novel_configurations

    policy_settings, arguments = check_replay_config(cfg)
    check_library_robot(cfg, library)
    task = build_task(cfg)
    replayer = Replayer(library, policy_settings, task=task, **arguments)
    configs = novel_configurations(task, cfg.replay.num_configs, cfg.replay.config_seed)
    make_backend, perception = robot_factory(cfg, task), perception_config(cfg, task)
    n_jobs = min(replay_jobs(cfg), len(configs))
    if n_jobs > 1:
        results = replayer.replay_trials_in_workers(make_backend, partial(instantiate, perception), configs, n_jobs)
    else:
        backend = make_backend()
        try:
            results = replayer.replay_trials(backend, instantiate(perception), configs, progress=True)
        finally:
            backend.close()
    if viz is not None:
        for i, (result, config) in enumerate(zip(results, configs)):
            viz.log_trial(result, library=library, config=config, trial=f"{i:03d}_{config.name}", task=task)
    return results


def replay_metrics(trials: list) -> dict[str, Any]:
    """The ``replay.*`` keys of ``metrics.json`` (see :func:`run_metrics`)."""
    from lfud.replay import summarize_trials

    summary = summarize_trials(trials)
    return {
        "replay.trials": summary["trials"],
        "replay.successes": summary["successes"],
        "replay.success_rate": summary["success_rate"],
        "replay.failure_reasons": summary["failure_reasons"],
        "replay.successes_with_held_goals": summary["successes_with_held_goals"],
        "replay.seconds_per_trial": summary["seconds"].get("total", {}).get("mean", float("nan")),
        "replay.per_trial": [{"config": r.config_name, "success": r.success, "reason": r.reason, "chosen_demo": r.chosen_demo,
                              "held_goals": [s.order for s in r.segments if s.goal_held]} for r in trials],
    }


def replay_summary_lines(metrics: dict[str, Any]) -> list[str]:
    """The replay part of the printed summary: successes (and how many needed a held segment), failures by reason."""
    successes, n = metrics["replay.successes"], metrics["replay.trials"]
    if n == 0:
        return ["replay: no configurations replayed (replay.num_configs=0)"]
    held = metrics.get("replay.successes_with_held_goals", 0)
    lines = [f"replay: {successes}/{n} novel configurations succeeded ({100 * metrics['replay.success_rate']:.0f} %)"
             + (f", {held} of them with a segment held where it was demonstrated (replay.hold_failed_goals)" if held else "")]
    from lfud.replay import failure_kind

    first = {}  # the numbers are stripped from a kind of failure to count alike ones together: show one in full
    for trial in metrics.get("replay.per_trial", []):
        if not trial["success"]:
            first.setdefault(failure_kind(trial["reason"]), trial)
    for kind, count in metrics["replay.failure_reasons"].items():
        lines.append(f"  {count:>3} x {kind}")
        if kind in first and first[kind]["reason"] != kind:
            lines.append(f"        e.g. {first[kind]['config']}: {first[kind]['reason']}")
    return lines


def run_metrics(learned: LearnResult, trials: list, seconds: dict[str, float]) -> dict[str, Any]:
    """The documented ``metrics.json`` of ``lfud-run``.

    Keys:
        ``replay.trials``, ``replay.successes``, ``replay.success_rate``: the evaluation protocol
        (novel configurations, success decided by the simulator's success check);
        ``replay.failure_reasons``: failures counted by reason (numbers stripped);
        ``replay.successes_with_held_goals``: successes that needed ``replay.hold_failed_goals``;
        ``replay.per_trial``: per trial ``{config, success, reason, chosen_demo, held_goals}``
        (``held_goals``: orders of the segments whose goal was held);
        ``replay.seconds_per_trial``: mean wall seconds of a trial;
        ``learn.num_demonstrations``, ``learn.num_labels``, ``learn.num_skills``;
        ``learn.skills``: list of ``{index, label, frame, num_examples}``, plus ``true_phase_steps``
        (``{phase: steps}`` its examples cover; evaluation only) when the dataset has true phases;
        ``learn.log_likelihood``: the chosen chain's log-likelihood;
        ``learn.evaluation``: Hamming / NMI / ARI against the true phases when the dataset has
        them (reporting only, never used to choose anything);
        ``time.<stage>``: wall seconds per stage (load, preprocess, segment, frames, skills,
        replay) and ``time.total``.
    """
    assignment = learned.assignment
    metrics: dict[str, Any] = {
        **replay_metrics(trials),
        "learn.num_demonstrations": len(learned.demos),
        "learn.num_labels": learned.segmentation.num_labels,
        "learn.num_skills": assignment.num_skills,
        "learn.skills": [
            {"index": k.index, "label": k.label, "frame": k.frame, "num_examples": len(assignment.segments_of(k.index)),
             **({"true_phase_steps": learned.skill_phases[k.index]} if learned.skill_phases else {})}
            for k in assignment.skills
        ],
        "learn.log_likelihood": learned.segmentation.log_likelihood,
        "learn.evaluation": learned.evaluation,
    }
    metrics.update({f"time.{stage}": t for stage, t in seconds.items()})
    metrics["time.total"] = float(sum(seconds.values()))
    return metrics


def run(cfg: DictConfig, out_dir: Path, viz: Any = None) -> str:
    """The main job: learn, replay in novel configurations, evaluate; writes metrics.json and summary.txt."""
    import time

    check_replay_config(cfg)  # before minutes of learning, not after
    learned = learn(cfg, out_dir, viz)
    start = time.perf_counter()
    trials = replay(cfg, learned.library, viz)
    seconds = {**learned.seconds, "replay": time.perf_counter() - start}
    metrics = run_metrics(learned, trials, seconds)
    lines = [learned.summary(times=False), *replay_summary_lines(metrics)]  # one times line, with replay
    lines.append("times: " + ", ".join(f"{k} {v:.1f} s" for k, v in seconds.items()) + f" (total {metrics['time.total']:.1f} s)")
    summary = "\n".join(lines)
    record_in_manifest(out_dir, RUN_MANIFEST, [METRICS_JSON, SUMMARY_TXT])  # what overwrite may replace, before they are there
    write_json_atomic(out_dir / METRICS_JSON, metrics)
    with atomic_output(out_dir / SUMMARY_TXT) as tmp:
        tmp.write_text(summary + "\n")
    return summary


"""``lfud-generate``: a few demonstrations -> a large LeRobot dataset of new successful ones (MimicGen's idea,
without its hand-marked subtasks: the skills are the segmenter's).

A skill library (learned by ``lfud-learn`` / ``lfud-run``, or learned here first from a dataset) is replayed
(:class:`lfud.replay.Replayer`) in configurations drawn from the task's sampler, attempt ``a`` in
``task.sample_configuration(config_seed + a)``, in worker processes, until ``num_episodes`` attempts succeeded
(the task's own success check) or ``max_attempts`` were made. Every success becomes an episode, written with
lerobot's own ``LeRobotDataset``:

==================================  =========  ==============================================================
feature                             shape      content
==================================  =========  ==============================================================
``observation.state``               (J+1,)     measured arm joints + gripper at the start of the frame's step
``observation.ee_pose``             (7,)       measured tool pose then (base frame)
``observation.object_poses``        (7·N,)     the object poses perception reported at the episode start
``observation.images.<camera>``     (H, W, 3)  the backend's camera, a video (``camera.*``; lerobot's encoder)
``action``                          (C,)       the command sent at that step (joint targets or tool pose + gripper)
``skill_index``                     (1,) int   the library skill being executed (also ``language_persistent``
                                               ``subtask`` rows, :func:`lfud.convert.labels.write_skill_labels`)
``segment_index``                   (1,) int   the replayed segment (order in the source demonstration)
``episode.config_name``             (1,) str   the configuration (``episode.config_seed``: its seed)
``episode.source_episode``          (1,) int   the source dataset's episode that was replayed
``episode.attempt``                 (1,) int   the attempt number (``config_seed + attempt`` is the seed)
``episode.held_segments``           (1,) str   segments left where demonstrated (``replay.hold_failed_goals``), "0,3"
``eval.object_poses``, ``eval.phase``          true object poses at the start (evaluation only); phase -1
==================================  =========  ==============================================================

The frame rate is the backend's control rate (``fps``: a divisor of it subsamples). The dataset is also an
lfud dataset (``meta/lfud/dataset.json``): ``lfud-learn dataset.root=<output>`` learns from it.

Long runs (the output folder, ``<output>``, holds nothing but lfud-generate's work until the dataset is done):

* Episodes are committed in shards of ``shard_attempts`` consecutive attempts: a worker writes a shard as a
  complete LeRobot dataset in a temporary folder, the app renames it into ``<output>/generate/shards/`` and then
  records it in ``<output>/generate/state.json`` (written atomically: the commit). A kill at any moment leaves
  whole shards only; ``resume=true`` on the same output makes the attempts no committed shard holds, and since an
  attempt depends on its number alone the result is the dataset an uninterrupted run makes. A kill loses at most
  the shards in progress (``n_jobs`` x ``shard_attempts`` attempts).
* A trial that fails, or raises, is an attempt that failed (its reason is recorded); it never ends the run.
* When enough episodes are committed, the shards are merged (lerobot's ``aggregate_datasets``), the skills
  written into lerobot's language columns, the report added (``meta/lfud/generate.json``, every attempt in
  ``meta/lfud/attempts.json``) and the dataset renamed onto ``<output>`` in place of the work folder.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import shutil
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lfud.errors import ConfigError, InputError, OutputExistsError

log = logging.getLogger("lfud.generate")

#: How often the worker processes are started again after one died, before the run stops (resume=true continues it).
MAX_WORKER_RESTARTS = 2


class GenerateStopped(InputError):
    """The run stopped before it was done; what it committed is kept and ``resume=true`` continues it."""


#: The work folder inside an unfinished output, and its commit record.
WORK_DIR = "generate"
STATE_FILE = f"{WORK_DIR}/state.json"
SHARDS_DIR = f"{WORK_DIR}/shards"
LIBRARY_DIR = f"{WORK_DIR}/library"
#: The report, in the finished dataset and in the app's run folder.
REPORT_FILE = "meta/lfud/generate.json"
ATTEMPTS_FILE = "meta/lfud/attempts.json"
GENERATE_JSON = "generate.json"
WRITER = "lfud.generate"
STATE_VERSION = 1
#: Bytes a frame takes besides the camera (measured on lfud's schema, parquet with lerobot's compression, + margin).
NUMERIC_BYTES_PER_FRAME = 400
#: Bytes a 128 x 96 video frame takes with lerobot's default AV1 encoder (measured 1.0 KB on a moving arm; scaled by pixels).
VIDEO_BYTES_PER_FRAME_128x96 = 1000
#: Peak disk use in units of the finished dataset: the shards, their merge and its labelled copy exist together.
PEAK_COPIES = 3


# --------------------------------------------------------------------------------------------
# Settings
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CameraSettings:
    """The camera stream written as a video: the backend's camera, ``width`` x ``height`` px, rendered at ``fps``
    (``None``: every frame); between renders the last frame is held, as lerobot's recording loop does with a camera
    slower than its rate. ``enabled=False``: no video feature."""

    enabled: bool = True
    width: int = 128
    height: int = 96
    fps: float | None = 10.0


@dataclass(frozen=True)
class GenerateSettings:
    """What :func:`generate` makes (the app's top-level options, see ``conf/generate.yaml``)."""

    num_episodes: int
    max_attempts: int
    config_seed: int = 100000
    n_jobs: int = 2
    shard_attempts: int = 5
    fps: int | None = None
    camera: CameraSettings = field(default_factory=CameraSettings)
    repo_id: str = "lfud/generated"

    def check(self) -> None:
        """Refuse impossible counts, naming the option and the value."""
        def whole(name: str, value: Any, minimum: int) -> None:
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
                raise ConfigError(f"{name} must be a whole number >= {minimum}, got {value!r}")

        whole("num_episodes", self.num_episodes, 1)
        whole("max_attempts", self.max_attempts, 1)
        if self.max_attempts < self.num_episodes:
            raise ConfigError(f"max_attempts ({self.max_attempts}) is below num_episodes ({self.num_episodes}): every episode needs an "
                              "attempt; raise max_attempts (a few times num_episodes leaves room for failures)")
        whole("config_seed", self.config_seed, 0)
        whole("n_jobs", self.n_jobs, 1)
        whole("shard_attempts", self.shard_attempts, 1)
        if self.fps is not None:
            whole("fps", self.fps, 1)
        cam = self.camera
        if cam.enabled:
            whole("camera.width", cam.width, 8)
            whole("camera.height", cam.height, 8)
            if cam.fps is not None and (isinstance(cam.fps, bool) or not isinstance(cam.fps, (int, float)) or cam.fps <= 0):
                raise ConfigError(f"camera.fps must be > 0 (or null: every frame), got {cam.fps!r}")

    def stride(self, control_rate_hz: float) -> int:
        """Control steps per dataset frame: ``control_rate_hz / fps`` (1 without ``fps``)."""
        if self.fps is None:
            if abs(control_rate_hz - round(control_rate_hz)) > 1e-9:
                raise ConfigError(f"the backend's control rate {control_rate_hz} Hz is not a whole number: give fps=<a divisor of it>")
            return 1
        ratio = control_rate_hz / self.fps
        if abs(ratio - round(ratio)) > 1e-9:
            raise ConfigError(f"fps={self.fps} does not divide the backend's control rate {control_rate_hz:g} Hz; choose a divisor of it")
        return int(round(ratio))

    def camera_every(self, control_rate_hz: float) -> int:
        """Control steps between two camera renders (a whole number of dataset frames)."""
        stride = self.stride(control_rate_hz)
        if self.camera.fps is None:
            return stride
        frames = max(1, int(round(control_rate_hz / stride / float(self.camera.fps))))
        return frames * stride


def _default_attempts(num_episodes: Any) -> Any:
    """``max_attempts`` when not given: 5 x ``num_episodes`` (a bad ``num_episodes`` is left to the check)."""
    return 5 * num_episodes if isinstance(num_episodes, int) and not isinstance(num_episodes, bool) else num_episodes


def settings_from_config(cfg: Any) -> GenerateSettings:
    """:class:`GenerateSettings` from the app's config (``num_episodes``, ``max_attempts``, ``config_seed``, ``n_jobs``,
    ``shard_attempts``, ``fps``, ``camera.*``, ``repo_id``), checked."""
    from omegaconf import OmegaConf

    cam = OmegaConf.to_container(cfg.camera, resolve=True) if "camera" in cfg else {}
    unknown = sorted(set(cam) - {"enabled", "width", "height", "fps"})
    if unknown:
        raise ConfigError(f"unknown camera settings {unknown}; expected some of ['enabled', 'fps', 'height', 'width']")
    if not isinstance(cam.get("enabled", True), bool):
        raise ConfigError(f"camera.enabled must be true or false, got {cam['enabled']!r}")
    settings = GenerateSettings(
        num_episodes=cfg.num_episodes, max_attempts=_default_attempts(cfg.num_episodes) if cfg.max_attempts is None else cfg.max_attempts,
        config_seed=cfg.config_seed, n_jobs=cfg.n_jobs,
        shard_attempts=cfg.shard_attempts, fps=cfg.fps, camera=CameraSettings(**cam), repo_id=str(cfg.repo_id))
    settings.check()
    return settings


# --------------------------------------------------------------------------------------------
# Checks before any work
# --------------------------------------------------------------------------------------------


def check_library_task(library: Any, task: Any, where: str = "the skill library") -> None:
    """Refuse a library learnt on another task than ``task``: its demonstrations' objects must be the task's, and a
    configuration name that says its task (``<task>/seed_<s>``, MetaWorld's) must say this one."""
    objects = sorted({name for demo in library.demos for name in demo.object_poses})
    expected = sorted(task.object_names)
    if objects != expected:
        raise InputError(f"{where} was learnt on a task with the objects {objects}, but the task {task.name!r} has {expected}; "
                         "generate with the task it was learnt on (task=...), or learn a library on this task")
    named = sorted({demo.config_name.split("/", 1)[0] for demo in library.demos if "/" in (demo.config_name or "")})
    if named and named != [task.name]:
        raise InputError(f"{where} was learnt on demonstrations of the task {', '.join(map(repr, named))}, but the task is {task.name!r}; "
                         f"generate with task.name={named[0]} (or learn a library on {task.name!r})")


def _manifest_writer(root: Path) -> str | None:
    """The ``writer`` lfud recorded in ``root``'s dataset mark, or None."""
    from lfud.dataset import WRITTEN_BY_FILE

    try:
        payload = json.loads((root / WRITTEN_BY_FILE).read_text())
    except (OSError, ValueError):
        return None
    return payload.get("writer") if isinstance(payload, dict) and payload.get("written_by") == "lfud" else None


def output_status(output: Path) -> str:
    """``"new"`` (absent or an empty folder), ``"in_progress"`` or ``"complete"`` (an earlier output of
    lfud-generate), or ``"foreign"`` (anything else)."""
    if not (output.exists() or output.is_symlink()):
        return "new"
    if output.is_dir() and not output.is_symlink() and not any(output.iterdir()):
        return "new"
    if not output.is_dir() or _manifest_writer(output) != WRITER:
        return "foreign"
    if (output / STATE_FILE).is_file():
        return "in_progress"
    return "complete" if (output / REPORT_FILE).is_file() else "foreign"


def check_generate_output(output: Path, resume: bool, overwrite: bool) -> str:
    """Refuse ``output`` unless it is new, or an earlier output of lfud-generate with ``resume`` or ``overwrite``
    (and then holds nothing lfud did not write: :func:`lfud.dataset.check_output`). Returns :func:`output_status`.

    Raises:
        ConfigError: both ``resume`` and ``overwrite``.
        OutputExistsError: naming the output and what to pass.
    """
    from lfud.dataset import check_output

    if resume and overwrite:
        raise ConfigError("resume=true and overwrite=true exclude each other: resume continues the earlier run, overwrite starts afresh")
    status = output_status(output)
    if status == "new":
        from lfud.files import check_writable

        check_writable(output / "x", "output")
        return status
    if status == "foreign":
        raise OutputExistsError(f"output {output} already exists and is not an output of lfud-generate; refusing to write there "
                                "(choose a new output=...)")
    if not (resume or overwrite):
        what = "an unfinished run of lfud-generate" if status == "in_progress" else "a dataset lfud-generate made"
        raise OutputExistsError(f"output {output} already holds {what}; pass resume=true to continue it, or overwrite=true to replace it")
    check_output(output, True, "overwrite=true")  # nothing in it that lfud did not write
    return status


def expected_bytes(settings: GenerateSettings, library: Any, control_rate_hz: float, feature_count: int) -> int:
    """A rough size (bytes) of the finished dataset: ``num_episodes`` episodes as long as the library's demonstrations
    on average, at the dataset's rate, numeric features plus video (:data:`VIDEO_BYTES_PER_FRAME_128x96` scaled)."""
    seconds = float(np.mean([d.num_steps / library.rate_hz for d in library.demos])) if library.demos else 10.0
    frames = settings.num_episodes * seconds * control_rate_hz / settings.stride(control_rate_hz)
    per_frame = NUMERIC_BYTES_PER_FRAME + 4 * feature_count
    if settings.camera.enabled:
        per_frame += VIDEO_BYTES_PER_FRAME_128x96 * settings.camera.width * settings.camera.height / (128 * 96)
    return int(frames * per_frame)


def warn_if_disk_short(output: Path, needed: int) -> str | None:
    """The warning printed (and returned) when the file system of ``output`` has less free space than ``needed``
    bytes times :data:`PEAK_COPIES`; None otherwise."""
    folder = output if output.exists() else output.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    free = shutil.disk_usage(folder).free
    if free >= PEAK_COPIES * needed:
        return None
    message = (f"warning: the dataset is expected to take about {needed / 1e9:.2f} GB (up to {PEAK_COPIES * needed / 1e9:.2f} GB while "
               f"its shards are merged), but {folder} has {free / 1e9:.2f} GB free; the run may fail for lack of space")
    print(message, file=sys.stderr, flush=True)
    return message


# --------------------------------------------------------------------------------------------
# One trial -> one episode (in a worker)
# --------------------------------------------------------------------------------------------


@dataclass
class EpisodeSchema:
    """What every episode of one generated dataset holds (built once, in the app; pickled to the workers)."""

    object_names: tuple[str, ...]
    robot: str
    joint_names: tuple[str, ...]
    action_names: tuple[str, ...]
    control_rate_hz: float
    stride: int
    camera: Any  # lfud.robot.StepCamera or None
    camera_key: str | None
    task_text: str
    source_episodes: tuple[int, ...]
    repo_id: str

    @property
    def fps(self) -> int:
        return int(round(self.control_rate_hz / self.stride))

    def features(self) -> dict:
        """The LeRobot feature dict (:func:`lfud.dataset.dataset_features` + the camera, skills and provenance)."""
        from lfud.dataset import dataset_features

        features = dataset_features(self.object_names, self.joint_names, action_names=self.action_names, with_ground_truth=True)
        if self.camera is not None:
            features[self.camera_key] = {"dtype": "video", "shape": (self.camera.height, self.camera.width, 3),
                                         "names": ["height", "width", "channels"]}
        one = lambda dtype: {"dtype": dtype, "shape": (1,), "names": None}  # noqa: E731
        features.update({"skill_index": one("int64"), "segment_index": one("int64"), "episode.config_seed": one("int64"),
                         "episode.source_episode": one("int64"), "episode.attempt": one("int64"), "episode.held_segments": one("string")})
        return features


def episode_frames(result: Any, schema: EpisodeSchema, attempt: int, config_seed: int) -> list[dict]:
    """The ``add_frame`` dicts of a successful trial kept with ``keep_execution`` (:class:`lfud.replay.TrialResult`).

    Frame ``j`` is control step ``k = j * stride``: the state measured at the start of that step (the reset state for
    the first), the command of step ``k + stride - 1`` (where the robot is sent by the next frame), the camera's
    latest frame at step ``k``, the skill being executed.
    """
    from lfud.dataset import demonstration_frames
    from lfud.demonstration import Demonstration

    ex = result.executed
    lg = ex.log
    n, s = lg.num_steps, schema.stride
    steps = np.arange(0, n, s)
    measured = np.column_stack([lg.joint_positions, lg.gripper])
    state = np.vstack([ex.start_state[None], measured[:-1]])[steps]
    tool = np.vstack([ex.start_tool[None], lg.tool_poses[:-1]])[steps]
    action = np.asarray(lg.commanded, dtype=np.float64)[np.minimum(steps + s - 1, n - 1)]
    missing = [o for o in schema.object_names if o not in ex.observed]
    if missing:
        raise InputError(f"perception did not report {missing} at the start")
    demo = Demonstration(
        joint_positions=state[:, :-1], gripper=state[:, -1], fps=schema.fps, object_poses={o: ex.observed[o] for o in schema.object_names},
        ee_pose=tool, action=action, task=schema.task_text, config_name=result.config_name,
        true_object_poses={o: ex.true_object_poses[o] for o in schema.object_names if o in ex.true_object_poses},
        robot=schema.robot, joint_names=schema.joint_names, action_names=schema.action_names)
    if len(demo.true_object_poses) != len(schema.object_names):
        demo.true_object_poses = {}
    held = ",".join(str(r.order) for r in result.segments if r.goal_held)
    source = schema.source_episodes[result.chosen_demo] if result.chosen_demo is not None else -1
    images = lg.images[lg.image_of_step()[steps]] if schema.camera is not None else None
    frames = []
    for j, frame in enumerate(demonstration_frames(demo, schema.object_names, with_ground_truth=True)):
        frame.update({
            "skill_index": np.array([ex.step_skill[steps[j]]], dtype=np.int64),
            "segment_index": np.array([ex.step_segment[steps[j]]], dtype=np.int64),
            "episode.config_seed": np.array([config_seed], dtype=np.int64),
            "episode.source_episode": np.array([source], dtype=np.int64),
            "episode.attempt": np.array([attempt], dtype=np.int64),
            "episode.held_segments": held,
        })
        if images is not None:
            frame[schema.camera_key] = images[j]
        frames.append(frame)
    return frames


def attempt_record(attempt: int, config_seed: int, result: Any) -> dict[str, Any]:
    """What the report keeps of one attempt (JSON-ready): configuration, outcome, replayed demonstration, held
    segments, the object positions perception reported (for coverage), seconds."""
    from lfud.files import json_ready

    observed = result.executed.observed if result.executed is not None else {}
    return json_ready({
        "attempt": attempt, "config_seed": config_seed, "config": result.config_name, "success": bool(result.success),
        "reason": result.reason, "chosen_demo": result.chosen_demo, "held_segments": [r.order for r in result.segments if r.goal_held],
        "object_positions": {k: [float(x) for x in np.asarray(v)[:3]] for k, v in observed.items()},
        "seconds": float(result.seconds.get("total", 0.0)), "episode": None,
    })


#: a generation worker's replayer, backend, perception, task and schema (:func:`_start_generate_worker`)
_worker: dict[str, Any] = {}


def _start_generate_worker(replayer: Any, make_backend: Callable[[], Any], make_perception: Callable[[], Any], schema: EpisodeSchema,
                           config_seed: int) -> None:
    import atexit

    from lfud.replay import _close_at_exit

    try:  # libav's muxer reports every video it finishes ("Starting second pass ..."): errors only, under the progress bar
        import av.logging

        av.logging.set_level(av.logging.ERROR)
    except ImportError:  # pragma: no cover - lerobot[dataset] brings PyAV
        pass
    backend = make_backend()
    atexit.register(_close_at_exit, backend)
    _worker.update(replayer=replayer, backend=backend, perception=make_perception(), schema=schema, config_seed=int(config_seed))


@contextlib.contextmanager
def without_image_embedding(features: Mapping[str, Mapping[str, Any]]):
    """While writing episodes of a dataset with no ``image``-dtype feature, lerobot's ``embed_images`` (called by
    every ``save_episode`` of lerobot 0.6.1) is skipped: a row-by-row Hugging Face ``map`` of ``embed_table_storage``,
    which only embeds the bytes of image features and gives such a table back unchanged, at ~6 ms a frame (nine
    tenths of writing an episode of this schema; the files are the same, tests/test_generate.py checks)."""
    import lerobot.datasets.dataset_writer as writer

    if any(spec.get("dtype") == "image" for spec in features.values()) or not hasattr(writer, "embed_images"):
        yield
        return
    original = writer.embed_images
    writer.embed_images = lambda dataset: dataset
    try:
        yield
    finally:
        writer.embed_images = original


def _generate_shard(shard_root: str, attempts: Sequence[int]) -> dict[str, Any]:
    """Replay ``attempts`` in turn, writing each success as an episode of a new LeRobot dataset at ``shard_root``
    (created at the first success; finalized at the end). A trial that fails or raises, or whose episode cannot be
    written, is a failed attempt. Returns ``{"root": shard_root or None, "episodes": n, "attempts": [records]}``."""
    from lfud.dataset import _quiet_lerobot

    _quiet_lerobot()
    w = _worker
    replayer, backend, perception, schema = w["replayer"], w["backend"], w["perception"], w["schema"]
    with without_image_embedding(schema.features()):
        return _replay_into_shard(shard_root, attempts, replayer, backend, perception, schema)


def short_videos(episode: Mapping[str, Any], num_frames: int, fps: float) -> str | None:
    """Which videos of a just-saved episode (lerobot's episode metadata: ``videos/<key>/from_timestamp`` and
    ``to_timestamp``, seconds, one-element lists) hold fewer or more than its ``num_frames`` frames at ``fps``;
    None if every one matches."""
    wrong = []
    for name in episode:
        if name.startswith("videos/") and name.endswith("/from_timestamp"):
            key = name[len("videos/"):-len("/from_timestamp")]
            seconds = float(episode[f"videos/{key}/to_timestamp"][0]) - float(episode[name][0])
            if round(seconds * fps) != num_frames:
                wrong.append(f"{key} has {round(seconds * fps)} of its {num_frames} frames")
    return "the video " + "; ".join(wrong) if wrong else None


def _replay_into_shard(shard_root: str, attempts: Sequence[int], replayer: Any, backend: Any, perception: Any, schema: EpisodeSchema) -> dict[str, Any]:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    w = _worker
    records, ds, episodes = [], None, 0
    try:
        for attempt in attempts:
            seed = w["config_seed"] + int(attempt)
            start = time.perf_counter()
            try:
                config = replayer.task.sample_configuration(seed)
            except Exception as err:  # noqa: BLE001 - a sampler failure fails this attempt only
                records.append({"attempt": int(attempt), "config_seed": seed, "config": None, "success": False,
                                "reason": f"the configuration could not be sampled: {type(err).__name__}: {err}", "chosen_demo": None,
                                "held_segments": [], "object_positions": {}, "seconds": time.perf_counter() - start, "episode": None})
                continue
            result = replayer._replay_or_fail(backend, perception, config, keep_execution=True, camera=schema.camera)
            record = attempt_record(int(attempt), seed, result)
            if result.success:
                try:
                    frames = episode_frames(result, schema, int(attempt), seed)
                    if ds is None:
                        # The episode is whole in memory before it is written, so the encoder's queue is unbounded
                        # (maxsize 0): lerobot's default of 30 frames drops every frame it cannot take within 0.1 s,
                        # which on busy cores left videos shorter than their episodes.
                        ds = LeRobotDataset.create(schema.repo_id, fps=schema.fps, features=schema.features(), root=shard_root,
                                                   robot_type=schema.robot, use_videos=schema.camera is not None, video_backend="pyav",
                                                   streaming_encoding=schema.camera is not None, encoder_queue_maxsize=0)
                    for frame in frames:
                        ds.add_frame(frame)
                    ds.save_episode()
                    record["episode"] = episodes
                    episodes += 1
                    short = short_videos(ds.meta.latest_episode, len(frames), schema.fps)
                    if short:  # saved, so the assembly drops it as it drops every episode of a failed attempt
                        record["success"], record["reason"] = False, f"the episode could not be written: {short}"
                except Exception as err:  # noqa: BLE001 - an episode that cannot be written is a failed attempt
                    if ds is not None:
                        ds.clear_episode_buffer()
                    record["success"], record["reason"] = False, f"the episode could not be written: {type(err).__name__}: {err}"
            record["seconds"] = time.perf_counter() - start
            records.append(record)
    finally:
        if ds is not None:
            ds.finalize()
    return {"root": shard_root if episodes else None, "episodes": episodes, "attempts": records}


# --------------------------------------------------------------------------------------------
# The run's state (commit record) and shards
# --------------------------------------------------------------------------------------------


def _fingerprint(parts: Mapping[str, Any]) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


def library_digest(folder: Path) -> str:
    """A digest of every file of a saved skill library (which library a run replays)."""
    digest = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        digest.update(str(path.relative_to(folder)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _read_state(output: Path) -> dict[str, Any]:
    from lfud.files import read_json

    state = read_json(output / STATE_FILE, STATE_FILE)
    if not isinstance(state, dict) or state.get("version") != STATE_VERSION:
        raise InputError(f"{output / STATE_FILE} is not a state file of this lfud-generate (version {STATE_VERSION}); "
                         "pass overwrite=true to start afresh")
    return state


def _write_state(output: Path, state: dict[str, Any]) -> None:
    from lfud.files import write_json_atomic

    write_json_atomic(output / STATE_FILE, state)


def _relative_files(root: Path, base: Path) -> list[str]:
    return [p.relative_to(base).as_posix() for p in sorted(root.rglob("*")) if p.is_file() or p.is_symlink()]


def _move_into_output(built: Path, output: Path, relative: str) -> None:
    """Record every file of ``built`` in the output's mark (so ``overwrite`` may replace it), then rename ``built``
    to ``output/relative`` (one rename: the files are all there, or none)."""
    from lfud.dataset import WRITTEN_BY_FILE
    from lfud.files import record_in_manifest

    target = output / relative
    record_in_manifest(output, WRITTEN_BY_FILE, [f"{relative}/{f}" for f in _relative_files(built, built)])
    target.parent.mkdir(parents=True, exist_ok=True)
    if target.exists():  # a shard renamed in before a kill that came before its commit: not in the state, so redone
        shutil.rmtree(target)
    os.rename(built, target)


def uncovered_attempts(state: dict[str, Any], max_attempts: int) -> list[int]:
    """The attempts ``0 .. max_attempts - 1`` no committed shard holds."""
    covered = np.zeros(max_attempts, dtype=bool)
    for shard in state["shards"]:
        covered[shard["first_attempt"] : min(shard["first_attempt"] + shard["num_attempts"], max_attempts)] = True
    return [int(a) for a in np.flatnonzero(~covered)]


def committed_records(state: dict[str, Any]) -> list[dict[str, Any]]:
    """Every committed attempt record, in attempt order."""
    return sorted((r for shard in state["shards"] for r in shard["attempts"]), key=lambda r: r["attempt"])


def kept_records(state: dict[str, Any], num_episodes: int) -> list[dict[str, Any]]:
    """The attempts that count: the committed ones in order, up to the ``num_episodes``-th success, and only while no
    attempt before is missing (a gap would make the count depend on which shards a kill lost)."""
    kept, successes = [], 0
    for expected, record in enumerate(committed_records(state)):
        if record["attempt"] != expected or successes >= num_episodes:
            break
        kept.append(record)
        successes += record["success"]
    return kept


def _jobs(attempts: Sequence[int], size: int) -> list[list[int]]:
    """Consecutive runs of ``attempts`` cut into shards of at most ``size``."""
    jobs: list[list[int]] = []
    for a in attempts:
        if jobs and a == jobs[-1][-1] + 1 and len(jobs[-1]) < size:
            jobs[-1].append(a)
        else:
            jobs.append([a])
    return jobs


# --------------------------------------------------------------------------------------------
# Coverage
# --------------------------------------------------------------------------------------------


#: m: an axis along which the sampler's positions spread less than this is left out of ``span_fraction``
MIN_VARYING_SPAN = 0.005


def _positions(records: Sequence[Mapping[str, Any]], objects: Sequence[str]) -> np.ndarray:
    """``(n, N, 3)`` object positions of the records that have all ``objects``."""
    rows = [[r["object_positions"][o] for o in objects] for r in records if all(o in r["object_positions"] for o in objects)]
    return np.asarray(rows, dtype=np.float64).reshape(-1, len(objects), 3)


def coverage(records: Sequence[Mapping[str, Any]], source_poses: Sequence[Mapping[str, np.ndarray]], objects: Sequence[str]) -> dict[str, Any]:
    """How the generated configurations spread over the sampler's range, against the source demonstrations' spread.

    The sampler's range is seen through every attempt (each a draw from the task's sampler); the generated set is
    the successful attempts; the source set is the library's demonstrations. Positions are the object poses
    perception reported at the start (m, base frame). Per object and axis: ``min``/``max``/``std`` of each set and
    ``span`` = (max - min) of the set / of the sampler; ``span_fraction`` averages that over objects and axes.
    ``distance_to_nearest_source``: per set, the mean / 90th percentile / max over its configurations of the distance
    (sum over objects of the position distance, m, as replay chooses a demonstration) to the nearest source
    demonstration; ``success_rate_by_distance``: the yield in quartiles of that distance over the attempts.
    """
    sampled = _positions(records, objects)
    generated = _positions([r for r in records if r["success"]], objects)
    source = np.asarray([[np.asarray(p[o])[:3] for o in objects] for p in source_poses if all(o in p for o in objects)],
                        dtype=np.float64).reshape(-1, len(objects), 3)
    if not len(sampled):
        return {}

    def stats(points: np.ndarray) -> dict[str, Any]:
        if not len(points):
            return {}
        lo, hi = points.min(axis=0), points.max(axis=0)
        base = np.maximum(sampled.max(axis=0) - sampled.min(axis=0), 1e-12)
        out = {o: {axis: {"min": float(lo[i, k]), "max": float(hi[i, k]), "std": float(points[:, i, k].std()),
                          "span": float((hi[i, k] - lo[i, k]) / base[i, k])} for k, axis in enumerate("xyz")}
               for i, o in enumerate(objects)}
        varying = base > MIN_VARYING_SPAN  # an axis the sampler (nearly) does not vary says nothing
        out["span_fraction"] = float(((hi - lo) / base)[varying].mean()) if varying.any() else float("nan")
        out["count"] = int(len(points))
        return out

    def nearest(points: np.ndarray) -> np.ndarray:
        if not len(points) or not len(source):
            return np.zeros(0)
        d = np.linalg.norm(points[:, None] - source[None], axis=-1).sum(axis=-1)  # (n, demos)
        return d.min(axis=1)

    def summary(d: np.ndarray) -> dict[str, float]:
        return {"mean": float(d.mean()), "p90": float(np.percentile(d, 90)), "max": float(d.max())} if d.size else {}

    report = {"objects": list(objects), "sampler": stats(sampled), "generated": stats(generated), "source": stats(source),
              "distance_to_nearest_source": {"sampler": summary(nearest(sampled)), "generated": summary(nearest(generated)),
                                             "source": summary(np.zeros(len(source))) if len(source) else {}}}
    with_all = [r for r in records if all(o in r["object_positions"] for o in objects)]
    d = nearest(sampled)
    if d.size >= 4:
        edges = np.quantile(d, [0, 0.25, 0.5, 0.75, 1.0])
        which = np.clip(np.searchsorted(edges, d, side="right") - 1, 0, 3)
        ok = np.array([r["success"] for r in with_all])
        report["success_rate_by_distance"] = [
            {"from": float(edges[q]), "to": float(edges[q + 1]), "attempts": int((which == q).sum()),
             "success_rate": float(ok[which == q].mean()) if (which == q).any() else float("nan")} for q in range(4)]
    return report


def coverage_lines(cov: Mapping[str, Any]) -> list[str]:
    """The coverage part of the printed summary."""
    if not cov:
        return ["coverage: no configuration observed"]
    lines = [f"coverage (object positions at the start, against the {cov['sampler']['count']} sampled configurations): "
             f"generated span {100 * cov['generated'].get('span_fraction', float('nan')):.0f} % of the sampler's range "
             f"(source demonstrations {100 * cov['source'].get('span_fraction', float('nan')):.0f} %)"]
    dist = cov["distance_to_nearest_source"]
    if dist.get("generated"):
        lines.append(f"  distance to the nearest source demonstration: generated mean {100 * dist['generated']['mean']:.1f} cm, "
                     f"max {100 * dist['generated']['max']:.1f} cm; sampler mean {100 * dist['sampler']['mean']:.1f} cm, max {100 * dist['sampler']['max']:.1f} cm")
    return lines


# --------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------


@dataclass
class GenerateResult:
    """What :func:`generate` made: the dataset's folder and the report (``generate.json``)."""

    output: Path
    report: dict[str, Any]

    def summary(self) -> str:
        r = self.report
        lines = [f"generated {r['episodes']} episodes in {r['attempts']} attempts (yield {100 * r['yield']:.1f} %), "
                 f"{r['frames']} frames at {r['fps']} Hz, {r['dataset_bytes'] / 1e6:.1f} MB"]
        lines += [f"  {count:>4} x {kind}" for kind, count in r["failure_reasons"].items()]
        lines.append(f"time: {r['seconds']['generate']:.0f} s generating with n_jobs={r['n_jobs']} "
                     f"({r['episodes_per_minute']:.2f} episodes per minute), {r['seconds']['assemble']:.0f} s assembling")
        lines += coverage_lines(r["coverage"])
        return "\n".join(lines)


class _Progress:
    """A tqdm bar over successes, showing attempts and the yield (stderr); updated as shards are committed."""

    def __init__(self, total: int, enabled: bool, initial: int = 0) -> None:
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=min(initial, total), desc="episodes", unit="ep", dynamic_ncols=True)  # initial: a resumed run's

    def show(self, successes: int, attempts: int) -> None:
        if self.bar is not None:
            self.bar.n = min(successes, self.bar.total)
            self.bar.set_postfix_str(f"attempts {attempts}, yield {100 * successes / max(attempts, 1):.0f} %")
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def generate(cfg: Any, output: Path, *, library_path: Path | None, resume: bool = False, overwrite: bool = False,
             progress: bool = True, report_dir: Path | None = None) -> GenerateResult:
    """Make the dataset at ``output`` (see the module docstring) from the library at ``library_path``, or, with
    ``library_path=None``, from a library learnt first on ``cfg.dataset`` (:func:`lfud.pipeline.learn`).

    Raises:
        ConfigError: bad settings, neither a library nor a dataset; InputError: a library of another robot or task;
        OutputExistsError: an output that is not new nor an earlier output of lfud-generate with ``resume``/``overwrite``.
    """
    from functools import partial

    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from lfud.dataset import WRITTEN_BY_FILE
    from lfud.files import staging_folder, user_path, write_manifest
    from lfud.pipeline import build_task, check_library_robot, check_replay_config, perception_config, robot_factory
    from lfud.replay import Replayer
    from lfud.robot import StepCamera
    from lfud.skills import SkillLibrary
    from lfud.workers import WorkerError, run_in_workers

    wall_start = time.perf_counter()
    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 (lerobot's video encoder) prints its configuration per video at level 3; errors only
    settings = settings_from_config(cfg)
    if library_path is None and cfg.get("dataset") is None:
        raise ConfigError("lfud-generate needs skills to replay: give library=<folder of a saved skill library> or dataset=<a dataset "
                          "config, e.g. dataset=whiteboard_survey> to learn one first")
    policy_settings, arguments = check_replay_config(cfg)
    output = user_path(output)
    status = check_generate_output(output, resume, overwrite)
    task = build_task(cfg)
    seconds = {"learn": 0.0}
    state: dict[str, Any] | None = None
    if status == "complete":  # resume of a finished run: nothing to do
        report = json.loads((output / REPORT_FILE).read_text())
        if report.get("episodes", 0) < settings.num_episodes and report.get("attempts", 0) < settings.max_attempts:
            raise OutputExistsError(f"output {output} is a finished dataset of {report.get('episodes')} episodes; it cannot be extended to "
                                    f"{settings.num_episodes}: pass overwrite=true to make it again, or choose a new output")
        if report_dir is not None:
            from lfud.files import write_json_atomic

            write_json_atomic(Path(report_dir) / GENERATE_JSON, report)
        return GenerateResult(output, report)
    if status == "in_progress" and resume:
        state = _read_state(output)
    elif status != "new":  # overwrite: the earlier output of lfud-generate goes now
        log.warning("overwrite=true: removing the earlier output of lfud-generate at %s", output)
        shutil.rmtree(output)
    if resume and state is None:
        log.info("resume=true: %s holds no unfinished run; starting one", output)

    # the library: given, learnt earlier in this run (resume), or learnt now
    learn_first = library_path is None  # the run's settings say so, whether it is learnt now or was before a resume
    if library_path is None and state is not None and (output / LIBRARY_DIR).is_dir():
        library_path = output / LIBRARY_DIR
    learned_here = False
    if library_path is None:
        from lfud.pipeline import learn

        start = time.perf_counter()
        learned = learn(cfg)
        seconds["learn"] = time.perf_counter() - start
        library = learned.library
        learned_here = True
    else:
        library = SkillLibrary.load(user_path(library_path))
    check_library_robot(cfg, library)
    check_library_task(library, task)

    make_backend = robot_factory(cfg, task)
    perception = perception_config(cfg, task)
    probe = make_backend()  # the backend's rate, camera and features, before any worker starts
    try:
        rate = float(probe.control_rate_hz)
        description = probe.description
        action_names = tuple(probe.action_features["action"]["names"])
        camera_keys = [k for k, v in probe.observation_features.items() if v.get("dtype") in ("image", "video") and k.startswith("observation.images.")]
    finally:
        probe.close()
    if settings.camera.enabled and not camera_keys:
        raise ConfigError(f"the robot backend {cfg.robot._target_} has no camera; pass camera.enabled=false")
    camera = StepCamera(settings.camera.width, settings.camera.height, settings.camera_every(rate)) if settings.camera.enabled else None
    schema = EpisodeSchema(
        object_names=tuple(task.object_names), robot=description.name, joint_names=tuple(description.joint_names), action_names=action_names,
        control_rate_hz=rate, stride=settings.stride(rate), camera=camera, camera_key=camera_keys[0] if camera else None,
        task_text=task.description, source_episodes=tuple(d.episode_index for d in library.demos), repo_id=settings.repo_id)
    warning = warn_if_disk_short(output, expected_bytes(settings, library, rate, len(schema.features())))

    replayer = Replayer(library, policy_settings, task=task, **arguments)
    fingerprint_parts = {
        "task": OmegaConf.to_container(cfg.task, resolve=True), "robot": OmegaConf.to_container(cfg.robot, resolve=True),
        "perception": {k: v for k, v in perception.items() if k != "tags"}, "replay": OmegaConf.to_container(cfg.replay, resolve=True),
        "seed": cfg.seed, "config_seed": settings.config_seed, "fps": settings.fps, "camera": asdict(settings.camera),
        "library": None if learn_first else library_digest(user_path(library_path)), "repo_id": settings.repo_id,
    }
    for key in ("n_jobs", "num_configs"):  # how many and on how many processes: not what an attempt does
        fingerprint_parts["replay"].pop(key, None)
    if learn_first:
        fingerprint_parts["learn"] = {g: OmegaConf.to_container(cfg[g], resolve=True) for g in ("dataset", "preprocess", "segmenter", "frames", "policy") if g in cfg}
    fingerprint = _fingerprint(fingerprint_parts)
    if state is not None and state["fingerprint"] != fingerprint:
        raise InputError(f"resume=true: output {output} was started with other settings (task, robot, perception, replay, seeds, fps, "
                         f"camera or library; see its {STATE_FILE}); resume it with the same ones, or pass overwrite=true to start afresh")

    with staging_folder(output) as scratch:
        if state is None:
            output.mkdir(parents=True, exist_ok=True)
            state = {"version": STATE_VERSION, "fingerprint": fingerprint, "settings": fingerprint_parts, "shards": [], "sessions": [],
                     "learn_seconds": seconds["learn"]}
            write_manifest(output, WRITTEN_BY_FILE, WRITER, status="in_progress")
            from lfud.files import record_in_manifest

            record_in_manifest(output, WRITTEN_BY_FILE, [STATE_FILE])
            _write_state(output, state)
            if learned_here:
                library.save(scratch / "library")
                _move_into_output(scratch / "library", output, LIBRARY_DIR)
        session = {"started": time.time(), "seconds": 0.0, "n_jobs": settings.n_jobs, "attempts": 0}
        state["sessions"].append(session)

        successes = sum(r["success"] for r in committed_records(state))
        kept = kept_records(state, settings.num_episodes)
        bar = _Progress(settings.num_episodes, progress, initial=sum(r["success"] for r in kept))
        bar.show(sum(r["success"] for r in kept), len(kept))
        gen_start = time.perf_counter()
        todo: list[list[int]] = []

        def commit(index: int, shard: dict[str, Any]) -> None:
            nonlocal successes
            attempts = todo[index]
            name = f"shard-{attempts[0]:07d}"
            if shard["root"] is not None:
                _move_into_output(Path(shard["root"]), output, f"{SHARDS_DIR}/{name}")
            state["shards"].append({"name": name if shard["root"] is not None else None, "first_attempt": attempts[0],
                                    "num_attempts": len(attempts), "episodes": shard["episodes"], "attempts": shard["attempts"]})
            session["seconds"] = time.perf_counter() - gen_start
            session["attempts"] += len(attempts)
            _write_state(output, state)  # the commit
            successes += sum(r["success"] for r in shard["attempts"])
            kept = kept_records(state, settings.num_episodes)
            bar.show(sum(r["success"] for r in kept), len(kept))

        stop = lambda: successes >= settings.num_episodes  # noqa: E731 - the shards in flight still finish
        init = (_start_generate_worker, (replayer, make_backend, partial(instantiate, perception), schema, settings.config_seed))
        try:
            for retry in range(MAX_WORKER_RESTARTS + 1):
                todo[:] = _jobs(uncovered_attempts(state, settings.max_attempts), settings.shard_attempts)
                jobs = [(_generate_shard, (str(scratch / f"shard-{a[0]:07d}"), a)) for a in todo]
                if stop() or not jobs:
                    break
                if settings.n_jobs > 1 and len(jobs) > 1:
                    try:
                        run_in_workers(jobs, min(settings.n_jobs, len(jobs)), initializer=init, on_result=commit, stop_when=stop)
                        break
                    except WorkerError as err:  # a worker died (a trial's own errors are failed attempts): start new ones
                        if retry == MAX_WORKER_RESTARTS:
                            raise GenerateStopped(f"a worker process failed {retry + 1} times ({str(err).splitlines()[0]}); the episodes "
                                                  f"committed so far are kept in {output}: resume=true continues") from err
                        print(f"lfud-generate: a worker process failed ({str(err).splitlines()[0]}); starting new workers for the "
                              "attempts not committed", file=sys.stderr, flush=True)
                else:
                    init[0](*init[1])
                    try:
                        for index, (function, args) in enumerate(jobs):
                            if stop():
                                break
                            commit(index, function(*args))
                    finally:
                        _worker["backend"].close()
                        _worker.clear()
                    break
        finally:
            bar.close()
            session["seconds"] = time.perf_counter() - gen_start
            _write_state(output, state)

        kept = kept_records(state, settings.num_episodes)
        episodes = sum(r["success"] for r in kept)
        if episodes < settings.num_episodes and len(kept) < settings.max_attempts:
            raise GenerateStopped(f"lfud-generate stopped before it was done ({episodes} episodes in {len(kept)} attempts); "
                             f"resume=true continues it")
        if episodes == 0:
            raise InputError(f"none of the {len(kept)} attempts succeeded: no dataset to write (the failures are in {output / STATE_FILE})")
        report = _assemble(output, scratch, state, kept, library, schema, settings, seconds, wall_start, warning)
    if report_dir is not None:
        from lfud.files import write_json_atomic

        write_json_atomic(Path(report_dir) / GENERATE_JSON, report)
    return GenerateResult(output, report)


def skill_names(library: Any) -> list[str]:
    """One distinct name per library skill: ``skill_<k> (<frame>)``."""
    return [f"skill_{k.index} ({k.frame or 'no frame'})" for k in library.skills]


def _assemble(output: Path, scratch: Path, state: dict[str, Any], kept: list[dict[str, Any]], library: Any, schema: EpisodeSchema,
              settings: GenerateSettings, seconds: dict[str, float], wall_start: float, warning: str | None) -> dict[str, Any]:
    """Merge the committed shards' episodes of ``kept`` into one dataset, write the skills into lerobot's language
    columns, the report and the sidecar, and rename it onto ``output``. Returns the report."""
    from lfud.dataset import _quiet_lerobot

    _quiet_lerobot()
    root_logger = logging.getLogger()
    level = root_logger.level
    root_logger.setLevel(max(level, logging.WARNING))  # lerobot's dataset tools log every step at INFO on the root logger
    try:
        return _assemble_quietly(output, scratch, state, kept, library, schema, settings, seconds, wall_start, warning)
    finally:
        root_logger.setLevel(level)


def _assemble_quietly(output: Path, scratch: Path, state: dict[str, Any], kept: list[dict[str, Any]], library: Any, schema: EpisodeSchema,
                      settings: GenerateSettings, seconds: dict[str, float], wall_start: float, warning: str | None) -> dict[str, Any]:
    from lerobot.datasets.aggregate import aggregate_datasets
    from lerobot.datasets.dataset_tools import delete_episodes

    from lfud.convert.labels import write_skill_labels
    from lfud.convert.segmented import quiet_lerobot_reopen
    from lfud.dataset import SIDECAR_FILE, install_dataset, mark_dataset, open_lerobot_dataset
    from lfud.replay import failure_kind

    assemble_start = time.perf_counter()
    last = kept[-1]["attempt"]
    keep_attempts = {r["attempt"] for r in kept if r["success"]}
    roots = []
    for shard in sorted(state["shards"], key=lambda s: s["first_attempt"]):
        if shard["name"] is None or shard["first_attempt"] > last:
            continue
        root = output / SHARDS_DIR / shard["name"]
        drop = [r["episode"] for r in shard["attempts"] if r["episode"] is not None and r["attempt"] not in keep_attempts]
        if drop:  # successes after the num_episodes-th: a shard in flight when enough were done
            if len(drop) == shard["episodes"]:
                continue
            with quiet_lerobot_reopen():
                delete_episodes(open_lerobot_dataset(root), drop, output_dir=scratch / f"trimmed-{shard['name']}", repo_id=settings.repo_id)
            root = scratch / f"trimmed-{shard['name']}"
        roots.append(root)
    merged = scratch / "merged"
    with quiet_lerobot_reopen():
        # one data and video file per shard, as written: packing them into lerobot's 100/200 MB files rewrites the growing
        # file once per shard (minutes at a few hundred shards); lerobot reads many files the same way
        aggregate_datasets([settings.repo_id] * len(roots), settings.repo_id, roots=roots, aggr_root=merged,
                           concatenate_videos=False, concatenate_data=False)
    ds = open_lerobot_dataset(merged)
    table = ds.hf_dataset.with_format("numpy")[:]
    episode_of_row, skill = np.asarray(table["episode_index"]).reshape(-1), np.asarray(table["skill_index"]).reshape(-1)
    frame_of_row = np.asarray(table["frame_index"]).reshape(-1)
    labels = []
    for e in range(ds.meta.total_episodes):
        rows = np.flatnonzero(episode_of_row == e)
        labels.append(skill[rows[np.argsort(frame_of_row[rows])]].astype(np.int64))
    labelled = scratch / "dataset"
    write_skill_labels(merged, labels, labelled, skill_names=skill_names(library))

    # the report
    failures: dict[str, int] = {}
    for r in kept:
        if not r["success"]:
            failures[failure_kind(r["reason"])] = failures.get(failure_kind(r["reason"]), 0) + 1
    gen_seconds = float(sum(s["seconds"] for s in state["sessions"]))
    episodes = len(keep_attempts)
    size = sum(p.stat().st_size for p in labelled.rglob("*") if p.is_file())
    report = {
        "output": str(output), "episodes": episodes, "attempts": len(kept), "yield": episodes / len(kept),
        "failure_reasons": dict(sorted(failures.items(), key=lambda kv: -kv[1])),
        "frames": int(ds.meta.total_frames), "fps": schema.fps, "control_rate_hz": schema.control_rate_hz,
        "dataset_bytes": int(size), "n_jobs": settings.n_jobs, "sessions": len(state["sessions"]),
        "seconds": {"learn": float(state.get("learn_seconds", seconds.get("learn", 0.0))), "generate": gen_seconds,
                    "total": time.perf_counter() - wall_start},
        "episodes_per_minute": 60.0 * episodes / gen_seconds if gen_seconds > 0 else float("nan"),
        "coverage": coverage(kept, [d.object_poses for d in library.demos], schema.object_names),
        "settings": {**asdict(settings), "camera": asdict(settings.camera)},
        "camera": None if schema.camera is None else {"key": schema.camera_key, "width": schema.camera.width, "height": schema.camera.height,
                                                      "every_control_steps": schema.camera.every,
                                                      "fps": schema.control_rate_hz / schema.camera.every},
        "skills": skill_names(library), "source_demonstrations": len(library.demos), "robot": schema.robot,
        "task": schema.task_text, "disk_warning": warning,
    }
    if len(state["sessions"]) > 1:
        report["episodes_per_minute_note"] = "over all sessions of a resumed run (the generating time of each, summed)"
    side = labelled / "meta" / "lfud"
    side.mkdir(parents=True, exist_ok=True)
    (labelled / SIDECAR_FILE).write_text(json.dumps({"schema_version": 1, "object_names": list(schema.object_names), "phase_names": [],
                                                    "joint_names": list(schema.joint_names), "camera_files": {}}, indent=2) + "\n")
    (labelled / ATTEMPTS_FILE).write_text(json.dumps(kept) + "\n")
    report["dataset_bytes"] = int(sum(p.stat().st_size for p in labelled.rglob("*") if p.is_file()))
    report["seconds"]["assemble"] = time.perf_counter() - assemble_start
    report["seconds"]["total"] = time.perf_counter() - wall_start
    (labelled / REPORT_FILE).write_text(json.dumps(report, indent=2, default=float) + "\n")
    open_lerobot_dataset(labelled)  # refuse to install what lerobot cannot read back
    mark_dataset(labelled, WRITER)
    install_dataset(labelled, output, overwrite=True)
    return report

"""Visual debugging with rerun: every rerun call of the project lives in this module.

rerun's Python API changes every few releases (``reference/environment.md`` §4.5); this module is
written for rerun-sdk 0.41 and is the one place to adapt. Two visualisers share one interface
(:class:`Visualizer`): :class:`RerunVisualizer` records (to an ``.rrd`` file, or to a spawned
viewer) and :class:`NullVisualizer` does nothing and never imports rerun, so logging off costs
nothing. ``conf/viz/none.yaml`` and ``conf/viz/rerun.yaml`` build them. The environment variable
``RERUN=off`` also turns a :class:`RerunVisualizer` into a no-op (rerun's own switch).

Timelines (one per kind of index):

``demo_time``
    duration, seconds from the start of a demonstration (preprocessed samples).
``step``
    sequence, index of the preprocessed (resampled, 10 Hz by default) step of a demonstration.
``sampler_iteration``
    sequence, sweep of the segmenter's MCMC chains.
``plan_time``
    duration, seconds from the start of a trial's first plan (plans chained in order).
``replay_time`` / ``replay_step``
    duration (s) / sequence (control step) from the start of a trial's execution.

Entity paths (``<k>``: a demonstration's episode index, ``<dim>``: a name of
:data:`lfud.preprocess.DIMENSION_NAMES`, ``<c>``: a chain, ``<trial>``: a trial name,
``<camera>``: a camera name):

========================================  =====================================================
``demos/<k>/series/<dim>``                Scalars, one row per step: the preprocessed series
                                          (m, unit quaternion, gripper opening) on ``demo_time``
                                          and ``step``
``demos/<k>/skill``                       Scalars, one row per step: the skill index (the label
                                          without frame inference), points coloured by skill
``demos/<k>/segments``                    TextLog, one row per segment at its first step
``world``                                 the robot's ``torso_lift_link`` frame (x forward, y
                                          left, z up); all 3-D data is expressed in it
``world/frames/torso``                    static axes of the torso frame (a candidate frame)
``world/frames/<k>/<object>``             static Transform3D + axes + labelled origin: an
                                          object's (tag) pose at the start of demonstration k
``world/demos/<k>/path``                  static LineStrips3D, one strip per segment, coloured
                                          by skill (the whole path in one colour unsegmented)
``world/demos/<k>/segment_ends``          static Points3D, the last sample of every segment
``world/demos/<k>/tool``                  Points3D, one row per step: the tool position
``camera/<camera>/rgb``, ``.../depth``    Image / DepthImage (metres), static
``camera/<camera>/tags``                  static LineStrips2D: tag outlines (detected pixel
                                          corners, else the object poses projected with K)
``camera/<camera>/tag_centres``           static Points2D with the object names
``world/camera/<camera>``                 static Transform3D + Pinhole: the camera frustum
``sampler/chain_<c>``                     Scalars, one row per sweep: log-likelihood (nats) of
                                          chain c; the chosen chain drawn wide and coloured
``world/replay/<trial>/plans``            static LineStrips3D: each planned segment (skill colour)
``world/replay/<trial>/examples``         static LineStrips3D: the demonstrated examples
``world/replay/<trial>/plan_ends``        static Points3D: the plans' final poses
``world/replay/<trial>/goals``            static Points3D: the re-targeted goals of the trial's
                                          segments (labelled with how each segment fared)
``replay/<trial>/outcome``                static TextLog: success or the failure reason
``replay/<trial>/plan/<dim>``             Scalars on ``plan_time``: the plans, chained
``replay/<trial>/example/<dim>``          Scalars on ``plan_time``: the examples, each shifted
                                          to start with its plan
``world/replay/<trial>/tool_path``        static LineStrips3D: the executed tool path
``world/replay/<trial>/tool``             Points3D, one row per control step
``world/replay/<trial>/<drawing>``        static LineStrips3D / Points3D: what the task draws
                                          (its :class:`Drawing` s, ``Task.scene_geometry``), e.g.
                                          the whiteboard survey's ``checkboxes`` and pen ``contacts``
``replay/<trial>/gripper``                Scalars per control step: measured opening
``replay/<trial>/gripper_command``        Scalars per control step: commanded opening
``replay/<trial>/tracking_error``         Scalars per control step: max joint error (rad)
``replay/<trial>/events``                 TextLog per event (grasp, release, contacts)
========================================  =====================================================

Rerun quaternions are scalar-last ``(x, y, z, w)`` like the project's; none is converted here.

The visualiser knows no task. What is a task's own to draw, it asks the task given to a call
(``task=``): the outlines and points of :meth:`scene_geometry` (an optional method of a task,
returning :class:`Drawing` s) and the tag sizes of its tag table (``tags``, object name ->
``{"id", "size"}``), by which tag poses are drawn as squares. Without a task those are left out.
"""

from __future__ import annotations

import logging
import os
import re
import sys
from contextlib import ExitStack
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from lfud.errors import ConfigError, OutputExistsError

if TYPE_CHECKING:  # pragma: no cover
    from lfud.demonstration import Demonstration
    from lfud.frames import FrameAssignment
    from lfud.perception import ObjectObservation
    from lfud.policy import Plan
    from lfud.preprocess import PreprocessedDemos
    from lfud.replay import TaskPlan, TrialResult
    from lfud.robot import CameraFrame, ExecutionLog
    from lfud.segmentation import Segmentation
    from lfud.skills import SkillLibrary

log = logging.getLogger("lfud.viz")

DEMO_TIME = "demo_time"
STEP = "step"
SAMPLER_ITERATION = "sampler_iteration"
PLAN_TIME = "plan_time"
REPLAY_TIME = "replay_time"
REPLAY_STEP = "replay_step"

#: Colour (RGB) of skill ``k`` is ``SKILL_PALETTE[k % len(SKILL_PALETTE)]``: the same skill has the
#: same colour in every demonstration, plan and view. (Tableau 10, then its lighter companions.)
SKILL_PALETTE: np.ndarray = np.array(
    [
        [31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
        [140, 86, 75], [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207],
        [174, 199, 232], [255, 187, 120], [152, 223, 138], [255, 152, 150], [197, 176, 213],
        [196, 156, 148], [247, 182, 210], [199, 199, 199], [219, 219, 141], [158, 218, 229],
    ],
    dtype=np.uint8,
)
#: Colour of things that have no skill (an unsegmented path).
NO_SKILL_COLOR = np.array([90, 90, 90], dtype=np.uint8)
#: Colours of the preprocessed dimensions' series lines (x, y, z, qx, qy, qz, qw, gripper).
DIMENSION_COLORS: np.ndarray = np.array(
    [[228, 26, 28], [77, 175, 74], [55, 126, 184], [255, 127, 0], [152, 78, 163], [166, 86, 40], [247, 129, 191], [60, 60, 60]],
    dtype=np.uint8,
)
#: Colour of tool positions and executed tool paths (light: the viewer's background is dark).
_TOOL_COLOR = np.array([235, 235, 235], dtype=np.uint8)
#: Length (m) of the drawn frame axes.
AXIS_LENGTH = 0.05
#: The kinds of :class:`Drawing`.
DRAWING_KINDS = ("lines", "points")


@dataclass
class Drawing:
    """Geometry a task asks visualisers to draw, in the robot's base frame (what ``Task.scene_geometry`` returns).

    Attributes:
        name: the entity it becomes under its trial, ``world/replay/<trial>/<name>``.
        kind: ``"lines"``: ``positions`` is a list of ``(N_i, 3)`` polylines (m); ``"points"``:
            ``positions`` is ``(K, 3)`` points (m).
        positions: as ``kind`` says.
        colors: ``(S, 3)`` uint8 RGB, one per polyline or point (``(3,)``: one for all); ``None``: the viewer's.
        labels: one per polyline or point, or ``None``.
        radius: of the lines or points, in UI points; ``None``: the viewer's default.
    """

    name: str
    kind: str
    positions: Any
    colors: Any = None
    labels: Sequence[str] | None = None
    radius: float | None = None

    def __post_init__(self) -> None:
        _entity_name(self.name)
        if self.kind not in DRAWING_KINDS:
            raise ValueError(f"drawing {self.name!r}: kind must be one of {DRAWING_KINDS}, got {self.kind!r}")
        if self.kind == "lines":
            self.positions = [np.asarray(p, dtype=np.float64) for p in self.positions]
            bad = [p.shape for p in self.positions if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 2]
            if bad:
                raise ValueError(f"drawing {self.name!r}: each polyline must be (N, 3) with N >= 2, got shapes {bad}")
            count = len(self.positions)
        else:
            self.positions = np.asarray(self.positions, dtype=np.float64).reshape(-1, 3)
            count = self.positions.shape[0]
        if self.colors is not None:
            colors = np.asarray(self.colors, dtype=np.uint8)
            self.colors = np.tile(colors, (count, 1)) if colors.shape == (3,) else colors
            if self.colors.shape != (count, 3):
                raise ValueError(f"drawing {self.name!r}: colors must be ({count}, 3) RGB, one per {'polyline' if self.kind == 'lines' else 'point'}, "
                                 f"got shape {colors.shape}")
        if self.labels is not None and len(self.labels) != count:
            raise ValueError(f"drawing {self.name!r}: {len(self.labels)} labels for {count} {'polylines' if self.kind == 'lines' else 'points'}")


def task_drawings(task: Any, config: Any, execution: Any = None) -> list[Drawing]:
    """The task's :class:`Drawing` s of ``config`` (and of an ``execution``), or none: a task without
    ``scene_geometry`` (or no task) has nothing of its own to draw."""
    scene_geometry = getattr(task, "scene_geometry", None)
    if scene_geometry is None:
        return []
    drawings = list(scene_geometry(config, execution))
    for d in drawings:
        if not isinstance(d, Drawing):
            raise TypeError(f"{type(task).__name__}.scene_geometry must return lfud.viz.Drawing objects, got {type(d).__name__}")
    return drawings


def tag_sizes(task: Any) -> dict[str, float]:
    """Side (m) of each object's tag black square, from the task's tag table (``task.tags``; none without one)."""
    tags = getattr(task, "tags", None) or {}
    return {str(name): float(row["size"]) for name, row in tags.items()}


def skill_colors(indices: np.ndarray | Sequence[int]) -> np.ndarray:
    """``(N, 3)`` uint8 RGB colour of every skill index in ``(N,)`` ``indices`` (negative: no skill)."""
    indices = np.asarray(indices, dtype=np.int64).reshape(-1)
    colors = SKILL_PALETTE[np.mod(indices, len(SKILL_PALETTE))]
    colors[indices < 0] = NO_SKILL_COLOR
    return colors


def project_points(points: np.ndarray, camera_pose: np.ndarray, intrinsics: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole projection of torso-frame points into a camera image.

    Args:
        points: ``(N, 3)`` points in the torso frame (m).
        camera_pose: ``(7,)`` camera pose in the torso frame, OpenCV optical axes (z forward,
            x right, y down).
        intrinsics: ``(3, 3)`` pinhole matrix K (pixels), no distortion.
    Returns:
        ``(pixels (N, 2), in_front (N,) bool)``: pixel coordinates ``(u, v)`` (NaN behind the
        camera) and whether each point lies in front of the camera (``z > 0``).
    """
    from lfud.geometry import invert_pose, transform_points

    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    camera_pose = _check_pose("camera pose", camera_pose)
    intrinsics = np.asarray(intrinsics, dtype=np.float64)
    if intrinsics.shape != (3, 3):
        raise ValueError(f"intrinsics must be a (3, 3) matrix K, got shape {intrinsics.shape}")
    in_camera = transform_points(invert_pose(camera_pose), points)
    in_front = in_camera[:, 2] > 0
    homogeneous = in_camera @ intrinsics.T
    with np.errstate(divide="ignore", invalid="ignore"):
        pixels = homogeneous[:, :2] / homogeneous[:, 2:3]
    pixels[~in_front] = np.nan
    return pixels, in_front


def tag_corners(tag_pose: np.ndarray, size: float) -> np.ndarray:
    """``(4, 3)`` torso-frame corners of a square tag of side ``size`` (m) with pose ``(7,)``.

    Order TL, TR, BR, BL as one looks at the tag (tag axes: x right, y up, z out of the face),
    the order OpenCV's ArUco detector reports.
    """
    from lfud.geometry import transform_points

    h = size / 2.0
    local = np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])
    return transform_points(_check_pose("tag pose", tag_pose), local)


def _check_pose(what: str, pose: Any) -> np.ndarray:
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (7,) or not np.all(np.isfinite(pose)):
        raise ValueError(f"{what} must be a finite (7,) pose (x, y, z, qx, qy, qz, qw), got shape {pose.shape}")
    return pose


def _entity_name(name: Any) -> str:
    """A name usable as one entity-path part (anything but letters, digits, ``_``, ``-`` becomes ``_``)."""
    text = re.sub(r"[^A-Za-z0-9_\-]", "_", str(name))
    if not text:
        raise ValueError(f"{name!r} cannot name an entity")
    return text


def demo_keys(demos: Sequence[Demonstration]) -> list[str]:
    """The ``<k>`` of ``demos/<k>/...`` per demonstration: its episode index, or its position if it has none."""
    keys = [str(d.episode_index) if d.episode_index >= 0 else str(i) for i, d in enumerate(demos)]
    if len(set(keys)) != len(keys):
        raise ValueError(f"demonstrations must have distinct episode indices to be told apart, got {keys}")
    return keys


@runtime_checkable
class Visualizer(Protocol):
    """What the pipeline calls; :class:`RerunVisualizer` records, :class:`NullVisualizer` does nothing.

    Use as a context manager (``with viz: ...``) or call :meth:`open` / :meth:`close`.
    """

    def open(self) -> "Visualizer": ...

    def close(self) -> None: ...

    def log_demonstrations(self, demos: Sequence[Demonstration], preprocessed: PreprocessedDemos,
                           segmentation: Segmentation | None = None, assignment: FrameAssignment | None = None,
                           *, cameras: bool = True, task: Any = None) -> None: ...

    def log_camera(self, camera: CameraFrame | Mapping[str, np.ndarray], observations: Mapping[str, ObjectObservation] | None = None,
                   *, object_poses: Mapping[str, np.ndarray] | None = None, name: str = "head", task: Any = None) -> None: ...

    def log_sampler_traces(self, segmentation: Segmentation) -> None: ...

    def log_plans(self, plans: Sequence[Plan | None], examples: Sequence[Any], *, trial: str = "0") -> None: ...

    def log_execution(self, execution: ExecutionLog, *, trial: str = "0", config: Any = None, task: Any = None) -> None: ...

    def log_trial(self, result: TrialResult, *, plan: TaskPlan | None = None, library: SkillLibrary | None = None,
                  execution: ExecutionLog | None = None, config: Any = None, trial: str | None = None, task: Any = None) -> None: ...


class NullVisualizer:
    """A visualiser that logs nothing (``viz=none``); it never imports rerun."""

    enabled = False

    def open(self) -> "NullVisualizer":
        return self

    def close(self) -> None:
        pass

    def __enter__(self) -> "NullVisualizer":
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def log_demonstrations(self, demos, preprocessed, segmentation=None, assignment=None, *, cameras=True, task=None) -> None:
        pass

    def log_camera(self, camera, observations=None, *, object_poses=None, name="head", task=None) -> None:
        pass

    def log_sampler_traces(self, segmentation) -> None:
        pass

    def log_plans(self, plans, examples, *, trial="0") -> None:
        pass

    def log_execution(self, execution, *, trial="0", config=None, task=None) -> None:
        pass

    def log_trial(self, result, *, plan=None, library=None, execution=None, config=None, trial=None, task=None) -> None:
        pass

    def blueprint(self, active_tab: int = 0) -> None:
        return None


def rerun_viewer() -> Path:
    """The ``rerun`` viewer executable: the one on ``PATH``, else the one beside this interpreter (the
    virtual environment's, when it is not activated)."""
    import shutil

    found = shutil.which("rerun")
    return Path(found) if found else Path(sys.executable).parent / "rerun"


def _check_viewer_can_start() -> None:
    """Before ``spawn``: a Linux viewer needs a display (without one it dies and the stream waits for it),
    and rerun looks for its ``rerun`` executable on ``PATH`` only: put the one :func:`rerun_viewer` finds there."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ConfigError("spawning the rerun viewer needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set: record to an "
                          ".rrd file instead (lfud-viz without spawn=true, or viz=rerun without viz.spawn=true) and open it with "
                          "'rerun <file>' where there is a screen")
    viewer = rerun_viewer()
    if viewer.is_file() and str(viewer.parent) not in os.environ.get("PATH", "").split(os.pathsep):
        os.environ["PATH"] = os.pathsep.join([str(viewer.parent), os.environ.get("PATH", "")])


def _log_examples(rec: Any, trial: str, skills: Sequence[int], poses: Sequence[np.ndarray]) -> None:
    """``world/replay/<trial>/examples``: demonstrated segments (``(n, 7)`` torso-frame poses each), dimmed skill colours."""
    import rerun as rr

    colors = skill_colors(skills)
    rec.log(f"world/replay/{trial}/examples", rr.LineStrips3D([p[:, :3] for p in poses], colors=colors // 2 + 100, radii=rr.Radius.ui_points(1.0),
                                                                labels=[f"skill {k}" for k in skills], show_labels=False), static=True)


def _log_drawings(rec: Any, trial: str, drawings: Sequence[Drawing]) -> None:
    """``world/replay/<trial>/<drawing>``: a task's :class:`Drawing` s."""
    import rerun as rr

    for d in drawings:
        radii = None if d.radius is None else rr.Radius.ui_points(d.radius)
        labels = None if d.labels is None else list(d.labels)
        archetype = rr.LineStrips3D if d.kind == "lines" else rr.Points3D
        rec.log(f"world/replay/{trial}/{_entity_name(d.name)}", archetype(d.positions, colors=d.colors, labels=labels, radii=radii), static=True)


#: The first bytes of a rerun recording (``RRF`` + format version)
RRD_MAGIC = b"RRF"


def check_recording_output(path: Path, overwrite: bool) -> None:
    """Refuse to replace an existing ``path`` unless ``overwrite``, and even then anything but a rerun recording.

    Raises:
        OutputExistsError: naming ``path`` and what to do.
    """
    if not (path.exists() or path.is_symlink()):
        return
    if path.is_dir() or path.is_symlink():
        raise OutputExistsError(f"recording output {path} exists and is not a file lfud wrote; choose another output")
    with open(path, "rb") as f:
        is_recording = f.read(len(RRD_MAGIC)) == RRD_MAGIC
    if not is_recording:
        raise OutputExistsError(f"recording output {path} exists and is not a rerun recording; refusing to replace it"
                                f"{' even with overwrite' if overwrite else ''}; choose another output")
    if not overwrite:
        raise OutputExistsError(f"recording output {path} exists; refusing to overwrite it (pass overwrite=true to replace it)")


class RerunVisualizer:
    """Records the pipeline's data with rerun.

    Args:
        path: ``.rrd`` file to write (parent folders are created); ``None`` with ``spawn=False``
            keeps the recording in memory only (useful for tests). It is recorded under a temporary
            name beside ``path`` and renamed onto it at :meth:`close`, so a killed run leaves no
            truncated recording in place of an earlier one (the temporary is removed by the next write).
        overwrite: replace an existing ``path``; only a rerun recording (an ``.rrd`` file) is ever
            replaced, never another file.
        spawn: start (or connect to) a local rerun viewer and stream to it.
        application_id: rerun application id (no ``/``: rerun 0.41 warns about it).
        recording_id: rerun recording id; ``None`` lets rerun pick a random one.

    The constructor only stores the arguments; :meth:`open` (or ``with``) starts the recording.
    The file sink is attached *before* anything is logged, so the file has rerun's footer. The
    default blueprint (:meth:`blueprint`, a layout of what was logged) is sent at :meth:`close`.
    """

    def __init__(self, path: str | Path | None = None, spawn: bool = False, application_id: str = "lfud",
                 recording_id: str | None = None, overwrite: bool = False) -> None:
        self.path = path
        self.overwrite = overwrite
        self.spawn = spawn
        self.application_id = application_id
        self.recording_id = recording_id
        self._rec: Any = None
        self._memory: Any = None
        self._output: ExitStack | None = None  # the temporary .rrd, renamed onto ``path`` at close
        self._segmented: set[str] = set()
        self._logged: dict[str, list[str]] = {"demos": [], "cameras": [], "trials": [], "trial_series": [], "sampler": []}
        self._tool_positions: list[np.ndarray] = []  # (n, 3) blocks, to aim the 3-D views

    # ------------------------------------------------------------------ lifecycle
    @property
    def enabled(self) -> bool:
        """Open and recording (``False`` before :meth:`open`, after :meth:`close`, or under ``RERUN=off``)."""
        return self._rec is not None and bool(self._rec.is_enabled())

    def open(self) -> "RerunVisualizer":
        """Start the recording stream and attach its sink (file and/or viewer)."""
        import rerun as rr

        if self._rec is not None:
            raise RuntimeError("this RerunVisualizer is already open")
        if "/" in self.application_id:
            raise ConfigError(f"application_id must not contain '/', got {self.application_id!r}")
        rec = rr.RecordingStream(self.application_id, recording_id=self.recording_id)
        self._rec = rec
        self._logged = {"demos": [], "cameras": [], "trials": [], "trial_series": [], "sampler": []}
        self._segmented = set()
        self._tool_positions = []
        if not rec.is_enabled():  # RERUN=off: stay silent instead of one warning per call
            log.info("rerun logging is disabled (RERUN=off): nothing is recorded")
            return self
        rec.set_log_time_enabled(False)  # recordings depend on the data only, not on the wall clock
        if self.path is not None:
            from lfud.files import atomic_output

            check_recording_output(Path(self.path), self.overwrite)
            self._output = ExitStack()
            rec.save(self._output.enter_context(atomic_output(Path(self.path))))
        if self.spawn:
            _check_viewer_can_start()
            rec.spawn()
        if self.path is None and not self.spawn:
            self._memory = rec.memory_recording()  # a sink must exist, or rerun buffers without bound
        rr_world = rr.ViewCoordinates.RIGHT_HAND_Z_UP
        rec.log("world", rr_world, static=True)
        rec.log("world/frames/torso", rr.TransformAxes3D(axis_length=2 * AXIS_LENGTH),
                rr.Points3D([[0.0, 0.0, 0.0]], labels=["torso"], radii=rr.Radius.ui_points(5.0)), static=True)
        return self

    def close(self) -> None:
        """Send the blueprint, flush and detach the sinks. Closing a closed visualiser does nothing."""
        if self._rec is None:
            return
        rec = self._rec
        try:
            if rec.is_enabled():
                rec.send_blueprint(self.blueprint())
                rec.flush()
                rec.disconnect()
        finally:
            self._rec = None
            output, self._output = self._output, None
            if output is not None:  # also after an error in the run: its recording shows what happened up to it
                output.close()

    def __enter__(self) -> "RerunVisualizer":
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _stream(self) -> Any:
        """The open stream, or ``None`` when logging is off."""
        if self._rec is None:
            raise RuntimeError("RerunVisualizer is not open: call open() or use it as a context manager")
        return self._rec if self._rec.is_enabled() else None

    # ------------------------------------------------------------------ demonstrations
    def log_demonstrations(self, demos: Sequence[Demonstration], preprocessed: PreprocessedDemos,
                           segmentation: Segmentation | None = None, assignment: FrameAssignment | None = None,
                           *, cameras: bool = True, task: Any = None) -> None:
        """The preprocessed series, segments by skill, 3-D tool paths and candidate frames per demo.

        Args:
            demos: the demonstrations (their ``object_poses`` are the candidate frames).
            preprocessed: index-aligned :class:`~lfud.preprocess.PreprocessedDemos`; per demo
                ``raw`` ``(T'_i, D)`` (x y z qx qy qz qw gripper) and ``timestamps`` ``(T'_i,)`` s.
            segmentation: labels ``(T'_i,)`` per demo at the preprocessed rate, or ``None``.
            assignment: frame inference result; then segments are coloured by skill (label ×
                frame), otherwise by label.
            cameras: also log each demonstration's first camera frame (``Demonstration.camera``)
                as camera ``demo_<k>``, its object poses projected (:meth:`log_camera`).
            task: the demonstrations' task, for the sizes of its tags in the camera images (:meth:`log_camera`).
        """
        rec = self._stream()
        keys = demo_keys(demos)
        if len(preprocessed.raw) != len(demos):
            raise ValueError(f"preprocessed has {len(preprocessed.raw)} series for {len(demos)} demonstrations")
        step_skill = self._step_skills(preprocessed, segmentation, assignment)
        if rec is None:
            return
        import rerun as rr

        names = preprocessed.dimension_names
        for i, (demo, key) in enumerate(zip(demos, keys)):
            raw, times = np.asarray(preprocessed.raw[i], dtype=np.float64), np.asarray(preprocessed.timestamps[i], dtype=np.float64)
            steps = np.arange(raw.shape[0])
            index = [rr.TimeColumn(DEMO_TIME, duration=times), rr.TimeColumn(STEP, sequence=steps)]
            for d, dim in enumerate(names):
                entity = f"demos/{key}/series/{dim}"
                rec.log(entity, rr.SeriesLines(names=dim, colors=DIMENSION_COLORS[d % len(DIMENSION_COLORS)]), static=True)
                rec.send_columns(entity, indexes=index, columns=rr.Scalars.columns(scalars=raw[:, d]))
            rec.send_columns(f"world/demos/{key}/tool", indexes=index, columns=rr.Points3D.columns(positions=raw[:, :3]))
            rec.log(f"world/demos/{key}/tool", rr.Points3D.from_fields(radii=rr.Radius.ui_points(5.0), colors=[_TOOL_COLOR]), static=True)
            self._log_frames(rec, key, demo.object_poses)
            self._tool_positions.append(raw[:, :3])
            if step_skill is None:
                rec.log(f"world/demos/{key}/path", rr.LineStrips3D([raw[:, :3]], colors=[NO_SKILL_COLOR], labels=[f"demo {key}"],
                                                                   show_labels=False), static=True)
            else:
                self._log_segments(rec, key, raw, times, step_skill[i], segmentation, assignment, i)
            self._logged["demos"].append(key)
            if step_skill is not None:
                self._segmented.add(key)
            if cameras and demo.camera:
                self.log_camera(demo.camera, object_poses=demo.object_poses, name=f"demo_{key}", task=task)

    @staticmethod
    def _step_skills(preprocessed: PreprocessedDemos, segmentation: Segmentation | None,
                     assignment: FrameAssignment | None) -> list[np.ndarray] | None:
        """Per demo ``(T'_i,)`` the skill index of every step (the label without an assignment)."""
        if segmentation is None:
            if assignment is not None:
                raise ValueError("an assignment needs its segmentation")
            return None
        if len(segmentation.labels) != len(preprocessed.raw):
            raise ValueError(f"segmentation has {len(segmentation.labels)} label sequences for {len(preprocessed.raw)} demonstrations")
        for i, (lab, raw) in enumerate(zip(segmentation.labels, preprocessed.raw)):
            if lab.shape[0] != raw.shape[0]:
                raise ValueError(f"segmentation.labels[{i}] has {lab.shape[0]} steps, preprocessed.raw[{i}] has {raw.shape[0]}: "
                                 "labels must be at the preprocessed rate")
        if assignment is None:
            return [lab.copy() for lab in segmentation.labels]
        segments = segmentation.segments
        if len(assignment.segments) != len(segments) or any(a != b for a, b in zip(assignment.segments, segments)):
            raise ValueError("the assignment's segments are not those of the segmentation")
        out = [np.empty_like(lab) for lab in segmentation.labels]
        for seg, skill in zip(segments, assignment.segment_skill):
            out[seg.sequence][seg.start : seg.end] = skill
        return out

    def _log_frames(self, rec: Any, key: str, object_poses: Mapping[str, np.ndarray]) -> None:
        import rerun as rr

        for name, pose in object_poses.items():
            pose = _check_pose(f"object pose {name!r}", pose)
            rec.log(f"world/frames/{key}/{_entity_name(name)}",
                    rr.Transform3D(translation=pose[:3], quaternion=pose[3:]),
                    rr.TransformAxes3D(axis_length=AXIS_LENGTH),
                    rr.Points3D([[0.0, 0.0, 0.0]], labels=[name], radii=rr.Radius.ui_points(3.0), show_labels=False), static=True)

    def _log_segments(self, rec: Any, key: str, raw: np.ndarray, times: np.ndarray, step_skill: np.ndarray,
                      segmentation: Segmentation, assignment: FrameAssignment | None, sequence: int) -> None:
        import rerun as rr

        steps = np.arange(raw.shape[0])
        colors = skill_colors(step_skill)
        word = "skill" if assignment is not None else "label"
        entity = f"demos/{key}/skill"
        rec.log(entity, rr.SeriesPoints(names=word, marker_sizes=3.0), static=True)
        rec.send_columns(entity, indexes=[rr.TimeColumn(DEMO_TIME, duration=times), rr.TimeColumn(STEP, sequence=steps)],
                         columns=[*rr.Scalars.columns(scalars=step_skill.astype(np.float64)), *rr.SeriesPoints.columns(colors=colors)])
        if assignment is not None:
            pairs = [(s, assignment.skills[int(k)], f) for s, k, f in zip(assignment.segments, assignment.segment_skill, assignment.frames)]
            pairs = [(s, sk.index, f"skill {sk.index} (label {sk.label}, frame {f or 'unassigned'})") for s, sk, f in pairs if s.sequence == sequence]
        else:
            pairs = [(s, s.label, f"label {s.label}") for s in segmentation.segments if s.sequence == sequence]
        starts = np.array([s.start for s, _, _ in pairs])
        rec.send_columns(f"demos/{key}/segments", indexes=[rr.TimeColumn(DEMO_TIME, duration=times[starts]), rr.TimeColumn(STEP, sequence=starts)],
                         columns=rr.TextLog.columns(text=[text for _, _, text in pairs]))
        # Each strip runs to the next segment's first sample, so the drawn path has no gaps.
        strips = [raw[s.start : min(s.end + 1, raw.shape[0]), :3] for s, _, _ in pairs]
        strip_colors = skill_colors([k for _, k, _ in pairs])
        rec.log(f"world/demos/{key}/path", rr.LineStrips3D(strips, colors=strip_colors, labels=[t for _, _, t in pairs], radii=rr.Radius.ui_points(1.5),
                                                                  show_labels=False), static=True)
        ends = np.array([raw[s.end - 1, :3] for s, _, _ in pairs])
        rec.log(f"world/demos/{key}/segment_ends", rr.Points3D(ends, colors=strip_colors, radii=rr.Radius.ui_points(4.0), labels=[f"{word} {k}" for _, k, _ in pairs],
                                                                          show_labels=False), static=True)

    # ------------------------------------------------------------------ camera
    def log_camera(self, camera: CameraFrame | Mapping[str, np.ndarray], observations: Mapping[str, ObjectObservation] | None = None,
                   *, object_poses: Mapping[str, np.ndarray] | None = None, name: str = "head", task: Any = None) -> None:
        """A camera's images with the tags: detected pixel corners, else projected object poses.

        Args:
            camera: a :class:`~lfud.robot.CameraFrame` or the ``Demonstration.camera`` dict
                (``rgb`` ``(H, W, 3)`` uint8, ``depth`` ``(H, W)`` m, optional ``intrinsics``
                ``(3, 3)`` and ``pose`` ``(7,)``; projection needs both).
            observations: perception's result; an observation whose ``details`` hold
                ``"corners"`` ``(4, 2)`` pixels (TL, TR, BR, BL) is drawn from them, otherwise its
                pose is projected.
            object_poses: ``(7,)`` tag poses by name (e.g. ``Demonstration.object_poses``), projected;
                used for objects without an observation.
            name: the ``<camera>`` of the entity paths (e.g. ``demo_3`` or ``head``).
            task: the task whose tag table (``task.tags``) gives the tags' sizes: a projected pose is drawn as its
                tag's square; without one (or for an object without a tag) as a point.
        """
        sizes = tag_sizes(task)
        data = camera.as_dict() if hasattr(camera, "as_dict") else dict(camera)
        rgb, depth = data.get("rgb"), data.get("depth")
        intrinsics, pose = data.get("intrinsics"), data.get("pose")
        if rgb is None and depth is None:
            raise ValueError(f"camera must have an 'rgb' or a 'depth' image, got keys {sorted(data)}")
        if rgb is not None and (np.asarray(rgb).ndim != 3 or np.asarray(rgb).shape[2] != 3):
            raise ValueError(f"camera rgb must be (H, W, 3), got shape {np.asarray(rgb).shape}")
        if depth is not None and np.asarray(depth).ndim != 2:
            raise ValueError(f"camera depth must be (H, W), got shape {np.asarray(depth).shape}")
        # Collect outlines (detected or projected) before touching rerun: bad input fails the same either way.
        outlines: list[tuple[str, np.ndarray, bool]] = []  # (object, (4, 2) or (1, 2) pixels, detected)
        can_project = intrinsics is not None and pose is not None
        poses = dict(object_poses or {})
        for obj, obs in (observations or {}).items():
            corners = (obs.details or {}).get("corners")
            if corners is not None:
                corners = np.asarray(corners, dtype=np.float64)
                if corners.shape != (4, 2):
                    raise ValueError(f"observation {obj!r} details['corners'] must be (4, 2) pixels, got {corners.shape}")
                outlines.append((obj, corners, True))
                poses.pop(obj, None)
            elif obs.pose is not None:
                poses[obj] = obs.pose
        if can_project:
            for obj, tag_pose in poses.items():
                size = sizes.get(obj)
                points = tag_corners(tag_pose, size) if size else _check_pose(f"object pose {obj!r}", tag_pose)[None, :3]
                pixels, front = project_points(points, pose, intrinsics)
                if front.all():
                    outlines.append((obj, pixels, False))
        rec = self._stream()
        if rec is None:
            return
        import rerun as rr

        cam = _entity_name(name)
        if rgb is not None:
            rec.log(f"camera/{cam}/rgb", rr.Image(np.asarray(rgb, dtype=np.uint8)), static=True)
        if depth is not None:
            rec.log(f"camera/{cam}/depth", rr.DepthImage(np.asarray(depth, dtype=np.float32), meter=1.0), static=True)
        if outlines:
            squares = [(o, p, d) for o, p, d in outlines if len(p) == 4]
            if squares:
                rec.log(f"camera/{cam}/tags", rr.LineStrips2D([np.vstack([p, p[:1]]) for _, p, _ in squares],
                                                              colors=[[0, 220, 0] if d else [255, 200, 0] for _, _, d in squares]), static=True)
            rec.log(f"camera/{cam}/tag_centres", rr.Points2D([p.mean(axis=0) for _, p, _ in outlines], radii=3.0,
                                                             labels=[o if d else f"{o} (projected)" for o, _, d in outlines]), static=True)
        if can_project:
            height, width = np.asarray(rgb if rgb is not None else depth).shape[:2]
            pose = _check_pose("camera pose", pose)
            rec.log(f"world/camera/{cam}", rr.Transform3D(translation=pose[:3], quaternion=pose[3:]),
                    rr.Pinhole(image_from_camera=np.asarray(intrinsics, dtype=np.float64), resolution=[width, height],
                               camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=0.1), static=True)
        self._logged["cameras"].append(cam)

    # ------------------------------------------------------------------ sampler
    def log_sampler_traces(self, segmentation: Segmentation) -> None:
        """Per chain the log-likelihood trace ``diagnostics["log_likelihood_traces"]`` ``(C, I)`` (nats).

        The chosen chain (``diagnostics["chosen_chain"]``, else the best final value) is drawn
        wide and coloured, the others thin and grey; the sample returned (``diagnostics["chosen_sweep"]``,
        which the min-expected-Hamming rule may take before the last sweep; under the aligned-majority rule
        the medoid the majority started from) is a point on it,
        ``sampler/chosen_sample``. A segmentation without traces logs nothing.
        """
        traces = segmentation.diagnostics.get("log_likelihood_traces")
        if traces is None:
            log.info("the segmentation has no log_likelihood_traces: no sampler traces to show")
            return
        traces = np.asarray(traces, dtype=np.float64)
        if traces.ndim != 2 or traces.shape[1] == 0:
            raise ValueError(f"log_likelihood_traces must be (num_chains, num_iterations), got shape {traces.shape}")
        chosen = segmentation.diagnostics.get("chosen_chain")
        chosen = int(np.nanargmax(traces[:, -1])) if chosen is None else int(chosen)
        if not 0 <= chosen < traces.shape[0]:
            raise ValueError(f"chosen_chain {chosen} out of range for {traces.shape[0]} chains")
        rec = self._stream()
        if rec is None:
            return
        import rerun as rr

        iterations = [rr.TimeColumn(SAMPLER_ITERATION, sequence=np.arange(traces.shape[1]))]
        for c, trace in enumerate(traces):
            style = (rr.SeriesLines(names=f"chain {c} (chosen)", colors=[214, 39, 40], widths=3.0) if c == chosen
                     else rr.SeriesLines(names=f"chain {c}", colors=[150, 150, 150], widths=1.0))
            rec.log(f"sampler/chain_{c}", style, static=True)
            rec.send_columns(f"sampler/chain_{c}", indexes=iterations, columns=rr.Scalars.columns(scalars=trace))
        sweep = segmentation.diagnostics.get("chosen_sweep")
        if sweep is not None and 0 <= int(sweep) < traces.shape[1]:
            rec.log("sampler/chosen_sample", rr.SeriesPoints(names="sample returned", colors=[214, 39, 40], marker_sizes=6.0), static=True)
            rec.send_columns("sampler/chosen_sample", indexes=[rr.TimeColumn(SAMPLER_ITERATION, sequence=[int(sweep)])],
                             columns=rr.Scalars.columns(scalars=[traces[chosen, int(sweep)]]))
        self._logged["sampler"].append("sampler")

    # ------------------------------------------------------------------ replay
    def log_plans(self, plans: Sequence[Plan | None], examples: Sequence[Any], *, trial: str = "0") -> None:
        """A trial's DMP plans against the demonstrated examples they were fitted to.

        Args:
            plans: per replayed segment its :class:`~lfud.policy.Plan` (``poses`` ``(N, 7)``,
                ``times`` ``(N,)`` s, ``gripper`` ``(N,)`` or ``None``), ``None`` if not planned.
            examples: index-aligned segment examples, objects with ``times`` ``(n,)`` s,
                ``poses`` ``(n, 7)``, optional ``gripper`` ``(n,)`` and ``skill`` (index), e.g.
                :class:`lfud.skills.LibrarySegment`.
            trial: the ``<trial>`` of the entity paths.
        """
        if len(plans) != len(examples):
            raise ValueError(f"need one example per plan, got {len(examples)} examples for {len(plans)} plans")
        rows = []  # (skill, plan, example times, example poses, example gripper)
        for j, (plan, ex) in enumerate(zip(plans, examples)):
            ex_times, ex_poses = np.asarray(ex.times, dtype=np.float64), np.asarray(ex.poses, dtype=np.float64)
            if ex_poses.ndim != 2 or ex_poses.shape[1] != 7 or ex_times.shape != (ex_poses.shape[0],):
                raise ValueError(f"example {j} must have times (n,) and poses (n, 7), got {ex_times.shape} and {ex_poses.shape}")
            if plan is not None and (plan.poses.ndim != 2 or plan.poses.shape[1] != 7 or plan.times.shape != (plan.poses.shape[0],)):
                raise ValueError(f"plan {j} must have times (N,) and poses (N, 7), got {plan.times.shape} and {plan.poses.shape}")
            gripper = getattr(ex, "gripper", None)
            rows.append((int(getattr(ex, "skill", -1)), plan, ex_times, ex_poses, None if gripper is None else np.asarray(gripper, dtype=np.float64)))
        rec = self._stream()
        if rec is None:
            return
        import rerun as rr

        from lfud.preprocess import DIMENSION_NAMES

        t = _entity_name(trial)
        planned = [(k, p, et, ep, eg) for k, p, et, ep, eg in rows if p is not None]
        colors = skill_colors([k for k, *_ in planned])
        labels = [f"skill {k}" for k, *_ in planned]
        _log_examples(rec, t, [k for k, *_ in planned], [ep for _, _, _, ep, _ in planned])
        rec.log(f"world/replay/{t}/plans", rr.LineStrips3D([p.poses[:, :3] for _, p, *_ in planned], colors=colors, radii=rr.Radius.ui_points(2.5), labels=labels,
                                                           show_labels=False), static=True)
        rec.log(f"world/replay/{t}/plan_ends", rr.Points3D([p.poses[-1, :3] for _, p, *_ in planned], colors=colors, radii=rr.Radius.ui_points(5.0), labels=labels,
                                                                show_labels=False), static=True)
        offset, plan_t, plan_v, ex_t, ex_v = 0.0, [], [], [], []
        for _, p, et, ep, eg in planned:
            grip = p.gripper if p.gripper is not None else np.full(p.num_steps, np.nan)
            plan_t.append(offset + p.times)
            plan_v.append(np.column_stack([p.poses, grip]))
            ex_t.append(offset + et - et[0])
            ex_v.append(np.column_stack([ep, eg if eg is not None else np.full(ep.shape[0], np.nan)]))
            offset += p.duration
        if not planned:
            return
        for kind, times, values in (("plan", plan_t, plan_v), ("example", ex_t, ex_v)):
            times, values = np.concatenate(times), np.vstack(values)
            for d, dim in enumerate(DIMENSION_NAMES):
                if np.all(np.isnan(values[:, d])):
                    continue
                entity = f"replay/{t}/{kind}/{dim}"
                color = DIMENSION_COLORS[d] if kind == "plan" else DIMENSION_COLORS[d] // 2 + 64  # examples dimmer, under the plans
                rec.log(entity, rr.SeriesLines(names=f"{kind} {dim}", colors=color, widths=2.5 if kind == "plan" else 1.0), static=True)
                rec.send_columns(entity, indexes=[rr.TimeColumn(PLAN_TIME, duration=times)], columns=rr.Scalars.columns(scalars=values[:, d]))
        self._note_trial(t, series=True)

    def log_execution(self, execution: ExecutionLog, *, trial: str = "0", config: Any = None, task: Any = None) -> None:
        """The executed replay: tool path and position per control step, gripper, tracking error, events, and
        what the task draws of it.

        Args:
            execution: the backend's :class:`~lfud.robot.ExecutionLog` (``tool_poses`` ``(N, 7)``, ...),
                at ``rate_hz``.
            trial: the ``<trial>`` of the entity paths.
            config: the trial's task configuration (given to the task's drawing).
            task: the task: its :class:`Drawing` s of ``config`` and ``execution`` (``task.scene_geometry``,
                e.g. the whiteboard survey's checkboxes and its pen contacts coloured by whether they lie
                in the "robot" box) are drawn.
        """
        n = execution.num_steps
        tool = np.asarray(execution.tool_poses, dtype=np.float64)
        if tool.shape != (n, 7):
            raise ValueError(f"execution.tool_poses must be ({n}, 7) (one pose per commanded step), got {tool.shape}")
        if not execution.rate_hz > 0:
            raise ValueError(f"execution.rate_hz must be > 0, got {execution.rate_hz}")
        drawings = task_drawings(task, config, execution)
        rec = self._stream()
        if rec is None:
            return
        import rerun as rr

        t = _entity_name(trial)
        steps = np.arange(n)
        index = [rr.TimeColumn(REPLAY_TIME, duration=steps / execution.rate_hz), rr.TimeColumn(REPLAY_STEP, sequence=steps)]
        rec.log(f"world/replay/{t}/tool_path", rr.LineStrips3D([tool[:, :3]], colors=[_TOOL_COLOR], radii=rr.Radius.ui_points(1.5)), static=True)
        self._tool_positions.append(tool[:, :3])
        rec.log(f"world/replay/{t}/tool", rr.Points3D.from_fields(radii=rr.Radius.ui_points(6.0), colors=[_TOOL_COLOR]), static=True)
        rec.send_columns(f"world/replay/{t}/tool", indexes=index, columns=rr.Points3D.columns(positions=tool[:, :3]))
        _log_drawings(rec, t, drawings)
        series = {"gripper": np.asarray(execution.gripper, dtype=np.float64)}
        commanded = np.asarray(execution.commanded, dtype=np.float64)
        if commanded.ndim == 2 and commanded.shape[1] >= 2:  # joint targets or tool pose, then the gripper
            series["gripper_command"] = commanded[:, -1]
        if np.asarray(execution.tracking_error).shape == (n,):
            series["tracking_error"] = np.asarray(execution.tracking_error, dtype=np.float64)
        for name, values in series.items():
            if values.shape != (n,):
                raise ValueError(f"execution {name} must have shape ({n},), got {values.shape}")
            rec.log(f"replay/{t}/{name}", rr.SeriesLines(names=name), static=True)
            rec.send_columns(f"replay/{t}/{name}", indexes=index, columns=rr.Scalars.columns(scalars=values))
        if execution.events:
            ev_steps = np.array([s for s, _ in execution.events], dtype=np.int64)
            rec.send_columns(f"replay/{t}/events", indexes=[rr.TimeColumn(REPLAY_TIME, duration=ev_steps / execution.rate_hz),
                                                            rr.TimeColumn(REPLAY_STEP, sequence=ev_steps)],
                             columns=rr.TextLog.columns(text=[text for _, text in execution.events]))
        self._note_trial(t, series=True)

    def log_trial(self, result: TrialResult, *, plan: TaskPlan | None = None, library: SkillLibrary | None = None,
                  execution: ExecutionLog | None = None, config: Any = None, trial: str | None = None, task: Any = None) -> None:
        """One replay trial: its outcome, re-targeted goals, and (when given) plans and execution.

        A :class:`~lfud.replay.TrialResult` holds the outcome and each segment's goal, not the plans
        or the execution (they stay in the replaying process); what the caller has beyond it is
        logged too.

        Args:
            result: the :class:`~lfud.replay.TrialResult`.
            plan: the trial's :class:`~lfud.replay.TaskPlan`; its plans are logged against their
                examples (:meth:`log_plans`); needs ``library``.
            library: the :class:`~lfud.skills.SkillLibrary` replayed: gives the examples of the
                plans, or without ``plan`` the chosen demonstration's examples (3-D), beside the goals.
            execution: the executed :class:`~lfud.robot.ExecutionLog` (:meth:`log_execution`).
            config: the trial's task configuration.
            trial: the ``<trial>`` of the entity paths (default: ``result.config_name``).
            task: the task: what it draws of ``config`` (and of ``execution``) is drawn
                (:class:`Drawing`, e.g. the whiteboard survey's checkboxes).
        """
        if plan is not None and library is None:
            raise ValueError("a plan needs the library: the library gives the plans' examples")
        if plan is not None and plan.demo != result.chosen_demo:
            raise ValueError(f"the plan replays demonstration {plan.demo} but the trial chose {result.chosen_demo}")
        t = _entity_name(trial if trial is not None else result.config_name)
        reached = [r for r in result.segments if r.goal is not None]
        goals = np.array([_check_pose(f"segment {r.order} goal", r.goal)[:3] for r in reached]).reshape(-1, 3)
        drawings = task_drawings(task, config) if execution is None and config is not None else []
        rec = self._stream()
        if rec is not None:
            import rerun as rr

            distance = f"{result.demo_distance:.3f} m" if np.isfinite(result.demo_distance) else "-"
            text = f"{'success' if result.success else 'FAILED'}: {result.reason} (demo {result.chosen_demo}, distance {distance})"
            rec.log(f"replay/{t}/outcome", rr.TextLog(text, level=rr.TextLogLevel.INFO if result.success else rr.TextLogLevel.WARN), static=True)
            if reached:
                labels = [f"segment {r.order}: skill {r.skill} ({r.frame or 'no frame'}) " + ("ok" if r.ok else r.reason) for r in reached]
                rec.log(f"world/replay/{t}/goals", rr.Points3D(goals, colors=skill_colors([r.skill for r in reached]), radii=rr.Radius.ui_points(6.0),
                                                               labels=labels, show_labels=False), static=True)
            if plan is None and library is not None and result.chosen_demo is not None:
                examples = library.replayed_segments(result.chosen_demo)
                _log_examples(rec, t, [s.skill for s in examples], [np.asarray(s.poses, dtype=np.float64) for s in examples])
            _log_drawings(rec, t, drawings)
            self._note_trial(t)
        if plan is not None:
            self.log_plans(plan.plans, library.replayed_segments(plan.demo), trial=t)
        if execution is not None:
            self.log_execution(execution, trial=t, config=config, task=task)

    def _note_trial(self, trial: str, series: bool = False) -> None:
        """Remember a logged trial for the blueprint (``series``: it has plans or execution over time)."""
        for key, add in (("trials", True), ("trial_series", series)):
            if add and trial not in self._logged[key]:
                self._logged[key].append(trial)

    # ------------------------------------------------------------------ layout
    def _demo_view(self, rrb: Any, key: str) -> Any:
        """One demonstration's series view, over its skill band when it was segmented."""
        series = rrb.TimeSeriesView(origin=f"demos/{key}/series", name=f"demo {key}")
        if key not in self._segmented:
            return series
        band = rrb.TimeSeriesView(origin=f"demos/{key}/skill", name=f"demo {key} skills")
        return rrb.Vertical(series, band, row_shares=[3, 1], name=f"demo {key}")

    def _eye(self, rrb: Any) -> Any:
        """3-D eye behind and above the robot, looking at the centre of the logged tool positions."""
        if not self._tool_positions:
            return None
        points = np.vstack(self._tool_positions)
        low, high = np.percentile(points, [5, 95], axis=0)  # a few far excursions should not zoom the view out
        target = 0.5 * (low + high)
        extent = float(np.max(high - low))
        position = target + max(extent, 0.2) * np.array([-1.6, 0.7, 1.2])
        return rrb.EyeControls3D(position=position, look_target=target, eye_up=[0.0, 0.0, 1.0])

    def blueprint(self, active_tab: int = 0) -> Any:
        """The viewer layout of what was logged so far (an ``rerun.blueprint.Blueprint``).

        ``active_tab`` is the index of the tab shown first (0: demonstrations).

        One tab per kind of timeline, since a rerun view shows the data of the selected timeline
        only (each tab's name says which to select): **demonstrations** (``step`` or
        ``demo_time``: per demonstration its 8-D series over its skill band, tabs beyond four
        demonstrations; the 3-D scene with paths, frames, camera frusta, plans and replays; the
        camera images), **sampler** (``sampler_iteration``: the chains' log-likelihood traces)
        and per trial **replay** (``plan_time`` for the plans against their examples,
        ``replay_time`` for the execution; the trial's 3-D scene).
        """
        import rerun.blueprint as rrb

        demos = [self._demo_view(rrb, k) for k in self._logged["demos"]]
        cameras = [rrb.Spatial2DView(origin=f"camera/{c}", name=f"camera {c}") for c in self._logged["cameras"]]
        eye = self._eye(rrb)
        scene = [rrb.Spatial3DView(origin="world", name="3-D (torso frame)", eye_controls=eye)]
        if cameras:
            scene.append(rrb.Tabs(*cameras, name="cameras") if len(cameras) > 1 else cameras[0])
        scene_column = rrb.Vertical(*scene, row_shares=[2, 1][: len(scene)])
        if demos:
            left = rrb.Tabs(*demos) if len(demos) > 4 else rrb.Vertical(*demos)
            tabs = [rrb.Horizontal(left, scene_column, column_shares=[1, 1], name=f"demonstrations ({STEP} / {DEMO_TIME})")]
        else:
            tabs = [rrb.Horizontal(scene_column, name="scene")]
        if self._logged["sampler"]:
            tabs.append(rrb.TimeSeriesView(origin="sampler", name=f"sampler log-likelihood ({SAMPLER_ITERATION})"))
        for t in self._logged["trials"]:
            world = rrb.Spatial3DView(origin="world", contents=["+ $origin", f"+ world/replay/{t}/**", "+ world/frames/torso/**"],
                                      name=f"replay {t} 3-D", eye_controls=eye)
            if t not in self._logged["trial_series"]:  # outcome and goals only (lfud-run, lfud-replay): no empty time series
                tabs.append(rrb.Horizontal(world, name=f"replay {t}"))
                continue
            plans = rrb.TimeSeriesView(origin=f"replay/{t}", contents=[f"+ replay/{t}/plan/**", f"+ replay/{t}/example/**"],
                                       name=f"plans vs examples ({PLAN_TIME})")
            execution = rrb.TimeSeriesView(origin=f"replay/{t}", contents=["+ $origin/**", f"- replay/{t}/plan/**", f"- replay/{t}/example/**"],
                                           name=f"execution ({REPLAY_TIME})")
            tabs.append(rrb.Horizontal(world, rrb.Vertical(plans, execution), name=f"replay {t} ({PLAN_TIME} / {REPLAY_TIME})"))
        return rrb.Blueprint(rrb.Tabs(*tabs, active_tab=active_tab), rrb.TimePanel(timeline=STEP, state="collapsed"), rrb.BlueprintPanel(state="collapsed"),
                             rrb.SelectionPanel(state="collapsed"))

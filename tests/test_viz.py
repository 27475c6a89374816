"""Visual debugging (lfud.viz, lfud-viz): recordings written with rerun and read back row by row."""

from __future__ import annotations

import inspect
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from lfud.demonstration import Demonstration
from lfud.errors import ConfigError, InputError, OutputExistsError
from lfud.frames import FrameAssignment
from lfud.perception import ObjectObservation
from lfud.policy import Plan
from lfud.preprocess import DIMENSION_NAMES, PreprocessedDemos, resample_times
from lfud.robot import CameraFrame, ExecutionLog
from lfud.segmentation import Segmentation
from lfud.viz import (
    SKILL_PALETTE,
    Drawing,
    NullVisualizer,
    RerunVisualizer,
    project_points,
    skill_colors,
    tag_corners,
)

REPO = Path(__file__).resolve().parents[1]
PYTHON = sys.executable
K = np.array([[100.0, 0.0, 32.0], [0.0, 100.0, 24.0], [0.0, 0.0, 1.0]])
OBJECT_POSES = {"robot_box": np.array([0.6, 0.1, -0.3, 0, 0, 0, 1.0]), "marker_holder": np.array([0.5, 0.3, -0.25, 0, 0, 0.3826834, 0.9238795])}


# ------------------------------------------------------------------ reading recordings back
def read_rows(path: Path) -> tuple[dict[str, int], dict[str, int], dict[str, dict]]:
    """``(temporal rows, static rows, static/temporal columns as Python lists)`` per entity path."""
    from rerun.chunk import RrdReader

    temporal: dict[str, int] = {}
    static: dict[str, int] = {}
    columns: dict[str, dict] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        target = static if chunk.is_static else temporal
        target[chunk.entity_path] = target.get(chunk.entity_path, 0) + chunk.num_rows
        batch = chunk.to_record_batch()
        cols = columns.setdefault(chunk.entity_path, {})
        for name in batch.schema.names:
            if name != "rerun.controls.RowId":
                cols.setdefault(name, []).extend(batch.column(name).to_pylist())
    return temporal, static, columns


def _seconds(values) -> np.ndarray:
    """A duration timeline column (pandas timedeltas, whole nanoseconds) in seconds."""
    return np.array([v.value for v in values], dtype=np.float64) / 1e9


def _flat(values) -> np.ndarray:
    """A column's rows (each a list of equally many values) as one flat float array."""
    return np.asarray(values, dtype=np.float64).ravel()


# ------------------------------------------------------------------ synthetic data
LENGTHS = (12, 9)
LABELS = (np.repeat([0, 1, 0], [4, 3, 5]), np.repeat([1, 2], [5, 4]))
FRAMES = ["robot_box", "torso", "marker_holder", "torso", "robot_box"]  # per segment, in order


@pytest.fixture(scope="module")
def learned():
    """Two demonstrations (12 and 9 steps at 10 Hz), their labels, frames and sampler traces."""
    rng = np.random.default_rng(0)
    demos, raws, times = [], [], []
    for k, T in enumerate(LENGTHS):
        raw = np.column_stack([rng.uniform(-0.5, 0.5, (T, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (T, 1)), np.linspace(1, 0, T)])
        raws.append(raw)
        times.append(np.arange(T) / 10.0)
        demos.append(Demonstration(joint_positions=np.zeros((T, 7)), gripper=raw[:, 7], fps=10.0, episode_index=k + 3,
                                   object_poses=OBJECT_POSES))
    pre = PreprocessedDemos(times, raws, raws, np.zeros(8), np.ones(8), times, DIMENSION_NAMES)
    traces = rng.normal(size=(3, 15)).cumsum(axis=1)
    seg = Segmentation(list(LABELS), -1.0, {"log_likelihood_traces": traces, "chosen_chain": 1, "chosen_sweep": 9})
    assignment = FrameAssignment.from_frames(seg.segments, FRAMES)
    return demos, pre, seg, assignment


def test_recording_has_series_paths_frames_and_traces(learned, tmp_path, monkeypatch):
    monkeypatch.delenv("RERUN", raising=False)
    demos, pre, seg, assignment = learned
    path = tmp_path / "sub" / "lfud.rrd"
    with RerunVisualizer(path, recording_id="test") as viz:
        assert viz.enabled
        viz.log_demonstrations(demos, pre, seg, assignment)
        viz.log_sampler_traces(seg)
    temporal, static, cols = read_rows(path)
    skills = [assignment.segment_skill[[s.sequence == i for s in assignment.segments]] for i in range(2)]
    for i, (key, T) in enumerate(zip(("3", "4"), LENGTHS)):
        for d, dim in enumerate(DIMENSION_NAMES):
            entity = f"/demos/{key}/series/{dim}"
            assert temporal[entity] == T
            np.testing.assert_array_equal(_flat(cols[entity]["Scalars:scalars"]), pre.raw[i][:, d])
        np.testing.assert_allclose(_seconds(cols[f"/demos/{key}/series/x"]["demo_time"]), pre.timestamps[i], atol=1e-9)
        assert temporal[f"/world/demos/{key}/tool"] == T
        # The skill band: one row per step holding the step's skill, coloured by skill.
        segments = [s for s in assignment.segments if s.sequence == i]
        expected = np.concatenate([np.full(s.length, k) for s, k in zip(segments, skills[i])])
        np.testing.assert_array_equal(_flat(cols[f"/demos/{key}/skill"]["Scalars:scalars"]), expected)
        assert temporal[f"/demos/{key}/segments"] == len(segments)
        # One static path per demo, one strip per segment, in skill colours.
        assert static[f"/world/demos/{key}/path"] == 1
        strips = cols[f"/world/demos/{key}/path"]["LineStrips3D:strips"][0]
        assert len(strips) == len(segments)
        assert [len(s) for s in strips] == [min(s.end + 1, T) - s.start for s in segments]
        assert len(cols[f"/world/demos/{key}/segment_ends"]["Points3D:positions"][0]) == len(segments)
        for name, pose in OBJECT_POSES.items():
            frame = cols[f"/world/frames/{key}/{name}"]
            np.testing.assert_allclose(_flat(frame["Transform3D:translation"]), pose[:3], atol=1e-6)
            np.testing.assert_allclose(_flat(frame["Transform3D:quaternion"]), pose[3:], atol=1e-6)
    # Same skill, same colour in every demonstration (skill 1 = label 1 in the torso frame occurs in both).
    c3, c4 = (np.array(cols[f"/world/demos/{k}/path"]["LineStrips3D:colors"][0]) for k in ("3", "4"))
    assert skills[0][1] == skills[1][0] and c3[1] == c4[0]
    assert {int(c) for c in c3} | {int(c) for c in c4} == {int(c) for c in _rgba_u32(skill_colors(assignment.segment_skill))}
    assert "/world/frames/torso" in static
    traces = seg.diagnostics["log_likelihood_traces"]
    for c in range(3):
        assert temporal[f"/sampler/chain_{c}"] == traces.shape[1]
        np.testing.assert_array_equal(_flat(cols[f"/sampler/chain_{c}"]["Scalars:scalars"]), traces[c])
    assert cols["/sampler/chain_1"]["SeriesLines:names"] == [["chain 1 (chosen)"]]
    assert temporal["/sampler/chosen_sample"] == 1  # the sample returned, on the chosen chain's trace
    np.testing.assert_array_equal(_flat(cols["/sampler/chosen_sample"]["Scalars:scalars"]), [traces[1, 9]])
    from rerun.chunk import RrdReader

    assert [b.kind for b in RrdReader(path).blueprints()] == ["blueprint"]


def _rgba_u32(rgb: np.ndarray) -> np.ndarray:
    """rerun's packed 0xRRGGBBAA colour of ``(N, 3)`` uint8 RGB."""
    rgb = rgb.astype(np.uint64)
    return (rgb[:, 0] << 24) | (rgb[:, 1] << 16) | (rgb[:, 2] << 8) | 0xFF


def test_unsegmented_demos_get_one_grey_path_and_no_skill_band(learned, tmp_path, monkeypatch):
    monkeypatch.delenv("RERUN", raising=False)
    demos, pre, _, _ = learned
    path = tmp_path / "plain.rrd"
    with RerunVisualizer(path) as viz:
        viz.log_demonstrations(demos, pre)
    temporal, static, cols = read_rows(path)
    assert len(cols["/world/demos/3/path"]["LineStrips3D:strips"][0]) == 1
    assert not any(e.endswith("/skill") or e.endswith("/segments") for e in temporal)


def test_skill_palette_is_fixed_and_indexed_by_skill():
    np.testing.assert_array_equal(skill_colors([0, 3, len(SKILL_PALETTE) + 3]), SKILL_PALETTE[[0, 3, 3]])
    assert len({tuple(c) for c in SKILL_PALETTE}) == len(SKILL_PALETTE)


# ------------------------------------------------------------------ camera
def test_projection_matches_opencv():
    import cv2
    from scipy.spatial.transform import Rotation

    from lfud.geometry import invert_pose

    rng = np.random.default_rng(1)
    cam = np.concatenate([[0.1, -0.2, 0.5], Rotation.from_euler("xyz", [2.2, 0.1, -0.3]).as_quat()])
    camera_from_torso = invert_pose(cam)
    points = rng.uniform(-0.5, 0.5, (20, 3)) + [0.6, 0.0, 0.0]
    pixels, front = project_points(points, cam, K)
    rvec = Rotation.from_quat(camera_from_torso[3:]).as_rotvec()
    expected, _ = cv2.projectPoints(points, rvec, camera_from_torso[:3], K, None)
    assert front.any() and (~front).any()  # both cases exercised
    np.testing.assert_allclose(pixels[front], expected.reshape(-1, 2)[front], atol=1e-9)
    assert np.isnan(pixels[~front]).all()


def test_projection_tiny_case_and_tag_corners():
    pixels, front = project_points([[0.1, -0.05, 1.0], [0.0, 0.0, -1.0]], [0, 0, 0, 0, 0, 0, 1.0], K)
    np.testing.assert_allclose(pixels[0], [42.0, 19.0])
    assert front.tolist() == [True, False]
    corners = tag_corners([1.0, 2.0, 3.0, 0, 0, 0, 1.0], 0.1)
    np.testing.assert_allclose(corners, [[0.95, 2.05, 3], [1.05, 2.05, 3], [1.05, 1.95, 3], [0.95, 1.95, 3]])
    with pytest.raises(ValueError, match=r"intrinsics must be a \(3, 3\)"):
        project_points([[0, 0, 1.0]], [0, 0, 0, 0, 0, 0, 1.0], np.eye(2))


def test_camera_images_with_detected_and_projected_tags(tmp_path, monkeypatch):
    monkeypatch.delenv("RERUN", raising=False)
    rng = np.random.default_rng(2)
    # Camera at the torso origin looking along torso +x (optical z), x right (= torso -y), y down (= torso -z).
    from scipy.spatial.transform import Rotation

    look_x = Rotation.from_matrix(np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])).as_quat()
    frame = CameraFrame(rgb=rng.integers(0, 255, (48, 64, 3), dtype=np.uint8), depth=rng.random((48, 64), dtype=np.float32),
                        intrinsics=K, pose=np.concatenate([[0.0, 0.0, 0.0], look_x]))
    detected = np.array([[10.0, 10.0], [20.0, 10.0], [20.0, 20.0], [10.0, 20.0]])
    observations = {"robot_box": ObjectObservation("robot_box", OBJECT_POSES["robot_box"], "aruco_pnp", details={"corners": detected}),
                    "male_box": ObjectObservation("male_box", np.array([1.0, 0.0, 0.0, 0, 0, 0, 1.0]), "ground_truth")}
    path = tmp_path / "cam.rrd"
    with RerunVisualizer(path) as viz:
        viz.log_camera(frame, observations, task=_TaggedTask())
        viz.log_camera(frame, observations, name="no_task")  # without a task's tag table: projected poses are points
    _, static, cols = read_rows(path)
    assert {"/camera/head/rgb", "/camera/head/depth", "/camera/head/tags", "/world/camera/head"} <= set(static)
    strips = [np.array(s) for s in cols["/camera/head/tags"]["LineStrips2D:strips"][0]]
    np.testing.assert_allclose(strips[0], np.vstack([detected, detected[:1]]))
    projected, _ = project_points(tag_corners(observations["male_box"].pose, 0.05), frame.pose, K)  # the task's size of the male box's tag
    np.testing.assert_allclose(strips[1][:4], projected, atol=1e-4)
    # male_box 1 m ahead on the optical axis: its tag centre projects onto the principal point.
    np.testing.assert_allclose(projected.mean(axis=0), [32.0, 24.0], atol=1e-9)
    assert cols["/camera/head/tag_centres"]["Points2D:labels"][0] == ["robot_box", "male_box (projected)"]
    assert len(cols["/camera/no_task/tags"]["LineStrips2D:strips"][0]) == 1  # the detected one only
    np.testing.assert_allclose(cols["/camera/no_task/tag_centres"]["Points2D:positions"][0][1], [32.0, 24.0], atol=1e-4)


class _TaggedTask:
    """A task with a tag table (object -> id, black square's side) and nothing to draw."""

    tags = {"robot_box": {"id": 0, "size": 0.05}, "male_box": {"id": 1, "size": 0.05}}


# ------------------------------------------------------------------ plans and execution
def _plan(start: np.ndarray, goal: np.ndarray, n: int, dt: float) -> Plan:
    w = np.linspace(0, 1, n)[:, None]
    poses = (1 - w) * start + w * goal
    return Plan(times=np.arange(n) * dt, poses=poses, velocities=np.gradient(poses, dt, axis=0), gripper=np.linspace(1, 0, n), at_goal=True)


class _Example:
    def __init__(self, times, poses, gripper, skill):
        self.times, self.poses, self.gripper, self.skill = times, poses, gripper, skill


def test_plans_against_examples(tmp_path, monkeypatch):
    monkeypatch.delenv("RERUN", raising=False)
    a, b, c = (np.array([x, 0.0, 0.0, 0, 0, 0, 1.0]) for x in (0.0, 0.1, 0.3))
    plans = [_plan(a, b, 5, 0.1), None, _plan(b, c, 4, 0.1)]
    examples = [_Example(2.0 + np.arange(6) * 0.1, np.repeat(a[None], 6, axis=0), np.ones(6), 0),
                _Example(np.arange(2) * 0.1, np.repeat(b[None], 2, axis=0), None, 1),
                _Example(5.0 + np.arange(3) * 0.1, np.repeat(c[None], 3, axis=0), None, 2)]
    path = tmp_path / "plans.rrd"
    with RerunVisualizer(path) as viz:
        viz.log_plans(plans, examples, trial="t1")
    temporal, _, cols = read_rows(path)
    assert temporal["/replay/t1/plan/x"] == 9 and temporal["/replay/t1/example/x"] == 9
    # Plans chained: the second planned segment starts when the first ends (0.4 s).
    # (rerun keeps rows sorted by time and durations in whole nanoseconds)
    np.testing.assert_allclose(_seconds(cols["/replay/t1/plan/x"]["plan_time"]), [0, .1, .2, .3, .4, .4, .5, .6, .7], atol=2e-9)
    np.testing.assert_allclose(_seconds(cols["/replay/t1/example/x"]["plan_time"]), [0, .1, .2, .3, .4, .4, .5, .5, .6], atol=2e-9)
    np.testing.assert_allclose(_flat(cols["/replay/t1/plan/x"]["Scalars:scalars"])[-1], 0.3)
    assert temporal["/replay/t1/plan/gripper"] == 9 and temporal["/replay/t1/example/gripper"] == 9
    assert len(cols["/world/replay/t1/plans"]["LineStrips3D:strips"][0]) == 2
    np.testing.assert_array_equal(np.array(cols["/world/replay/t1/plans"]["LineStrips3D:colors"][0]), _rgba_u32(skill_colors([0, 2])))
    with pytest.raises(ValueError, match="one example per plan"):
        with RerunVisualizer(tmp_path / "bad.rrd") as viz:
            viz.log_plans(plans, examples[:2])


def _execution(n: int = 10, contacts: np.ndarray | None = None) -> ExecutionLog:
    """A 10-step execution at 50 Hz whose signals hold the whiteboard survey's pen contacts (steps 6-8)."""
    contacts = np.zeros((3, 3)) if contacts is None else contacts
    return ExecutionLog(
        rate_hz=50.0, commanded=np.zeros((n, 8)), joint_positions=np.zeros((n, 7)), gripper=np.linspace(1, 0, n),
        tool_poses=np.tile([0.5, 0, 0, 0, 0, 0, 1.0], (n, 1)), tracking_error=np.full(n, 0.01), events=[(2, "grasp"), (6, "contact begins")],
        signals={"pen_contact_steps": np.array([6, 7, 8]), "pen_contact_points": contacts, "marker_attached": np.ones(n, bool),
                 "grasp_step": 2, "release_steps": [], "marker_lift_height": 0.1})


def test_execution_with_the_tasks_drawings(tmp_path, monkeypatch):
    """The generic execution series, and what the task draws of it: the whiteboard survey's checkboxes and its
    pen contacts coloured by the "robot" box (viz knows neither)."""
    monkeypatch.delenv("RERUN", raising=False)
    from lfud.plugins.tasks.whiteboard_survey import WhiteboardSurvey

    task = WhiteboardSurvey()
    config = task.named_configurations()["config_a"]
    n = 10
    robot, male = config.checkbox_poses["robot"][:3], config.checkbox_poses["male"][:3]
    execution = _execution(n, np.vstack([robot, robot + [0.01, 0, 0], male]))
    path = tmp_path / "exec.rrd"
    with RerunVisualizer(path) as viz:
        viz.log_execution(execution, trial="config_a", config=config, task=task)
        viz.log_execution(execution, trial="no_task", config=config)
    temporal, static, cols = read_rows(path)
    for entity in ("/world/replay/config_a/tool", "/replay/config_a/gripper", "/replay/config_a/gripper_command", "/replay/config_a/tracking_error"):
        assert temporal[entity] == n
    np.testing.assert_allclose(_seconds(cols["/replay/config_a/events"]["replay_time"]), [0.04, 0.12])
    green, red, grey = _rgba_u32(np.array([[0, 170, 0], [220, 0, 0], [120, 120, 120]], dtype=np.uint8))
    assert cols["/world/replay/config_a/contacts"]["Points3D:colors"][0] == [green, green, red]
    assert len(cols["/world/replay/config_a/checkboxes"]["LineStrips3D:strips"][0]) == 3
    assert cols["/world/replay/config_a/checkboxes"]["LineStrips3D:colors"][0] == [green, grey, grey]
    assert cols["/world/replay/config_a/checkboxes"]["LineStrips3D:labels"][0] == ["robot", "male", "female"]
    # without a task: the execution, nothing of the task's
    assert temporal["/world/replay/no_task/tool"] == n
    assert not {"/world/replay/no_task/contacts", "/world/replay/no_task/checkboxes"} & set(static)
    bad = ExecutionLog(**{**execution.__dict__, "tool_poses": np.zeros((n - 1, 7))})
    with pytest.raises(ValueError, match=r"tool_poses must be \(10, 7\)"):
        with RerunVisualizer(tmp_path / "bad.rrd") as viz:
            viz.log_execution(bad)


class _DrawingTask:
    """Any task: draws a goal marker and, with an execution, its tool's end point."""

    def scene_geometry(self, config, log=None):
        drawings = [Drawing("goal", "points", [[0.5, 0.1, 0.2]], colors=[255, 0, 0], labels=[config], radius=4.0),
                    Drawing("table edge", "lines", [[[0.3, -0.5, 0.0], [0.3, 0.5, 0.0]]])]
        if log is not None:
            drawings.append(Drawing("reached", "points", log.tool_poses[-1:, :3]))
        return drawings


def test_any_tasks_drawings_are_drawn_under_its_trial(tmp_path, monkeypatch):
    monkeypatch.delenv("RERUN", raising=False)
    path = tmp_path / "drawings.rrd"
    with RerunVisualizer(path) as viz:
        viz.log_execution(_execution(), trial="t", config="seed_3", task=_DrawingTask())
    _, static, cols = read_rows(path)
    np.testing.assert_allclose(cols["/world/replay/t/goal"]["Points3D:positions"][0], [[0.5, 0.1, 0.2]])
    assert cols["/world/replay/t/goal"]["Points3D:labels"][0] == ["seed_3"]
    assert cols["/world/replay/t/goal"]["Points3D:colors"][0] == [_rgba_u32(np.array([[255, 0, 0]], np.uint8))[0]]
    assert len(cols["/world/replay/t/table_edge"]["LineStrips3D:strips"][0]) == 1  # the name made an entity part
    np.testing.assert_allclose(cols["/world/replay/t/reached"]["Points3D:positions"][0], [[0.5, 0.0, 0.0]])
    with pytest.raises(ValueError, match="kind must be one of"):
        Drawing("x", "mesh", [])
    with pytest.raises(ValueError, match=r"colors must be \(2, 3\)"):
        Drawing("x", "points", np.zeros((2, 3)), colors=np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"each polyline must be \(N, 3\) with N >= 2"):
        Drawing("x", "lines", [np.zeros((1, 3))])
    with pytest.raises(ValueError, match="1 labels for 2 points"):
        Drawing("x", "points", np.zeros((2, 3)), labels=["a"])

    class _Wrong:
        def scene_geometry(self, config, log=None):
            return [{"name": "goal"}]

    with pytest.raises(TypeError, match="must return lfud.viz.Drawing"):
        with RerunVisualizer(tmp_path / "bad.rrd") as viz:
            viz.log_execution(_execution(), task=_Wrong())


# ------------------------------------------------------------------ off switches and bad input
def test_null_visualizer_has_the_same_methods_and_never_imports_rerun():
    public = lambda cls: {n: inspect.signature(getattr(cls, n)) for n in dir(cls) if not n.startswith("_") and callable(getattr(cls, n))}  # noqa: E731
    null, real = public(NullVisualizer), public(RerunVisualizer)
    assert set(null) == set(real)
    for name in real:
        assert list(null[name].parameters) == list(real[name].parameters), name
    code = (
        "import sys, numpy as np\n"
        "from hydra.utils import instantiate\nfrom omegaconf import OmegaConf\n"
        "viz = instantiate(OmegaConf.load('conf/viz/none.yaml'))\n"
        "from lfud.demonstration import Demonstration\n"
        "with viz:\n"
        "    viz.log_demonstrations([Demonstration(np.zeros((3, 7)), np.ones(3), 10.0)], None)\n"
        "    viz.log_sampler_traces(None); viz.log_plans([], []); viz.log_execution(None); viz.log_camera({})\n"
        "assert type(viz).__name__ == 'NullVisualizer'\n"
        "print('rerun' in sys.modules)\n"
    )
    out = subprocess.run([PYTHON, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_rerun_off_records_nothing_but_still_checks_input(learned, tmp_path, monkeypatch):
    monkeypatch.setenv("RERUN", "off")
    demos, pre, seg, assignment = learned
    path = tmp_path / "off.rrd"
    with RerunVisualizer(path) as viz:
        assert not viz.enabled
        viz.log_demonstrations(demos, pre, seg, assignment)
        viz.log_sampler_traces(seg)
        with pytest.raises(ValueError, match=r"labels\[1\] has 4 steps, preprocessed.raw\[1\] has 9"):
            viz.log_demonstrations(demos, pre, Segmentation([LABELS[0], LABELS[1][:4]]))
    assert not path.exists()


def test_bad_input_is_named(learned, tmp_path, monkeypatch):
    monkeypatch.delenv("RERUN", raising=False)
    demos, pre, seg, assignment = learned
    with pytest.raises(RuntimeError, match="not open"):
        RerunVisualizer(tmp_path / "x.rrd").log_demonstrations(demos, pre)
    with RerunVisualizer(tmp_path / "x.rrd") as viz:
        with pytest.raises(ValueError, match="distinct episode indices"):
            viz.log_demonstrations([demos[0], demos[0]], pre)
        with pytest.raises(ValueError, match="assignment's segments are not those"):
            viz.log_demonstrations(demos, pre, Segmentation([np.zeros(12, int), np.zeros(9, int)]), assignment)
        with pytest.raises(ValueError, match=r"log_likelihood_traces must be \(num_chains, num_iterations\)"):
            viz.log_sampler_traces(Segmentation([np.zeros(3, int)], diagnostics={"log_likelihood_traces": np.zeros(4)}))
        with pytest.raises(ValueError, match="must have an 'rgb' or a 'depth'"):
            viz.log_camera({"intrinsics": K})


# ------------------------------------------------------------------ the lfud-viz app
def _small_dataset(root: Path) -> list[Demonstration]:
    from lfud.dataset import save_demonstrations

    rng = np.random.default_rng(0)
    demos = []
    for T in (60, 45):
        demos.append(Demonstration(
            joint_positions=np.cumsum(rng.normal(scale=0.01, size=(T, 7)), axis=0), gripper=np.linspace(1, 0, T), fps=30.0,
            object_poses=OBJECT_POSES, task="fill out the survey", config_name="config_a", robot="pr2",
            camera={"rgb": rng.integers(0, 255, (48, 64, 3), dtype=np.uint8), "depth": rng.random((48, 64), dtype=np.float32),
                    "intrinsics": K, "pose": np.array([0, 0, 0.5, 0, 0, 0, 1.0])}))
    save_demonstrations(demos, root)
    return demos


def _learn_outputs(out_dir: Path, demos: list[Demonstration], inputs: dict | None = None) -> FrameAssignment:
    """segmentation.npz + learn.json as lfud-learn writes them (lfud.pipeline.save_learn_outputs)."""
    from lfud.pipeline import LearnResult, save_learn_outputs

    for k, d in enumerate(demos):
        d.episode_index = k
    times = [resample_times(d.duration, 10.0) for d in demos]  # the default preprocessing's 10 Hz steps
    labels = [np.repeat([0, 1, 0], [5, 5, len(t) - 10]) for t in times]
    from lfud.plugins.policies.dmp import DMPPolicy
    from lfud.skills import build_library

    series = [np.column_stack([np.linspace(0, 0.1, len(t))[:, None] * np.ones(3), np.zeros((len(t), 3)), np.ones(len(t)), np.ones(len(t))]) for t in times]
    pre = PreprocessedDemos(times, series, series, np.zeros(8), np.ones(8), [d.timestamps for d in demos], DIMENSION_NAMES)
    seg = Segmentation(labels, -12.5)
    assignment = FrameAssignment.from_frames(seg.segments, ["marker_holder", "torso", "robot_box"] * len(demos))
    library = build_library(demos, pre, seg, assignment, DMPPolicy)
    result = LearnResult(demos, pre, seg, [np.zeros(d.num_steps, int) for d in demos], assignment, library)
    save_learn_outputs(result, out_dir, OmegaConf.create({"segmenter": {"_target_": "lfud.plugins.segmenters.arhmm.ARHMM"}, "seed": 0, **(inputs or {})}))
    with np.load(out_dir / "segmentation.npz") as npz:
        arrays = dict(npz)
    np.savez(out_dir / "segmentation.npz", **arrays, log_likelihood_traces=np.arange(20.0).reshape(2, 10), chosen_chain=1)
    return assignment


def test_lfud_viz_app_writes_a_recording_of_dataset_and_learned_segments(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("RERUN", raising=False)
    demos = _small_dataset(tmp_path / "ds")
    assignment = _learn_outputs(tmp_path / "learn", demos)
    from lfud.apps.viz import main

    # In-process (the console script's own entry point): a subprocess would import torch and lerobot again.
    monkeypatch.setattr(sys, "argv", ["lfud-viz", f"dataset.root={tmp_path / 'ds'}", f"learn_dir={tmp_path / 'learn'}",
                                      f"hydra.run.dir={tmp_path / 'run'}"])
    main()
    out = capsys.readouterr()
    path = tmp_path / "run" / "lfud.rrd"
    assert f"recording written to {path}" in out.out
    temporal, static, cols = read_rows(path)
    steps = [len(resample_times(d.duration, 10.0)) for d in demos]
    for k, T in enumerate(steps):
        assert temporal[f"/demos/{k}/series/gripper"] == T
        expected = np.repeat(assignment.segment_skill[3 * k : 3 * k + 3], [5, 5, T - 10])
        np.testing.assert_array_equal(_flat(cols[f"/demos/{k}/skill"]["Scalars:scalars"]), expected)
        assert {f"/camera/demo_{k}/rgb", f"/world/frames/{k}/robot_box"} <= set(static)
    assert temporal["/sampler/chain_0"] == 10 and cols["/sampler/chain_1"]["SeriesLines:names"] == [["chain 1 (chosen)"]]


def test_load_learned_rejects_a_run_of_other_demonstrations(tmp_path):
    from lfud.apps.viz import load_learned

    demos = [Demonstration(np.zeros((31, 7)), np.ones(31), 10.0, object_poses=OBJECT_POSES, episode_index=0),
             Demonstration(np.zeros((21, 7)), np.ones(21), 10.0, object_poses=OBJECT_POSES, episode_index=1)]
    _learn_outputs(tmp_path, demos)
    times = [resample_times(d.duration, 10.0) for d in demos]
    pre = PreprocessedDemos(times, [np.zeros((len(t), 8)) for t in times], [np.zeros((len(t), 8)) for t in times], np.zeros(8), np.ones(8), times, DIMENSION_NAMES)
    seg, assignment = load_learned(tmp_path, demos, pre)
    assert [s.label for s in assignment.segments] == [0, 1, 0, 0, 1, 0] and seg.log_likelihood == -12.5
    assert seg.diagnostics["chosen_chain"] == 1
    other = Demonstration(np.zeros((31, 7)), np.ones(31), 10.0, episode_index=7)
    with pytest.raises(ValueError, match="has no 'episode_7_resampled'"):
        load_learned(tmp_path, [other], pre)
    short = PreprocessedDemos(times, [np.zeros((5, 8)), np.zeros((3, 8))], [], np.zeros(8), np.ones(8), times, DIMENSION_NAMES)
    with pytest.raises(ValueError, match="use the preprocess options of that run"):
        load_learned(tmp_path, demos, short)
    with pytest.raises(FileNotFoundError, match="learn_dir .*nowhere does not exist"):
        load_learned(tmp_path / "nowhere", demos, pre)
    with pytest.raises(FileNotFoundError, match=rf"library has no segmentation.npz: .*; did you mean {tmp_path} \(the run that holds it\)"):
        load_learned(tmp_path / "library", demos, pre)


def test_load_learned_names_the_dataset_or_preprocess_option_that_differs(tmp_path):
    from lfud.apps.viz import load_learned

    demos = [Demonstration(np.zeros((31, 7)), np.ones(31), 10.0, object_poses=OBJECT_POSES, episode_index=0)]
    dataset = {"_target_": "lfud.plugins.datasets.lerobot_dataset.LeRobotDemonstrations", "root": str(tmp_path / "ds"), "episodes": None}
    preprocess = {"_target_": "lfud.preprocess.Preprocessor", "rate_hz": 10.0, "smoothing_radius": 2}
    _learn_outputs(tmp_path / "learn", demos, {"dataset": dataset, "preprocess": preprocess})
    times = [resample_times(d.duration, 10.0) for d in demos]
    pre = PreprocessedDemos(times, [np.zeros((len(t), 8)) for t in times], [np.zeros((len(t), 8)) for t in times], np.zeros(8), np.ones(8), times, DIMENSION_NAMES)
    # the same inputs (a subset of the episodes is fine)
    load_learned(tmp_path / "learn", demos, pre, {"dataset": {**dataset, "episodes": [0]}, "preprocess": preprocess})
    with pytest.raises(InputError, match=r"was learned with preprocess\.rate_hz=10\.0 \(here 20\.0\): pass the same"):
        load_learned(tmp_path / "learn", demos, pre, {"dataset": dataset, "preprocess": {**preprocess, "rate_hz": 20.0}})
    # another folder: refused if it holds another dataset, accepted if it holds a copy (a run from another clone)
    for name, episodes in (("ds", 2), ("copy", 2), ("other", 3)):
        (tmp_path / name / "meta").mkdir(parents=True)
        (tmp_path / name / "meta" / "info.json").write_text(json.dumps({"total_episodes": episodes}))
    load_learned(tmp_path / "learn", demos, pre, {"dataset": {**dataset, "root": str(tmp_path / "copy")}, "preprocess": preprocess})
    with pytest.raises(InputError, match=rf"was learned with dataset\.root='{tmp_path / 'ds'}' \(here '{tmp_path / 'other'}'\)"):
        load_learned(tmp_path / "learn", demos, pre, {"dataset": {**dataset, "root": str(tmp_path / "other")}, "preprocess": preprocess})


def test_trial_outcome_and_retargeted_goals(tmp_path, monkeypatch):
    monkeypatch.delenv("RERUN", raising=False)
    from lfud.replay import SegmentReport, TrialResult

    reports = [SegmentReport(0, 0, skill=2, label=1, frame="marker_holder", ok=True, goal=np.array([0.5, 0.2, -0.2, 0, 0, 0, 1.0])),
               SegmentReport(1, 1, skill=4, label=3, frame="robot_box", ok=False, reason="goal unreachable", goal=np.array([0.6, 0.1, -0.3, 0, 0, 0, 1.0])),
               SegmentReport(2, 2, skill=1, label=0, frame="torso", reason="not attempted: an earlier segment failed")]
    result = TrialResult("config_b", False, "segment 1 (skill 4): goal unreachable", chosen_demo=2, demo_distance=0.05, segments=reports)
    path = tmp_path / "trial.rrd"
    with RerunVisualizer(path) as viz:
        viz.log_trial(result)
        with pytest.raises(ValueError, match="a plan needs the library"):
            viz.log_trial(result, plan=object())
    _, static, cols = read_rows(path)
    assert cols["/replay/config_b/outcome"]["TextLog:text"] == [["FAILED: segment 1 (skill 4): goal unreachable (demo 2, distance 0.050 m)"]]
    assert cols["/replay/config_b/outcome"]["TextLog:level"] == [["WARN"]]
    np.testing.assert_allclose(np.array(cols["/world/replay/config_b/goals"]["Points3D:positions"][0]), [[0.5, 0.2, -0.2], [0.6, 0.1, -0.3]], atol=1e-6)
    assert cols["/world/replay/config_b/goals"]["Points3D:labels"][0] == [
        "segment 0: skill 2 (marker_holder) ok", "segment 1: skill 4 (robot_box) goal unreachable"]



class _Library:
    """What log_trial reads of a SkillLibrary: the replayed segments of a demonstration."""

    def __init__(self, segments: dict[int, list]):
        self.segments = segments

    def replayed_segments(self, demo: int) -> list:
        return self.segments[demo]


def test_trial_as_the_pipeline_logs_it_result_library_and_config(tmp_path, monkeypatch):
    """lfud-run / lfud-replay viz=rerun: a TrialResult holds no plan or execution, only the library and the
    configuration are at hand; the chosen demonstration's examples and the checkboxes are drawn beside the goals."""
    monkeypatch.delenv("RERUN", raising=False)
    from lfud.replay import SegmentReport, TrialResult
    from lfud.plugins.tasks.whiteboard_survey import WhiteboardSurvey

    task = WhiteboardSurvey()
    config = task.named_configurations()["config_a"]
    goal = np.array([0.5, 0.2, -0.2, 0, 0, 0, 1.0])
    result = TrialResult("config_a", True, "X drawn", chosen_demo=1, demo_distance=0.02,
                         segments=[SegmentReport(0, 3, skill=2, label=1, frame="marker_holder", ok=True, goal=goal)])
    example = _Example(np.arange(4) * 0.1, np.tile(goal, (4, 1)), None, 2)
    library = _Library({0: [], 1: [example, _Example(np.arange(2) * 0.1, np.tile(goal, (2, 1)), None, 5)]})
    path = tmp_path / "trial.rrd"
    with RerunVisualizer(path) as viz:
        viz.log_trial(result, library=library, config=config, trial="000_config_a", task=task)
        viz.log_trial(TrialResult("config_b", False, "no demonstration qualifies"), library=library, config=config, trial="001_config_b", task=task)
        tabs = [tab.name for tab in viz.blueprint().root_container.contents]
    _, static, cols = read_rows(path)
    assert cols["/replay/000_config_a/outcome"]["TextLog:text"] == [["success: X drawn (demo 1, distance 0.020 m)"]]
    assert len(cols["/world/replay/000_config_a/examples"]["LineStrips3D:strips"][0]) == 2
    assert cols["/world/replay/000_config_a/examples"]["LineStrips3D:labels"][0] == ["skill 2", "skill 5"]
    assert len(cols["/world/replay/000_config_a/checkboxes"]["LineStrips3D:strips"][0]) == 3
    assert "/world/replay/001_config_b/examples" not in static  # no demonstration chosen: no examples
    assert "/replay/001_config_b/outcome" in static
    # no plans or execution logged: the trial's tab is its 3-D view, without empty time-series views
    assert tabs[-2:] == ["replay 000_config_a", "replay 001_config_b"]

def test_memory_recording_and_lifecycle(learned, monkeypatch):
    monkeypatch.delenv("RERUN", raising=False)
    demos, pre, seg, assignment = learned
    viz = RerunVisualizer()  # no file, no viewer: an in-memory recording
    with viz:
        assert viz.enabled
        viz.log_demonstrations(demos, pre, seg, assignment)
        with pytest.raises(RuntimeError, match="already open"):
            viz.open()
    assert not viz.enabled
    viz.close()  # closing twice is harmless
    with pytest.raises(ValueError, match="must not contain '/'"):
        RerunVisualizer(application_id="lfud/x").open()


def test_viz_configs_name_the_visualisers_and_their_arguments():
    rerun_cfg, none_cfg = (OmegaConf.load(REPO / f"conf/viz/{n}.yaml") for n in ("rerun", "none"))
    assert rerun_cfg._target_ == "lfud.viz.RerunVisualizer" and none_cfg._target_ == "lfud.viz.NullVisualizer"
    params = set(inspect.signature(RerunVisualizer).parameters)
    assert set(rerun_cfg) - {"_target_"} <= params and set(none_cfg) == {"_target_"}
    assert OmegaConf.to_container(rerun_cfg)["path"] == "${hydra:runtime.output_dir}/lfud.rrd" and rerun_cfg.spawn is False


def test_spawning_the_viewer_without_a_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("RERUN", raising=False)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    with pytest.raises(ConfigError, match="spawning the rerun viewer needs a display"):
        RerunVisualizer(spawn=True).open()


def test_load_learned_reads_learn_json_only_up_to_a_bound(tmp_path):
    from lfud.apps.viz import load_learned
    from lfud.files import MAX_JSON_BYTES

    demos = [Demonstration(np.zeros((31, 7)), np.ones(31), 10.0, object_poses=OBJECT_POSES, episode_index=0)]
    _learn_outputs(tmp_path, demos)
    with open(tmp_path / "learn.json", "r+b") as f:  # sparse: never read
        f.truncate(MAX_JSON_BYTES + 1)
    with pytest.raises(InputError, match=rf"learn\.json is {MAX_JSON_BYTES + 1:,} bytes, more than the {MAX_JSON_BYTES:,} bytes lfud reads"):
        load_learned(tmp_path, demos, None)


def test_load_learned_reads_only_the_labels_it_shows(tmp_path):
    """segmentation.npz comes with a learn_dir a user may have been handed: arrays lfud-viz does not show are never
    decompressed, and labels declaring another length are refused from the header."""
    from test_files import add_declared_only

    from lfud.apps.viz import load_learned

    demos = [Demonstration(np.zeros((31, 7)), np.ones(31), 10.0, object_poses=OBJECT_POSES, episode_index=0)]
    _learn_outputs(tmp_path, demos)
    times = [resample_times(d.duration, 10.0) for d in demos]
    pre = PreprocessedDemos(times, [np.zeros((len(t), 8)) for t in times], [np.zeros((len(t), 8)) for t in times], np.zeros(8), np.ones(8), times, DIMENSION_NAMES)
    add_declared_only(tmp_path / "segmentation.npz", "junk", (10**6, 10**6))  # 8 TB declared
    assert load_learned(tmp_path, demos, pre)[0].labels[0].shape == (len(times[0]),)
    add_declared_only(tmp_path / "segmentation.npz", "episode_0_resampled", (10**11,), "<i8")
    with pytest.raises(ValueError, match=r"'episode_0_resampled' has 100000000000 labels but the preprocessed episode has 31 steps"):
        load_learned(tmp_path, demos, pre)


def test_a_recording_replaces_only_an_earlier_recording_and_only_when_complete(tmp_path, monkeypatch):
    """The .rrd is written under a temporary name and renamed at close: while recording (or after a kill) an
    earlier recording at the path is intact; an existing one is replaced only with overwrite, another file never."""
    monkeypatch.delenv("RERUN", raising=False)
    path = tmp_path / "lfud.rrd"
    with RerunVisualizer(path=path) as viz:
        viz._stream().log("marker", __import__("rerun").Points3D([[0.0, 0.0, 0.0]]))
    first = path.read_bytes()
    assert first.startswith(b"RRF") and not [p.name for p in tmp_path.iterdir() if p.name != "lfud.rrd"]

    with pytest.raises(OutputExistsError, match="refusing to overwrite it"):
        RerunVisualizer(path=path).open()
    viz = RerunVisualizer(path=path, overwrite=True).open()
    assert path.read_bytes() == first  # mid-recording, the earlier one is still whole
    viz.close()
    assert path.read_bytes().startswith(b"RRF") and not [p.name for p in tmp_path.iterdir() if p.name != "lfud.rrd"]

    notes = tmp_path / "notes.rrd"
    notes.write_text("my notes")
    with pytest.raises(OutputExistsError, match="is not a rerun recording; refusing to replace it even with overwrite;"):
        RerunVisualizer(path=notes, overwrite=True).open()
    assert notes.read_text() == "my notes"


def test_lfud_viz_refuses_an_existing_output_before_loading(tmp_path, monkeypatch):
    from lfud.apps.viz import visualize

    notes = tmp_path / "notes.txt"
    notes.write_text("mine")
    cfg = OmegaConf.create({"output": str(notes), "spawn": False, "overwrite": True, "learn_dir": None, "cameras": False,
                            "dataset": {"_target_": "nonexistent.Dataset"}, "preprocess": {}})
    with pytest.raises(OutputExistsError, match="not a rerun recording"):  # before the dataset (which cannot load) is read
        visualize(cfg, None)
    assert notes.read_text() == "mine"


def test_viz_imports_no_task_code():
    """What is a task's own (its drawings, its tags) comes from the task given to a call, never from an import."""
    source = (REPO / "lfud" / "viz.py").read_text()
    assert "lfud.plugins.tasks" not in source and "TaskConfiguration" not in source

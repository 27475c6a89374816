"""Conversion tools: recordings -> dataset, per-skill export, skill labels; bad input; no partial output."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from lfud.convert import export
from lfud.convert.common import ConversionError
from lfud.convert.export import export_skill_datasets
from lfud.convert.export import main as export_main
from lfud.convert.labels import main as label_main
from lfud.convert.labels import write_skill_labels
from lfud.convert.recordings import convert_recordings, joint_limit_problems, read_recording
from lfud.convert.recordings import main as convert_main
from lfud.convert.segmented import check_labels, copy_with_frame_features
from lfud.dataset import DatasetError, load_demonstrations, open_lerobot_dataset, save_demonstrations
from lfud.demonstration import Demonstration
from lfud.kinematics import kinematics_of
from lfud.robot import RobotDescription
from lfud.segmentation_file import SegmentationFileError, load_segmentation_labels, save_segmentation_labels

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "tools" / "examples" / "recordings"
PR2 = RobotDescription.load("pr2")
COLUMNS = ("timestamp", *PR2.joint_names, "gripper")
f32 = lambda x: np.asarray(x, np.float32).astype(np.float64)  # noqa: E731 - datasets store float32


def tree_digest(root: Path) -> dict[str, str]:
    """sha256 of every file under ``root``, by relative path."""
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*")) if p.is_file()}


def read_csv(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1)


def leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))  # lfud's temporary names are hidden


@pytest.fixture()
def recordings(tmp_path) -> Path:
    """A private copy of the example recordings, to damage freely."""
    folder = tmp_path / "recordings"
    folder.mkdir()
    for f in EXAMPLES.iterdir():
        (folder / f.name).write_bytes(f.read_bytes())
    return folder


@pytest.fixture(scope="module")
def converted(tmp_path_factory) -> Path:
    return convert_recordings(EXAMPLES, EXAMPLES / "objects.yaml", tmp_path_factory.mktemp("conv") / "dataset")


# ------------------------------------------------------------------------ (a) conversion


def test_examples_are_valid_and_within_limits():
    for name in ("demo1.csv", "demo2.csv"):
        rec = read_recording(EXAMPLES / name)
        assert rec.robot is PR2
        assert np.all(kinematics_of(PR2).within_limits(rec.joints))
        assert joint_limit_problems(rec) == []


def test_csv_conversion_round_trips_through_lerobot(converted):
    demos = load_demonstrations(converted)
    assert [d.config_name for d in demos] == ["config_a", "config_b"]
    assert all(d.fps == 10.0 and d.task == "pick up the marker" for d in demos)
    # demo1 is already uniform at 10 Hz: the samples go in unchanged.
    raw1 = read_csv(EXAMPLES / "demo1.csv")
    np.testing.assert_array_equal(demos[0].joint_positions, f32(raw1[:, 1:8]))
    np.testing.assert_array_equal(demos[0].gripper, f32(raw1[:, 8]))
    # demo2 has jittered timestamps: linear interpolation onto t0 + k/10 up to its last sample.
    raw2 = read_csv(EXAMPLES / "demo2.csv")
    grid = np.arange(int(np.floor(raw2[-1, 0] * 10 + 0.01)) + 1) / 10
    assert demos[1].num_steps == grid.size == 24
    expected = np.column_stack([np.interp(grid, raw2[:, 0], raw2[:, c]) for c in range(1, 9)])
    np.testing.assert_allclose(demos[1].state, expected, atol=1e-6)
    for d in demos:  # FK of the stored joints
        np.testing.assert_allclose(d.ee_pose, kinematics_of(PR2).forward(d.joint_positions), atol=2e-6)
        np.testing.assert_array_equal(d.action, d.state)
    # Shared pose for demo1; demo2 overrides marker_holder. Object order is the YAML's.
    assert list(demos[0].object_poses) == ["whiteboard", "marker_holder"] == list(demos[1].object_poses)
    np.testing.assert_allclose(demos[0].object_poses["marker_holder"], [0.6, 0.3, -0.3, 0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-7)
    np.testing.assert_allclose(demos[1].object_poses["marker_holder"], [0.58, 0.22, -0.3, 0, 0, 0, 1], atol=1e-7)
    # Converted data carries no evaluation-only ground truth.
    info = json.loads((converted / "meta" / "info.json").read_text())
    assert not any(name.startswith("eval.") for name in info["features"])


def _write_csv(path: Path, table: np.ndarray) -> Path:
    path.write_text(",".join(COLUMNS) + "\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in table) + "\n")
    return path


def _tiny_table(timestamps) -> np.ndarray:
    t = np.asarray(timestamps, dtype=np.float64)
    base = np.array([0.5, 0.3, 0.5, -1.2, 0.0, -0.8, 0.0])
    joints = base + np.outer(t, np.arange(1, 8) * 0.1)
    return np.column_stack([t, joints, np.linspace(1, 0, t.size)])


def test_resampling_by_hand_and_fps_inference(tmp_path):
    # Samples at 0, 0.1, 0.25, 0.3 s, asked for 10 Hz: frame 2 (t = 0.2) lies 2/3 of the way from 0.1 to 0.25.
    table = _tiny_table([0.0, 0.1, 0.25, 0.3])
    table[:, 8] = [1.0, 0.7, 0.1, 0.0]
    _write_csv(tmp_path / "a.csv", table)
    (tmp_path / "o.yaml").write_text("objects:\n  box: [0.5, 0, 0, 0, 0, 0, 1]\n")
    root = convert_recordings([tmp_path / "a.csv"], tmp_path / "o.yaml", tmp_path / "out", fps=10)
    (demo,) = load_demonstrations(root)
    assert demo.num_steps == 4
    expected_gripper = [1.0, 0.7, 0.7 + (2 / 3) * (0.1 - 0.7), 0.0]
    np.testing.assert_allclose(demo.gripper, expected_gripper, atol=1e-6)
    np.testing.assert_allclose(demo.joint_positions[2], table[1, 1:8] + (2 / 3) * (table[2, 1:8] - table[1, 1:8]), atol=1e-6)
    # Median step 0.05 s -> 20 Hz inferred; a 0.52 s recording gives frames up to 0.5 s.
    _write_csv(tmp_path / "b.csv", _tiny_table([0.0, 0.05, 0.1, 0.16, 0.2, 0.25, 0.3, 0.52]))
    root = convert_recordings([tmp_path / "b.csv"], tmp_path / "o.yaml", tmp_path / "out20")
    (demo,) = load_demonstrations(root)
    assert demo.fps == 20.0 and demo.num_steps == 11


@pytest.mark.parametrize("layout", ["per_joint", "joints"])
def test_npz_conversion_matches_csv(tmp_path, layout, converted):
    raw = read_csv(EXAMPLES / "demo1.csv")
    if layout == "per_joint":
        arrays = {name: raw[:, k] for k, name in enumerate(COLUMNS)}
    else:
        arrays = {"timestamp": raw[:, 0], "joints": raw[:, 1:8], "gripper": raw[:, 8], "note": np.zeros(2)}
    np.savez(tmp_path / "demo1.npz", **arrays)
    objects = _shared_objects_yaml(tmp_path)
    objects.write_text(objects.read_text() + "demonstrations:\n  demo1:\n    config_name: config_a\n")
    root = convert_recordings([tmp_path / "demo1.npz"], objects, tmp_path / "out")
    (demo,) = load_demonstrations(root)
    reference = load_demonstrations(converted, episodes=[0])[0]
    np.testing.assert_array_equal(demo.state, reference.state)
    np.testing.assert_array_equal(demo.ee_pose, reference.ee_pose)
    assert demo.config_name == "config_a"  # the YAML entry matches by stem too


def _shared_objects_yaml(folder: Path) -> Path:
    """The example objects without the per-recording entries (for recordings of other names)."""
    path = folder / "objects.yaml"
    path.write_text((EXAMPLES / "objects.yaml").read_text().split("demonstrations:")[0])
    return path


def _damage_csv(folder: Path, line: int, column: str | None, value: str | None = None, *, drop_field: bool = False) -> None:
    """Edit ``demo2.csv`` in place: 1-based ``line``; set one cell, or drop the last field."""
    path = folder / "demo2.csv"
    lines = path.read_text().splitlines()
    fields = lines[line - 1].split(",")
    if drop_field:
        fields = fields[:-1]
    else:
        fields[COLUMNS.index(column)] = value
    lines[line - 1] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")


CSV_CASES = {
    "non_numeric": (dict(line=14, column="l_elbow_flex_joint", value="abc"), "demo2.csv line 14, column 'l_elbow_flex_joint': 'abc' is not a number"),
    "nan": (dict(line=5, column="l_wrist_flex_joint", value="nan"), "demo2.csv line 5, column 'l_wrist_flex_joint': nan is not a finite number"),
    "not_increasing": (dict(line=9, column="timestamp", value="0.1"), "demo2.csv line 9: timestamp 0.1 s is not after the previous one"),
    "fields": (dict(line=7, column=None, drop_field=True), "demo2.csv line 7: 8 fields, expected 9"),
    "gripper": (dict(line=3, column="gripper", value="1.5"), "demo2.csv line 3, column 'gripper': 1.5 is outside [0, 1]"),
    "joint_limit": (dict(line=6, column="l_elbow_flex_joint", value="0.35"), "demo2.csv line 6, column 'l_elbow_flex_joint': 0.35 is outside the joint's limits [-2.3213, 0] by more than 0.02 (rad, "
                   "or m for a prismatic joint; the limits of the robot 'pr2')"),
}


@pytest.mark.parametrize("case", sorted(CSV_CASES))
def test_bad_csv_is_reported_precisely_and_nothing_is_written(recordings, tmp_path, case):
    damage, message = CSV_CASES[case]
    _damage_csv(recordings, **damage)
    before = tree_digest(recordings)
    with pytest.raises(ConversionError) as err:
        convert_recordings(recordings, recordings / "objects.yaml", tmp_path / "out")
    assert message in str(err.value)
    assert not (tmp_path / "out").exists() and leftovers(tmp_path) == []
    assert tree_digest(recordings) == before


def test_missing_column_and_missing_header(recordings, tmp_path):
    path = recordings / "demo1.csv"
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0].replace("l_elbow_flex_joint", "l_elbow_joint")] + lines[1:]) + "\n")
    with pytest.raises(ConversionError, match=r"demo1.csv line 1: missing column\(s\) \['l_elbow_flex_joint'\]"):
        convert_recordings(recordings, recordings / "objects.yaml", tmp_path / "out")
    path.write_text("\n".join(lines[1:]) + "\n")
    with pytest.raises(ConversionError, match="demo1.csv line 1: no header row"):
        convert_recordings(recordings, recordings / "objects.yaml", tmp_path / "out")


def test_every_bad_file_is_listed_at_once(recordings, tmp_path):
    _damage_csv(recordings, line=4, column="l_shoulder_pan_joint", value="x")
    (recordings / "demo1.csv").write_text("")
    with pytest.raises(ConversionError) as err:
        convert_recordings(recordings, recordings / "objects.yaml", tmp_path / "out")
    assert len(err.value.problems) == 2
    assert "demo1.csv: empty file" in err.value.problems[0] and "demo2.csv line 4" in err.value.problems[1]


def test_joint_limits_can_be_downgraded_to_a_warning(recordings, tmp_path):
    _damage_csv(recordings, line=6, column="l_elbow_flex_joint", value="0.35")
    with pytest.warns(UserWarning, match="demo2.csv line 6, column 'l_elbow_flex_joint': 0.35 is outside"):
        root = convert_recordings(recordings, recordings / "objects.yaml", tmp_path / "out", joint_limits="warn")
    assert load_demonstrations(root)[1].num_steps == 24


def test_lfuds_own_simulator_overshoot_passes_the_joint_limits_by_default(recordings, tmp_path, capsys):
    """The simulator presses the shoulder lift 2.8-5.1 mrad past its URDF stop (-0.5236 rad); 0.02 rad is allowed."""
    from lfud.convert.recordings import JOINT_LIMIT_TOLERANCE, SIMULATOR_OVERSHOOT

    assert SIMULATOR_OVERSHOOT == (0.0028, 0.0051) and JOINT_LIMIT_TOLERANCE >= 2 * SIMULATOR_OVERSHOOT[1]
    with pytest.raises(SystemExit):
        convert_main(["--help"])
    assert "lfud's own simulated PR2 recordings pass it by 2.8-5.1 mrad" in " ".join(capsys.readouterr().out.split())  # the help says what was measured
    _damage_csv(recordings, line=6, column="l_shoulder_lift_joint", value="-0.5287")  # 5.1 mrad past
    root = convert_recordings(recordings, recordings / "objects.yaml", tmp_path / "out")
    assert len(load_demonstrations(root)) == 2
    with pytest.raises(ConversionError, match=r"demo2.csv line 6, column 'l_shoulder_lift_joint': -0.5287 is outside the joint's "
                                              r"limits \[-0.5236, 1.3963\] by more than 0 \(rad"):
        convert_recordings(recordings, recordings / "objects.yaml", tmp_path / "exact", joint_limit_tolerance=0.0)
    _damage_csv(recordings, line=6, column="l_shoulder_lift_joint", value="-0.5736")  # 50 mrad past: a real problem
    with pytest.raises(ConversionError, match=r"-0.5736 is outside the joint's limits \[-0.5236, 1.3963\] by more than 0.02 \(rad"):
        convert_recordings(recordings, recordings / "objects.yaml", tmp_path / "far")
    assert convert_main([str(recordings), "--objects", str(recordings / "objects.yaml"), "--output", str(tmp_path / "cli"),
                         "--joint-limit-tolerance", "0.06"]) == 0


def test_bad_npz_is_reported(tmp_path):
    raw = read_csv(EXAMPLES / "demo1.csv")
    np.savez(tmp_path / "a.npz", timestamp=raw[:, 0], joints=raw[:, 1:7], gripper=raw[:, 8])
    with pytest.raises(ConversionError, match=r"a.npz: array 'joints' has shape \(21, 6\), expected \(T, 7\) with T = 21 \(the length of 'timestamp'\), one column per joint of the robot 'pr2'"):
        convert_recordings([tmp_path / "a.npz"], EXAMPLES / "objects.yaml", tmp_path / "out")
    np.savez(tmp_path / "b.npz", timestamp=raw[:, 0], gripper=raw[:, 8])
    with pytest.raises(ConversionError, match=r"b.npz: missing array\(s\) \['l_shoulder_pan_joint'"):
        convert_recordings([tmp_path / "b.npz"], EXAMPLES / "objects.yaml", tmp_path / "out")
    gripper = raw[:, 8].copy()
    gripper[3] = np.nan
    np.savez(tmp_path / "c.npz", timestamp=raw[:, 0], joints=raw[:, 1:8], gripper=gripper)
    with pytest.raises(ConversionError, match="c.npz sample 3, column 'gripper': nan is not a finite number"):
        convert_recordings([tmp_path / "c.npz"], EXAMPLES / "objects.yaml", tmp_path / "out")



def test_npz_recordings_and_labels_are_read_only_as_far_as_the_format_declares(tmp_path):
    """Arrays the format does not name are never decompressed; a declared size over the bound is refused from the header."""
    from test_files import add_declared_only

    raw = read_csv(EXAMPLES / "demo1.csv")
    path = tmp_path / "demo1.npz"
    np.savez_compressed(path, timestamp=raw[:, 0], joints=raw[:, 1:8], gripper=raw[:, 8])
    add_declared_only(path, "camera", (10**6, 10**6))  # the user's own extra array, declaring 8 TB
    objects = _shared_objects_yaml(tmp_path)
    root = convert_recordings([path], objects, tmp_path / "out")
    assert load_demonstrations(root)[0].num_steps > 0
    for name in ("timestamp", "joints", "gripper"):  # T = 2e8 samples: 1.6 GB of timestamps alone
        add_declared_only(path, name, (2 * 10**8, 7) if name == "joints" else (2 * 10**8,))
    with pytest.raises(ConversionError, match=r"demo1\.npz: array '\w+' declares shape \(200000000,( 7)?\) of float64 \([\d,]+ bytes\), more than"):
        convert_recordings([path], objects, tmp_path / "out2")
    labels = save_segmentation_labels(tmp_path / "segmentation.npz", dict(enumerate(LABELS)), skill_names=SKILLS)
    add_declared_only(labels, "log_likelihood_traces", (10**6, 10**6))
    assert len(load_segmentation_labels(labels, [0, 1]).labels) == len(LABELS)
    add_declared_only(labels, "episode_1", (2 * 10**8,), "<i8")
    with pytest.raises(SegmentationFileError, match=r"segmentation\.npz: array 'episode_1' declares shape \(200000000,\) of int64"):
        load_segmentation_labels(labels, [0, 1])

YAML_CASES = {
    "six_numbers": ("objects:\n  box: [0.5, 0, 0, 0, 0, 1]\n", "objects: box: expected 7 numbers [x, y, z, qx, qy, qz, qw], got 6 values"),
    "not_numbers": ("objects:\n  box: [0.5, 0, zero, 0, 0, 0, 1]\n", "objects: box: expected 7 finite numbers [x, y, z, qx, qy, qz, qw], got non-numbers ['zero']"),
    "non_unit": ("objects:\n  box: [0.5, 0, 0, 0, 0, 0.5, 1]\n", "objects: box: quaternion (qx, qy, qz, qw) = (0.0, 0.0, 0.5, 1.0) has norm 1.11803, expected a unit quaternion"),
    "inconsistent": (
        "objects:\n  box: [0.5, 0, 0, 0, 0, 0, 1]\ndemonstrations:\n  demo2.csv:\n    objects:\n      lid: [0.5, 0, 0, 0, 0, 0, 1]\n",
        "objects inconsistent across demonstrations: demo2.csv has ['box', 'lid'], demo1.csv has ['box']",
    ),
    "unknown_recording": ("objects:\n  box: [0.5, 0, 0, 0, 0, 0, 1]\ndemonstrations:\n  demo3.csv: {config_name: c}\n", "demonstrations: demo3.csv: no such recording among the inputs"),
    "typo_key": ("object:\n  box: [0.5, 0, 0, 0, 0, 0, 1]\n", "unknown key(s) ['object']"),
    "syntax": ("objects:\n  box: [0.5, 0, 0\n", "objects.yaml line 3, column 1: not valid YAML"),
    "no_objects": ("task: t\n", "demo1.csv has no object poses"),
}


@pytest.mark.parametrize("case", sorted(YAML_CASES))
def test_bad_object_yaml_is_reported(recordings, tmp_path, case):
    text, message = YAML_CASES[case]
    (recordings / "objects.yaml").write_text(text)
    with pytest.raises(ConversionError) as err:
        convert_recordings(recordings, recordings / "objects.yaml", tmp_path / "out")
    assert message in str(err.value)
    assert not (tmp_path / "out").exists()


def test_interrupted_conversion_leaves_nothing_and_keeps_old_output(recordings, tmp_path, monkeypatch):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    before = tree_digest(recordings)
    real_save_episode = LeRobotDataset.save_episode
    calls = []

    def fail_on_second_episode(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("simulated crash while writing")
        return real_save_episode(self, *args, **kwargs)

    monkeypatch.setattr(LeRobotDataset, "save_episode", fail_on_second_episode)
    with pytest.raises(RuntimeError, match="simulated crash"):
        convert_recordings(recordings, recordings / "objects.yaml", tmp_path / "out")
    assert not (tmp_path / "out").exists() and leftovers(tmp_path) == []
    assert tree_digest(recordings) == before
    # With overwrite=True an existing dataset survives a failed replacement untouched.
    monkeypatch.setattr(LeRobotDataset, "save_episode", real_save_episode)
    root = convert_recordings(recordings, recordings / "objects.yaml", tmp_path / "out")
    old = tree_digest(root)
    calls.clear()
    monkeypatch.setattr(LeRobotDataset, "save_episode", fail_on_second_episode)
    with pytest.raises(RuntimeError, match="simulated crash"):
        convert_recordings(recordings, recordings / "objects.yaml", root, overwrite=True)
    assert tree_digest(root) == old and leftovers(tmp_path) == []


def test_refuses_to_clobber_output_or_input(recordings, tmp_path, converted):
    with pytest.raises(FileExistsError, match="already exists"):
        convert_recordings(recordings, recordings / "objects.yaml", converted)
    with pytest.raises(ConversionError, match="overlaps the input"):
        convert_recordings(recordings, recordings / "objects.yaml", recordings, overwrite=True)
    with pytest.raises(ConversionError, match="fps must be a positive integer"):
        convert_recordings(recordings, recordings / "objects.yaml", tmp_path / "out", fps=0)
    _write_csv(tmp_path / "short.csv", _tiny_table([0.0, 0.05]))
    with pytest.raises(ConversionError, match="short.csv: lasts 0.05 s, less than one frame period at 10 Hz"):
        convert_recordings([tmp_path / "short.csv"], _shared_objects_yaml(tmp_path), tmp_path / "out", fps=10)


# ------------------------------------------------------------------------ robots other than the PR2

SAWYER_HOME = np.array([0.0, -0.6, 0.0, 1.4, 0.0, 0.8, 0.0])  # rad; the description's home


def _robot_csv(path: Path, joints: Sequence[str], q: np.ndarray, t: np.ndarray) -> Path:
    """A CSV recording with columns timestamp, ``joints``, gripper (the gripper closing over the take)."""
    table = np.column_stack([t, q, np.linspace(1, 0, t.size)])
    path.write_text(",".join(("timestamp", *joints, "gripper")) + "\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in table) + "\n")
    return path


def _dataset_info(root: Path) -> dict:
    return json.loads((root / "meta" / "info.json").read_text())


def test_sawyer_recordings_convert_with_its_joints_limits_and_kinematics(tmp_path, capsys):
    """The Sawyer's recordings: its joint columns (a CSV and an NPZ ``joints (T, 7)``), its limits, its FK, its name in the dataset."""
    sawyer = RobotDescription.load("sawyer")
    assert sawyer.joint_names == SAWYER_JOINTS
    folder = tmp_path / "rec"
    folder.mkdir()
    t = np.arange(15) / 10
    q = SAWYER_HOME + np.outer(t, [0.2, -0.3, 0.2, -0.3, 0.2, -0.2, 0.3])  # rad/s, inside the limits
    _robot_csv(folder / "take1.csv", SAWYER_JOINTS, q, t)
    np.savez(folder / "take2.npz", timestamp=t, joints=q[::-1], gripper=np.linspace(0, 1, t.size))
    objects = folder / "objects.yaml"
    objects.write_text("task: push the puck\nobjects:\n  puck: [0.0, 0.6, 0.02, 0, 0, 0, 1]\n")
    root = convert_recordings(folder, objects, tmp_path / "out", robot="sawyer")
    info = _dataset_info(root)
    assert info["robot_type"] == "sawyer"
    assert info["features"]["observation.state"]["names"] == [*SAWYER_JOINTS, "gripper"] == info["features"]["action"]["names"]
    demos = load_demonstrations(root)
    assert [d.robot for d in demos] == ["sawyer", "sawyer"] and all(d.joint_names == SAWYER_JOINTS for d in demos)
    np.testing.assert_allclose(demos[0].joint_positions, q, atol=1e-6)
    np.testing.assert_allclose(demos[1].joint_positions, q[::-1], atol=1e-6)
    for d in demos:  # the Sawyer's forward kinematics, not the PR2's
        np.testing.assert_allclose(d.ee_pose, kinematics_of(sawyer).forward(d.joint_positions), atol=2e-6)
        assert not np.allclose(d.ee_pose[:, :3], kinematics_of(PR2).forward(d.joint_positions)[:, :3], atol=0.05)
    # The Sawyer's limits: right_j1 lies in [-3.8, -0.5]; 0.0 is fine for the PR2's shoulder lift but not here.
    bad = q.copy()
    bad[4, 1] = 0.0
    _robot_csv(folder / "take1.csv", SAWYER_JOINTS, bad, t)
    with pytest.raises(ConversionError, match=r"take1.csv line 6, column 'right_j1': 0 is outside the joint's limits \[-3.8, -0.5\] by more "
                                              r"than 0.02 \(rad, or m for a prismatic joint; the limits of the robot 'sawyer'\)"):
        convert_recordings(folder, objects, tmp_path / "bad", robot="sawyer")
    # Without --robot the recordings are taken for the PR2's: the columns are missing, and the tool says whose they are.
    _robot_csv(folder / "take1.csv", SAWYER_JOINTS, q, t)
    status = convert_main([str(folder / "take1.csv"), "--objects", str(objects), "--output", str(tmp_path / "as_pr2")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and not (tmp_path / "as_pr2").exists()
    assert "take1.csv line 1: missing column(s) ['l_shoulder_pan_joint'" in err[0] and "the joints of the robot 'pr2'" in err[0]
    assert "it has the joints of the robot 'sawyer': convert it with robot='sawyer' / --robot sawyer" in err[0]
    assert convert_main([str(folder), "--objects", str(objects), "--output", str(tmp_path / "cli"), "--robot", "sawyer"]) == 0
    assert _dataset_info(tmp_path / "cli")["robot_type"] == "sawyer"


#: A planar arm of three revolute joints about z (links 0.3, 0.25, then a 0.1 m tool), its base 0.1 m below the first joint.
PLANAR_URDF = """<?xml version="1.0"?>
<robot name="planar3">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="tool"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" velocity="2.0" effort="10"/></joint>
  <joint name="elbow" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" velocity="2.0" effort="10"/></joint>
  <joint name="wrist" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.25 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" velocity="3.0" effort="10"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="l3"/><child link="tool"/><origin xyz="0.1 0 0"/></joint>
</robot>
"""
PLANAR_JOINTS = ("shoulder", "elbow", "wrist")


def _planar_description(folder: Path, **changes: str) -> Path:
    """A description .yaml of the planar arm (its URDF beside it); ``changes`` replace its top-level values."""
    folder.mkdir(exist_ok=True)
    (folder / "planar3.urdf").write_text(PLANAR_URDF)
    entries = {"name": "planar3", "source": "{format: urdf, file: planar3.urdf}", "base_link": "base", "tool_link": "tool",
               "joints": "[shoulder, elbow, wrist]", "home": "[0.0, 0.5, -0.5]"} | changes
    path = folder / "planar3.yaml"
    path.write_text("".join(f"{key}: {value}\n" for key, value in entries.items()))
    return path


def test_a_robot_of_ones_own_description_file_converts(tmp_path, capsys):
    """``--robot path/to/description.yaml``: a three-joint arm no one shipped; its columns, limits and kinematics are the file's."""
    description = _planar_description(tmp_path / "robot")
    folder = tmp_path / "rec"
    folder.mkdir()
    t = np.arange(11) / 10
    q = np.column_stack([np.linspace(-1, 1, t.size), np.linspace(0.5, -0.5, t.size), np.linspace(0, 1, t.size)])
    _robot_csv(folder / "a.csv", PLANAR_JOINTS, q, t)
    np.savez(folder / "b.npz", timestamp=t, gripper=np.ones(t.size), **{j: q[:, k] for k, j in enumerate(PLANAR_JOINTS)})
    objects = folder / "objects.yaml"
    objects.write_text("objects:\n  peg: [0.5, 0.1, 0.1, 0, 0, 0, 1]\n")
    assert convert_main([str(folder), "--objects", str(objects), "--output", str(tmp_path / "out"), "--robot", str(description)]) == 0
    info = _dataset_info(tmp_path / "out")
    assert info["robot_type"] == "planar3" and info["features"]["observation.state"]["names"] == [*PLANAR_JOINTS, "gripper"]
    demos = load_demonstrations(tmp_path / "out")
    assert all(d.robot == "planar3" and d.joint_names == PLANAR_JOINTS and d.joint_positions.shape == (11, 3) for d in demos)
    for d in demos:  # planar forward kinematics by hand: the tool turns by q1 + q2 + q3 about z, 0.1 m above the base
        c = np.cumsum(d.joint_positions, axis=1)
        x = 0.3 * np.cos(c[:, 0]) + 0.25 * np.cos(c[:, 1]) + 0.1 * np.cos(c[:, 2])
        y = 0.3 * np.sin(c[:, 0]) + 0.25 * np.sin(c[:, 1]) + 0.1 * np.sin(c[:, 2])
        np.testing.assert_allclose(d.ee_pose[:, :3], np.column_stack([x, y, np.full_like(x, 0.1)]), atol=1e-6)
        half = c[:, 2] / 2  # |q1 + q2 + q3| < pi here, so w = cos(half) > 0 as lfud's quaternions have it
        np.testing.assert_allclose(d.ee_pose[:, 3:], np.column_stack([0 * half, 0 * half, np.sin(half), np.cos(half)]), atol=1e-6)
    # The file's limits (wrist in [-1.5, 1.5]) and its width: a (T, 7) 'joints' array is another robot's.
    q[3, 2] = 1.6
    _robot_csv(folder / "a.csv", PLANAR_JOINTS, q, t)
    np.savez(folder / "b.npz", timestamp=t, gripper=np.ones(t.size), joints=np.zeros((t.size, 7)))
    with pytest.raises(ConversionError) as err:
        convert_recordings(folder, objects, tmp_path / "bad", robot=description)
    assert err.value.problems == [
        f"{folder / 'b.npz'}: array 'joints' has shape (11, 7), expected (T, 3) with T = 11 (the length of 'timestamp'), one column per joint of the robot 'planar3'",
    ]
    (folder / "b.npz").unlink()
    with pytest.raises(ConversionError, match=r"a.csv line 5, column 'wrist': 1.6 is outside the joint's limits \[-1.5, 1.5\].*the limits of the robot 'planar3'"):
        convert_recordings(folder, objects, tmp_path / "bad", robot=description)
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("case", ["unknown_name", "missing_file", "bad_link", "clashing_joint"])
def test_a_robot_that_cannot_be_used_is_one_line_before_anything_is_read(recordings, tmp_path, capsys, case):
    if case == "unknown_name":
        robot, message = "pr3", "lfud-convert: error: robot: unknown robot description 'pr3'; available: ['pr2', 'sawyer'] (or give the path of a description .yaml)"
    elif case == "missing_file":
        robot, message = str(tmp_path / "nowhere.yaml"), f"lfud-convert: error: robot: robot description file {tmp_path / 'nowhere.yaml'} does not exist"
    elif case == "bad_link":
        robot = str(_planar_description(tmp_path / "robot", tool_link="hand"))
        message = f"lfud-convert: error: robot 'planar3' ({robot}): its kinematics cannot be built from {tmp_path / 'robot' / 'planar3.urdf'}: "
    else:
        (tmp_path / "robot").mkdir()
        urdf = PLANAR_URDF.replace('joint name="wrist"', 'joint name="gripper"')
        robot = str(_planar_description(tmp_path / "robot", joints="[shoulder, elbow, gripper]"))
        (tmp_path / "robot" / "planar3.urdf").write_text(urdf)
        message = (f"lfud-convert: error: robot 'planar3' ({robot}): joint(s) ['gripper'] are named like a recording's other columns "
                   "('timestamp', 'gripper', the NPZ array 'joints'); rename them in the description")
    status = convert_main([str(recordings), "--objects", str(recordings / "objects.yaml"), "--output", str(tmp_path / "out"), "--robot", robot])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1
    if case == "bad_link":  # the cause is pytorch-kinematics' (a KeyError naming the link, as of 0.10.0)
        assert err[0].startswith(message) and "'hand'" in err[0]
    else:
        assert err == [message]
    assert not (tmp_path / "out").exists()
    with pytest.raises(ConversionError):
        read_recording(recordings / "demo1.csv", robot)


def test_help_names_the_robot_option():
    from lfud.robot import available_robots

    done = subprocess.run([str(Path(sys.executable).parent / "lfud-convert"), "--help"], capture_output=True, text=True, timeout=60)
    text = " ".join(done.stdout.split())
    assert "--robot NAME_OR_PATH" in text and f"a shipped robot description ({', '.join(available_robots())})" in text
    assert "default: pr2" in text and "PR2's left arm" not in text


# ------------------------------------------------------------------------ (b), (c) segmented datasets

OBJECTS = ("box", "lid")
LABELS = [np.array([0, 0, 0, 1, 1, 2, 2, 2, 2]), np.array([1, 1, 0, 0, 0, 0, 2])]
SKILLS = ["reach", "grasp box", "place"]


def _pose(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return np.concatenate([rng.uniform(-1, 1, 3), q / np.linalg.norm(q)])


#: The segmented dataset's robot: not the PR2, and with end-effector actions, which the exported skills keep.
SEGMENTED_ROBOT = "sawyer"
SAWYER_JOINTS = tuple(f"right_j{k}" for k in range(7))
EE_ACTIONS = ("x", "y", "z", "qx", "qy", "qz", "qw", "gripper")


@pytest.fixture(scope="module")
def segmented(tmp_path_factory) -> tuple[Path, list[Demonstration]]:
    """A small Sawyer dataset with ground truth and a camera image: 2 episodes of 9 and 7 frames at 10 Hz."""
    rng = np.random.default_rng(3)
    demos = []
    for k, lab in enumerate(LABELS):
        T = lab.size
        q = rng.uniform(-0.5, 0, size=(T, 7))
        demos.append(Demonstration(
            joint_positions=q, gripper=rng.uniform(0, 1, T), fps=10.0,
            object_poses={o: _pose(rng) for o in OBJECTS}, true_object_poses={o: _pose(rng) for o in OBJECTS},
            ee_pose=np.stack([_pose(rng) for _ in range(T)]), action=rng.normal(size=(T, 8)),
            task="stack", config_name=f"config_{k}", true_phase=lab, phase_names=["p0", "p1", "p2"],
            camera={"rgb": rng.integers(0, 255, (4, 5, 3), dtype=np.uint8)} if k == 0 else {},
            robot=SEGMENTED_ROBOT, joint_names=SAWYER_JOINTS, action_names=EE_ACTIONS,
        ))
    root = save_demonstrations(demos, tmp_path_factory.mktemp("seg") / "source")
    return root, load_demonstrations(root)


def test_export_gives_one_episode_per_segment_with_the_right_frames(segmented, tmp_path):
    source, demos = segmented
    before = tree_digest(source)
    paths = export_skill_datasets(source, LABELS, tmp_path / "skills", skill_names=SKILLS)
    assert tree_digest(source) == before
    assert [p.name for p in paths] == ["reach", "grasp_box", "place"]
    assert sorted(p.name for p in (tmp_path / "skills").iterdir()) == ["grasp_box", "lfud_export.json", "place", "reach"] and leftovers(tmp_path) == []
    # Segments (episode, start, end) by label, in source order.
    expected = {0: [(0, 0, 3), (1, 2, 6)], 1: [(0, 3, 5), (1, 0, 2)], 2: [(0, 5, 9), (1, 6, 7)]}
    for label, path in enumerate(paths):
        assert json.loads((path / "meta" / "info.json").read_text())["robot_type"] == SEGMENTED_ROBOT  # the source's, whatever it is
        exported = load_demonstrations(path)
        assert len(exported) == len(expected[label])
        table = open_lerobot_dataset(path).hf_dataset.with_format("numpy")[:]
        for k, (e, start, end) in enumerate(expected[label]):
            got, src = exported[k], demos[e]
            assert got.task == SKILLS[label] and got.config_name == src.config_name and got.fps == src.fps
            assert (got.robot, got.joint_names, got.action_names) == (SEGMENTED_ROBOT, SAWYER_JOINTS, EE_ACTIONS)
            np.testing.assert_array_equal(got.state, src.state[start:end])
            np.testing.assert_array_equal(got.ee_pose, src.ee_pose[start:end])
            np.testing.assert_array_equal(got.action, src.action[start:end])
            np.testing.assert_array_equal(got.true_phase, src.true_phase[start:end])
            for o in OBJECTS:
                np.testing.assert_array_equal(got.object_poses[o], src.object_poses[o])
            assert got.camera == {}
            rows = table["episode_index"] == k
            np.testing.assert_array_equal(table["segment.source_episode"][rows], np.full(end - start, e))
            np.testing.assert_array_equal(table["segment.source_start_frame"][rows], np.full(end - start, start))


def test_export_is_all_or_nothing(segmented, tmp_path, monkeypatch):
    source, _ = segmented
    real = export.copy_with_frame_features
    calls = []

    def fail_on_third_skill(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("simulated crash")
        return real(*args, **kwargs)

    monkeypatch.setattr(export, "copy_with_frame_features", fail_on_third_skill)
    with pytest.raises(RuntimeError, match="simulated crash"):
        export_skill_datasets(source, LABELS, tmp_path / "skills")
    assert list(tmp_path.iterdir()) == []


def test_export_of_a_source_that_does_not_name_its_robot_is_one_line(segmented, tmp_path, capsys):
    """The skill datasets' schema follows the robot; a source without robot_type (hand-edited, or another tool's) is refused up front."""
    source, _ = segmented
    unnamed = tmp_path / "unnamed"
    shutil.copytree(source, unnamed)
    info = _dataset_info(unnamed)
    info["robot_type"] = None
    (unnamed / "meta" / "info.json").write_text(json.dumps(info, indent=4))
    assert load_demonstrations(unnamed)[0].robot == ""
    labels = save_segmentation_labels(tmp_path / "segmentation.npz", dict(enumerate(LABELS)), skill_names=SKILLS)
    status = export_main([str(unnamed), "--labels", str(labels), "--output", str(tmp_path / "skills")])
    assert status == 2 and capsys.readouterr().err.strip().splitlines() == [
        f"lfud-export-skills: error: source dataset {unnamed} does not name its robot (info.json robot_type), which the skill datasets' schema follows"]
    assert not (tmp_path / "skills").exists()


def test_export_leaves_out_short_segments(segmented, tmp_path):
    source, _ = segmented
    paths = export_skill_datasets(source, LABELS, tmp_path / "skills", skill_names=SKILLS, min_segment_frames=3)
    assert [p.name for p in paths] == ["reach", "place"]  # both "grasp box" segments have 2 frames
    assert [d.num_steps for d in load_demonstrations(paths[1])] == [4]  # place: (0, 5..9) kept, (1, 6..7) dropped


def test_skill_labels_resolve_per_frame_as_skill_index_and_subtask(segmented, tmp_path):
    from lerobot.datasets.language_render import active_at

    source, demos = segmented
    before = tree_digest(source)
    out = write_skill_labels(source, LABELS, tmp_path / "labelled", skill_names=SKILLS)
    assert tree_digest(source) == before and leftovers(tmp_path) == []
    ds = open_lerobot_dataset(out)
    assert ds.meta.has_language_columns
    for i in range(ds.num_frames):
        item = ds[i]
        e, f = int(item["episode_index"]), int(item["frame_index"])
        assert int(item["skill_index"]) == LABELS[e][f]
        row = active_at(float(item["timestamp"]), persistent=item["language_persistent"], style="subtask")
        assert row is not None and row["content"] == SKILLS[LABELS[e][f]]
    # One subtask row per segment, at the segment's first frame.
    assert [(r["content"], r["timestamp"]) for r in ds[0]["language_persistent"]] == [("reach", 0.0), ("grasp box", pytest.approx(0.3)), ("place", pytest.approx(0.5))]
    # Still an lfud dataset with the same data, sidecar included (camera, phase names).
    back = load_demonstrations(out)
    for got, src in zip(back, demos):
        np.testing.assert_array_equal(got.state, src.state)
        np.testing.assert_array_equal(got.ee_pose, src.ee_pose)
        assert got.phase_names == ["p0", "p1", "p2"]
        assert (got.robot, got.joint_names, got.action_names) == (SEGMENTED_ROBOT, SAWYER_JOINTS, EE_ACTIONS)
    np.testing.assert_array_equal(back[0].camera["rgb"], demos[0].camera["rgb"])
    assert json.loads((out / "meta/lfud/skills.json").read_text()) == {"skill_names": SKILLS}
    # Relabelling a labelled dataset replaces the labels (its source untouched too).
    labelled = tree_digest(out)
    relabels = [np.zeros(9, dtype=int), np.ones(7, dtype=int)]
    again = write_skill_labels(out, relabels, tmp_path / "relabelled")
    assert tree_digest(out) == labelled
    ds = open_lerobot_dataset(again)
    assert [int(ds[i]["skill_index"]) for i in (0, 8, 9, 15)] == [0, 0, 1, 1]
    assert [r["content"] for r in ds[9]["language_persistent"]] == ["skill_1"]


def test_a_sidecar_link_out_of_the_dataset_is_not_copied_into_the_labelled_copy(segmented, tmp_path):
    source = tmp_path / "source"
    shutil.copytree(segmented[0], source)
    (tmp_path / "secret.txt").write_text("the user's")
    os.symlink(tmp_path / "secret.txt", source / "meta" / "lfud" / "notes.txt")
    # the dataset's own link check (read_info) refuses it before the sidecar copy would
    with pytest.raises(DatasetError, match=r"dataset .*source: an entry of the dataset is 'meta/lfud/notes\.txt', which leads outside .* symbolic link"):
        write_skill_labels(source, LABELS, tmp_path / "labelled", skill_names=SKILLS)
    assert not (tmp_path / "labelled").exists()


def test_relabelling_works_in_a_temporary_that_the_next_write_removes(segmented, tmp_path, monkeypatch):
    """The first pass of a relabelling (dropping the old labels) writes a whole copy; a kill during it must leave a
    temporary of lfud's naming, which remove_stale_temporaries clears, not a hidden ``.stripped-*`` nothing removes."""
    from lerobot.datasets import dataset_tools

    passes = []

    def killed(dataset, *, output_dir, **kwargs):
        passes.append(Path(output_dir))
        raise KeyboardInterrupt("killed in the first pass")

    monkeypatch.setattr(dataset_tools, "modify_features", killed)
    with pytest.raises(KeyboardInterrupt):
        copy_with_frame_features(segmented[0], tmp_path / "copy", {"skill_index": LABELS}, replace=["skill_index"])
    assert passes[0].parent.parent == tmp_path and passes[0].parent.name.startswith(f".copy.lfud-partial-{os.getpid()}-")
    assert leftovers(tmp_path) == []


def test_labels_must_match_the_episodes(segmented, tmp_path):
    source, _ = segmented
    with pytest.raises(ConversionError, match=r"episode 1: labels have shape \(5,\), expected \(7,\)"):
        write_skill_labels(source, [LABELS[0], np.zeros(5, dtype=int)], tmp_path / "x")
    with pytest.raises(ConversionError, match="labels given for 1 episodes, but the dataset has 2 episodes"):
        export_skill_datasets(source, LABELS[:1], tmp_path / "x")
    with pytest.raises(ConversionError, match="episode 0: labels have dtype float64, expected integers"):
        check_labels([np.zeros(3)], [3])
    with pytest.raises(ConversionError, match="2 skill names for labels up to 2"):
        check_labels(LABELS, [9, 7], ["a", "b"])
    with pytest.raises(ConversionError, match="episode 0: label -1 at frame 1 is negative"):
        check_labels([np.array([0, -1])], [2])
    assert not (tmp_path / "x").exists()


def test_segmentation_file_round_trip_and_errors(tmp_path):
    path = save_segmentation_labels(tmp_path / "segmentation.npz", dict(enumerate(LABELS)), skill_names=SKILLS)
    read = load_segmentation_labels(path, [0, 1])
    assert read.skill_names == SKILLS and all(np.array_equal(a, b) for a, b in zip(read.labels, LABELS))
    np.savez(tmp_path / "gap.npz", episode_0=LABELS[0], episode_2=LABELS[1])
    with pytest.raises(SegmentationFileError, match=r"gap\.npz has no 'episode_1': episode\(s\) 1 were not in the run that wrote it \(it has 'episode_0', 'episode_2'\)"):
        load_segmentation_labels(tmp_path / "gap.npz", [0, 1])
    np.savez(tmp_path / "none.npz", labels=LABELS[0])
    with pytest.raises(SegmentationFileError, match="has no 'episode_0', 'episode_1': .*it has no episode_<e> arrays"):
        load_segmentation_labels(tmp_path / "none.npz", [0, 1])
    np.savez(tmp_path / "many.npz", **{f"episode_{k}": LABELS[0] for k in range(412)})  # a long listing is cut short
    with pytest.raises(SegmentationFileError, match=r"labels episode\(s\) 2, 3, .*, 11 and 400 more, which the dataset does not have \(it has 2: 0, 1\)"):
        load_segmentation_labels(tmp_path / "many.npz", [0, 1], only_these=True)
    assert len(load_segmentation_labels(tmp_path / "many.npz", [0, 1]).labels) == 2  # lfud-viz shows some of a run's episodes
    np.savez(tmp_path / "float.npz", episode_0=LABELS[0] + 0.5)
    with pytest.raises(SegmentationFileError, match=r"float\.npz: array 'episode_0' has dtype float64, expected integer labels"):
        load_segmentation_labels(tmp_path / "float.npz", [0])
    np.savez(tmp_path / "names.npz", episode_0=LABELS[0], skill_names=np.arange(3))
    with pytest.raises(SegmentationFileError, match="'skill_names' must be a 1-D string array, got dtype int64"):
        load_segmentation_labels(tmp_path / "names.npz", [0])
    with pytest.raises(FileNotFoundError, match="nowhere.npz: no such labels file"):
        load_segmentation_labels(tmp_path / "nowhere.npz", [0])


def test_the_labels_of_an_lfud_learn_run_are_read_by_episode_index(tmp_path):
    """Issue 17: one segmentation.npz format, keyed by the dataset's episode index, for lfud-learn, the conversion tools and
    lfud-viz. A file as lfud-learn wrote it before (np.savez_compressed of its own arrays) reads as it did; a run on some
    episodes, in any order, holds theirs."""
    resampled = [np.array([0, 1, 1]), np.array([2, 2])]
    np.savez_compressed(tmp_path / "old.npz", episode_3=LABELS[0], episode_3_resampled=resampled[0], episode_1=LABELS[1],
                        episode_1_resampled=resampled[1], log_likelihood_traces=np.arange(6.0).reshape(2, 3), chosen_chain=np.asarray(1))
    written = save_segmentation_labels(tmp_path / "new.npz", {3: LABELS[0], 1: LABELS[1]}, resampled={3: resampled[0], 1: resampled[1]},
                                       diagnostics={"log_likelihood_traces": np.arange(6.0).reshape(2, 3), "chosen_chain": 1})
    for path in (tmp_path / "old.npz", written):
        with np.load(path) as npz:
            assert sorted(npz) == sorted(["episode_3", "episode_3_resampled", "episode_1", "episode_1_resampled", "log_likelihood_traces", "chosen_chain"])
        read = load_segmentation_labels(path, [1, 3])
        assert [lab.tolist() for lab in read.labels] == [LABELS[1].tolist(), LABELS[0].tolist()] and read.diagnostics == {}
        read = load_segmentation_labels(path, [3], resampled=True, lengths=[3], diagnostics=True)
        assert read.labels[0].tolist() == [0, 1, 1] and read.labels[0].dtype == np.int64 and read.diagnostics["chosen_chain"] == 1
        assert read.diagnostics["log_likelihood_traces"].shape == (2, 3) and read.skill_names is None
        with pytest.raises(SegmentationFileError, match=r"'episode_3_resampled' has 3 labels but the preprocessed episode has 4 steps: use the preprocess"):
            load_segmentation_labels(path, [3], resampled=True, lengths=[4])
        with pytest.raises(SegmentationFileError, match=r"'episode_3' has 9 labels but the dataset's episode 3 has 8 frames"):
            load_segmentation_labels(path, [3], lengths=[8])
    with pytest.raises(ValueError, match=r"unknown segmentation diagnostics \['chosen_sweep'\]"):
        save_segmentation_labels(tmp_path / "x.npz", {0: LABELS[0]}, diagnostics={"chosen_sweep": 3})
    assert not (tmp_path / "x.npz").exists()


def test_labels_for_other_episodes_than_the_datasets_are_refused(segmented, tmp_path, capsys):
    """The tools label every episode of a dataset by its episode_index: a run on some of them, or labels of the dataset before
    lerobot's delete_episodes renumbered the episodes it kept (0..K-1 again), are refused in one line, naming the arrays."""
    from lerobot.datasets.dataset_tools import delete_episodes

    source, _ = segmented
    labels = save_segmentation_labels(tmp_path / "segmentation.npz", dict(enumerate(LABELS)), skill_names=SKILLS)
    deleted = tmp_path / "deleted"
    delete_episodes(open_lerobot_dataset(source), [0], output_dir=deleted)
    assert open_lerobot_dataset(deleted).meta.episodes["episode_index"] == [0]  # what was episode 1
    subset = save_segmentation_labels(tmp_path / "subset.npz", {1: LABELS[1]})  # lfud-learn dataset.episodes=[1]
    for main in (label_main, export_main):
        capsys.readouterr()
        assert main([str(deleted), "--labels", str(labels), "--output", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].endswith("segmentation.npz labels episode(s) 1, which the dataset does not have (it has 1: 0): "
                                                  "the labels must come from a run on this dataset, as it is now"), err
        assert main([str(source), "--labels", str(subset), "--output", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "subset.npz has no 'episode_0': episode(s) 0 were not in the run that wrote it (it has 'episode_1')" in err[0], err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------ command lines


def test_cli_user_error_is_one_line_with_status_2(recordings, tmp_path, capsys):
    _damage_csv(recordings, line=14, column="l_elbow_flex_joint", value="abc")
    status = convert_main([str(recordings), "--objects", str(recordings / "objects.yaml"), "--output", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1
    assert err[0].startswith("lfud-convert: error: ") and "demo2.csv line 14, column 'l_elbow_flex_joint': 'abc' is not a number" in err[0]
    assert not (tmp_path / "out").exists()


def test_clis_export_and_label_from_a_segmentation_file(segmented, tmp_path, capsys):
    source, _ = segmented
    labels = save_segmentation_labels(tmp_path / "segmentation.npz", dict(enumerate(LABELS)), skill_names=SKILLS)
    assert export_main([str(source), "--labels", str(labels), "--output", str(tmp_path / "skills")]) == 0
    assert sorted(p.name for p in (tmp_path / "skills").iterdir()) == ["grasp_box", "lfud_export.json", "place", "reach"]
    assert label_main([str(source), "--labels", str(labels), "--output", str(tmp_path / "labelled")]) == 0
    assert (tmp_path / "labelled" / "meta/lfud/skills.json").is_file()
    capsys.readouterr()
    assert label_main([str(source), "--labels", str(labels), "--output", str(tmp_path / "labelled")]) == 2
    assert "already exists" in capsys.readouterr().err


@pytest.mark.parametrize("script", ["lfud-convert", "lfud-export-skills", "lfud-label-dataset"])
def test_console_scripts_run(script):
    done = subprocess.run([str(Path(sys.executable).parent / script), "--help"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "usage:" in done.stdout


def test_one_recording_in_two_formats_is_refused(recordings, tmp_path):
    """``demo1.csv`` beside ``demo1.npz`` is most likely one demonstration exported twice (two episodes would weigh it double)."""
    from lfud.convert.recordings import recording_files

    table = np.loadtxt(recordings / "demo1.csv", delimiter=",", skiprows=1)
    np.savez(recordings / "demo1.npz", **{name: table[:, k] for k, name in enumerate(COLUMNS)})
    with pytest.raises(ConversionError, match=r"same name in two formats: .*demo1.csv.*demo1.npz"):
        recording_files(recordings)
    (recordings / "demo1.npz").rename(recordings / "demo3.npz")
    assert [f.name for f in recording_files(recordings)] == ["demo1.csv", "demo2.csv", "demo3.npz"]


def test_a_long_gap_between_samples_is_warned_about(tmp_path):
    """Dropped samples (or two takes in one file) are interpolated as a straight line: say so, with where."""
    folder = tmp_path / "rec"
    folder.mkdir()
    table = _tiny_table(np.arange(12) * 0.1)
    table[10:, 0] = [4.0, 4.1]  # 3.1 s with no sample between t = 0.9 s and 4.0 s
    _write_csv(folder / "gappy.csv", table)
    (folder / "objects.yaml").write_text("objects:\n  whiteboard: [0.75, 0.10, -0.05, 0.0, 0.0, 0.0, 1.0]\n")
    with pytest.warns(UserWarning, match=r"gappy.csv: 3.1 s between samples 9 and 10"):
        convert_recordings(folder, folder / "objects.yaml", tmp_path / "out", fps=10)


def test_overwrite_replaces_lfuds_own_outputs_only(recordings, converted, segmented, tmp_path, capsys):
    """Issue 16, item 5: ``--overwrite`` replaces what lfud-convert, lfud-export-skills and lfud-label-dataset wrote,
    and refuses (one line, nothing deleted) a folder holding two of the user's datasets."""
    source, _ = segmented
    labels = save_segmentation_labels(tmp_path / "segmentation.npz", dict(enumerate(LABELS)), skill_names=SKILLS)
    for main, out in ((export_main, tmp_path / "skills"), (label_main, tmp_path / "labelled")):
        args = [str(source), "--labels", str(labels), "--output", str(out)]
        assert main(args) == 0 and main([*args, "--overwrite"]) == 0, capsys.readouterr().err
    mine = tmp_path / "mydatasets"
    shutil.copytree(converted, mine / "a")
    shutil.copytree(converted, mine / "b")
    before = tree_digest(mine)
    capsys.readouterr()
    status = convert_main([str(recordings), "--objects", str(recordings / "objects.yaml"), "--output", str(mine), "--overwrite"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "mydatasets exists and is not a dataset or a skill export lfud wrote" in err[0]
    assert tree_digest(mine) == before
    assert convert_main([str(recordings), "--objects", str(recordings / "objects.yaml"), "--output", str(mine / "a"), "--overwrite"]) == 0


def test_an_output_that_cannot_be_written_is_one_line_before_reading_the_inputs(recordings, tmp_path, capsys):
    (tmp_path / "a_file").write_text("x")
    out = tmp_path / "a_file" / "ds"
    status = convert_main([str(recordings), "--objects", str(recordings / "objects.yaml"), "--output", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and err == [f"lfud-convert: error: output {out} cannot be written: {tmp_path / 'a_file'} is not a folder"]

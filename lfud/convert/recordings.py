"""``lfud-convert``: plain joint-angle recordings (CSV or NPZ, one file per demonstration) of any robot
with a description (:class:`lfud.robot.RobotDescription`) plus a YAML of object poses -> a LeRobot dataset
with the lfud schema (:func:`lfud.dataset.dataset_features`), end-effector pose by forward kinematics
(:func:`convert_recordings`; the command line: :func:`main`).

The input is never modified, and no partial output is left behind: every input is validated before
anything is written, and the dataset is built in a temporary sibling folder that is renamed into place
only when complete.

The robot
---------
``robot`` (``--robot``) names a shipped robot description (``pr2``, the default, or ``sawyer``: see
:func:`lfud.robot.available_robots`) or gives the path of a description ``.yaml``. Its
:attr:`~lfud.robot.RobotDescription.joint_names` are the recordings' joint columns, its joint limits
(:meth:`~lfud.robot.RobotDescription.joint_limits`) check them, its kinematics
(:func:`lfud.kinematics.kinematics_of`) give the end-effector pose, and the dataset records its name
(lerobot's ``robot_type``) and its joint names (``observation.state``'s names).

Recording files
---------------
One file per demonstration. Joint positions in the units of the robot description (rad, or m for a
prismatic joint), time in seconds, gripper opening in ``[0, 1]`` (0 closed, 1 open). ``J`` below is
the number of the robot's arm joints (7 for the PR2's left arm and for the Sawyer).

* **CSV**: a header row naming the columns, then one row per sample, comma separated. Required
  columns (any order): ``timestamp``, the robot's joint names, ``gripper``. Other columns are
  ignored. Blank lines are skipped. Example of the PR2 (``tools/examples/recordings/demo1.csv``)::

      timestamp,l_shoulder_pan_joint,l_shoulder_lift_joint,...,l_wrist_roll_joint,gripper
      0.000,0.40,0.10,...,0.00,1.0

* **NPZ** (``numpy.savez``), one of two layouts, all arrays numeric and of the same length ``T``:
  ``timestamp (T,)``, one ``(T,)`` array per joint name and ``gripper (T,)``; or
  ``timestamp (T,)``, ``joints (T, J)`` (columns in the description's joint order) and ``gripper (T,)``.
  Other arrays are ignored. Samples are referred to by their 0-based index in messages.

Timestamps must increase strictly; they need not be uniform. Every recording is resampled onto
a uniform grid at one integer rate ``fps`` (given, or ``round(1 / median step)`` over all
recordings) by linear interpolation of each column; a recording already on that grid (every
timestamp within 1 % of a period of ``t0 + k / fps``) is taken as is. What was done is logged
on the ``lfud.convert`` logger. The episode's time starts at its first sample.

Object-pose YAML
----------------
Poses are ``[x, y, z, qx, qy, qz, qw]`` in the robot's base frame (its description's ``base_link``:
``torso_lift_link`` for the PR2, ``base`` for the Sawyer), in metres with a unit quaternion, scalar
last (quaternions within 1e-3 of unit norm are normalised, others are an error). Every demonstration
must end up with the same set of objects::

    task: fill out the survey          # optional: the episodes' task string
    objects:                           # optional: poses shared by every demonstration
      marker_holder: [0.62, 0.25, -0.32, 0.0, 0.0, 0.0, 1.0]
    demonstrations:                    # optional: per recording, by file name or stem
      demo1.csv:
        config_name: config_a          # optional: the task configuration it was recorded in
        objects:                       # optional: overrides / adds to the shared poses
          whiteboard: [0.7, 0.0, -0.1, 0.0, 0.0, 0.0, 1.0]
        task: ...                      # optional: overrides the task string
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import re
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from lfud.convert.common import ConversionError, log, refuse_output_over, run_cli, some
from lfud.dataset import DEFAULT_REPO_ID, check_output, save_demonstrations
from lfud.demonstration import Demonstration
from lfud.files import NpzArchive
from lfud.robot import RobotDescription, RobotDescriptionError, available_robots

#: The robot whose recordings are converted when none is named (the whiteboard survey's).
DEFAULT_ROBOT = "pr2"
TIMESTAMP_COLUMN = "timestamp"
GRIPPER_COLUMN = "gripper"
#: The NPZ array holding every joint at once, ``(T, J)``.
JOINTS_ARRAY = "joints"
RECORDING_SUFFIXES = (".csv", ".npz")
#: A recording counts as already uniform when every timestamp is this fraction of a period from the grid.
GRID_TOLERANCE = 0.01
#: Quaternions whose norm is this close to 1 are normalised; others are rejected.
QUATERNION_NORM_TOLERANCE = 1e-3


# ============================================================================ the robot


def load_robot(robot: RobotDescription | str | os.PathLike = DEFAULT_ROBOT) -> RobotDescription:
    """The robot description whose recordings are converted, checked for everything conversion needs.

    Args:
        robot: a description, the name of a shipped one (:func:`lfud.robot.available_robots`) or the path
            of a description ``.yaml``.
    Returns:
        The description; its joint limits are readable and its kinematics (:func:`lfud.kinematics.kinematics_of`,
        built here once and shared) have its joints, so nothing fails after the recordings are read.
    Raises:
        ConversionError: an unknown name (listing the shipped ones), a bad description file, a chain its
            kinematic source does not have, or a joint named like a recording's other columns.
    """
    from lfud.kinematics import kinematics_of

    if not isinstance(robot, RobotDescription):
        try:
            robot = RobotDescription.load(robot)
        except RobotDescriptionError as err:
            raise ConversionError([f"robot: {err}"]) from None
    where = f"robot {robot.name!r} ({robot.description_file or 'built in code'})"
    clashes = [j for j in robot.joint_names if j in (TIMESTAMP_COLUMN, GRIPPER_COLUMN, JOINTS_ARRAY)]
    if clashes:
        raise ConversionError([f"{where}: joint(s) {clashes} are named like a recording's other columns "
                               f"({TIMESTAMP_COLUMN!r}, {GRIPPER_COLUMN!r}, the NPZ array {JOINTS_ARRAY!r}); rename them in the description"])
    try:
        robot.joint_limits()
        kinematics_of(robot)
    except (RobotDescriptionError, RuntimeError, KeyError) as err:  # KeyError: pytorch-kinematics, a link its source lacks
        raise ConversionError([f"{where}: its kinematics cannot be built from {robot.source}: {type(err).__name__}: {err}"]) from None
    return robot


def recording_columns(robot: RobotDescription) -> tuple[str, ...]:
    """Every column a recording of ``robot`` must have, in the order they are stored: time, its joints, gripper."""
    return (TIMESTAMP_COLUMN, *robot.joint_names, GRIPPER_COLUMN)


def _other_robot_hint(names: Sequence[str], robot: RobotDescription) -> str:
    """`` (it has the joints of the robot 'sawyer': ...)`` when ``names`` hold every joint of another shipped robot, else ``""``."""
    for other in available_robots():
        if other == robot.name:
            continue
        try:
            joints = RobotDescription.load(other).joint_names
        except RobotDescriptionError:  # e.g. its source's distribution is not installed
            continue
        if set(joints) <= set(names):
            return f" (it has the joints of the robot {other!r}: convert it with robot={other!r} / --robot {other})"
    return ""


# ============================================================================ recordings


@dataclass
class Recording:
    """One demonstration as recorded, before resampling.

    Attributes:
        path: the file it was read from.
        robot: the robot it is a recording of.
        timestamps: ``(T,)`` s, strictly increasing.
        joints: ``(T, J)`` rad (m for a prismatic joint), in ``robot.joint_names`` order.
        gripper: ``(T,)`` opening in ``[0, 1]``.
        locations: ``(T,)`` where each sample is in the file, for messages ("line 14", "sample 13").
    """

    path: Path
    robot: RobotDescription = field(repr=False)
    timestamps: np.ndarray
    joints: np.ndarray
    gripper: np.ndarray
    locations: list[str] = field(repr=False)


def read_recording(path: str | os.PathLike, robot: RobotDescription | str | os.PathLike = DEFAULT_ROBOT) -> Recording:
    """Read and check one CSV or NPZ recording of ``robot`` (a description, or as :func:`load_robot` takes;
    format in the module docstring).

    Raises:
        ConversionError: every problem found in the file, each naming file, line (or sample),
            column and what was expected; or a bad ``robot`` (:func:`load_robot`).
    """
    robot = load_robot(robot)
    path = Path(path)
    if not path.is_file():
        raise ConversionError([f"{path}: no such file"])
    suffix = path.suffix.lower()
    if suffix == ".csv":
        columns, locations = _read_csv_columns(path, robot)
    elif suffix == ".npz":
        columns, locations = _read_npz_columns(path, robot)
    else:
        raise ConversionError([f"{path}: unknown recording type '{path.suffix}', expected one of {', '.join(RECORDING_SUFFIXES)}"])
    recording = Recording(
        path=path,
        robot=robot,
        timestamps=columns[TIMESTAMP_COLUMN],
        joints=np.column_stack([columns[j] for j in robot.joint_names]),
        gripper=columns[GRIPPER_COLUMN],
        locations=locations,
    )
    _check_samples(recording)
    return recording


def _read_csv_columns(path: Path, robot: RobotDescription) -> tuple[dict[str, np.ndarray], list[str]]:
    """The required columns of a CSV recording of ``robot`` as float64 arrays, and each row's "line N"."""
    columns = recording_columns(robot)
    problems: list[str] = []
    try:
        with path.open(newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            header = next((row for row in reader if row), None)
            if header is None:
                raise ConversionError([f"{path}: empty file, expected a header row naming the columns {', '.join(columns)}"])
            header = [name.strip() for name in header]
            header_line = reader.line_num
            if all(_is_number(name) for name in header):
                raise ConversionError([f"{path} line {header_line}: no header row; the first line must name the columns {', '.join(columns)}"])
            duplicated = sorted({n for n in header if header.count(n) > 1})
            if duplicated:
                raise ConversionError([f"{path} line {header_line}: column(s) {duplicated} appear more than once in the header"])
            missing = [c for c in columns if c not in header]
            if missing:
                raise ConversionError([f"{path} line {header_line}: missing column(s) {missing}; the header must name {', '.join(columns)}, "
                                       f"the joints of the robot {robot.name!r} (has {header}){_other_robot_hint(header, robot)}"])
            index = {c: header.index(c) for c in columns}
            values: list[list[float]] = []
            locations: list[str] = []
            for row in reader:
                if not row or all(not cell.strip() for cell in row):
                    continue
                where = f"{path} line {reader.line_num}"
                if len(row) != len(header):
                    problems.append(f"{where}: {len(row)} fields, expected {len(header)} (one per header column)")
                    continue
                parsed = []
                for c in columns:
                    cell = row[index[c]].strip()
                    try:
                        parsed.append(float(cell))
                    except ValueError:
                        problems.append(f"{where}, column '{c}': {cell!r} is not a number")
                        parsed.append(math.nan)
                values.append(parsed)
                locations.append(f"line {reader.line_num}")
    except UnicodeDecodeError as err:
        raise ConversionError([f"{path}: not a UTF-8 text file ({err.reason} at byte {err.start})"]) from err
    except csv.Error as err:
        raise ConversionError([f"{path}: not a valid CSV file ({err})"]) from err
    if problems:
        raise ConversionError(problems)
    table = np.asarray(values, dtype=np.float64).reshape(-1, len(columns))
    return {c: table[:, k] for k, c in enumerate(columns)}, locations


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _read_npz_columns(path: Path, robot: RobotDescription) -> tuple[dict[str, np.ndarray], list[str]]:
    """The required columns of an NPZ recording of ``robot`` as float64 arrays, and each sample's "sample i".

    Only the format's arrays are decompressed, and only once their headers' dtypes and shapes fit
    (:class:`lfud.files.NpzArchive`, which also bounds their total size): other arrays in the file
    cost nothing, and a crafted header claiming gigabytes is refused before anything is allocated.
    """
    joints = robot.joint_names
    try:
        npz = NpzArchive(path, error=lambda message: ConversionError([message]))
    except Exception as err:  # zipfile.BadZipFile, OSError, EOFError ...
        raise ConversionError([f"{path}: not a valid .npz file ({type(err).__name__}: {err})"]) from err
    with npz:
        per_joint = [j for j in joints if j in npz]
        if JOINTS_ARRAY in npz and per_joint:
            raise ConversionError([f"{path}: has both a {JOINTS_ARRAY!r} array and per-joint arrays {per_joint}; use one layout"])
        if JOINTS_ARRAY in npz:
            layout = [TIMESTAMP_COLUMN, JOINTS_ARRAY, GRIPPER_COLUMN]
        else:
            layout = list(recording_columns(robot))
        missing = [name for name in layout if name not in npz]
        if missing:
            raise ConversionError([
                f"{path}: missing array(s) {some(missing)}; expected 'timestamp', 'gripper' and either {JOINTS_ARRAY!r} (T, {len(joints)}) "
                f"or one (T,) array per joint of the robot {robot.name!r} {list(joints)} (has {some(sorted(npz.keys()))})"
                + _other_robot_hint(list(npz.keys()), robot)
            ])
        headers = {name: npz.header(name) for name in layout}  # (shape, dtype), nothing decompressed yet
        problems = [
            f"{path}: array '{name}' has dtype {dtype}, expected numbers (float or int)" for name, (_, dtype) in headers.items() if dtype.kind not in "iuf"
        ]
        if problems:
            raise ConversionError(problems)
        if len(headers[TIMESTAMP_COLUMN][0]) != 1:
            raise ConversionError([f"{path}: array 'timestamp' has shape {headers[TIMESTAMP_COLUMN][0]}, expected (T,)"])
        T = headers[TIMESTAMP_COLUMN][0][0]
        for name in layout:
            expected = (T, len(joints)) if name == JOINTS_ARRAY else (T,)
            if headers[name][0] != expected:
                what, per = (f"(T, {len(joints)})", f", one column per joint of the robot {robot.name!r}") if name == JOINTS_ARRAY else ("(T,)", "")
                problems.append(f"{path}: array '{name}' has shape {headers[name][0]}, expected {what} with T = {T} (the length of 'timestamp'){per}")
        if problems:
            raise ConversionError(problems)
        arrays = {name: npz.read(name) for name in layout}
    columns = {TIMESTAMP_COLUMN: arrays[TIMESTAMP_COLUMN].astype(np.float64), GRIPPER_COLUMN: arrays[GRIPPER_COLUMN].astype(np.float64)}
    if JOINTS_ARRAY in arrays:
        columns |= {j: arrays[JOINTS_ARRAY][:, k].astype(np.float64) for k, j in enumerate(joints)}
    else:
        columns |= {j: arrays[j].astype(np.float64) for j in joints}
    return columns, [f"sample {i}" for i in range(T)]


def _check_samples(rec: Recording) -> None:
    """Values every recording must satisfy, whatever its format: finite, increasing time, gripper range."""
    problems = []
    named = {TIMESTAMP_COLUMN: rec.timestamps, GRIPPER_COLUMN: rec.gripper} | {j: rec.joints[:, k] for k, j in enumerate(rec.robot.joint_names)}
    for name in recording_columns(rec.robot):
        for i in np.flatnonzero(~np.isfinite(named[name]))[:3]:
            problems.append(f"{rec.path} {rec.locations[i]}, column '{name}': {named[name][i]} is not a finite number")
    if problems:
        raise ConversionError(problems)
    if rec.timestamps.shape[0] < 2:
        raise ConversionError([f"{rec.path}: {rec.timestamps.shape[0]} sample(s), expected at least 2"])
    for i in np.flatnonzero(np.diff(rec.timestamps) <= 0)[:3] + 1:
        problems.append(
            f"{rec.path} {rec.locations[i]}: timestamp {rec.timestamps[i]:g} s is not after the previous one "
            f"{rec.timestamps[i - 1]:g} s ({rec.locations[i - 1]}); timestamps must increase strictly"
        )
    for i in np.flatnonzero((rec.gripper < 0) | (rec.gripper > 1))[:3]:
        problems.append(f"{rec.path} {rec.locations[i]}, column '{GRIPPER_COLUMN}': {rec.gripper[i]:g} is outside [0, 1] (0 closed, 1 open)")
    if problems:
        raise ConversionError(problems)


#: rad lfud's own simulated PR2 presses past the shoulder-lift stop, least and most measured (MuJoCo's joint
#: limits are soft constraints, and the PD loop pushes into them, the harder the faster): 2.8 mrad in
#: datasets/whiteboard_survey, 3.2 mrad with lfud-record seed=1, 3.6 mrad with seed=2
#: demonstrator.time_scale=0.8, 5.1 mrad with seed=3 time_scale=0.5.
SIMULATOR_OVERSHOOT = (0.0028, 0.0051)
#: rad (m for a prismatic joint) a joint may pass its limit before a recording is refused: 20 mrad (1.1°)
#: passes lfud's own recordings (:data:`SIMULATOR_OVERSHOOT`) with a margin of 4x, and is still far below a
#: real mistake (degrees for radians, columns in the wrong order, another robot's recording).
JOINT_LIMIT_TOLERANCE = 0.02


def joint_limit_problems(rec: Recording, tolerance: float = JOINT_LIMIT_TOLERANCE) -> list[str]:
    """One message per joint of ``rec`` that leaves its robot's limits (:meth:`lfud.robot.RobotDescription.joint_limits`:
    the kinematic source's, overridden by the description; continuous joints ±2π) by more than ``tolerance``
    (rad, m for a prismatic joint), at its first offending sample."""
    problems = []
    for k, limit in enumerate(rec.robot.joint_limits()):
        q = rec.joints[:, k]
        outside = np.flatnonzero((q < limit.lower - tolerance) | (q > limit.upper + tolerance))
        if outside.size:
            i = outside[0]
            problems.append(
                f"{rec.path} {rec.locations[i]}, column '{limit.name}': {q[i]:g} is outside the joint's limits "
                f"[{limit.lower:g}, {limit.upper:g}] by more than {tolerance:g} (rad, or m for a prismatic joint; the limits of the robot "
                f"{rec.robot.name!r})" + (f" ({outside.size} samples outside)" if outside.size > 1 else "")
            )
    return problems


def infer_fps(recordings: Sequence[Recording]) -> int:
    """``round(1 / median step)`` over every step of every recording (Hz, at least 1)."""
    steps = np.concatenate([np.diff(r.timestamps) for r in recordings])
    median = float(np.median(steps))
    fps = int(round(1.0 / median))
    if fps < 1:
        raise ConversionError([f"the recordings' median time step is {median:g} s (below 1 Hz once rounded); pass fps explicitly"])
    return fps


def resample(rec: Recording, fps: int) -> tuple[np.ndarray, np.ndarray, bool]:
    """Joints ``(N, 7)`` and gripper ``(N,)`` at ``t0 + k / fps``, ``k = 0 .. N-1``, up to the last sample.

    Linear interpolation per column; a recording already on that grid (within
    :data:`GRID_TOLERANCE` of a period) is returned unchanged. Returns ``(joints, gripper, resampled)``.
    """
    t = rec.timestamps
    n = int(math.floor((t[-1] - t[0]) * fps + GRID_TOLERANCE)) + 1
    grid = t[0] + np.arange(n) / fps
    if t.shape[0] == n and np.max(np.abs(t - grid)) <= GRID_TOLERANCE / fps:
        return rec.joints.copy(), rec.gripper.copy(), False
    joints = np.column_stack([np.interp(grid, t, rec.joints[:, k]) for k in range(rec.joints.shape[1])])
    return joints, np.interp(grid, t, rec.gripper), True


# ============================================================================ object poses


@dataclass
class EpisodeFacts:
    """What the object-pose YAML says about one recording."""

    object_poses: dict[str, np.ndarray]
    config_name: str = ""
    task: str = ""


_TOP_KEYS = {"task", "objects", "demonstrations"}
_DEMO_KEYS = {"config_name", "objects", "task"}


def read_objects_yaml(path: str | os.PathLike, recordings: Sequence[str | os.PathLike]) -> list[EpisodeFacts]:
    """Read the object-pose YAML (format in the module docstring) for the given recording files.

    Returns:
        One :class:`EpisodeFacts` per recording, in order, all with the same objects in the same order.
    Raises:
        ConversionError: every problem found, naming the YAML entry and what was expected.
    """
    import yaml

    path = Path(path)
    if not path.is_file():
        raise ConversionError([f"{path}: no such object-pose file"])
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ConversionError([f"{path}{where}: not valid YAML ({getattr(err, 'problem', None) or err})"]) from err
    except UnicodeDecodeError as err:
        raise ConversionError([f"{path}: not a UTF-8 text file"]) from err
    if not isinstance(doc, dict):
        raise ConversionError([f"{path}: expected a mapping with keys {sorted(_TOP_KEYS)}, got {type(doc).__name__}"])
    problems: list[str] = []
    unknown = sorted(set(map(str, doc)) - _TOP_KEYS)
    if unknown:
        problems.append(f"{path}: unknown key(s) {unknown}; expected {sorted(_TOP_KEYS)}")
    task = _yaml_string(doc.get("task", ""), f"{path}: task", problems)
    shared = _yaml_poses(doc.get("objects") or {}, f"{path}: objects", problems)
    sections = doc.get("demonstrations") or {}
    if not isinstance(sections, dict):
        problems.append(f"{path}: demonstrations: expected a mapping from recording file name to its entry, got {type(sections).__name__}")
        sections = {}
    recordings = [Path(r) for r in recordings]
    by_key = _match_sections(path, sections, recordings, problems)
    facts = []
    for rec in recordings:
        key = by_key.get(rec)
        entry = sections.get(key) if key is not None else None
        where = f"{path}: demonstrations: {key}"
        poses = dict(shared)
        config_name, demo_task = "", task
        if entry is not None:
            if not isinstance(entry, dict):
                problems.append(f"{where}: expected a mapping with keys {sorted(_DEMO_KEYS)}, got {type(entry).__name__}")
                entry = {}
            unknown = sorted(set(map(str, entry)) - _DEMO_KEYS)
            if unknown:
                problems.append(f"{where}: unknown key(s) {unknown}; expected {sorted(_DEMO_KEYS)}")
            poses |= _yaml_poses(entry.get("objects") or {}, f"{where}: objects", problems)
            config_name = _yaml_string(entry.get("config_name", ""), f"{where}: config_name", problems)
            demo_task = _yaml_string(entry.get("task", task), f"{where}: task", problems) or task
        facts.append(EpisodeFacts(poses, config_name, demo_task))
    if problems:
        raise ConversionError(problems)
    _check_same_objects(path, recordings, facts)
    return facts


def _match_sections(path: Path, sections: dict, recordings: list[Path], problems: list[str]) -> dict[Path, str]:
    """Which ``demonstrations`` entry (by file name or stem) belongs to each recording."""
    by_key: dict[Path, str] = {}
    for key in sections:
        matches = [r for r in recordings if str(key) in (r.name, r.stem)]
        if not matches:
            problems.append(f"{path}: demonstrations: {key}: no such recording among the inputs ({', '.join(r.name for r in recordings)}); convert it too or remove the entry")
        elif len(matches) > 1:
            problems.append(f"{path}: demonstrations: {key}: matches several recordings ({', '.join(map(str, matches))}); use the full file name")
        elif matches[0] in by_key:
            problems.append(f"{path}: demonstrations: {key} and {by_key[matches[0]]} both describe {matches[0]}")
        else:
            by_key[matches[0]] = key
    return by_key


def _yaml_string(value, where: str, problems: list[str]) -> str:
    if value is None:
        return ""
    if not isinstance(value, (str, int, float)) or isinstance(value, bool):
        problems.append(f"{where}: expected a string, got {type(value).__name__}")
        return ""
    return str(value)


def _yaml_poses(value, where: str, problems: list[str]) -> dict[str, np.ndarray]:
    """Object name -> ``(7,)`` pose with a normalised quaternion; problems appended, bad entries dropped."""
    if not isinstance(value, dict):
        problems.append(f"{where}: expected a mapping from object name to [x, y, z, qx, qy, qz, qw], got {type(value).__name__}")
        return {}
    poses = {}
    for name, pose in value.items():
        if not isinstance(name, str) or not name.strip() or name != name.strip():
            problems.append(f"{where}: object name {name!r} must be a non-empty string without surrounding spaces")
            continue
        here = f"{where}: {name}"
        if not isinstance(pose, (list, tuple)) or len(pose) != 7:
            got = f"{len(pose)} values" if isinstance(pose, (list, tuple)) else repr(pose)
            problems.append(f"{here}: expected 7 numbers [x, y, z, qx, qy, qz, qw], got {got}")
            continue
        bad = [v for v in pose if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)]
        if bad:
            problems.append(f"{here}: expected 7 finite numbers [x, y, z, qx, qy, qz, qw], got non-numbers {bad}")
            continue
        pose = np.asarray(pose, dtype=np.float64)
        norm = float(np.linalg.norm(pose[3:]))
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            problems.append(f"{here}: quaternion (qx, qy, qz, qw) = {tuple(pose[3:].tolist())} has norm {norm:.6g}, expected a unit quaternion (norm 1, scalar last)")
            continue
        pose[3:] /= norm
        poses[name] = pose
    return poses


def _check_same_objects(path: Path, recordings: list[Path], facts: list[EpisodeFacts]) -> None:
    reference = list(facts[0].object_poses)
    if not reference:
        raise ConversionError([f"{path}: {recordings[0]} has no object poses; give them under 'objects' or 'demonstrations: {recordings[0].name}: objects'"])
    problems = []
    for rec, f in zip(recordings, facts):
        missing = [o for o in reference if o not in f.object_poses]
        extra = [o for o in f.object_poses if o not in reference]
        if missing or extra:
            problems.append(
                f"{path}: objects inconsistent across demonstrations: {rec.name} has {sorted(f.object_poses)}, "
                f"{recordings[0].name} has {sorted(reference)} (every demonstration needs the same objects)"
            )
    if problems:
        raise ConversionError(problems)
    for f in facts:  # one object order for every episode, as the dataset schema needs
        f.object_poses = {o: f.object_poses[o] for o in reference}


# ============================================================================ conversion


#: a gap between samples longer than this (and than 10 median steps) is warned about when converting
GAP_WARNING_SECONDS = 1.0


def recording_files(inputs: str | os.PathLike | Sequence[str | os.PathLike]) -> list[Path]:
    """The recording files named by ``inputs``: a folder (its ``*.csv`` / ``*.npz``, natural name order) or files."""
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    files: list[Path] = []
    for item in map(Path, inputs):
        if item.is_dir():
            found = sorted((p for p in item.iterdir() if p.is_file() and p.suffix.lower() in RECORDING_SUFFIXES), key=_natural_key)
            if not found:
                raise ConversionError([f"{item}: no recordings (*.csv, *.npz) in this folder"])
            files.extend(found)
        elif item.is_file():
            files.append(item)
        else:
            raise ConversionError([f"{item}: no such file or folder"])
    resolved = [f.resolve() for f in files]
    duplicated = sorted({str(f) for f in resolved if resolved.count(f) > 1})
    if duplicated:
        raise ConversionError([f"recording(s) given more than once: {duplicated}"])
    stems = [(f.parent, f.stem.lower()) for f in resolved]
    twins = sorted({str(f) for f, key in zip(files, stems) if stems.count(key) > 1})
    if twins:  # most likely one recording exported twice; as two episodes it would weigh double
        raise ConversionError([f"recordings with the same name in two formats: {twins}; keep one of each (or rename one if both are real demonstrations)"])
    return files


def _natural_key(path: Path) -> list:
    """``demo2`` before ``demo10``."""
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", path.name)]


def convert_recordings(
    inputs: str | os.PathLike | Sequence[str | os.PathLike],
    objects_yaml: str | os.PathLike,
    output_root: str | os.PathLike,
    *,
    robot: RobotDescription | str | os.PathLike = DEFAULT_ROBOT,
    fps: int | None = None,
    overwrite: bool = False,
    joint_limits: str = "error",
    joint_limit_tolerance: float = JOINT_LIMIT_TOLERANCE,
    repo_id: str = DEFAULT_REPO_ID,
) -> Path:
    """Convert plain recordings of a robot into a LeRobot dataset with the lfud schema.

    Args:
        inputs: a folder of recordings, or recording files (CSV / NPZ, format in the module
            docstring); each file is one episode, in the order given (a folder: natural name order).
        objects_yaml: the object-pose YAML (module docstring).
        output_root: the dataset folder to create.
        robot: the robot the recordings are of: a description, the name of a shipped one (default ``"pr2"``) or the
            path of a description ``.yaml`` (:func:`load_robot`; module docstring).
        fps: the dataset's integer rate (Hz); ``None`` infers ``round(1 / median step)``.
        overwrite: replace an existing dataset at ``output_root``.
        joint_limits: ``"error"`` (default) rejects samples outside the robot's joint limits;
            ``"warn"`` issues a :class:`UserWarning` per offending joint and keeps the values.
        joint_limit_tolerance: rad (m for a prismatic joint) a joint may pass its limit unremarked
            (:data:`JOINT_LIMIT_TOLERANCE`, what lfud's own simulated recordings need; 0: the limits exactly).
        repo_id: stored in the dataset metadata.
    Returns:
        The absolute dataset path. Its ``robot_type`` is the robot's name and ``observation.state`` is
        named by its joints + ``gripper``; the end-effector pose ``observation.ee_pose`` is the forward
        kinematics of the (resampled) joints in the robot's base frame; ``action`` equals the state (a
        recording holds what the arm did, not what it was commanded).
    Raises:
        ConversionError: any bad input (every problem listed), an unknown or bad robot description;
            nothing is written then.
        FileExistsError: ``output_root`` exists and ``overwrite`` is False.
    """
    if joint_limits not in ("error", "warn"):
        raise ValueError(f"joint_limits must be 'error' or 'warn', got {joint_limits!r}")
    if not joint_limit_tolerance >= 0:
        raise ConversionError([f"the joint-limit tolerance must be >= 0 rad, got {joint_limit_tolerance!r}"])
    if fps is not None and (isinstance(fps, bool) or not float(fps).is_integer() or fps < 1):
        raise ConversionError([f"fps must be a positive integer (LeRobot datasets need one), got {fps!r}"])
    robot = load_robot(robot)
    output_root = Path(output_root)
    files = recording_files(inputs)
    refuse_output_over(output_root, [*files, Path(objects_yaml)], "input")
    check_output(output_root, overwrite, "overwrite=True / --overwrite")

    # Validate everything before writing anything.
    problems: list[str] = []
    recordings: list[Recording] = []
    for f in files:
        try:
            recordings.append(read_recording(f, robot))
        except ConversionError as err:
            problems.extend(err.problems)
    try:
        facts = read_objects_yaml(objects_yaml, files)
    except ConversionError as err:
        problems.extend(err.problems)
    if problems:
        raise ConversionError(problems)
    limit_problems = [p for rec in recordings for p in joint_limit_problems(rec, joint_limit_tolerance)]
    if limit_problems and joint_limits == "error":
        raise ConversionError(limit_problems + ["(pass joint_limits='warn' / --joint-limits warn to keep such values)"])
    for p in limit_problems:
        warnings.warn(p, UserWarning, stacklevel=2)

    if fps is None:
        fps = infer_fps(recordings)
        log.info("rate: %d Hz, inferred from the median time step of the recordings", fps)
    fps = int(fps)
    short = [f"{rec.path}: lasts {rec.timestamps[-1] - rec.timestamps[0]:g} s, less than one frame period at {fps} Hz; expected at least 2 frames"
             for rec in recordings if (rec.timestamps[-1] - rec.timestamps[0]) * fps + GRID_TOLERANCE < 1]
    if short:
        raise ConversionError(short)
    demos = [_demonstration(rec, f, fps) for rec, f in zip(recordings, facts)]
    return save_demonstrations(demos, output_root, repo_id=repo_id, overwrite=overwrite)


def _demonstration(rec: Recording, facts: EpisodeFacts, fps: int) -> Demonstration:
    from lfud.kinematics import kinematics_of

    joints, gripper, resampled = resample(rec, fps)
    steps = np.diff(rec.timestamps)
    gap = int(np.argmax(steps))
    if steps[gap] > max(GAP_WARNING_SECONDS, 10 * np.median(steps)):  # dropped samples, or two recordings in one file
        warnings.warn(f"{rec.path}: {steps[gap]:.3g} s between samples {gap} and {gap + 1} (t = {rec.timestamps[gap]:.3f} s; median step "
                      f"{np.median(steps):.3g} s); the motion across it is a straight-line interpolation", UserWarning, stacklevel=2)
    if resampled:
        log.info(
            "%s: %d samples over %.3f s (steps %.4g-%.4g s) resampled to %d frames at %d Hz by linear interpolation",
            rec.path, rec.timestamps.size, rec.timestamps[-1] - rec.timestamps[0], steps.min(), steps.max(), joints.shape[0], fps,
        )
    else:
        log.info("%s: %d samples, already uniform at %d Hz (no resampling)", rec.path, joints.shape[0], fps)
    return Demonstration(
        joint_positions=joints,
        gripper=gripper,
        fps=float(fps),
        object_poses=facts.object_poses,
        ee_pose=kinematics_of(rec.robot).forward(joints),
        task=facts.task,
        config_name=facts.config_name,
        robot=rec.robot.name,
        joint_names=rec.robot.joint_names,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``lfud-convert``: recordings + object poses -> LeRobot dataset. Returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="lfud-convert",
        description="Convert joint-angle recordings of a robot (CSV/NPZ, one per demonstration; the columns are the robot "
        "description's joint names) and an object-pose YAML into an lfud LeRobot dataset. "
        "Formats: see the lfud.convert.recordings module docstring or tools/examples/recordings/.",
    )
    parser.add_argument("inputs", nargs="+", help="a folder of recordings (*.csv, *.npz) or recording files")
    parser.add_argument("--objects", required=True, help="object-pose YAML")
    parser.add_argument("--output", required=True, help="dataset folder to create")
    parser.add_argument("--robot", default=DEFAULT_ROBOT, metavar="NAME_OR_PATH",
                        help=f"the robot the recordings are of: a shipped robot description ({', '.join(available_robots())}) or the path of a "
                             f"description .yaml (default: {DEFAULT_ROBOT})")
    parser.add_argument("--fps", type=int, default=None, help="dataset rate in Hz (default: inferred from the median time step)")
    parser.add_argument("--joint-limits", choices=("error", "warn"), default="error", help="what to do with joint positions outside the robot's joint limits")
    parser.add_argument("--joint-limit-tolerance", type=float, default=JOINT_LIMIT_TOLERANCE, metavar="RAD",
                        help=f"how far (rad; m for a prismatic joint) a joint may pass its limit (default {JOINT_LIMIT_TOLERANCE:g}; lfud's own simulated PR2 recordings "
                             f"pass it by {1e3 * SIMULATOR_OVERSHOOT[0]:.1f}-{1e3 * SIMULATOR_OVERSHOOT[1]:.1f} mrad)")
    parser.add_argument("--repo-id", default=DEFAULT_REPO_ID, help="repository id stored in the metadata")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output dataset")
    args = parser.parse_args(argv)

    def body():
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            warnings.showwarning = lambda message, *a, **k: print(f"lfud-convert: warning: {message}", file=sys.stderr)
            root = convert_recordings(args.inputs, args.objects, args.output, robot=args.robot, fps=args.fps, overwrite=args.overwrite,
                                      joint_limits=args.joint_limits, joint_limit_tolerance=args.joint_limit_tolerance, repo_id=args.repo_id)
        print(f"wrote {root}")

    return run_cli("lfud-convert", body)

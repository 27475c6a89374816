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

On-disk format (a folder, version :data:`FORMAT_VERSION`), written atomically (a temporary folder
next to the target, renamed into place), never a pickle:

``library.json``
    ``format`` (``"lfud.skill_library"``), ``format_version``, ``written_by`` (``"lfud"``: what
    ``overwrite`` may replace) and ``lfud_version``, ``rate_hz`` (segmentation rate,
    Hz), ``policy`` (the policy's config: ``_target_`` class path and constructor arguments, the
    form ``hydra.utils.instantiate`` takes), ``dimension_names``, ``skills`` (``index``, ``label``,
    ``frame``), ``demos`` (``episode_index``, ``config_name``, ``num_steps``, ``object_poses``
    name → 7 floats, ``segments``: indices into ``segments``), ``segments`` (``demo``, ``order``,
    ``start``, ``end``, ``label``, ``skill``, ``frame``, ``num_samples``, ``policy_frame`` (the
    frame the policy's coordinates are in, see :func:`build_library`), ``policy_state``: the
    policy's scalar and string state entries, ``null`` for a segment without a policy).
``arrays.npz``
    ``labels/<demo>`` ``(T_i,)`` int64; ``segments/<i>/times`` ``(n,)`` s, ``segments/<i>/poses``
    ``(n, 7)``, ``segments/<i>/gripper`` ``(n,)`` (absent without a gripper dimension);
    ``segments/<i>/policy/<key>`` the policy's array state entries (float64, bit-exact); only those
    its ``state_arrays`` declares are read, each of the declared shape.

JSON floats are written with Python's shortest round-trip representation, so poses and the
policies' scalar state reload bit-identically; a loaded library plans exactly as the fitted one.

Conventions: poses ``(x, y, z, qx, qy, qz, qw)``, metres, scalar-last quaternions, torso frame;
time in seconds; gripper opening in ``[0, 1]``.
"""

from __future__ import annotations

import inspect
import json
import math
import os
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lfud.demonstration import Demonstration
from lfud.errors import ConfigError, InputError, InputNotFoundError, check_option_types, check_params
from lfud.files import NpzArchive, check_replaceable, install, lfud_version, read_json, staging_folder
from lfud.frames import TORSO_FRAME, FrameAssignment, Skill
from lfud.geometry import relative_pose
from lfud.policy import MAX_PLAN_STEPS, Policy
from lfud.preprocess import DIMENSION_NAMES, PreprocessedDemos
from lfud.segmentation import Segmentation

FORMAT_NAME = "lfud.skill_library"
#: Version of the on-disk format written by :meth:`SkillLibrary.save`; loading refuses others.
FORMAT_VERSION = 1
#: Fewest samples a segment example needs for a policy to be fitted (a DMP needs velocity and
#: acceleration, so three).
MIN_EXAMPLE_SAMPLES = 3
#: The fastest segmentation rate a library may declare (Hz): replay plans at ``1 / rate_hz`` by default, and
#: lfud's demonstrations are recorded at tens of Hz (the simulator's control rate is 100 Hz).
MAX_RATE_HZ = 10_000.0
_JSON_NAME = "library.json"
_ARRAYS_NAME = "arrays.npz"


def library_files_lfud_wrote(path: Path) -> dict[str, str] | None:
    """The files of the skill library lfud wrote at ``path``, as :func:`lfud.files.read_manifest` gives them
    (``library.json`` and ``arrays.npz``, regular files), if its ``library.json`` says ``written_by: lfud``; else None."""
    try:
        payload = read_json(path / _JSON_NAME, str(path / _JSON_NAME))
    except (OSError, ValueError):  # InputError (too large) is a ValueError too
        return None
    return {_JSON_NAME: "file", _ARRAYS_NAME: "file"} if isinstance(payload, dict) and payload.get("written_by") == "lfud" else None


class SkillLibraryFormatError(InputError):
    """A skill library folder that cannot be read: the message names the file and the field."""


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
    """

    skills: list[Skill]
    demos: list[LibraryDemo]
    segments: list[LibrarySegment]
    labels: list[np.ndarray]
    rate_hz: float
    policy_config: dict[str, Any]
    dimension_names: tuple[str, ...] = DIMENSION_NAMES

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
        """Write the library folder at ``path`` atomically (see the module docstring for the format).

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
        path = Path(path)
        check_replaceable(path, overwrite, "overwrite=True", library_files_lfud_wrote, "a skill library")
        payload, arrays = self._to_payload()
        payload.update(written_by="lfud", lfud_version=lfud_version())  # what overwrite may replace
        with staging_folder(path) as staging:
            tmp = staging / path.name
            tmp.mkdir()
            with open(tmp / _JSON_NAME, "w") as f:
                json.dump(payload, f, indent=1, allow_nan=False)
                f.write("\n")
            np.savez(tmp / _ARRAYS_NAME, **arrays)
            install(tmp, path)
        return path

    def _to_payload(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        arrays: dict[str, np.ndarray] = {}
        for d, lab in enumerate(self.labels):
            arrays[f"labels/{d}"] = np.asarray(lab, dtype=np.int64)
        segments = []
        for i, seg in enumerate(self.segments):
            arrays[f"segments/{i}/times"] = np.asarray(seg.times, dtype=np.float64)
            arrays[f"segments/{i}/poses"] = np.asarray(seg.poses, dtype=np.float64)
            if seg.gripper is not None:
                arrays[f"segments/{i}/gripper"] = np.asarray(seg.gripper, dtype=np.float64)
            policy_state = None
            if seg.policy is not None:
                policy_state = {}
                for key, value in seg.policy.get_state().items():
                    if isinstance(value, str):
                        policy_state[key] = value
                    elif isinstance(value, np.ndarray) and value.ndim > 0:
                        arrays[f"segments/{i}/policy/{key}"] = np.asarray(value, dtype=np.float64)
                    else:
                        policy_state[key] = float(value)
            segments.append({
                "demo": seg.demo, "order": seg.order, "start": seg.start, "end": seg.end, "label": seg.label,
                "skill": seg.skill, "frame": seg.frame, "num_samples": int(seg.times.shape[0]), "policy_frame": seg.policy_frame,
                "policy_state": policy_state,
            })
        payload = {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "rate_hz": float(self.rate_hz),
            "policy": self.policy_config,
            "dimension_names": list(self.dimension_names),
            "skills": [{"index": s.index, "label": int(s.label), "frame": s.frame} for s in self.skills],
            "demos": [
                {"episode_index": d.episode_index, "config_name": d.config_name, "num_steps": d.num_steps,
                 "object_poses": {k: [float(x) for x in v] for k, v in d.object_poses.items()}, "segments": list(d.segments)}
                for d in self.demos
            ],
            "segments": segments,
        }
        return payload, arrays

    # ------------------------------------------------------------------ load
    @classmethod
    def load(cls, path: str | os.PathLike) -> "SkillLibrary":
        """Read a library folder written by :meth:`save`; policies are rebuilt, not re-fitted.

        Raises:
            FileNotFoundError: no folder, or it lacks ``library.json`` / ``arrays.npz``.
            SkillLibraryFormatError: an unknown format version or a malformed field (the message
                names the file and the field).
        """
        path = Path(path)
        if path.name == _JSON_NAME and path.is_file():
            path = path.parent  # the library's own JSON file names its folder
        json_path, npz_path = path / _JSON_NAME, path / _ARRAYS_NAME
        if not path.exists():
            raise InputNotFoundError(f"skill library {path} does not exist")
        for p in (json_path, npz_path):
            if not p.is_file():
                hint = f"; did you mean {path / 'library'} (the library inside that run's output)?" if (path / "library" / _JSON_NAME).is_file() else ""
                raise InputNotFoundError(f"{p} not found: {path} is not a skill library folder (expected {_JSON_NAME} and {_ARRAYS_NAME}){hint}")
        try:
            payload = read_json(json_path, str(json_path), error=SkillLibraryFormatError)
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise SkillLibraryFormatError(f"{json_path}: not valid JSON ({e})") from None
        r = _Reader(json_path, npz_path)
        if not isinstance(payload, dict):
            raise SkillLibraryFormatError(f"{json_path}: expected a JSON object at the top level, got {type(payload).__name__}")
        if payload.get("format") != FORMAT_NAME:
            raise SkillLibraryFormatError(f"{json_path}: field 'format' must be {FORMAT_NAME!r}, got {payload.get('format')!r}")
        version = payload.get("format_version")
        if version != FORMAT_VERSION:
            raise SkillLibraryFormatError(
                f"{json_path}: field 'format_version' is {version!r}; this lfud reads version {FORMAT_VERSION} only"
            )
        try:  # arrays are decompressed one by one as the fields below ask for them, their declared shapes checked first
            npz = NpzArchive(npz_path, error=SkillLibraryFormatError)
        except (zipfile.BadZipFile, OSError) as e:
            raise SkillLibraryFormatError(f"{npz_path}: not a .npz archive ({e}); it must be the arrays.npz that SkillLibrary.save wrote") from None
        with npz:
            r.npz = npz
            return cls._from_payload(payload, r)

    @classmethod
    def _from_payload(cls, payload: dict, r: "_Reader") -> "SkillLibrary":
        """The library ``payload`` (``library.json``) describes, its arrays read through ``r.npz``."""
        json_path, npz_path = r.json_path, r.npz_path
        rate_hz = r.number(payload, "rate_hz", positive=True)
        if rate_hz > MAX_RATE_HZ:
            raise r._fail("rate_hz", f"is {rate_hz:g} Hz, more than the {MAX_RATE_HZ:g} Hz a skill library may have")
        policy_config = r.get(payload, "policy", dict)
        policy_class = _policy_class(policy_config, r)
        try:  # an option of the wrong type or out of range (sizing a loop or an allocation) refuses the library, not each trial
            check_option_types(policy_class, {k: v for k, v in policy_config.items() if k != "_target_"}, "policy")
            check_params(_build_policy(policy_class, policy_config, r))
        except ConfigError as e:
            raise SkillLibraryFormatError(f"{json_path}: field 'policy' is refused: {e}") from None
        dimension_names = tuple(r.get(payload, "dimension_names", list))
        if not all(isinstance(name, str) for name in dimension_names):
            raise SkillLibraryFormatError(f"{json_path}: field 'dimension_names' must be a list of strings, got {list(dimension_names)!r}")
        skills = []
        for k, item in enumerate(r.get(payload, "skills", list)):
            where = f"skills[{k}]"
            if r.integer(item, "index", where) != k:
                raise SkillLibraryFormatError(f"{json_path}: field '{where}.index' must be {k} (skills are listed by index)")
            skills.append(Skill(k, r.integer(item, "label", where), r.frame(item, "frame", where)))
        raw_segments = r.get(payload, "segments", list)
        demos = []
        for d, item in enumerate(r.get(payload, "demos", list)):
            where = f"demos[{d}]"
            poses = r.get(item, "object_poses", dict, where)
            object_poses = {name: r.pose(value, f"{where}.object_poses.{name}") for name, value in poses.items()}
            seg_ids = r.get(item, "segments", list, where)
            for j, s in enumerate(seg_ids):
                if not (isinstance(s, int) and 0 <= s < len(raw_segments)):
                    raise SkillLibraryFormatError(f"{json_path}: field '{where}.segments[{j}]' must index 'segments' (0..{len(raw_segments) - 1}), got {s!r}")
            demos.append(LibraryDemo(
                episode_index=r.integer(item, "episode_index", where), config_name=r.get(item, "config_name", str, where),
                num_steps=r.integer(item, "num_steps", where, minimum=1), object_poses=object_poses, segments=list(seg_ids),
            ))
        labels = []
        for d, demo in enumerate(demos):
            lab = r.array(f"labels/{d}", (demo.num_steps,))
            if not np.issubdtype(lab.dtype, np.integer):
                raise SkillLibraryFormatError(f"{npz_path}: array 'labels/{d}' must be integers, got {lab.dtype}")
            labels.append(lab.astype(np.int64))
        segments = []
        for i, item in enumerate(raw_segments):
            where = f"segments[{i}]"
            demo = r.integer(item, "demo", where, minimum=0)
            if demo >= len(demos):
                raise SkillLibraryFormatError(f"{json_path}: field '{where}.demo' is {demo}, but there are {len(demos)} demos")
            skill = r.integer(item, "skill", where, minimum=0)
            if skill >= len(skills):
                raise SkillLibraryFormatError(f"{json_path}: field '{where}.skill' is {skill}, but there are {len(skills)} skills")
            n = r.integer(item, "num_samples", where, minimum=1)
            start, end = r.integer(item, "start", where, minimum=0), r.integer(item, "end", where, minimum=1)
            # the example is the steps start .. end (end - 1 at the demonstration's end): its size follows from them
            if not (start < end <= demos[demo].num_steps and end - start <= n <= end - start + 1):
                raise SkillLibraryFormatError(f"{json_path}: '{where}' has start {start}, end {end} and num_samples {n}, but a segment "
                                              f"of demos[{demo}] ({demos[demo].num_steps} steps) covers start < end <= num_steps "
                                              "and has end - start or end - start + 1 samples")
            times = r.array(f"segments/{i}/times", (n,))
            if n > 1 and not np.all(np.diff(times) > 0):
                raise SkillLibraryFormatError(f"{npz_path}: array 'segments/{i}/times' must increase")
            if (times[-1] - times[0]) * rate_hz > MAX_PLAN_STEPS:
                raise SkillLibraryFormatError(f"{npz_path}: array 'segments/{i}/times' spans {times[-1] - times[0]:g} s, "
                                              f"{(times[-1] - times[0]) * rate_hz:.4g} steps at rate_hz, more than the "
                                              f"{MAX_PLAN_STEPS:,} any plan may take (lfud.policy.MAX_PLAN_STEPS)")
            poses = r.array(f"segments/{i}/poses", (n, 7))
            key = f"segments/{i}/gripper"
            gripper = r.array(key, (n,)) if key in r.npz else None
            state = item.get("policy_state", "missing") if isinstance(item, dict) else None
            if state == "missing":
                raise SkillLibraryFormatError(f"{json_path}: field '{where}.policy_state' is missing (use null for no policy)")
            policy = None
            if state is not None:
                if not isinstance(state, dict):
                    raise SkillLibraryFormatError(f"{json_path}: field '{where}.policy_state' must be an object or null, got {type(state).__name__}")
                full = dict(state)
                policy = _build_policy(policy_class, policy_config, r)
                # only the arrays the policy's state has, each of the shape its settings and the example imply
                # (a missing one is named by set_state, after it has checked the state is of these settings)
                shapes = policy.state_arrays(n, gripper is not None)
                full.update({k: r.array(f"segments/{i}/policy/{k}", shape) for k, shape in shapes.items() if f"segments/{i}/policy/{k}" in r.npz})
                try:
                    policy.set_state(full)
                except (ValueError, TypeError) as e:
                    raise SkillLibraryFormatError(f"{json_path} / {npz_path}: '{where}.policy_state': {e}") from None
            policy_frame = r.get(item, "policy_frame", str, where)
            if policy_frame != TORSO_FRAME and policy_frame not in demos[demo].object_poses:
                raise SkillLibraryFormatError(f"{json_path}: field '{where}.policy_frame' is {policy_frame!r}, which is neither "
                                              f"{TORSO_FRAME!r} nor an object of demos[{demo}].object_poses")
            label, frame = r.integer(item, "label", where), r.frame(item, "frame", where)
            if (label, frame) != (skills[skill].label, skills[skill].frame):  # a skill is (label, frame): both must agree
                raise SkillLibraryFormatError(f"{json_path}: '{where}' has label {label} and frame {frame!r}, but its skill "
                                              f"skills[{skill}] has label {skills[skill].label} and frame {skills[skill].frame!r}")
            segments.append(LibrarySegment(
                demo=demo, order=r.integer(item, "order", where, minimum=0), start=start, end=end, label=label, skill=skill,
                frame=frame, times=times, poses=poses, gripper=gripper, policy=policy,
                policy_frame=policy_frame,
            ))
        _check_rate(rate_hz, segments, json_path, npz_path)
        return cls(skills=skills, demos=demos, segments=segments, labels=labels, rate_hz=rate_hz,
                   policy_config=policy_config, dimension_names=dimension_names)


def _check_rate(rate_hz: float, segments: list[LibrarySegment], json_path: Path, npz_path: Path) -> None:
    """``rate_hz`` must be the rate the segments' example times were sampled at (replay steps by ``1 / rate_hz``)."""
    steps = [np.diff(s.times) for s in segments if s.times.size > 1]
    if not steps:
        return
    step = float(np.median(np.concatenate(steps)))
    if not step > 0:
        raise SkillLibraryFormatError(f"{npz_path}: the segments' sample times must increase")
    if not math.isclose(step * rate_hz, 1.0, rel_tol=0.01):
        raise SkillLibraryFormatError(f"{json_path}: field 'rate_hz' is {rate_hz:g} Hz, but the segments' sample times in "
                                      f"{npz_path} are {step:g} s apart ({1.0 / step:g} Hz)")


class _Reader:
    """Typed field access for :meth:`SkillLibrary.load` with errors naming file and field."""

    def __init__(self, json_path: Path, npz_path: Path) -> None:
        self.json_path, self.npz_path = json_path, npz_path
        self.npz: NpzArchive | None = None  # arrays.npz, open while loading

    def _fail(self, field_name: str, message: str) -> SkillLibraryFormatError:
        return SkillLibraryFormatError(f"{self.json_path}: field '{field_name}' {message}")

    def get(self, obj: Any, key: str, kind: type, where: str = "") -> Any:
        name = f"{where}.{key}" if where else key
        if not isinstance(obj, dict):
            raise self._fail(where or key, f"must be an object, got {type(obj).__name__}")
        if key not in obj:
            raise self._fail(name, "is missing")
        value = obj[key]
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            raise self._fail(name, f"must be of type {kind.__name__}, got {type(value).__name__} {value!r:.80}")
        return value

    def integer(self, obj: Any, key: str, where: str, minimum: int | None = None) -> int:
        value = self.get(obj, key, int, where)
        if minimum is not None and value < minimum:
            raise self._fail(f"{where}.{key}", f"must be >= {minimum}, got {value}")
        return value

    def number(self, obj: Any, key: str, positive: bool = False) -> float:
        value = obj.get(key) if isinstance(obj, dict) else None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self._fail(key, f"must be a finite number, got {value!r}")
        if positive and not value > 0:
            raise self._fail(key, f"must be > 0, got {value}")
        return float(value)

    def frame(self, obj: Any, key: str, where: str) -> str | None:
        if not isinstance(obj, dict) or key not in obj:
            raise self._fail(f"{where}.{key}", "is missing (use null for no frame)")
        value = obj[key]
        if value is not None and not isinstance(value, str):
            raise self._fail(f"{where}.{key}", f"must be a frame name or null, got {value!r}")
        return value

    def pose(self, value: Any, name: str) -> np.ndarray:
        if not (isinstance(value, list) and len(value) == 7 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)):
            raise self._fail(name, f"must be a list of 7 numbers (x, y, z, qx, qy, qz, qw), got {value!r:.80}")
        pose = np.array(value, dtype=np.float64)
        if not np.all(np.isfinite(pose)) or not 0.5 < np.linalg.norm(pose[3:]) < 2.0:
            raise self._fail(name, f"must be a finite pose with a unit quaternion, got {value!r:.80}")
        return pose

    def array(self, key: str, shape: tuple[int, ...]) -> np.ndarray:
        a = self.npz.read(key, shape)  # missing, another shape or too large: refused before decompressing
        if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
            raise SkillLibraryFormatError(f"{self.npz_path}: array '{key}' contains NaN or inf")
        return a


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


def _policy_class(config: dict[str, Any], r: _Reader) -> type:
    """The class ``policy._target_`` names; it must be a registered policy (:func:`lfud.plugins.registered_targets`),
    checked before anything is imported: a library must never choose which code lfud runs."""
    from hydra.utils import get_class

    from lfud.plugins import registered_targets

    target = config.get("_target_")
    allowed = registered_targets("policy")
    if target not in allowed.values():
        names = ", ".join(f"{t} (policy={n})" for n, t in sorted(allowed.items()))
        raise r._fail("policy._target_", f"is {target!r:.200}, which is not a registered policy; lfud loads only these: {names}")
    try:
        cls = get_class(target)
    except Exception as e:  # noqa: BLE001 - an installed plugin that does not import (Hydra wraps the ImportError)
        raise r._fail("policy._target_", f"names {target!r}, which cannot be imported ({e})") from None
    if not (isinstance(cls, type) and all(callable(getattr(cls, name, None)) for name in ("plan", "set_state", "state_arrays"))):
        raise r._fail("policy._target_", f"names {target!r}, which is not a policy class with plan(), set_state() and state_arrays()")
    return cls


def _build_policy(cls: type, config: dict[str, Any], r: _Reader) -> Any:
    kwargs = {k: v for k, v in config.items() if k != "_target_"}
    try:
        return cls(**kwargs)
    except TypeError as e:
        raise r._fail("policy", f"does not match the constructor of {cls.__name__} ({e})") from None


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
                        dimension_names=names)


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

"""The skill library's file format: :meth:`lfud.skills.SkillLibrary.save` and :meth:`~lfud.skills.SkillLibrary.load`.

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
    frame the policy's coordinates are in, see :func:`lfud.skills.build_library`), ``policy_state``: the
    policy's scalar and string state entries, ``null`` for a segment without a policy).
``arrays.npz``
    ``labels/<demo>`` ``(T_i,)`` int64; ``segments/<i>/times`` ``(n,)`` s, ``segments/<i>/poses``
    ``(n, 7)``, ``segments/<i>/gripper`` ``(n,)`` (absent without a gripper dimension);
    ``segments/<i>/policy/<key>`` the policy's array state entries (float64, bit-exact); only those
    its ``state_arrays`` declares are read, each of the declared shape.

JSON floats are written with Python's shortest round-trip representation, so poses and the
policies' scalar state reload bit-identically; a loaded library plans exactly as the fitted one.

Loading checks every field before it is used and names the file and the field of the first that is
wrong (:class:`SkillLibraryFormatError`): the policy class must be a registered policy
(:func:`lfud.plugins.registered_targets`, checked before anything is imported), the JSON and the
arrays are read with bounds (:func:`lfud.files.read_json`, :class:`lfud.files.NpzArchive`), and
only the policy state arrays the policy declares are read, each of its declared shape.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from lfud.errors import ConfigError, InputError, InputNotFoundError, check_option_types, check_params
from lfud.files import NpzArchive, check_replaceable, install, lfud_version, read_json, staging_folder
from lfud.frames import TORSO_FRAME, Skill
from lfud.policy import MAX_PLAN_STEPS
from lfud.skills import LibraryDemo, LibrarySegment, SkillLibrary

FORMAT_NAME = "lfud.skill_library"
#: Version of the on-disk format written by :meth:`SkillLibrary.save`; loading refuses others.
FORMAT_VERSION = 1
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


def save_library(library: SkillLibrary, path: str | os.PathLike, *, overwrite: bool = False) -> Path:
    """:meth:`lfud.skills.SkillLibrary.save`: write ``library`` as the folder ``path``, atomically."""
    path = Path(path)
    check_replaceable(path, overwrite, "overwrite=True", library_files_lfud_wrote, "a skill library")
    payload, arrays = _to_payload(library)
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


def _to_payload(library: SkillLibrary) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """``library.json``'s content (without ``written_by``/``lfud_version``) and ``arrays.npz``'s arrays of ``library``."""
    arrays: dict[str, np.ndarray] = {}
    for d, lab in enumerate(library.labels):
        arrays[f"labels/{d}"] = np.asarray(lab, dtype=np.int64)
    segments = []
    for i, seg in enumerate(library.segments):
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
        "rate_hz": float(library.rate_hz),
        "policy": library.policy_config,
        "dimension_names": list(library.dimension_names),
        "robot": library.robot,
        "skills": [{"index": s.index, "label": int(s.label), "frame": s.frame} for s in library.skills],
        "demos": [
            {"episode_index": d.episode_index, "config_name": d.config_name, "num_steps": d.num_steps,
             "object_poses": {k: [float(x) for x in v] for k, v in d.object_poses.items()}, "segments": list(d.segments)}
            for d in library.demos
        ],
        "segments": segments,
    }
    return payload, arrays


def load_library(path: str | os.PathLike, library_class: type[SkillLibrary] = SkillLibrary) -> SkillLibrary:
    """:meth:`lfud.skills.SkillLibrary.load`: the library in the folder ``path``, an instance of ``library_class``."""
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
        return _from_payload(payload, r, library_class)


def _from_payload(payload: dict, r: "_Reader", library_class: type[SkillLibrary]) -> SkillLibrary:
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
    robot = payload.get("robot") or ""  # absent in libraries saved before robots were described
    if not isinstance(robot, str):
        raise r._fail("robot", f"must be a robot description's name (a string), got {robot!r:.60}")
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
    return library_class(skills=skills, demos=demos, segments=segments, labels=labels, rate_hz=rate_hz,
               policy_config=policy_config, dimension_names=dimension_names, robot=robot)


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

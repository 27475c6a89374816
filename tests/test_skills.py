"""Skill library: building from segments and frames, save/load round trip, bad files."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lfud.demonstration import Demonstration
from lfud.errors import OutputExistsError
from lfud.frames import FrameAssignment
from lfud.plugins.policies.dmp import DMPPolicy
from lfud.preprocess import DIMENSION_NAMES, PreprocessedDemos
from lfud.segmentation import Segmentation, true_phase_segmentation
from lfud.skill_library_file import FORMAT_VERSION, SkillLibraryFormatError
from lfud.skills import SkillLibrary, build_library, policy_config

RATE = 10.0


def _series(T: int, offset: float) -> np.ndarray:
    """``(T, 8)`` smooth pose + gripper series: a curve in xyz, a slow turn about z, a gripper closing."""
    t = np.arange(T) / RATE
    xyz = np.column_stack([0.4 + 0.1 * np.sin(t) + offset, 0.1 * t, -0.1 + 0.02 * np.cos(2 * t)])
    quat = Rotation.from_euler("z", 0.2 * t[:, None]).as_quat()
    grip = np.clip(1.5 - t, 0.0, 1.0)
    return np.column_stack([xyz, quat, grip])


def make_inputs(lengths=(20, 17), labels=None):
    """Two tiny demonstrations, their 'preprocessing', labels and frames, built by hand."""
    raws = [_series(T, 0.01 * i) for i, T in enumerate(lengths)]
    if labels is None:
        labels = [np.r_[[0] * 8, [1] * 7, [2] * 5], np.r_[[1] * 9, [2] * 7, [0]]]
    timestamps = [np.arange(T) / RATE for T in lengths]
    pre = PreprocessedDemos(timestamps=timestamps, raw=raws, normalized=[r.copy() for r in raws], mean=np.zeros(8),
                            scale=np.ones(8), original_timestamps=timestamps, dimension_names=DIMENSION_NAMES)
    poses = [{"cup": np.array([0.5, 0.1 * i, 0.0, 0, 0, 0, 1.0]), "board": np.array([0.6, -0.1, 0.0, 0, 0, 0.3826834, 0.9238795])}
             for i in range(len(lengths))]
    demos = [Demonstration(robot="pr2", joint_positions=np.zeros((T, 7)), gripper=np.ones(T), fps=RATE, object_poses=p,
                           config_name=f"config_{i}", episode_index=10 + i) for i, (T, p) in enumerate(zip(lengths, poses))]
    seg = Segmentation(labels=labels)
    frame_of_label = {0: "torso", 1: "cup", 2: "board"}
    frames = [frame_of_label[s.label] for s in seg.segments]
    frames[-1] = None  # the last, one-step segment of demo 1 stays unassigned
    return demos, pre, seg, FrameAssignment.from_frames(seg.segments, frames)


@pytest.fixture(scope="module")
def library():
    demos, pre, seg, fa = make_inputs()
    return build_library(demos, pre, seg, fa, lambda: DMPPolicy(approximator="fourier", num_bases=8))


def test_build_cuts_examples_with_shared_boundaries(library):
    demos, pre, seg, fa = make_inputs()
    assert [d.config_name for d in library.demos] == ["config_0", "config_1"]
    assert [d.episode_index for d in library.demos] == [10, 11]
    np.testing.assert_array_equal(library.demos[1].object_poses["cup"], demos[1].object_poses["cup"])
    assert library.rate_hz == pytest.approx(RATE)
    assert library.skills == fa.skills
    # Demo 0: labels 0 0..7 | 1 8..14 | 2 15..19; examples share the next segment's first sample.
    s0, s1, s2 = library.demo_segments(0)
    assert (s0.start, s0.end, s0.label, s0.frame, s0.order) == (0, 8, 0, "torso", 0)
    np.testing.assert_array_equal(s0.poses, pre.raw[0][0:9, :7])
    np.testing.assert_array_equal(s0.gripper, pre.raw[0][0:9, 7])
    np.testing.assert_array_equal(s0.times, pre.timestamps[0][0:9])
    np.testing.assert_array_equal(s1.poses[0], s0.poses[-1])
    # The last segment ends at the demonstration's last sample.
    np.testing.assert_array_equal(s2.poses, pre.raw[0][15:20, :7])
    assert s2.duration == pytest.approx(0.4)
    # Demo 1's final one-step segment has a 1-sample example: no policy, not replayed, no frame.
    last = library.demo_segments(1)[-1]
    assert last.times.size == 1 and last.policy is None and last.frame is None
    assert [s.order for s in library.replayed_segments(1)] == [0, 1]
    assert library.missing_frames(1) == []
    # Policies of object-frame skills are fitted in that object's coordinates, the rest in torso ones.
    assert [s.policy_frame for s in library.segments] == ["torso", "cup", "board", "cup", "board", "torso"]
    local_goal = s1.policy.get_state()["goal"]
    np.testing.assert_allclose(local_goal[:3], s1.goal[:3] - demos[0].object_poses["cup"][:3], atol=1e-12)
    # Skill indices follow the frame assignment.
    assert [s.skill for s in library.segments] == fa.segment_skill.tolist()
    # A fitted policy reproduces its own example's goal.
    plan = s1.policy.plan(s1.poses[0], s1.goal)
    np.testing.assert_allclose(plan.poses[-1, :3], s1.goal[:3], atol=0.01)


def test_build_rejects_inputs_that_do_not_belong_together():
    demos, pre, seg, fa = make_inputs()
    with pytest.raises(ValueError, match="one preprocessed series and one label sequence per demonstration"):
        build_library(demos[:1], pre, seg, fa, DMPPolicy)
    short = Segmentation(labels=[seg.labels[0][:-1], seg.labels[1]])
    with pytest.raises(ValueError, match=r"labels\[0\] has shape \(19,\)"):
        build_library(demos, pre, short, FrameAssignment.from_frames(short.segments, [None] * len(short.segments)), DMPPolicy)
    other = Segmentation(labels=[np.zeros(20, int), np.zeros(17, int)])
    with pytest.raises(ValueError, match="not computed on this segmentation"):
        build_library(demos, pre, other, fa, DMPPolicy)


def test_examples_can_come_from_a_second_preprocessing():
    demos, pre, seg, fa = make_inputs()
    shifted = PreprocessedDemos(pre.timestamps, [r + np.r_[0.05, np.zeros(7)] for r in pre.raw], pre.normalized, pre.mean,
                                pre.scale, pre.original_timestamps, pre.dimension_names)
    lib = build_library(demos, pre, seg, fa, DMPPolicy, examples=shifted)
    np.testing.assert_array_equal(lib.segments[0].poses, shifted.raw[0][0:9, :7])
    bad = PreprocessedDemos([t[:-1] for t in pre.timestamps], [r[:-1] for r in pre.raw], pre.normalized, pre.mean, pre.scale,
                            pre.original_timestamps, pre.dimension_names)
    with pytest.raises(ValueError, match="examples timestamps of demo 0"):
        build_library(demos, pre, seg, fa, DMPPolicy, examples=bad)


def test_save_load_round_trip_plans_bit_identically(library, tmp_path):
    path = library.save(tmp_path / "lib")
    payload = json.loads((path / "library.json").read_text())
    assert payload["format_version"] == FORMAT_VERSION and payload["policy"]["approximator"] == "fourier"
    loaded = SkillLibrary.load(path)
    assert loaded.skills == library.skills
    assert loaded.rate_hz == library.rate_hz and loaded.policy_config == library.policy_config
    for a, b in zip(library.labels, loaded.labels):
        np.testing.assert_array_equal(a, b)
    for d, (da, db) in enumerate(zip(library.demos, loaded.demos)):
        assert (da.config_name, da.episode_index, da.num_steps, da.segments) == (db.config_name, db.episode_index, db.num_steps, db.segments)
        for name in da.object_poses:
            np.testing.assert_array_equal(da.object_poses[name], db.object_poses[name])
    goal_shift = np.array([0.03, -0.02, 0.01, 0, 0, 0, 0])
    for sa, sb in zip(library.segments, loaded.segments):
        fields = ("demo", "order", "start", "end", "label", "skill", "frame", "policy_frame")
        assert [getattr(sa, f) for f in fields] == [getattr(sb, f) for f in fields]
        np.testing.assert_array_equal(sa.poses, sb.poses)
        np.testing.assert_array_equal(sa.times, sb.times)
        if sa.policy is None:
            assert sb.policy is None
            continue
        assert isinstance(sb.policy, DMPPolicy) and sb.policy.num_bases == 8
        pa = sa.policy.plan(sa.poses[0], sa.goal + goal_shift, dt=0.05)
        pb = sb.policy.plan(sa.poses[0], sa.goal + goal_shift, dt=0.05)
        np.testing.assert_array_equal(pa.poses, pb.poses)
        np.testing.assert_array_equal(pa.gripper, pb.gripper)


@pytest.mark.parametrize("approximator", ["linear", "rbf"])
@pytest.mark.parametrize("orientation", ["components", "quaternion"])
def test_dmp_state_round_trip_for_every_variant(approximator, orientation, tmp_path):
    demos, pre, seg, fa = make_inputs()
    lib = build_library(demos, pre, seg, fa, lambda: DMPPolicy(approximator=approximator, orientation=orientation, num_bases=6))
    loaded = SkillLibrary.load(lib.save(tmp_path / "lib"))
    sa, sb = lib.segments[1], loaded.segments[1]
    goal = sa.goal.copy()
    goal[:3] += 0.05
    np.testing.assert_array_equal(sa.policy.plan(sa.poses[0], goal).poses, sb.policy.plan(sa.poses[0], goal).poses)


def test_save_is_atomic_and_refuses_to_overwrite(library, tmp_path):
    path = library.save(tmp_path / "lib")
    with pytest.raises(FileExistsError, match="overwrite=True"):
        library.save(path)
    assert json.loads((path / "library.json").read_text())["written_by"] == "lfud"  # what overwrite may replace
    before = (path / "arrays.npz").stat().st_ino
    library.save(path, overwrite=True)
    assert (path / "arrays.npz").stat().st_ino != before and (path / "library.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lib"]  # no temporary folders left
    notes = tmp_path / "notes"  # overwrite replaces a skill library, never a folder of the user's
    notes.mkdir()
    (notes / "keep.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="notes exists and is not a skill library lfud wrote"):
        library.save(notes, overwrite=True)
    assert [p.name for p in notes.iterdir()] == ["keep.txt"]


def test_overwrite_keeps_a_library_with_the_users_files_or_one_lfud_did_not_write(library, tmp_path):
    """Issue 16, items 5-6 for libraries: the user's file inside a library is named, and a library.json that
    lfud did not write (no written_by) is not replaced; nothing is deleted."""
    path = library.save(tmp_path / "lib")
    (path / "NOTES.md").write_text("mine")
    with pytest.raises(FileExistsError, match=r"lib holds files lfud did not write there \(NOTES.md\)"):
        library.save(path, overwrite=True)
    assert (path / "NOTES.md").read_text() == "mine"
    (path / "NOTES.md").unlink()
    payload = json.loads((path / "library.json").read_text())
    del payload["written_by"]
    (path / "library.json").write_text(json.dumps(payload))
    with pytest.raises(FileExistsError, match="not a skill library lfud wrote"):
        library.save(path, overwrite=True)
    assert "written_by" not in json.loads((path / "library.json").read_text())



def test_load_accepts_the_json_file_and_points_from_a_run_folder_to_its_library(library, tmp_path):
    path = library.save(tmp_path / "run" / "library")
    assert len(SkillLibrary.load(path / "library.json").segments) == len(library.segments)
    with pytest.raises(FileNotFoundError, match=r"did you mean .*run/library"):
        SkillLibrary.load(tmp_path / "run")


def test_policy_config_names_class_and_arguments():
    cfg = policy_config(DMPPolicy(K=64.0, approximator="rbf", goal_threshold=[0.01] * 7))
    assert cfg["_target_"] == "lfud.plugins.policies.dmp.DMPPolicy"
    assert cfg["K"] == 64.0 and cfg["approximator"] == "rbf" and cfg["goal_threshold"] == [0.01] * 7 and cfg["D"] is None


def _edit_json(path, edit):
    payload = json.loads((path / "library.json").read_text())
    edit(payload)
    (path / "library.json").write_text(json.dumps(payload))


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda p: p.update(format_version=99), r"library\.json: field 'format_version' is 99; this lfud reads version 1"),
        (lambda p: p.update(format="something"), r"library\.json: field 'format' must be 'lfud.skill_library'"),
        (lambda p: p["segments"][2].update(start="x"), r"library\.json: field 'segments\[2\]\.start' must be of type int"),
        (lambda p: p["segments"][0].pop("frame"), r"field 'segments\[0\]\.frame' is missing"),
        (lambda p: p["segments"][1].update(skill=50), r"field 'segments\[1\]\.skill' is 50, but there are"),
        (lambda p: p["demos"][0]["object_poses"].update(cup=[1, 2]), r"field 'demos\[0\]\.object_poses\.cup' must be a list of 7 numbers"),
        (lambda p: p["demos"][1].update(segments=[3, 99]), r"field 'demos\[1\]\.segments\[1\]' must index 'segments'"),
        (lambda p: p.update(rate_hz=-1), r"field 'rate_hz' must be > 0"),
        (lambda p: p.update(rate_hz=20), r"field 'rate_hz' is 20 Hz, but the segments' sample times in .*arrays\.npz are 0\.1 s apart \(10 Hz\)"),
        (lambda p: p.update(dimension_names=["x", 3]), r"field 'dimension_names' must be a list of strings"),
        (lambda p: p["segments"][1].update(policy_frame="lamp"), r"field 'segments\[1\]\.policy_frame' is 'lamp', which is neither"),
        (lambda p: p["policy"].update(_target_="os.path.join"), r"field 'policy\._target_' is 'os.path.join', which is not a registered policy; lfud loads only these: lfud\.plugins\.policies\.dmp\.DMPPolicy \(policy=dmp\)"),
        (lambda p: p["policy"].update(approximator="linear"), r"'segments\[0\]\.policy_state': DMP state was learned with approximator='fourier'"),
        (lambda p: p["segments"][0]["policy_state"].pop("tau"), r"'segments\[0\]\.policy_state': DMP state lacks 'tau'"),
        (lambda p: p["segments"][0].update(frame="robot_bx"), r"'segments\[0\]' has label \d+ and frame 'robot_bx', but its skill"),
    ],
)
def test_malformed_library_json_names_file_and_field(library, tmp_path, edit, message):
    path = library.save(tmp_path / "lib")
    _edit_json(path, edit)
    with pytest.raises(SkillLibraryFormatError, match=message):
        SkillLibrary.load(path)


def test_a_saved_library_has_the_permissions_of_any_new_folder(library, tmp_path):
    import os
    import stat

    umask = os.umask(0o022)
    try:
        path = library.save(tmp_path / "lib")
    finally:
        os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o755  # not mkdtemp's 0700: others on a shared machine can read it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lib"]  # no staging folder left


def test_broken_files_give_clear_errors(library, tmp_path):
    with pytest.raises(FileNotFoundError, match="skill library .*nowhere does not exist"):
        SkillLibrary.load(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="not a skill library folder"):
        SkillLibrary.load(tmp_path / "empty")
    path = library.save(tmp_path / "lib")
    (path / "library.json").write_text("{not json")
    with pytest.raises(SkillLibraryFormatError, match=r"library\.json: not valid JSON"):
        SkillLibrary.load(path)
    path = library.save(tmp_path / "lib2")
    arrays = dict(np.load(path / "arrays.npz"))
    arrays["segments/1/poses"] = arrays["segments/1/poses"][:, :6]
    np.savez(path / "arrays.npz", **arrays)
    with pytest.raises(SkillLibraryFormatError, match=r"arrays\.npz: array 'segments/1/poses' must have shape \(\d+, 7\)"):
        SkillLibrary.load(path)
    del arrays["labels/1"]
    np.savez(path / "arrays.npz", **arrays)
    with pytest.raises(SkillLibraryFormatError, match=r"arrays\.npz: array 'labels/1' is missing"):
        SkillLibrary.load(path)
    (path / "arrays.npz").write_bytes(b"garbage")
    with pytest.raises(SkillLibraryFormatError, match=r"arrays\.npz: not a \.npz archive \(no zip structure\)"):
        SkillLibrary.load(path)
    (path / "arrays.npz").write_bytes(b"PK\x05\x06" + b"\x00" * 18)  # an empty zip: readable, but no arrays
    with pytest.raises(SkillLibraryFormatError, match=r"arrays\.npz: array 'labels/0' is missing"):
        SkillLibrary.load(path)
    shutil.rmtree(path)


def test_true_phase_segmentation_is_nearest_in_time_and_compact():
    phase = np.r_[[3] * 7, [5] * 8, [3] * 5]  # 20 samples at 20 Hz: 0.0 .. 0.95 s
    demo = Demonstration(robot="pr2", joint_positions=np.zeros((20, 7)), gripper=np.ones(20), fps=20.0, true_phase=phase)
    ts = np.arange(10) / 10.0  # resampled at 10 Hz: sample k <-> original 2k
    pre = PreprocessedDemos([ts], [np.zeros((10, 8))], [np.zeros((10, 8))], np.zeros(8), np.ones(8), [np.arange(20) / 20.0], DIMENSION_NAMES)
    seg = true_phase_segmentation([demo], pre)
    np.testing.assert_array_equal(seg.labels[0], [0, 0, 0, 0, 1, 1, 1, 1, 0, 0])
    assert seg.diagnostics["phase_of_label"] == [3, 5]
    with pytest.raises(ValueError, match="has no true_phase"):
        true_phase_segmentation([Demonstration(robot="pr2", joint_positions=np.zeros((20, 7)), gripper=np.ones(20), fps=20.0)], pre)


def test_a_library_cannot_make_lfud_import_a_module_of_its_choosing(library, tmp_path, monkeypatch):
    """``policy._target_`` may only name a registered policy; anything else is refused before any import."""
    marker = tmp_path / "imported"
    modules = tmp_path / "modules"
    modules.mkdir()
    (modules / "lfud_evil_policy.py").write_text(f"open({str(marker)!r}, 'w').write('ran')\nclass Policy:\n    pass\n")
    monkeypatch.syspath_prepend(str(modules))
    path = library.save(tmp_path / "lib")
    for target in ("lfud_evil_policy.Policy", "lfud_evil_policy"):
        _edit_json(path, lambda p: p["policy"].update(_target_=target))
        with pytest.raises(SkillLibraryFormatError, match=rf"library\.json: field 'policy\._target_' is '{target}', which is not a registered policy; "
                                                          r"lfud loads only these: lfud\.plugins\.policies\.dmp\.DMPPolicy \(policy=dmp\)"):
            SkillLibrary.load(path)
    assert not marker.exists()
    assert SkillLibrary.load(library.save(tmp_path / "again")).policy_config["_target_"] == "lfud.plugins.policies.dmp.DMPPolicy"  # what save writes


@pytest.mark.parametrize("option, value, message", [
    ("integrate_iter", 10**9, r"integrate_iter must be an integer in 1\.\.1000, got 1000000000"),
    ("max_duration_factor", 1e9, r"max_duration_factor must be in 1\.\.100 \(plans last at least tau\), got 1000000000\.0"),
    ("num_bases", 10**7, r"num_bases must be an integer in 0\.\.1000 for 'fourier', got 10000000"),
])
def test_a_policy_option_without_bound_refuses_the_library_at_load(library, tmp_path, option, value, message):
    path = library.save(tmp_path / "lib")
    _edit_json(path, lambda p: p["policy"].update({option: value}))
    with pytest.raises(SkillLibraryFormatError, match=rf"library\.json: field 'policy' is refused: {message}"):
        SkillLibrary.load(path)


def test_a_library_cannot_make_a_plan_exhaust_memory(library, tmp_path):
    """Values in library.json / arrays.npz that size a plan (the policy's dt, the rate, a segment's duration)
    are refused at load, naming the field, before any plan allocates (dt=1e-9 was OOM-killed)."""
    import tracemalloc

    path = library.save(tmp_path / "lib")
    SkillLibrary.load(path)  # imports done: the peak below is the loading's
    tracemalloc.start()
    try:
        _edit_json(path, lambda p: p["segments"][0]["policy_state"].update(dt=1e-9))
        with pytest.raises(SkillLibraryFormatError, match=r"'segments\[0\]\.policy_state': DMP state 'dt' is 1e-09 s"):
            SkillLibrary.load(path)
        _edit_json(path, lambda p: p["segments"][0]["policy_state"].update(dt=library.segments[0].policy.dt_) or p.update(rate_hz=1e9))
        with pytest.raises(SkillLibraryFormatError, match=r"library\.json: field 'rate_hz' is 1e\+09 Hz, more than the 10000 Hz"):
            SkillLibrary.load(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 10 << 20
    _edit_json(path, lambda p: p.update(rate_hz=library.rate_hz))
    with np.load(path / "arrays.npz") as npz:
        arrays = dict(npz)
    arrays["segments/0/times"] = arrays["segments/0/times"] * 1e7  # a segment lasting years
    np.savez(path / "arrays.npz", **arrays)
    with pytest.raises(SkillLibraryFormatError, match=r"arrays\.npz: array 'segments/0/times' spans [\d.e+]+ s, [\d.e+]+ steps at rate_hz, more than the 2,000,000"):
        SkillLibrary.load(path)
    arrays["segments/0/times"] = arrays["segments/0/times"][::-1].copy()
    np.savez(path / "arrays.npz", **arrays)
    with pytest.raises(SkillLibraryFormatError, match=r"array 'segments/0/times' must increase"):
        SkillLibrary.load(path)


def test_library_json_is_read_only_up_to_a_bound(library, tmp_path):
    from lfud.files import MAX_JSON_BYTES

    path = library.save(tmp_path / "lib")
    with open(path / "library.json", "r+b") as f:  # sparse: never read
        f.truncate(MAX_JSON_BYTES + 1)
    with pytest.raises(SkillLibraryFormatError, match=rf"lib/library\.json is {MAX_JSON_BYTES + 1:,} bytes, more than the {MAX_JSON_BYTES:,} bytes lfud reads"):
        SkillLibrary.load(path)
    with pytest.raises(OutputExistsError, match="not a skill library lfud wrote"):  # and it does not mark the folder as lfud's
        library.save(path, overwrite=True)


def test_arrays_npz_is_read_only_as_far_as_library_json_declares_it(library, tmp_path):
    from test_files import add_declared_only

    path = library.save(tmp_path / "lib")
    add_declared_only(path / "arrays.npz", "junk", (10**6, 10**6))  # a key lfud never reads, declaring 8 TB
    add_declared_only(path / "arrays.npz", "segments/99/policy/forcing.values", (10**6, 10**6))  # no such segment: never read either
    assert len(SkillLibrary.load(path).segments) == len(library.segments)  # reading them would be a MemoryError
    # a policy key its state does not have is never read either (the policy declares its arrays: state_arrays)
    add_declared_only(path / "arrays.npz", "segments/0/policy/junk", (10**6, 10**6))
    assert len(SkillLibrary.load(path).segments) == len(library.segments)
    # the arrays it does have, and the examples, must have the shapes library.json and the policy's settings imply,
    # checked from the header, before anything is allocated
    n = library.segments[0].times.size
    for key, declared, want in [("segments/0/policy/forcing.weights", (10**6, 10**6), (9, 7)), ("segments/0/policy/u", (2 * 10**8,), (n,)),
                                ("segments/0/times", (2 * 10**8,), (n,))]:
        saved = library.save(tmp_path / key.replace("/", "_"))
        add_declared_only(saved / "arrays.npz", key, declared)
        with pytest.raises(SkillLibraryFormatError, match=rf"arrays\.npz: array '{key}' must have shape {re.escape(str(want))}, got {re.escape(str(declared))}"):
            SkillLibrary.load(saved)
    _edit_json(path, lambda p: p["segments"][0].update(num_samples=2 * 10**8))  # more samples than its steps
    with pytest.raises(SkillLibraryFormatError, match=r"library\.json: 'segments\[0\]' has start 0, end \d+ and num_samples 200000000, but a segment"):
        SkillLibrary.load(path)

"""LeRobot dataset I/O: round trip, lerobot's own loader and tools, bad input, no clobbering."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from lfud.dataset import DatasetError, dataset_features, load_demonstrations, save_demonstrations, summarize
from lfud.demonstration import Demonstration

OBJECTS = ("robot_box", "male_box", "female_box", "marker_holder")


def _random_pose(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return np.concatenate([rng.uniform(-1, 1, 3), q / np.linalg.norm(q)])


def make_demo(rng: np.random.Generator, T: int, config: str, camera: bool = False) -> Demonstration:
    q = np.cumsum(rng.normal(scale=0.01, size=(T, 7)), axis=0)
    ee = np.stack([_random_pose(rng) for _ in range(T)])
    return Demonstration(
        robot="pr2",
        joint_positions=q,
        gripper=np.clip(np.linspace(1, 0, T) + rng.normal(scale=0.01, size=T), 0, 1),
        fps=100.0,
        object_poses={o: _random_pose(rng) for o in OBJECTS},
        true_object_poses={o: _random_pose(rng) for o in OBJECTS},
        ee_pose=ee,
        action=np.column_stack([q + 0.001, np.ones(T)]),
        task="fill out the survey",
        config_name=config,
        true_phase=np.repeat(np.arange(3), [T // 3, T // 3, T - 2 * (T // 3)]),
        phase_names=["reach", "grasp", "draw"],
        camera={"rgb": rng.integers(0, 255, (6, 8, 3), dtype=np.uint8), "depth": rng.random((6, 8), dtype=np.float32)} if camera else {},
    )


@pytest.fixture(scope="module")
def demos() -> list[Demonstration]:
    rng = np.random.default_rng(0)
    return [make_demo(rng, 40, "config_a", camera=True), make_demo(rng, 55, "config_b"), make_demo(rng, 31, "config_a")]


@pytest.fixture(scope="module")
def written(demos, tmp_path_factory) -> Path:
    return save_demonstrations(demos, tmp_path_factory.mktemp("ds") / "whiteboard")


def test_round_trip_gives_same_arrays_and_episode_facts(demos, written):
    back = load_demonstrations(written)
    assert len(back) == len(demos)
    for k, (a, b) in enumerate(zip(demos, back)):
        assert b.episode_index == k
        assert b.fps == a.fps and b.task == a.task and b.config_name == a.config_name
        f32 = lambda x: np.asarray(x, np.float32).astype(np.float64)  # noqa: E731 - stored as float32
        np.testing.assert_array_equal(b.joint_positions, f32(a.joint_positions))
        np.testing.assert_array_equal(b.gripper, f32(a.gripper))
        np.testing.assert_array_equal(b.ee_pose, f32(a.ee_pose))
        np.testing.assert_array_equal(b.action, f32(a.action))
        np.testing.assert_array_equal(b.true_phase, a.true_phase)
        assert b.phase_names == a.phase_names
        assert list(b.object_poses) == list(OBJECTS)
        for o in OBJECTS:
            np.testing.assert_array_equal(b.object_poses[o], f32(a.object_poses[o]))
            np.testing.assert_array_equal(b.true_object_poses[o], f32(a.true_object_poses[o]))
    np.testing.assert_array_equal(back[0].camera["rgb"], demos[0].camera["rgb"])
    np.testing.assert_array_equal(back[0].camera["depth"], demos[0].camera["depth"])
    assert back[1].camera == {}


def test_episode_subset(written, demos):
    back = load_demonstrations(written, episodes=[2, 0])
    assert [d.episode_index for d in back] == [2, 0]
    assert back[0].num_steps == demos[2].num_steps
    with pytest.raises(DatasetError, match=r"episodes \[7\] do not exist"):
        load_demonstrations(written, episodes=[7])
    # a repeat would weigh one demonstration double; an empty or non-numeric selection is a typo
    with pytest.raises(DatasetError, match=r"episodes \[0\] are selected more than once"):
        load_demonstrations(written, episodes=[0, 2, 0])
    with pytest.raises(DatasetError, match="the episode selection is empty"):
        load_demonstrations(written, episodes=[])
    with pytest.raises(DatasetError, match="must be a list of episode indices, got 'foo'"):
        load_demonstrations(written, episodes="foo")
    with pytest.raises(DatasetError, match="must be whole numbers"):
        load_demonstrations(written, episodes=[0, 1.5])


def test_a_damaged_dataset_names_the_broken_file(written, tmp_path):
    """A truncated data file, a missing episode index, or data columns that info.json does not declare each give
    one DatasetError naming the file (lerobot alone says "An error occurred while generating the dataset", or
    asks the Hub for the missing index and blames the network)."""
    truncated, no_index, undeclared = (tmp_path / name for name in ("truncated", "no_index", "undeclared"))
    for copy in (truncated, no_index, undeclared):
        shutil.copytree(written, copy)
    data_file = next((truncated / "data").rglob("*.parquet"))
    data_file.write_bytes(data_file.read_bytes()[: data_file.stat().st_size // 2])
    with pytest.raises(DatasetError, match=r"data/chunk-000/file-000.parquet cannot be read"):
        load_demonstrations(truncated)
    shutil.rmtree(no_index / "meta" / "episodes")
    with pytest.raises(DatasetError, match=r"meta/episodes/ has no parquet files"):
        load_demonstrations(no_index)
    info = json.loads((undeclared / "meta" / "info.json").read_text())
    del info["features"]["observation.ee_pose"]
    (undeclared / "meta" / "info.json").write_text(json.dumps(info))
    with pytest.raises(DatasetError, match=r"file-000.parquet does not match meta/info.json; columns not declared as features: \['observation.ee_pose'\]"):
        load_demonstrations(undeclared)


def test_the_sidecar_camera_files_must_lie_inside_the_dataset(written, demos, tmp_path):
    """A camera file name read from meta/lfud/dataset.json may not lead to any other .npz on the machine."""
    elsewhere = tmp_path / "secret.npz"
    np.savez(elsewhere, rgb=np.zeros((2, 2, 3), np.uint8))
    ds = tmp_path / "ds"
    shutil.copytree(written, ds)
    sidecar = ds / "meta" / "lfud" / "dataset.json"
    meta = json.loads(sidecar.read_text())
    camera = ds / meta["camera_files"]["0"]
    for name, why in [(str(elsewhere), "relative to it and without '..'"), ("../secret.npz", "without '..'")]:
        sidecar.write_text(json.dumps(meta | {"camera_files": {"0": name}}))
        with pytest.raises(DatasetError, match=rf"dataset .*ds: meta/lfud/dataset.json field 'camera_files.0' is .*{why}"):
            load_demonstrations(ds, episodes=[0])
    os.symlink(elsewhere, ds / "meta" / "lfud" / "camera" / "link.npz")  # a link out is refused wherever it lies (_check_links)
    sidecar.write_text(json.dumps(meta | {"camera_files": {"0": "meta/lfud/camera/link.npz"}}))
    with pytest.raises(DatasetError, match=r"dataset .*ds: an entry of the dataset is 'meta/lfud/camera/link.npz', which leads outside .* symbolic link"):
        load_demonstrations(ds, episodes=[0])
    (ds / "meta" / "lfud" / "camera" / "link.npz").unlink()
    sidecar.write_text(json.dumps(meta))
    from test_files import add_declared_only

    add_declared_only(camera, "extra", (10**6, 10**6))  # an array lfud never reads costs nothing
    assert sorted(load_demonstrations(ds, episodes=[0])[0].camera) == ["depth", "rgb"]
    add_declared_only(camera, "depth", (10**5, 10**5), "<f4")  # declaring 40 GB
    with pytest.raises(DatasetError, match=r"camera/episode_000000\.npz: array 'depth' declares shape \(100000, 100000\) of float32"):
        load_demonstrations(ds, episodes=[0])
    camera.write_bytes(camera.read_bytes()[:-10])  # truncated
    with pytest.raises(DatasetError, match=r"camera file meta/lfud/camera/episode_000000\.npz of episode 0 is not a readable \.npz \(BadZipFile"):
        load_demonstrations(ds, episodes=[0])


def test_info_json_path_templates_must_lead_inside_the_dataset(written, tmp_path):
    """lerobot reads and copies files at root / data_path, root / video_path (lfud-label-dataset copies videos)."""
    ds = tmp_path / "ds"
    shutil.copytree(written, ds)
    info = json.loads((ds / "meta" / "info.json").read_text())
    for edit, message in [({"data_path": "../../{chunk_index}.parquet"}, r"field 'data_path' is '\.\./\.\./0\.parquet': it must be a path inside"),
                          ({"video_path": "/home/{video_key}", "features": info["features"] | {"cam": {"dtype": "video", "shape": [1, 1, 3]}}},
                           r"field 'video_path' for video feature 'cam' is '/home/cam'"),
                          ({"data_path": "data/{nope}.parquet"}, r"field 'data_path' must be a path template")]:
        (ds / "meta" / "info.json").write_text(json.dumps(info | edit))
        with pytest.raises(DatasetError, match=rf"dataset .*ds: meta/info.json {message}"):
            load_demonstrations(ds)


def test_no_entry_of_a_dataset_may_link_outside_it(written, tmp_path):
    """Any file or folder under data/, videos/, meta/ (not only chunk 0 / file 0 of the path templates) that is a
    symbolic link leading out of the dataset is refused, naming it and saying how to make a real copy."""
    outside = tmp_path / "outside"
    shutil.copytree(written / "data", outside)
    ds = tmp_path / "ds"
    shutil.copytree(written, ds)
    data_file = next((ds / "data").rglob("*.parquet"))
    links = {"data/chunk-000/file-001.parquet": next(outside.rglob("*.parquet")),  # another file index
             "data/chunk-001": outside / "chunk-000",  # a folder: another chunk
             "videos/observation.images.cam/chunk-000/file-000.mp4": tmp_path / "x.mp4",  # a video (need not exist)
             "meta/episodes": outside,
             "data": outside}
    for rel, target in links.items():
        link = ds / rel
        if link.is_dir() and not link.is_symlink():
            shutil.move(link, tmp_path / "aside")
        link.parent.mkdir(parents=True, exist_ok=True)
        os.symlink(target, link)
        with pytest.raises(DatasetError, match=rf"dataset .*ds: an entry of the dataset is '{rel}', which leads outside .*ds \(a symbolic link to .*\): refusing to read it; "
                                               r"lfud reads a dataset only from its own folder .* e\.g\. cp -rL"):
            load_demonstrations(ds)
        link.unlink()
        if (tmp_path / "aside").exists():
            shutil.move(tmp_path / "aside", link)
    # links that stay inside the dataset are fine (and a link back up is walked once)
    os.symlink(data_file.name, data_file.parent / "same.parquet.lnk")
    os.symlink("..", ds / "meta" / "up")
    assert len(load_demonstrations(ds)) > 0


def test_json_files_of_a_dataset_are_read_only_up_to_a_bound(written, tmp_path):
    from lfud.files import MAX_JSON_BYTES

    for rel in ("meta/info.json", "meta/lfud/dataset.json"):
        ds = tmp_path / rel.replace("/", "_")
        shutil.copytree(written, ds)
        with open(ds / rel, "r+b") as f:  # sparse: never written, never read
            f.truncate(MAX_JSON_BYTES + 1)
        with pytest.raises(DatasetError, match=rf"^dataset .*: {rel} is {MAX_JSON_BYTES + 1:,} bytes, more than the {MAX_JSON_BYTES:,} bytes lfud reads"):
            load_demonstrations(ds)


def test_lerobot_own_loader_opens_it(written, demos):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("lfud/test", root=written, video_backend="pyav")
    assert ds.num_episodes == 3 and ds.num_frames == sum(d.num_steps for d in demos)
    item = ds[41]  # second frame of episode 1
    assert int(item["episode_index"]) == 1 and int(item["frame_index"]) == 1
    np.testing.assert_allclose(item["observation.state"].numpy()[:7], demos[1].joint_positions[1], atol=1e-6)
    assert item["task"] == "fill out the survey"
    assert ds.meta.features["observation.object_poses"]["names"][:2] == ["robot_box.x", "robot_box.y"]


def test_facts_survive_lerobot_delete_episodes(written, demos, tmp_path):
    from lerobot.datasets.dataset_tools import delete_episodes
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("lfud/test", root=written, video_backend="pyav")
    delete_episodes(ds, episode_indices=[0], output_dir=tmp_path / "pruned", repo_id="lfud/pruned")
    back = load_demonstrations(tmp_path / "pruned")
    assert [d.config_name for d in back] == ["config_b", "config_a"]
    np.testing.assert_allclose(back[0].object_poses["male_box"], demos[1].object_poses["male_box"], atol=1e-6)
    np.testing.assert_array_equal(back[1].true_phase, demos[2].true_phase)


def test_lerobot_rerun_visualiser_accepts_it(written, tmp_path, monkeypatch):
    monkeypatch.delenv("RERUN", raising=False)  # conftest turns rerun off for every other test
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.scripts.lerobot_dataset_viz import visualize_dataset

    ds = LeRobotDataset("lfud/test", root=written, episodes=[1], video_backend="pyav")
    rrd = visualize_dataset(ds, episode_index=1, save=True, output_dir=tmp_path, batch_size=16, num_workers=0)
    assert Path(rrd).is_file() and Path(rrd).stat().st_size > 0


def test_refuses_to_overwrite_and_keeps_original(demos, written, tmp_path):
    before = sorted(p.relative_to(written) for p in written.rglob("*"))
    with pytest.raises(FileExistsError, match="refusing to overwrite"):
        save_demonstrations(demos[:1], written)
    assert sorted(p.relative_to(written) for p in written.rglob("*")) == before
    copy = tmp_path / "copy"
    shutil.copytree(written, copy)
    save_demonstrations(demos[1:2], copy, overwrite=True)
    assert len(load_demonstrations(copy)) == 1


def test_overwrite_replaces_only_a_dataset_never_a_users_folder(demos, tmp_path, monkeypatch):
    """``overwrite`` deletes what it replaces, so it may replace only an earlier output of lfud's (or an empty
    folder); a user's folder, the working directory or a file is refused and left as it was."""
    from lfud.dataset import check_output

    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "important.txt").write_text("keep me")
    with pytest.raises(FileExistsError, match="notes exists and is not a dataset or a skill export lfud wrote.*refusing to replace it even with overwrite"):
        save_demonstrations(demos[:1], notes, overwrite=True)
    assert [p.name for p in notes.iterdir()] == ["important.txt"]
    monkeypatch.chdir(notes)
    with pytest.raises(FileExistsError, match="refusing to replace"):
        save_demonstrations(demos[:1], ".", overwrite=True)
    assert (notes / "important.txt").read_text() == "keep me"
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    with pytest.raises(FileExistsError, match="refusing to replace"):
        check_output(a_file, True)
    (tmp_path / "empty").mkdir()
    assert len(load_demonstrations(save_demonstrations(demos[:1], tmp_path / "empty", overwrite=True))) == 1


def _tree(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_overwrite_refuses_a_folder_of_the_users_datasets(demos, written, tmp_path):
    """Issue 16, item 5: a folder holding two datasets (lfud's or anyone's) is the user's, not lfud's output;
    replacing it by one dataset would delete both. Only a folder lfud wrote as a whole (a skill export) may go."""
    from lfud.dataset import EXPORT_MARKER, WRITTEN_BY_FILE, check_output, mark_export

    mine = tmp_path / "mydatasets"
    shutil.copytree(written, mine / "morning")
    shutil.copytree(written, mine / "evening")
    before = _tree(mine)
    with pytest.raises(FileExistsError, match=r"mydatasets exists and is not a dataset or a skill export lfud wrote \(it has no lfud marker\)"):
        save_demonstrations(demos[:1], mine, overwrite=True)
    assert _tree(mine) == before
    elsewhere = tmp_path / "recorded_elsewhere"  # a LeRobot dataset lfud did not write
    shutil.copytree(written, elsewhere)
    (elsewhere / WRITTEN_BY_FILE).unlink()
    with pytest.raises(FileExistsError, match="recorded_elsewhere exists and is not .* lfud wrote"):
        check_output(elsewhere, True)
    export = tmp_path / "export"  # what lfud-export-skills writes: marked as a whole
    shutil.copytree(written, export / "skill_a")
    mark_export(export, "test")
    assert (export / EXPORT_MARKER).is_file()
    check_output(export, True)
    (export / "readme.txt").write_text("mine")
    with pytest.raises(FileExistsError, match=r"holds files lfud did not write there \(readme.txt\)"):
        check_output(export, True)


def test_overwrite_refuses_a_dataset_holding_the_users_files(demos, written, tmp_path):
    """Issue 16, item 6: the user's own files inside an lfud dataset are named, and nothing is deleted."""
    ds = tmp_path / "ds"
    shutil.copytree(written, ds)
    (ds / "NOTES.md").write_text("my notes")
    (ds / "meta" / "todo.txt").write_text("x")
    (ds / "plots").mkdir()
    (ds / "plots" / "a.png").write_bytes(b"png")
    before = _tree(ds)
    with pytest.raises(FileExistsError, match=r"ds holds files lfud did not write there \(NOTES.md, meta/todo.txt, plots/\): refusing to replace it"):
        save_demonstrations(demos[:1], ds, overwrite=True)
    assert _tree(ds) == before
    for extra in ("NOTES.md", "meta/todo.txt"):
        (ds / extra).unlink()
    shutil.rmtree(ds / "plots")
    save_demonstrations(demos[:1], ds, overwrite=True)  # only lfud's files left: replaced
    assert len(load_demonstrations(ds)) == 1


@pytest.mark.parametrize("overwrite", [False, True])
def test_interrupted_write_leaves_destination_untouched(demos, written, tmp_path, monkeypatch, overwrite):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dest = tmp_path / "dest"
    if overwrite:
        shutil.copytree(written, dest)
    calls = {"n": 0}
    original = LeRobotDataset.save_episode

    def failing_save_episode(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt("simulated interruption")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(LeRobotDataset, "save_episode", failing_save_episode)
    with pytest.raises(KeyboardInterrupt):
        save_demonstrations(demos, dest, overwrite=overwrite)
    leftovers = [p.name for p in tmp_path.iterdir() if p.name != "dest"]
    assert leftovers == [], f"partial output left behind: {leftovers}"
    if overwrite:
        assert len(load_demonstrations(dest)) == 3  # the original is intact
    else:
        assert not dest.exists()


def test_missing_dataset_is_a_clear_error(tmp_path):
    with pytest.raises(DatasetError, match=rf"dataset {tmp_path / 'nope'}: not found"):
        load_demonstrations(tmp_path / "nope")
    assert not (tmp_path / "nope").exists()  # lerobot would have created it and called the Hub
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(DatasetError, match=rf"dataset {tmp_path / 'notes.txt'}: is a file, not a dataset folder"):
        load_demonstrations(tmp_path / "notes.txt")


def test_not_a_lerobot_dataset(tmp_path):
    (tmp_path / "plain").mkdir()
    (tmp_path / "plain" / "data.csv").write_text("a,b\n")
    with pytest.raises(DatasetError, match=r"not a LeRobot dataset \(no meta/info.json\)"):
        load_demonstrations(tmp_path / "plain")


def test_wrong_codebase_version(written, tmp_path):
    old = tmp_path / "old"
    shutil.copytree(written, old)
    info = json.loads((old / "meta/info.json").read_text())
    info["codebase_version"] = "v2.1"
    (old / "meta/info.json").write_text(json.dumps(info))
    with pytest.raises(DatasetError, match=r"codebase_version is 'v2.1', expected 'v3.0'.*convert_dataset_v21_to_v30"):
        load_demonstrations(old)


def test_missing_required_feature(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    feats = {k: v for k, v in dataset_features(OBJECTS, [f"j{k}" for k in range(7)]).items() if k != "observation.object_poses"}
    ds = LeRobotDataset.create("lfud/x", fps=10, features=feats, root=tmp_path / "x", use_videos=False)
    frame = {k: (np.zeros(v["shape"], np.float32) if v["dtype"] == "float32" else np.zeros(1, np.int64) if v["dtype"] == "int64" else "c") for k, v in feats.items()}
    for _ in range(3):
        ds.add_frame({**frame, "task": "t"})
    ds.save_episode()
    ds.finalize()
    with pytest.raises(DatasetError, match=r"required feature 'observation.object_poses' is missing \(expected float32 of shape \(7\*N,\)\)"):
        load_demonstrations(tmp_path / "x")


def test_wrong_feature_shape(written, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(written, bad)
    info = json.loads((bad / "meta/info.json").read_text())
    info["features"]["observation.state"]["shape"] = [1]
    (bad / "meta/info.json").write_text(json.dumps(info))
    with pytest.raises(DatasetError, match=r"feature 'observation.state' is float32 of shape \(1,\), expected float32 of shape \(J \+ 1,\): arm joints \+ gripper"):
        load_demonstrations(bad)


def test_inconsistent_demonstrations_rejected(demos, tmp_path):
    other = make_demo(np.random.default_rng(1), 20, "c")
    other.fps = 50.0
    with pytest.raises(ValueError, match="share one rate"):
        save_demonstrations([demos[0], other], tmp_path / "mixed")
    assert not (tmp_path / "mixed").exists()


def test_summary_lists_phases(demos):
    text = summarize(demos)
    assert "reach > grasp > draw" in text and "3 demonstrations" in text


@pytest.mark.parametrize("where, element", [("joints", "l_elbow_flex_joint"), ("gripper", "gripper")])
def test_a_non_finite_value_is_refused_at_load_naming_episode_frame_and_element(tmp_path, where, element):
    """Named by the dataset's episode_index (not the position in the selection), its frame_index and the element."""
    rng = np.random.default_rng(1)
    demos = [make_demo(rng, 30, "config_a") for _ in range(3)]
    if where == "joints":
        demos[2].joint_positions[7, 3] = np.nan
    else:
        demos[2].gripper[7] = np.inf
        demos[2].action[7, 7] = np.inf
    root = save_demonstrations(demos, tmp_path / "ds")
    value = "nan" if where == "joints" else "inf"
    with pytest.raises(DatasetError, match=rf"^dataset .*ds: episode 2, frame 7: observation.state element '{element}' is {value} \(expected a finite number\)"):
        load_demonstrations(root, episodes=[2, 0])
    assert len(load_demonstrations(root, episodes=[0, 1])) == 2  # the other episodes still load


def test_the_schema_follows_the_robot(tmp_path):
    """A robot with other joints: observation.state is named by its description, robot_type is its name,
    an action of another width (tool pose + gripper) keeps its names; all read back."""
    rng = np.random.default_rng(3)
    action_names = ("x", "y", "z", "qx", "qy", "qz", "qw", "gripper")
    demos = []
    for k in range(2):
        demo = make_demo(rng, 12, f"c{k}")
        demo = Demonstration(robot="sawyer", joint_positions=demo.joint_positions, gripper=demo.gripper, fps=demo.fps,
                             object_poses=demo.object_poses, ee_pose=demo.ee_pose, action=np.zeros((12, 8)),
                             action_names=action_names, config_name=f"c{k}")
        demos.append(demo)
    root = save_demonstrations(demos, tmp_path / "sawyer")
    info = json.loads((root / "meta/info.json").read_text())
    assert info["robot_type"] == "sawyer"
    assert info["features"]["observation.state"]["names"] == [f"right_j{k}" for k in range(7)] + ["gripper"]
    assert info["features"]["action"]["names"] == list(action_names)
    back = load_demonstrations(root)
    assert back[0].robot == "sawyer" and back[0].joint_names == tuple(f"right_j{k}" for k in range(7))
    assert back[0].action_names == action_names and back[0].action.shape == (12, 8)
    np.testing.assert_allclose(back[1].joint_positions, demos[1].joint_positions, atol=1e-6)


def test_demonstrations_of_two_robots_do_not_go_into_one_dataset(tmp_path):
    rng = np.random.default_rng(4)
    a, b = make_demo(rng, 10, "a"), make_demo(rng, 10, "b")
    b = Demonstration(robot="sawyer", joint_positions=b.joint_positions, gripper=b.gripper, fps=b.fps, object_poses=b.object_poses,
                      ee_pose=b.ee_pose)
    with pytest.raises(ValueError, match=r"demonstration 1 is of the robot 'sawyer'.*demonstration 0 of 'pr2'"):
        save_demonstrations([a, b], tmp_path / "mixed")
    assert not (tmp_path / "mixed").exists()

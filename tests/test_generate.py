"""lfud-generate: settings and outputs refused, a tiny run end to end (lerobot's loader, viewer and, slow, trainer take
its dataset), and a killed run resumed."""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
PYTHON_ENV = {**os.environ, "PYTHONPATH": str(REPO), "HYDRA_FULL_ERROR": "0"}
#: small and quick: ground-truth perception, a small camera rendered at 5 Hz, 20 Hz frames
QUICK = ["perception=ground_truth", "camera.width=48", "camera.height=32", "camera.fps=5", "fps=20", "n_jobs=1", "progress=false"]


def compose(overrides: list[str]):
    from hydra import compose as hydra_compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from lfud.apps.common import CONFIG_DIR

    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(version_base="1.3", config_dir=CONFIG_DIR):
            return hydra_compose("generate", overrides=overrides)
    finally:
        GlobalHydra.instance().clear()


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> Path:
    """A skill library of the 7 embedded demonstrations, segmented by their true phases (seconds, not minutes)."""
    from lfud.pipeline import learn
    from lfud.segmentation import true_phase_segmentation

    from hydra import compose as hydra_compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from lfud.apps.common import CONFIG_DIR

    GlobalHydra.instance().clear()
    with initialize_config_dir(version_base="1.3", config_dir=CONFIG_DIR):
        cfg = hydra_compose("learn")
    GlobalHydra.instance().clear()
    folder = tmp_path_factory.mktemp("library") / "library"
    learn(cfg, segment=true_phase_segmentation).library.save(folder)
    return folder


@pytest.fixture(scope="module")
def generated(library, tmp_path_factory):
    """Two episodes generated in this process: ``(result, output, report folder)``. The video encoder starts late, as
    on busy cores, where lerobot's default encoder queue (30 frames, 0.1 s) dropped frames."""
    from lerobot.datasets.video_utils import _CameraEncoderThread

    from lfud.generate import generate

    run = _CameraEncoderThread.run

    def late_run(self):
        time.sleep(0.5)
        run(self)

    base = tmp_path_factory.mktemp("generated")
    cfg = compose([*QUICK, "num_episodes=2", "max_attempts=6", "shard_attempts=1"])
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(_CameraEncoderThread, "run", late_run)
        result = generate(cfg, base / "dataset", library_path=library, progress=False, report_dir=base)
    return result, base / "dataset", base


# ------------------------------------------------------------------ refused before any work


@pytest.mark.parametrize("overrides, message", [
    (["num_episodes=0"], "num_episodes must be a whole number >= 1, got 0"),
    (["num_episodes=-3"], "num_episodes must be a whole number >= 1, got -3"),
    (["num_episodes=10", "max_attempts=5"], "max_attempts (5) is below num_episodes (10)"),
    (["fps=7"], None),
])
def test_bad_counts_are_refused(overrides, message):
    from lfud.errors import ConfigError
    from lfud.generate import settings_from_config

    cfg = compose(overrides)
    if message is None:  # a rate that does not divide the control rate is refused when the backend's rate is known
        with pytest.raises(ConfigError, match="fps=7 does not divide the backend's control rate 100 Hz"):
            settings_from_config(cfg).stride(100.0)
        return
    with pytest.raises(ConfigError) as err:
        settings_from_config(cfg)
    assert message in str(err.value)


def test_max_attempts_defaults_to_five_times_the_episodes():
    from lfud.generate import settings_from_config

    settings = settings_from_config(compose(["num_episodes=7"]))
    assert settings.max_attempts == 35 and settings.stride(100.0) == 1 and settings.camera_every(100.0) == 10
    assert settings_from_config(compose(["fps=20", "camera.fps=null"])).camera_every(100.0) == 5


def test_no_library_and_no_dataset_is_one_line_naming_both(tmp_path):
    res = subprocess.run([sys.executable, "-m", "lfud.apps.generate", f"hydra.run.dir={tmp_path / 'run'}", f"output={tmp_path / 'out'}"],
                         capture_output=True, text=True, env=PYTHON_ENV, cwd=tmp_path, timeout=300)
    assert res.returncode == 1
    lines = [line for line in res.stderr.splitlines() if "error:" in line]
    assert len(lines) == 1 and "library=" in lines[0] and "dataset=" in lines[0], res.stderr[-2000:]
    assert not (tmp_path / "out").exists()


def test_a_misspelled_option_is_named_with_the_closest_one(tmp_path):
    res = subprocess.run([sys.executable, "-m", "lfud.apps.generate", "num_episode=3", f"hydra.run.dir={tmp_path / 'run'}"],
                         capture_output=True, text=True, env=PYTHON_ENV, cwd=tmp_path, timeout=300)
    assert res.returncode == 1 and "num_episodes" in res.stderr and "error:" in res.stderr, res.stderr[-2000:]


def test_a_library_of_another_robot_or_task_is_refused(library):
    from lfud.errors import InputError
    from lfud.generate import check_library_task
    from lfud.pipeline import build_task, check_library_robot
    from lfud.skills import SkillLibrary

    lib = SkillLibrary.load(library)
    with pytest.raises(InputError, match="'pr2'.*'sawyer'"):
        check_library_robot(compose(["robot=metaworld", "task=metaworld"]), lib)

    class OtherTask:
        name, object_names = "pick-place-v3", ("object", "goal")

    with pytest.raises(InputError, match=r"objects \['female_box', 'male_box', 'marker_holder', 'robot_box'\].*'pick-place-v3' has \['goal', 'object'\]"):
        check_library_task(lib, OtherTask())
    check_library_task(lib, build_task(compose([])))  # its own task passes
    lib.demos[0].config_name = "push-v3/seed_3"  # a configuration name that says its task
    with pytest.raises(InputError, match="demonstrations of the task 'push-v3', but the task is 'whiteboard_survey'"):
        check_library_task(lib, build_task(compose([])))


def test_outputs_are_refused_unless_new_or_lfud_generates_with_resume_or_overwrite(tmp_path, generated):
    from lfud.errors import ConfigError, OutputExistsError
    from lfud.generate import check_generate_output

    assert check_generate_output(tmp_path / "new", False, False) == "new"
    (tmp_path / "empty").mkdir()
    assert check_generate_output(tmp_path / "empty", False, False) == "new"
    user = tmp_path / "user"
    user.mkdir()
    (user / "notes.txt").write_text("mine")
    for resume, overwrite in ((False, False), (True, False), (False, True)):
        with pytest.raises(OutputExistsError, match="is not an output of lfud-generate"):
            check_generate_output(user, resume, overwrite)
    _, output, _ = generated
    with pytest.raises(OutputExistsError, match="already holds a dataset lfud-generate made; pass resume=true .* or overwrite=true"):
        check_generate_output(output, False, False)
    assert check_generate_output(output, False, True) == "complete"
    with pytest.raises(ConfigError, match="exclude each other"):
        check_generate_output(output, True, True)
    # an lfud dataset of another writer (lfud-record's) is not lfud-generate's
    with pytest.raises(OutputExistsError, match="is not an output of lfud-generate"):
        check_generate_output(REPO / "datasets" / "whiteboard_survey", False, True)


def test_too_little_disk_space_is_warned_about(tmp_path, capsys):
    from lfud.generate import warn_if_disk_short

    assert warn_if_disk_short(tmp_path / "out", 1000) is None
    message = warn_if_disk_short(tmp_path / "out", 10**18)
    assert message and "expected to take about" in message and "free" in message
    assert "warning: the dataset is expected" in capsys.readouterr().err


# ------------------------------------------------------------------ the dataset


def test_the_dataset_opens_with_lerobot_and_holds_every_documented_feature(generated):
    from lerobot.datasets.language_render import active_at
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    result, output, report_dir = generated
    ds = LeRobotDataset("lfud/generated", root=output, video_backend="pyav")
    assert ds.num_episodes == 2 and ds.fps == 20
    for key in ("observation.state", "observation.ee_pose", "observation.object_poses", "action", "observation.images.head", "skill_index",
                "segment_index", "episode.config_seed", "episode.source_episode", "episode.attempt", "episode.held_segments",
                "language_persistent", "language_events"):
        assert key in ds.features, key
    assert ds.features["observation.images.head"]["dtype"] == "video"
    item = ds[5]
    assert tuple(item["observation.images.head"].shape) == (3, 32, 48) and item["task"].startswith("Pick the red marker")
    table = ds.hf_dataset.with_format("numpy")[:]
    skill = np.asarray(table["skill_index"]).reshape(-1)
    names = json.loads((output / "meta" / "lfud" / "skills.json").read_text())["skill_names"]
    rows = ds.hf_dataset
    for i in (0, len(rows) // 2, len(rows) - 1):  # the subtask row active at each frame names that frame's skill
        row = rows[i]
        assert active_at(float(row["timestamp"]), persistent=row["language_persistent"], style="subtask")["content"] == names[int(skill[i])]
    assert len(np.unique(skill)) >= 4  # reach, grasp, draw, ... : the episode goes through the skills
    # provenance: attempts in order, their seeds, a demonstration of the source dataset
    attempts = np.asarray(table["episode.attempt"]).reshape(-1)
    seeds = np.asarray(table["episode.config_seed"]).reshape(-1)
    assert np.all(seeds == 100000 + attempts) and np.all(np.diff(attempts) >= 0)
    assert set(np.asarray(table["episode.source_episode"]).reshape(-1)) <= set(range(7))
    # the first frame's state is the reset state: the gripper open
    assert np.asarray(table["observation.state"])[0, -1] > 0.9


def test_every_video_holds_every_frame_of_its_episode(generated):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lfud.generate import short_videos

    _, output, _ = generated
    ds = LeRobotDataset("lfud/generated", root=output, video_backend="pyav")
    for e in range(ds.num_episodes):
        episode = ds.meta.episodes[e]
        assert short_videos({k: [v] for k, v in episode.items()}, episode["length"], ds.fps) is None
        assert tuple(ds[episode["dataset_to_index"] - 1]["observation.images.head"].shape) == (3, 32, 48)  # its last frame decodes


def test_short_videos_names_the_video_and_its_frame_count():
    from lfud.generate import short_videos

    episode = {"episode_index": [0], "videos/observation.images.head/from_timestamp": [2.0],
               "videos/observation.images.head/to_timestamp": [3.5]}
    assert short_videos(episode, 30, 20) is None
    assert short_videos(episode, 33, 20) == "the video observation.images.head has 30 of its 33 frames"


def test_the_report_has_yield_reasons_rate_and_coverage(generated):
    result, output, report_dir = generated
    report = json.loads((report_dir / "generate.json").read_text())
    assert report == json.loads((output / "meta" / "lfud" / "generate.json").read_text())
    assert report["episodes"] == 2 and report["attempts"] >= 2 and report["yield"] == 2 / report["attempts"]
    assert sum(report["failure_reasons"].values()) == report["attempts"] - 2
    assert report["episodes_per_minute"] > 0 and report["n_jobs"] == 1 and report["dataset_bytes"] > 0
    cov = report["coverage"]
    assert cov["sampler"]["count"] == report["attempts"] and cov["source"]["count"] == 7
    assert set(cov["objects"]) == {"robot_box", "male_box", "female_box", "marker_holder"}
    assert 0 <= cov["generated"]["span_fraction"] <= 1.0 + 1e-9
    assert "yield" in result.summary() and "coverage" in result.summary()
    attempts = json.loads((output / "meta" / "lfud" / "attempts.json").read_text())
    assert [a["attempt"] for a in attempts] == list(range(report["attempts"]))


def test_lfud_reads_the_generated_dataset_as_demonstrations(generated):
    from lfud.dataset import load_demonstrations

    _, output, _ = generated
    demos = load_demonstrations(output)
    assert len(demos) == 2 and demos[0].robot == "pr2" and demos[0].config_name.startswith("sampled_")
    assert set(demos[0].object_poses) == {"robot_box", "male_box", "female_box", "marker_holder"}


def test_lerobot_dataset_viz_shows_it_headless(generated, tmp_path, monkeypatch):
    """lerobot's viewer (``visualize_dataset``, what ``lerobot-dataset-viz`` runs) logs an episode to a .rrd file headless.

    lerobot 0.6.1's viewer batches frames with torch's default collate, which refuses the ``None`` fields of
    ``language_persistent`` rows (any dataset with lerobot's language columns; lerobot-train uses
    ``lerobot_collate_fn`` for them): here its DataLoader gets that collate, as lerobot-train's does.
    """
    import functools

    import torch.utils.data
    from lerobot.scripts import lerobot_dataset_viz
    from lerobot.utils.collate import lerobot_collate_fn

    from lfud.dataset import open_lerobot_dataset

    _, output, _ = generated
    monkeypatch.delenv("RERUN", raising=False)  # the suite turns rerun off; this test is about what it records
    loader = functools.partial(torch.utils.data.DataLoader, collate_fn=lerobot_collate_fn)
    monkeypatch.setattr(lerobot_dataset_viz.torch.utils.data, "DataLoader", loader)
    lerobot_dataset_viz.visualize_dataset(open_lerobot_dataset(output, episodes=[1]), episode_index=1, mode="local", save=True,
                                          output_dir=tmp_path)
    recordings = list(tmp_path.glob("*.rrd"))
    assert len(recordings) == 1 and recordings[0].stat().st_size > 10_000


@pytest.mark.xfail(strict=True, reason="lerobot 0.6.1's lerobot-dataset-viz cannot batch language_persistent rows (torch's default collate "
                                       "refuses their None fields); passes once lerobot's viewer uses lerobot_collate_fn")
def test_the_lerobot_dataset_viz_command_shows_it(generated, tmp_path):
    viz = BIN / "lerobot-dataset-viz"
    _, output, _ = generated
    res = subprocess.run([str(viz), "--repo-id", "lfud/generated", "--root", str(output), "--episode-index", "1", "--save", "1",
                          "--output-dir", str(tmp_path), "--mode", "local"], capture_output=True, text=True, timeout=300,
                         env={**{k: v for k, v in os.environ.items() if k != "RERUN"}, "HF_HUB_OFFLINE": "1"})
    assert res.returncode == 0, res.stderr[-3000:]


@pytest.mark.slow
def test_lerobot_train_trains_a_small_act_policy_on_it(generated, tmp_path):
    train = BIN / "lerobot-train"
    if not train.exists() or importlib.util.find_spec("accelerate") is None:
        pytest.skip("lerobot-train needs lerobot[training] (accelerate), which this environment lacks")
    _, output, _ = generated
    res = subprocess.run([str(train), "--dataset.repo_id=lfud/generated", f"--dataset.root={output}", "--dataset.video_backend=pyav",
                          "--policy.type=act", "--policy.device=cpu", "--policy.push_to_hub=false", "--policy.pretrained_backbone_weights=null",
                          "--policy.dim_model=32", "--policy.dim_feedforward=64", "--policy.n_heads=2", "--policy.n_encoder_layers=1",
                          "--policy.n_decoder_layers=1", "--policy.chunk_size=5", "--policy.n_action_steps=5", "--steps=2", "--batch_size=2",
                          "--num_workers=0", "--save_checkpoint=false", "--log_freq=1", "--wandb.enable=false", f"--output_dir={tmp_path / 'train'}"],
                         capture_output=True, text=True, timeout=900, env={**os.environ, "HF_HUB_OFFLINE": "1"})
    assert res.returncode == 0, res.stderr[-3000:]
    assert "step:2" in res.stdout + res.stderr and "End of training" in res.stdout + res.stderr


def test_skipping_lerobots_image_embedding_writes_the_same_files(tmp_path):
    """:func:`lfud.generate.without_image_embedding` (a dataset without image features) changes nothing in the files."""
    import pyarrow.parquet as pq
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lfud.generate import without_image_embedding

    features = {"observation.state": {"dtype": "float32", "shape": (3,), "names": ["a", "b", "c"]},
                "skill_index": {"dtype": "int64", "shape": (1,), "names": None},
                "episode.held_segments": {"dtype": "string", "shape": (1,), "names": None},
                "observation.images.head": {"dtype": "video", "shape": (32, 48, 3), "names": ["height", "width", "channels"]}}
    rng = np.random.default_rng(0)
    frames = [{"observation.state": rng.normal(size=3).astype(np.float32), "skill_index": np.array([t // 10]), "episode.held_segments": "1,2",
               "observation.images.head": rng.integers(0, 255, (32, 48, 3), dtype=np.uint8)} for t in range(30)]
    tables = []
    for skip in (False, True):
        root = tmp_path / f"skip_{skip}"
        ds = LeRobotDataset.create("lfud/test", fps=10, features=features, root=root, use_videos=True, video_backend="pyav",
                                   streaming_encoding=True)
        with without_image_embedding(features) if skip else contextlib.nullcontext():
            for frame in frames:
                ds.add_frame({**frame, "task": "t"})
            ds.save_episode()
        ds.finalize()
        tables.append(pq.read_table(root / "data" / "chunk-000" / "file-000.parquet"))
    assert tables[0].equals(tables[1])
    import lerobot.datasets.dataset_writer as writer

    assert writer.embed_images.__name__ == "embed_images"  # restored
    with without_image_embedding({"x": {"dtype": "image"}}):  # a dataset with images keeps it
        assert writer.embed_images.__name__ == "embed_images"


# ------------------------------------------------------------------ long runs


def test_a_killed_run_resumes_keeping_its_committed_episodes(library, tmp_path):
    """Kill the app once a shard is committed; the output is no dataset yet; resume=true finishes it, the committed
    episode kept (its attempt is in the dataset) and nothing half-written."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    output = tmp_path / "dataset"
    args = [sys.executable, "-m", "lfud.apps.generate", f"library={library}", f"output={output}", *QUICK, "camera.enabled=false",
            "num_episodes=3", "max_attempts=9", "shard_attempts=1"]
    proc = subprocess.Popen([*args, f"hydra.run.dir={tmp_path / 'run1'}"], env=PYTHON_ENV, cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    state_file = output / "generate" / "state.json"
    deadline = time.time() + 300
    committed = []
    while time.time() < deadline and proc.poll() is None:
        if state_file.is_file():
            committed = [s for s in json.loads(state_file.read_text())["shards"] if s["episodes"]]
            if committed:
                break
        time.sleep(0.2)
    assert committed, "no shard was committed within 300 s"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (output / "meta" / "info.json").exists()  # no half dataset to load
    first = committed[0]["attempts"][0]["attempt"]
    res = subprocess.run([*args, "resume=true", f"hydra.run.dir={tmp_path / 'run2'}"], capture_output=True, text=True, env=PYTHON_ENV,
                         cwd=tmp_path, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    ds = LeRobotDataset("lfud/generated", root=output, video_backend="pyav")
    assert ds.num_episodes == 3
    attempts = np.asarray(ds.hf_dataset.with_format("numpy")[:]["episode.attempt"]).reshape(-1)
    assert first in set(attempts.tolist())
    report = json.loads((output / "meta" / "lfud" / "generate.json").read_text())
    assert report["sessions"] == 2 and report["episodes"] == 3
    assert not (output / "generate").exists()  # the work folder went with the install
    # resuming a finished run does nothing; without resume or overwrite it is refused
    again = subprocess.run([*args, "resume=true", f"hydra.run.dir={tmp_path / 'run3'}"], capture_output=True, text=True, env=PYTHON_ENV,
                           cwd=tmp_path, timeout=300)
    assert again.returncode == 0 and "generated 3 episodes" in again.stdout, again.stderr[-2000:]
    refused = subprocess.run([*args, f"hydra.run.dir={tmp_path / 'run4'}"], capture_output=True, text=True, env=PYTHON_ENV, cwd=tmp_path, timeout=300)
    assert refused.returncode == 1 and "pass resume=true to continue it, or overwrite=true" in refused.stderr


@pytest.mark.slow
def test_metaworld_learning_first_from_a_dataset(tmp_path):
    """robot=metaworld task=metaworld: ten demonstrations of MetaWorld's expert recorded, a library learnt from them by
    lfud-generate itself (dataset=...), two episodes at MetaWorld's 80 Hz with its corner2 camera, judged by
    MetaWorld's own success signal (minutes: recording and the default segmenter)."""
    pytest.importorskip("metaworld")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    task = ["robot=metaworld", "task=metaworld", "task.name=pick-place-v3"]
    rec = subprocess.run([sys.executable, "-m", "lfud.apps.record", *task, "num_demonstrations=10", f"output={tmp_path / 'demos'}",
                          f"hydra.run.dir={tmp_path / 'rec'}"], capture_output=True, text=True, env=PYTHON_ENV, cwd=tmp_path, timeout=1200)
    assert rec.returncode == 0, rec.stderr[-3000:]
    res = subprocess.run([sys.executable, "-m", "lfud.apps.generate", *task, "dataset=whiteboard_survey", f"dataset.root={tmp_path / 'demos'}",
                          f"output={tmp_path / 'gen'}", "num_episodes=2", "max_attempts=10", "camera.width=64", "camera.height=64",
                          "progress=false", f"hydra.run.dir={tmp_path / 'run'}"], capture_output=True, text=True, env=PYTHON_ENV, cwd=tmp_path,
                         timeout=1800)
    assert res.returncode == 0, res.stderr[-3000:]
    ds = LeRobotDataset("lfud/generated", root=tmp_path / "gen", video_backend="pyav")
    assert ds.num_episodes == 2 and ds.fps == 80 and "observation.images.corner2" in ds.features
    assert ds.meta.robot_type == "sawyer"
    report = json.loads((tmp_path / "run" / "generate.json").read_text())
    assert report["episodes"] == 2 and report["seconds"]["learn"] > 0

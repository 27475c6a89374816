"""What a kill leaves (issue 16, items 7-8) and outputs checked before the work: one run's outputs in a run
folder, stale temporaries of lfud's own naming removed by the next write, unwritable outputs named at once."""

from __future__ import annotations

import json
import logging
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lfud.demonstration import Demonstration
from lfud.errors import OutputError, OutputExistsError
from lfud.files import (STALE_AFTER_SECONDS, atomic_output, check_replaceable, check_writable, install, read_manifest, record_in_manifest,
                        remove_stale_temporaries, staging_folder, temporary_name, write_manifest)


def _dead_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _named(target: Path, kind: str, pid: int, host: str | None = None, suffix: str = "") -> Path:
    """A temporary name of lfud's for ``target``, as process ``pid`` on ``host`` (default: this machine) made it."""
    name = temporary_name(target, kind, suffix).name
    prefix, rest = name.split(f"-{os.getpid()}-", 1)
    if host is not None:
        rest = host + rest[rest.index("-"):]
    return target.with_name(f"{prefix}-{pid}-{rest}")


# ------------------------------------------------------------------ item 8: stale temporaries


def test_stale_temporaries_of_a_dead_writer_are_removed_and_said(tmp_path, caplog):
    target = tmp_path / "ds"
    dead = _dead_pid()
    partial = _named(target, "partial", dead)
    (partial / "dataset" / "meta").mkdir(parents=True)
    tmp_file = _named(target, "tmp", dead)
    tmp_file.write_text("half")
    legacy = tmp_path / ".ds.partial-ab12cd_3"  # the mkdtemp name lfud used before, a day old
    legacy.mkdir()
    os.utime(legacy, (time.time() - STALE_AFTER_SECONDS - 60,) * 2)
    with caplog.at_level(logging.WARNING, logger="lfud.files"):
        removed = remove_stale_temporaries(target)
    assert sorted(removed) == sorted([partial.name, tmp_file.name, legacy.name])
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    assert len(caplog.records) == 1 and "interrupted lfud write to ds" in caplog.text and partial.name in caplog.text


def test_live_writers_other_destinations_and_lookalikes_are_left_alone(tmp_path):
    target = tmp_path / "ds"
    keep = [
        _named(target, "partial", os.getpid()),                      # a live writer (this process)
        _named(target, "partial", _dead_pid(), host="othermachine"),  # another machine's, recent: cannot be checked
        _named(tmp_path / "ds2", "partial", _dead_pid()),            # another destination's
        tmp_path / ".ds.partial-ab12cd_3",                           # older naming, but recent
        tmp_path / ".ds.partial-notes",                              # not lfud's naming
        tmp_path / ".ds.notes",
    ]
    for path in keep:
        path.mkdir()
    assert remove_stale_temporaries(target) == []
    assert all(path.is_dir() for path in keep)


def test_a_kill_between_the_two_renames_of_a_replacement_is_undone_by_the_next_write(tmp_path):
    target = tmp_path / "lib"
    aside = _named(target, "old", _dead_pid())  # install() had renamed the earlier output aside
    aside.mkdir()
    (aside / "library.json").write_text("{}")
    assert "restored as lib" in remove_stale_temporaries(target)[0]
    assert (target / "library.json").is_file() and not aside.exists()


def _write(writer: str, target: Path) -> None:
    if writer == "dataset":
        from test_dataset import make_demo

        from lfud.dataset import save_demonstrations

        save_demonstrations([make_demo(np.random.default_rng(0), 12, "config_a")], target)
    elif writer == "library":
        from test_skills import make_inputs

        from lfud.plugins.policies.dmp import DMPPolicy
        from lfud.skills import build_library

        build_library(*make_inputs(), lambda: DMPPolicy(approximator="fourier", num_bases=8)).save(target)
    else:
        with atomic_output(target) as tmp:
            tmp.write_text("{}")


@pytest.mark.parametrize("writer", ["dataset", "library", "file"])
def test_each_writer_cleans_what_a_killed_write_to_the_same_destination_left(writer, tmp_path, caplog):
    """save_demonstrations, SkillLibrary.save and atomic_output (json, metrics) share the names and the clean-up."""
    target = tmp_path / ("out.json" if writer == "file" else "out")
    stale = _named(target, "tmp" if writer == "file" else "partial", _dead_pid(), suffix=target.suffix)
    stale.mkdir() if writer != "file" else stale.write_text("half")
    with caplog.at_level(logging.WARNING, logger="lfud.files"):
        _write(writer, target)
    assert not stale.exists() and stale.name in caplog.text
    assert [p.name for p in tmp_path.iterdir()] == [target.name]


def test_install_puts_the_earlier_output_back_when_the_rename_fails(tmp_path, monkeypatch):
    target, built = tmp_path / "out", tmp_path / "built"
    target.mkdir()
    (target / "old.txt").write_text("old")
    built.mkdir()
    real_rename = os.rename

    def rename(src, dst):
        if Path(src) == built:
            raise OSError("simulated failure")
        return real_rename(src, dst)

    monkeypatch.setattr(os, "rename", rename)
    with pytest.raises(OSError, match="simulated"):
        install(built, target)
    assert (target / "old.txt").read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["built", "out"]


def test_staging_folder_is_removed_and_has_the_users_umask(tmp_path):
    with staging_folder(tmp_path / "out") as staging:
        assert staging.name.startswith(".out.lfud-partial-") and staging.stat().st_mode & 0o777 == 0o777 & ~_umask()
        (staging / "x").write_text("x")
    assert list(tmp_path.iterdir()) == []


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# ------------------------------------------------------------------ item 7: one run's outputs in a run folder


def _demos() -> list[Demonstration]:
    rng = np.random.default_rng(0)
    poses = {"robot_box": np.array([0.6, 0.1, -0.3, 0, 0, 0, 1.0]), "marker_holder": np.array([0.5, 0.3, -0.25, 0, 0, 0, 1.0])}
    return [Demonstration(robot="pr2", joint_positions=np.cumsum(rng.normal(scale=0.01, size=(T, 7)), axis=0), gripper=np.linspace(1, 0, T),
                          fps=30.0, object_poses=poses, config_name="config_a") for T in (60, 45)]


def _run_outputs(run: Path) -> dict[str, object]:
    """What a reader sees of a run folder: the seed learn.json records, and the bytes of the other outputs."""
    seen: dict[str, object] = {"learn.seed": json.loads((run / "learn.json").read_text())["seed"]}
    for rel in ("segmentation.npz", "library/library.json", "library/arrays.npz", "metrics.json"):
        if (run / rel).is_file():
            seen[rel] = (run / rel).read_bytes()
    return seen


def test_an_earlier_run_folder_is_refused_unless_overwrite_and_then_replaced_whole(tmp_path):
    from test_viz import _learn_outputs

    run = tmp_path / "run"
    _learn_outputs(run, _demos(), {"seed": 3})
    record_in_manifest(run, "lfud_run.json", ["metrics.json"])  # lfud-run's, of that run (as pipeline.run records it)
    (run / "metrics.json").write_text('{"replay.success_rate": 1.0}')
    before = _run_outputs(run)
    with pytest.raises(OutputExistsError, match=r"run folder .*run already holds an earlier run's learn.json, segmentation.npz, library, "
                                                 r"metrics.json, lfud_run.json; refusing to mix .*\(pass overwrite=true"):
        _learn_outputs(run, _demos(), {"seed": 5})
    assert _run_outputs(run) == before
    _learn_outputs(run, _demos(), {"seed": 5, "overwrite": True})
    after = _run_outputs(run)
    assert after["learn.seed"] == 5 and "metrics.json" not in after  # the earlier run's metrics went with it
    assert sorted(p.name for p in run.iterdir()) == ["learn.json", "lfud_run.json", "library", "segmentation.npz"]


@pytest.mark.parametrize("fail_at", ["library", "rename"])
def test_a_rerun_killed_while_writing_leaves_the_earlier_run_intact(fail_at, tmp_path, monkeypatch):
    """Issue 16, item 7: labels of one seed beside the library of another never happen. A failure while the
    new outputs are written (the library save) or while they are renamed into place leaves the earlier run's."""
    from test_viz import _learn_outputs

    from lfud import pipeline
    from lfud.skills import SkillLibrary

    run = tmp_path / "run"
    _learn_outputs(run, _demos(), {"seed": 3})
    before = _run_outputs(run)
    if fail_at == "library":
        def save(self, path, **kwargs):
            (Path(path)).mkdir()
            raise KeyboardInterrupt("killed while saving the library")
        monkeypatch.setattr(SkillLibrary, "save", save)
    else:
        real_rename, failed = os.rename, []

        def rename(src, dst):
            if Path(dst) == run / "learn.json" and not failed:  # the last step: the new learn.json in
                failed.append(src)
                raise KeyboardInterrupt("killed while renaming")
            return real_rename(src, dst)
        monkeypatch.setattr(pipeline.os, "rename", rename)
    with pytest.raises(KeyboardInterrupt, match="killed"):
        _learn_outputs(run, _demos(), {"seed": 5, "overwrite": True})
    assert _run_outputs(run) == before
    assert sorted(p.name for p in run.iterdir()) == ["learn.json", "lfud_run.json", "library", "segmentation.npz"]  # nothing half-written left


def _lfud_run(run: Path, monkeypatch, inputs: dict) -> None:
    """pipeline.run into ``run`` with learning replaced by test_viz's tiny outputs and no trials: what lfud-run writes."""
    from test_viz import _learn_outputs

    from lfud import pipeline

    learned = []
    save = pipeline.save_learn_outputs
    monkeypatch.setattr(pipeline, "save_learn_outputs", lambda result, out_dir, cfg: (learned.append(result), save(result, out_dir, cfg)))
    monkeypatch.setattr(pipeline, "learn", lambda cfg, out_dir, viz: (_learn_outputs(out_dir, _demos(), inputs), learned[-1])[1])
    monkeypatch.setattr(pipeline, "check_replay_config", lambda cfg: None)
    monkeypatch.setattr(pipeline, "replay", lambda cfg, library, viz: [])
    pipeline.run(None, run)


def test_overwrite_replaces_what_lfud_run_wrote_after_learning(tmp_path, monkeypatch):
    """metrics.json and summary.txt, written by pipeline.run after the learning outputs, are recorded as lfud's too."""
    run = tmp_path / "run"
    _lfud_run(run, monkeypatch, {"seed": 3})
    assert {"metrics.json", "summary.txt"} <= set(read_manifest(run, "lfud_run.json"))
    _lfud_run(run, monkeypatch, {"seed": 5, "overwrite": True})
    assert json.loads((run / "learn.json").read_text())["seed"] == 5 and (run / "summary.txt").is_file()


@pytest.mark.parametrize("case", ["code in library", "own summary.txt", "no manifest", "folder for a file"])
def test_overwrite_never_deletes_what_lfud_did_not_write_in_a_run_folder(case, tmp_path):
    """Reviewer's finding on issue 16, item 7: overwrite=true replaced whatever stood under the outputs' names
    (out/library/my_code.py was deleted). Only what the run folder's manifest records as lfud's may go."""
    from test_viz import _learn_outputs

    from lfud.pipeline import check_run_folder

    run = tmp_path / "run"
    _learn_outputs(run, _demos(), {"seed": 3})
    mine, named = {"code in library": ("library/my_code.py", "library/my_code.py"), "own summary.txt": ("summary.txt", "summary.txt"),
                   "no manifest": ("notes.txt", "learn.json, segmentation.npz, library"),
                   "folder for a file": ("learn.json/thesis.tex", "learn.json/")}[case]
    if case == "no manifest":  # a folder of the user's with outputs under lfud's names
        (run / "lfud_run.json").unlink()
    if case == "folder for a file":
        (run / "learn.json").unlink()
        (run / "learn.json").mkdir()
    (run / mine).write_text("the user's")
    with pytest.raises(OutputExistsError, match=rf"run folder .*run holds {re.escape(named)}, which lfud did not write there .*"
                                                 r"refusing to replace them even with overwrite"):
        _learn_outputs(run, _demos(), {"seed": 5, "overwrite": True})
    assert (run / mine).read_text() == "the user's"
    with pytest.raises(OutputExistsError, match=re.escape(named)):
        check_run_folder(run, True)  # what lfud-run and lfud-learn check before learning


def _marked(root: Path) -> Path:
    """A folder lfud marked (write_manifest): a file, a file in a folder and a link to that folder."""
    (root / "meta").mkdir(parents=True)
    (root / "meta" / "info.json").write_text("{}")
    (root / "work").write_text("a file lfud wrote")
    os.symlink("meta", root / "link")
    write_manifest(root, "marker.json", "test")
    return root


@pytest.mark.parametrize("swap", ["folder where a link was", "folder where a file was", "file where a link was", "link where a file was"])
def test_an_entry_is_lfuds_only_as_the_kind_its_manifest_recorded(swap, tmp_path):
    """A name the manifest lists lets the entry go only if it is still what lfud wrote: a user's folder under the name of
    lfud's link or file, a file where lfud wrote a link and a link where it wrote a file are refused, naming them."""
    root = _marked(tmp_path / "out")
    known = lambda path: read_manifest(path, "marker.json")  # noqa: E731
    check_replaceable(root, True, "overwrite=True", known, "an output")  # as written: lfud's
    name, named = {"folder where a link was": ("link", "link/"), "folder where a file was": ("work", "work/"),
                   "file where a link was": ("link", "link"), "link where a file was": ("work", "work")}[swap]
    (root / name).unlink()
    if swap.startswith("folder"):
        (root / name).mkdir()
        (root / name / "thesis.tex").write_text("the user's")
    elif swap.startswith("file"):
        (root / name).write_text("the user's")
    else:
        os.symlink(tmp_path, root / name)
    with pytest.raises(OutputExistsError, match=rf"out holds files lfud did not write there \({re.escape(named)}\)"):
        check_replaceable(root, True, "overwrite=True", known, "an output")


def test_a_dataset_with_a_users_folder_where_lfud_wrote_a_link_is_refused(tmp_path):
    """The reviewer's case through lfud.dataset.check_output: lfud wrote ``link -> meta``, the user put a folder there."""
    from lfud.dataset import check_output, mark_dataset

    root = tmp_path / "ds"
    (root / "meta").mkdir(parents=True)
    (root / "meta" / "info.json").write_text("{}")
    os.symlink("meta", root / "link")
    mark_dataset(root, "test")
    check_output(root, True)
    (root / "link").unlink()
    (root / "link").mkdir()
    (root / "link" / "NOTES.md").write_text("mine")
    with pytest.raises(OutputExistsError, match=r"ds holds files lfud did not write there \(link/\)"):
        check_output(root, True)


@pytest.mark.parametrize("entry", ["../elsewhere.txt", "/etc/passwd", "meta/../../x"])
def test_a_manifest_naming_a_path_outside_its_folder_is_not_trusted(entry, tmp_path):
    root = _marked(tmp_path / "out")
    payload = json.loads((root / "marker.json").read_text())
    payload["files"].append(entry)
    (root / "marker.json").write_text(json.dumps(payload))
    with pytest.raises(OutputExistsError, match=rf"marker.json lists {re.escape(repr(entry))} among the files lfud wrote in .*out: "
                                                 r"not a path inside it \(absolute or with '\.\.'\)"):
        check_replaceable(root, True, "overwrite=True", lambda path: read_manifest(path, "marker.json"), "an output")


# ------------------------------------------------------------------ outputs checked before the work


def test_an_output_that_cannot_be_written_is_one_line_before_the_work(tmp_path):
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(OutputError, match=r"output .*a_file/ds cannot be written: .*a_file is not a folder"):
        check_writable(tmp_path / "a_file" / "ds", "output")
    check_writable(tmp_path / "new" / "deeper" / "ds", "output")  # folders to be created: their existing ancestor counts
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]  # the check leaves nothing behind


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_is_named(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o555)
    try:
        with pytest.raises(OutputError, match="folder .*locked is not writable"):
            check_writable(locked / "ds", "output")
    finally:
        locked.chmod(0o755)

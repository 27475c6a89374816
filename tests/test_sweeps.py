"""Hydra multirun sweeps: collecting jobs into a table, failed jobs, plots, real lfud-run sweeps."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from lfud.sweeps import (
    SweepError,
    aggregate_over_seeds,
    choose_metric,
    collect_sweep,
    find_job_dirs,
    flatten_metrics,
    main,
    parse_overrides,
    plot_sweep,
    write_error_file,
    write_table,
)

REPO = Path(__file__).resolve().parents[1]
BIN = REPO / ".venv" / "bin"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
RECORD_FAILURE = "++hydra.callbacks.record_failure._target_=lfud.sweeps.RecordFailure"


# --------------------------------------------------------------------------- a fabricated sweep


#: lfud-<app>'s config name (hydra.job.config_name); its job name (hydra.job.name) is the app's module
CONFIG_NAMES = {"run": "run", "learn": "learn", "replay": "replay_app", "record": "record", "viz": "viz_app"}


def make_job(sweep: Path, rel: str, overrides: list[str], metrics: dict | None = None, error: str | None = None,
             log: str | None = None, num: int | None = None, app: str = "run", results: str = "metrics.json",
             config: dict | None = None, job_name: str | None = None, cwd: Path | None = None) -> Path:
    """A job folder as Hydra and lfud-``app`` leave it (``metrics`` written into ``results``; ``config``: its
    composed config; ``job_name``: a ``hydra.job.name=...`` override; ``cwd``: where the sweep was started)."""
    job = sweep / rel
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
    runtime = {"cwd": str(cwd or sweep), "output_dir": str(job)}
    (job / ".hydra" / "hydra.yaml").write_text(yaml.safe_dump({"hydra": {
        "job": {"name": job_name or app, "config_name": CONFIG_NAMES[app], "num": num}, "runtime": runtime}}))
    (job / ".hydra" / "config.yaml").write_text(yaml.safe_dump(config or {"segmenter": {"kappa": 25.0, "_target_": "x.ARHMM"}, "seed": 0}))
    if metrics is not None:
        (job / results).write_text(json.dumps(metrics))
    if error is not None:
        (job / "error.txt").write_text(error)
    if log is not None:
        (job / "run.log").write_text(log)
    return job


def metrics_of(rate: float, nmi: float) -> dict:
    return {"replay.success_rate": rate, "replay.trials": 4, "learn.evaluation": {"nmi": nmi, "ari": nmi / 2},
            "learn.skills": [{"index": 0, "frame": "torso"}], "learn.num_skills": 3, "time.total": 1.5}


@pytest.fixture
def sweep(tmp_path: Path) -> Path:
    """kappa 10/100 x seed 0,1 (job 3 failed), a job killed without trace, and a nested sub-sweep."""
    root = tmp_path / "multirun"
    make_job(root, "0", ["segmenter.kappa=10", "seed=0"], metrics_of(0.50, 0.4), num=0)
    make_job(root, "1", ["segmenter.kappa=10", "seed=1"], metrics_of(0.75, 0.6), num=1)
    make_job(root, "2", ["segmenter.kappa=100", "seed=0"], metrics_of(1.00, 0.8), num=2)
    make_job(root, "3", ["segmenter.kappa=100", "seed=1"], error="DatasetError: dataset /nope: not found\n\nTraceback ...\n", num=3)
    make_job(root, "10", ["segmenter.kappa=100", "seed=2"], log="[2026-12-13 14:55:29,586][lfud][INFO] - start\n"
             "[2026-12-13 14:55:30,000][lfud][ERROR] - out of memory in chain 1\n", num=10)
    make_job(root, "extra/0", ["segmenter.kappa=10", "seed=2"], metrics_of(0.25, 0.2), num=0)
    # submitit's own folder holds pickles and logs, never jobs, even if it looks like one
    (root / ".submitit" / "123" / ".hydra").mkdir(parents=True)
    (root / ".submitit" / "123" / ".hydra" / "overrides.yaml").write_text("[]")
    return root


def test_parse_overrides_types_values_like_hydra():
    parsed = parse_overrides(["seed=1", "segmenter=arhmm", "frames.distance_threshold=0.05", "+x.y=[1,2]",
                              "++flag=true", "~z", "name='a b'", "segmenter@alt=bparhmm", "empty=null"])
    assert parsed == {"seed": 1, "segmenter": "arhmm", "frames.distance_threshold": 0.05, "x.y": "[1, 2]",
                      "flag": True, "z": "<deleted>", "name": "a b", "segmenter@alt": "bparhmm", "empty": None}
    assert type(parsed["seed"]) is int and type(parsed["frames.distance_threshold"]) is float


def test_flatten_metrics_dots_nested_keys_and_keeps_lists_as_json():
    flat = flatten_metrics({"learn.evaluation": {"nmi": 0.5, "deep": {"x": 1}}, "learn.skills": [{"a": 1}],
                            "empty": {}, "time.total": np.float64(2.0)})
    assert flat == {"learn.evaluation.nmi": 0.5, "learn.evaluation.deep.x": 1, "learn.skills": '[{"a": 1}]',
                    "empty": None, "time.total": 2.0}
    assert json.loads(flat["learn.skills"]) == [{"a": 1}]


def test_collect_sweep_rows_status_errors_and_columns(sweep):
    assert [p.relative_to(sweep).as_posix() for p in find_job_dirs(sweep)] == ["0", "1", "2", "3", "10", "extra/0"]
    table = collect_sweep(sweep, config_keys=["segmenter._target_", "no.such.key"])
    assert list(table["job"]) == ["0", "1", "2", "3", "10", "extra/0"]
    assert list(table["status"]) == ["ok", "ok", "ok", "failed", "missing", "ok"]
    assert table["error"].iloc[3] == "DatasetError: dataset /nope: not found"
    assert table["error"].iloc[4] == "out of memory in chain 1"  # from the job log, the only trace
    assert table["error"].iloc[[0, 1, 2, 5]].isna().all()
    assert list(table["override.segmenter.kappa"]) == [10, 10, 100, 100, 100, 10]
    assert list(table["override.seed"]) == [0, 1, 0, 1, 2, 2]
    assert list(table["job.num"]) == [0, 1, 2, 3, 10, 0]
    # the other jobs' results are kept; the failed/missing ones have no metrics
    np.testing.assert_array_equal(table["replay.success_rate"].to_numpy(), [0.5, 0.75, 1.0, np.nan, np.nan, 0.25])
    assert table["learn.evaluation.nmi"].iloc[2] == 0.8
    assert json.loads(table["learn.skills"].iloc[0]) == [{"index": 0, "frame": "torso"}]
    assert (table["config.segmenter._target_"] == "x.ARHMM").all() and table["config.no.such.key"].isna().all()
    assert list(table.columns[:6]) == ["job", "job.num", "status", "error", "override.seed", "override.segmenter.kappa"]


LEARN_JSON = {"num_labels": 5, "log_likelihood": -12.5, "segments": [{"episode": 0, "start": 0, "end": 9, "label": 0}],
              "skills": [{"index": 0, "label": 0, "frame": "torso"}, {"index": 1, "label": 1, "frame": "male_box"}],
              "labels_used": {"0": [0, 1], "1": [1]}, "seconds": {"load": 1.0, "segment": 2.5},
              "evaluation": {"nmi": 0.5}, "segmenter": {"seed": 1, "kappa": 25.0}, "seed": 0}


def test_every_apps_sweep_is_collected(tmp_path):
    """lfud-learn jobs (learn.json) and lfud-replay jobs (replay.json) are ok, with the names lfud-run uses;
    an lfud-run job killed after learn.json but before metrics.json is missing, not ok."""
    learn = tmp_path / "learn"
    make_job(learn, "0", ["segmenter.seed=1"], LEARN_JSON, app="learn", results="learn.json")
    make_job(learn, "1", ["segmenter.seed=2"], app="learn")
    table = collect_sweep(learn)
    assert list(table["status"]) == ["ok", "missing"]
    row = table.iloc[0]
    assert (row["learn.num_labels"], row["learn.num_skills"], row["learn.num_demonstrations"]) == (5, 2, 2)
    assert row["learn.log_likelihood"] == -12.5 and row["learn.evaluation.nmi"] == 0.5
    assert row["time.segment"] == 2.5 and row["time.total"] == 3.5
    assert choose_metric(table, "replay.success_rate") == "learn.evaluation.nmi"  # plots without naming --y

    replay = tmp_path / "replay"
    make_job(replay, "0", ["replay.translation_only=true"], {"replay.success_rate": 0.5, "replay.trials": 2}, app="replay", results="replay.json")
    make_job(replay, "1", ["replay.translation_only=false"], {"replay.success_rate": 1.0, "replay.trials": 2}, app="replay", results="replay.json")
    assert collect_sweep(replay)["replay.success_rate"].tolist() == [0.5, 1.0]

    run = tmp_path / "run"
    make_job(run, "0", ["seed=0"], metrics_of(0.5, 0.4))
    (run / "0" / "learn.json").write_text(json.dumps(LEARN_JSON))
    make_job(run, "1", ["seed=1"], LEARN_JSON, results="learn.json")  # killed during replay
    table = collect_sweep(run)
    assert list(table["status"]) == ["ok", "missing"] and table["replay.success_rate"].iloc[0] == 0.5
    assert table["learn.num_skills"].iloc[0] == 3  # from metrics.json, not learn.json

    (learn / "0" / "learn.json").write_text("{not json")
    assert collect_sweep(learn)["error"].iloc[0].startswith("learn.json is not valid JSON")


def _written(path: Path, job: Path, after_s: float, directory: bool = False) -> None:
    """``path`` written ``after_s`` seconds after ``job`` started (its .hydra/config.yaml); a folder holding one file."""
    started = (job / ".hydra" / "config.yaml").stat().st_mtime
    target = path / "meta" / "info.json" if directory else path
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text("{}")
    os.utime(target, (started + after_s, started + after_s))
    if directory:  # the folders' own times count too: older than the file
        for folder in (path / "meta", path):
            os.utime(folder, (started + after_s / 2, started + after_s / 2))


def test_record_and_viz_sweeps_are_collected_by_their_outputs(tmp_path):
    """lfud-record's job is done when its dataset (output=...) is written, lfud-viz's when its .rrd is: status ok,
    the output's path, the time from the job's start; no metrics. An output older than the job is an earlier run's."""
    record = tmp_path / "record"
    default = "${hydra:runtime.output_dir}/dataset"
    jobs = [make_job(record, str(k), [f"seed={k}"], app="record", config={"seed": k, "output": output}, cwd=tmp_path)
            for k, output in enumerate([default, default, default, "datasets/seed_${seed}"])]
    _written(jobs[0] / "dataset", jobs[0], 12.5, directory=True)
    _written(jobs[2] / "dataset", jobs[2], -60.0, directory=True)  # an earlier run's dataset in a re-used folder
    _written(tmp_path / "datasets" / "seed_3", jobs[3], 2.0, directory=True)  # relative: from where the sweep started
    (jobs[1] / "record.log").write_text("[2026-12-13 14:55:29,586][lfud][ERROR] - killed\n")
    table = collect_sweep(record)
    assert list(table["status"]) == ["ok", "missing", "missing", "ok"]
    assert table["output"].fillna("-").tolist() == [str(jobs[0] / "dataset"), "-", "-", str(tmp_path / "datasets" / "seed_3")]
    assert table["time.total"].iloc[0] == 12.5 and table["time.total"].iloc[3] == 2.0
    assert table["error"].iloc[1] == "killed"
    assert [c for c in table.columns if not c.startswith("override.")] == ["job", "job.num", "status", "error", "output", "time.total"]
    assert choose_metric(table, "replay.success_rate") == "time.total"

    viz = tmp_path / "viz"
    configs = [{"output": None, "spawn": False}, {"output": str(tmp_path / "demos.rrd"), "spawn": False}, {"output": None, "spawn": True},
               {"output": "${undefined_key}/x.rrd", "spawn": False}]
    jobs = [make_job(viz, str(k), ["cameras=false"], app="viz", config=c) for k, c in enumerate(configs)]
    _written(jobs[0] / "lfud.rrd", jobs[0], 3.0)
    _written(tmp_path / "demos.rrd", jobs[1], 4.0)
    table = collect_sweep(viz)
    assert list(table["status"]) == ["ok", "ok", "missing", "failed"]  # spawn=true writes nothing to collect
    assert table["output"].tolist()[:2] == [str(jobs[0] / "lfud.rrd"), str(tmp_path / "demos.rrd")]
    assert table["time.total"].tolist()[:2] == [3.0, 4.0]
    assert table["error"].iloc[3].startswith("config.yaml: cannot tell where the job wrote its output: output='${undefined_key}/x.rrd'")


def test_the_app_of_a_job_is_its_config_not_its_job_name(tmp_path):
    """With hydra.job.name=mine, an lfud-run job killed after learn.json is still missing, and an lfud-learn job ok."""
    sweep = tmp_path / "sweep"
    make_job(sweep, "0", ["seed=0"], LEARN_JSON, results="learn.json", job_name="mine")  # lfud-run, killed during replay
    make_job(sweep, "1", ["seed=1"], LEARN_JSON, app="learn", results="learn.json", job_name="mine")
    make_job(sweep, "2", ["seed=2"], {"replay.success_rate": 0.5}, app="replay", results="replay.json", job_name="run")
    assert list(collect_sweep(sweep)["status"]) == ["missing", "ok", "ok"]


def test_a_job_result_file_is_read_only_up_to_a_bound(tmp_path):
    from lfud.files import MAX_JSON_BYTES

    make_job(tmp_path, "0", ["seed=0"], {"y": 1.0})
    make_job(tmp_path, "1", ["seed=1"], {"y": 2.0})
    with open(tmp_path / "0" / "metrics.json", "r+b") as f:  # sparse: never read
        f.truncate(MAX_JSON_BYTES + 1)
    table = collect_sweep(tmp_path)  # it fails its own job only
    assert list(table["status"]) == ["failed", "ok"]
    assert table["error"].iloc[0] == f"metrics.json is {MAX_JSON_BYTES + 1:,} bytes, more than the {MAX_JSON_BYTES:,} bytes lfud reads from a JSON file: refusing to read it"


def test_collect_sweep_bad_input_is_named(tmp_path):
    with pytest.raises(SweepError, match="does not exist"):
        collect_sweep(tmp_path / "nope")
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(SweepError, match="notes.txt is a file, not a folder"):
        collect_sweep(tmp_path / "notes.txt")
    (tmp_path / "notes.txt").unlink()
    with pytest.raises(SweepError, match="no Hydra jobs under"):
        collect_sweep(tmp_path)
    make_job(tmp_path, "0", ["seed=0"])
    make_job(tmp_path, "1", ["seed=1"], {"y": 1.0})
    (tmp_path / "0" / "metrics.json").write_text("{not json")
    table = collect_sweep(tmp_path)  # an unreadable metrics file fails its own job only
    assert list(table["status"]) == ["failed", "ok"] and table["error"].iloc[0].startswith("metrics.json is not valid JSON")
    (tmp_path / "0" / "metrics.json").write_text("[1, 2]")
    assert collect_sweep(tmp_path)["error"].iloc[0] == "metrics.json holds a JSON list, expected an object of metrics"
    (tmp_path / "1" / ".hydra" / "overrides.yaml").write_text("- 'seed=1,'\n- '=oops'\n")
    with pytest.raises(SweepError, match=r"1/.hydra/overrides.yaml: cannot parse the overrides"):
        collect_sweep(tmp_path)
    (tmp_path / "1" / ".hydra" / "overrides.yaml").write_text("seed: 1\n")
    with pytest.raises(SweepError, match="expected a list of override strings"):
        collect_sweep(tmp_path)


def test_metric_named_like_a_meta_column_is_renamed(tmp_path):
    make_job(tmp_path, "0", ["seed=0"], {"status": "weird", "override.x": 1, "y": 2})
    row = collect_sweep(tmp_path).iloc[0]
    assert row["status"] == "ok" and row["metrics.status"] == "weird" and row["metrics.override.x"] == 1 and row["y"] == 2


def test_write_table_csv_and_parquet_round_trip_atomically(sweep, tmp_path):
    table = collect_sweep(sweep)
    table["mixed"] = [1, "auto", 2.5, None, None, 3]  # e.g. an override swept over 1,auto: one type per Parquet column
    csv = write_table(table, tmp_path / "out" / "sweep.csv")
    parquet = write_table(table, tmp_path / "out" / "sweep.parquet")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["sweep.csv", "sweep.parquet"]  # no temp files left
    back_csv, back_pq = pd.read_csv(csv), pd.read_parquet(parquet)
    assert list(back_csv.columns) == list(table.columns) == list(back_pq.columns)
    np.testing.assert_array_equal(back_pq["replay.success_rate"], table["replay.success_rate"])
    np.testing.assert_array_equal(back_csv["override.segmenter.kappa"], [10, 10, 100, 100, 100, 10])
    assert list(back_pq["status"]) == list(table["status"])
    assert list(back_pq["mixed"]) == ["1", "auto", "2.5", None, None, "3"]
    with pytest.raises(SweepError, match=r"ending in .csv or .parquet"):
        write_table(table, tmp_path / "sweep.xlsx")


def test_aggregate_over_seeds_exact(sweep):
    table = collect_sweep(sweep)
    stats = aggregate_over_seeds(table, "override.segmenter.kappa", "replay.success_rate", spread="std").set_index("override.segmenter.kappa")
    # kappa 10: jobs 0, 1, extra/0 -> 0.5, 0.75, 0.25; kappa 100: only job 2 succeeded -> 1.0
    assert stats.loc[10, "n"] == 3 and stats.loc[100, "n"] == 1
    assert stats.loc[10, "center"] == pytest.approx(0.5)
    assert stats.loc[10, "high"] - stats.loc[10, "center"] == pytest.approx(0.25)  # sample std of 0.25, 0.5, 0.75
    assert (stats.loc[100, "low"], stats.loc[100, "center"], stats.loc[100, "high"]) == (1.0, 1.0, 1.0)
    mm = aggregate_over_seeds(table, "override.segmenter.kappa", "learn.evaluation.nmi", spread="minmax").set_index("override.segmenter.kappa")
    assert (mm.loc[10, "low"], mm.loc[10, "center"], mm.loc[10, "high"]) == pytest.approx((0.2, 0.4, 0.6))
    with pytest.raises(SweepError, match="spread must be"):
        aggregate_over_seeds(table, "override.segmenter.kappa", "replay.success_rate", spread="sem")


def test_aggregate_refuses_to_pool_over_another_swept_key(sweep):
    make_job(sweep, "11", ["segmenter.kappa=10", "seed=3", "frames.distance_threshold=0.1"], metrics_of(0.0, 0.0))
    table = collect_sweep(sweep)
    with pytest.raises(SweepError, match="'frames.distance_threshold' also varies"):
        aggregate_over_seeds(table, "override.segmenter.kappa", "replay.success_rate")
    stats = aggregate_over_seeds(table, "override.segmenter.kappa", "replay.success_rate", hue="override.frames.distance_threshold")
    assert len(stats) == 3  # (nan, 10), (nan, 100), (0.1, 10)


def test_plot_sweep_writes_png_and_falls_back_to_present_metric(sweep, tmp_path):
    table = collect_sweep(sweep)
    png = plot_sweep(table, "segmenter.kappa", "replay.success_rate", path=tmp_path / "a.png")
    assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 5000
    assert choose_metric(table.drop(columns=["replay.success_rate"]), "replay.success_rate") == "learn.evaluation.nmi"
    png2 = plot_sweep(table.drop(columns=["replay.success_rate"]), "segmenter.kappa", hue="seed", spread="minmax", path=tmp_path / "b.png")
    assert png2.read_bytes()[:8] == PNG_MAGIC
    with pytest.raises(SweepError, match=r"no column 'segmenter.alpha'.*swept keys: \['seed', 'segmenter.kappa'\]"):
        plot_sweep(table, "segmenter.alpha", path=tmp_path / "c.png")
    with pytest.raises(SweepError, match="nor of any fallback metric"):
        plot_sweep(table[["job", "job.num", "status", "error", "override.seed"]], "seed", path=tmp_path / "d.png")


def test_cli_writes_tables_and_plot_and_reports_failed_jobs(sweep, capsys):
    assert main([str(sweep), "--plot", "x=segmenter.kappa", "--y", "replay.success_rate", "--where", "seed=0"]) == 0
    out = capsys.readouterr().out
    assert "6 jobs" in out and "4 ok" in out and "1 failed" in out and "1 missing" in out
    assert "job 3 failed: DatasetError: dataset /nope: not found" in out
    assert (sweep / "sweep.csv").is_file() and (sweep / "sweep.parquet").is_file()
    assert (sweep / "sweep.png").read_bytes()[:8] == PNG_MAGIC
    assert main([str(sweep / "nope")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main([str(sweep), "--plot", "x=segmenter.kappa", "--y", "replay.sucess_rate", "--where", "seed=0"]) == 0  # a typo
    assert "warning: no job has values of 'replay.sucess_rate'; plotted 'replay.success_rate' instead" in capsys.readouterr().err


def test_write_error_file_first_line_is_type_and_message(tmp_path):
    try:
        raise ValueError("num_iterations must be positive,\ngot -1")
    except ValueError as exc:
        path = write_error_file(tmp_path / "job", exc)
    text = path.read_text()
    assert text.splitlines()[0] == "ValueError: num_iterations must be positive, got -1"
    assert "Traceback (most recent call last)" in text and "test_write_error_file_first_line" in text


# --------------------------------------------------------------------------- real Hydra sweeps

TOY_APP = '''
import json
from pathlib import Path
import hydra
from hydra.core.hydra_config import HydraConfig

@hydra.main(version_base="1.3", config_path=None, config_name=None)
def main(cfg):
    if cfg.x < 0:
        raise ValueError(f"x must be >= 0, got {cfg.x}")
    out = Path(HydraConfig.get().runtime.output_dir)
    (out / "metrics.json").write_text(json.dumps({"y": cfg.x * 10}))

if __name__ == "__main__":
    main()
'''


@pytest.mark.parametrize("launcher", ["basic", "joblib"])
def test_record_failure_callback_keeps_the_other_jobs(tmp_path, launcher):
    """Hydra 1.3.8: a raising job does not stop the others; the callback puts its error into error.txt."""
    app = tmp_path / "toy_app.py"
    app.write_text(TOY_APP)
    sweep = tmp_path / "sweep"
    stale = sweep / "1" / "error.txt"  # left by an earlier run into the same directory
    stale.parent.mkdir(parents=True)
    stale.write_text("old")
    launcher_args = ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"] if launcher == "joblib" else []
    proc = subprocess.run([sys.executable, str(app), "--multirun", "+x=1,-1,2", f"hydra.sweep.dir={sweep}", RECORD_FAILURE, *launcher_args],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode != 0 and "x must be >= 0, got -1" in proc.stderr  # Hydra still reports the failure at the end
    table = collect_sweep(sweep)
    assert list(table["status"]) == ["ok", "failed", "ok"]
    assert table["error"].iloc[1] == "ValueError: x must be >= 0, got -1"
    assert list(table["y"].iloc[[0, 2]]) == [10, 20]
    # a rerun that succeeds removes the stale error.txt
    proc = subprocess.run([sys.executable, str(app), "+x=3", f"hydra.run.dir={sweep / '1'}", RECORD_FAILURE],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert not (sweep / "1" / "error.txt").exists()
    # a single run that raises: Hydra's report once (the callback reads the exception without repeating it)
    proc = subprocess.run([sys.executable, str(app), "+x=-1", f"hydra.run.dir={sweep / '1'}", RECORD_FAILURE],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode != 0 and proc.stderr.count("Error executing job") == 1, proc.stderr
    assert (sweep / "1" / "error.txt").read_text().startswith("ValueError: x must be >= 0, got -1")


def test_example_sweep_config_composes(tmp_path):
    """conf/sweep/example.yaml: global package, multirun mode, sweeper params, small segmenter settings."""
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(version_base="1.3", config_dir=str(REPO / "conf")):
        cfg = compose("run", overrides=["+sweep=example"], return_hydra_config=True)
    assert str(cfg.hydra.mode) == "RunMode.MULTIRUN"
    params = dict(cfg.hydra.sweeper.params)
    # 2 x 2 x 3 = 12 jobs, as the file and the README say; collecting them by frames.distance_threshold and segmenter pools only seeds
    assert params == {"segmenter": "bparhmm,arhmm", "frames.distance_threshold": "0.03,0.05", "seed": "0,1,2"}
    assert cfg.hydra.callbacks.record_failure._target_ == "lfud.sweeps.RecordFailure"
    assert cfg.segmenter.num_chains == 2 and cfg.segmenter.num_iterations == 100 and cfg.segmenter.n_jobs == 1
    assert "distance_threshold" in cfg.frames  # the swept key exists in the default frames option


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory) -> Path:
    """Four short random demonstrations in the lfud LeRobot schema (as tests/test_dataset.py makes them)."""
    from lfud.dataset import save_demonstrations
    from test_dataset import make_demo

    rng = np.random.default_rng(3)
    demos = [make_demo(rng, T, f"config_{i % 2}") for i, T in enumerate((60, 70, 55, 65))]
    return save_demonstrations(demos, tmp_path_factory.mktemp("sweep_ds") / "small")


TINY = ["segmenter=arhmm", "segmenter.num_states=4", "segmenter.num_chains=1", "segmenter.num_iterations=5",
        "segmenter.n_jobs=1", "segmenter.progress=false"]


def run_sweep(sweep: Path, *overrides: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MUJOCO_GL="egl", OMP_NUM_THREADS="1", HF_HUB_OFFLINE="1")
    launcher = [] if any(o.startswith("hydra/launcher=") for o in overrides) else ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]
    return subprocess.run([str(BIN / "lfud-run"), "--multirun", *launcher, f"hydra.sweep.dir={sweep}", RECORD_FAILURE, *TINY, *overrides],
                          capture_output=True, text=True, timeout=300, env=env, cwd=REPO)


def test_lfud_run_joblib_sweep_with_a_failing_job_keeps_the_others(small_dataset, tmp_path):
    """dataset.root good/missing x seed 0,1 on 2 joblib workers: 2 metrics files, 2 recorded failures, table, plot."""
    sweep = tmp_path / "sweep"
    missing = tmp_path / "no_such_dataset"
    proc = run_sweep(sweep, f"dataset.root={small_dataset},{missing}", "seed=0,1")
    assert proc.returncode != 0  # the sweep is reported as failed at the end ...
    assert f"dataset {missing}: not found" in proc.stderr
    # ... but every job ran, and the good ones' results are kept
    assert sorted(p.relative_to(sweep).as_posix() for p in sweep.glob("*/metrics.json")) == ["0/metrics.json", "1/metrics.json"]
    table = collect_sweep(sweep)
    assert list(table["status"]) == ["ok", "ok", "failed", "failed"]
    assert table["override.dataset.root"].tolist() == [str(small_dataset)] * 2 + [str(missing)] * 2
    assert list(table["override.seed"]) == [0, 1, 0, 1]
    assert (table["error"].iloc[2:] == f"DatasetError: dataset {missing}: not found (no such directory)").all()
    for _, row in table.iloc[:2].iterrows():  # the table holds what each job wrote
        written = flatten_metrics(json.loads((sweep / row["job"] / "metrics.json").read_text()))
        assert row["learn.num_skills"] == written["learn.num_skills"] >= 1
        assert row["time.total"] == pytest.approx(written["time.total"])
    assert table["learn.num_demonstrations"].iloc[:2].tolist() == [4, 4] and table["learn.num_demonstrations"].iloc[2:].isna().all()
    assert main([str(sweep), "--plot", "dataset.root", "--y", "learn.num_skills"]) == 0
    assert (sweep / "sweep.png").read_bytes()[:8] == PNG_MAGIC
    assert len(pd.read_parquet(sweep / "sweep.parquet")) == 4


@pytest.mark.slow
def test_lfud_run_joblib_sweep_without_failures_exits_zero(small_dataset, tmp_path):
    sweep = tmp_path / "sweep"
    proc = run_sweep(sweep, f"dataset.root={small_dataset}", "seed=0,1")
    assert proc.returncode == 0, proc.stderr[-3000:]
    table = collect_sweep(sweep)
    assert list(table["status"]) == ["ok", "ok"] and list(table["override.seed"]) == [0, 1]
    assert (sweep / "0" / "summary.txt").is_file() and (sweep / "1" / "summary.txt").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["basic", "submitit_local"])
def test_lfud_run_sweep_other_launchers_keep_the_others(small_dataset, tmp_path, launcher):
    """The same failure handling with the basic launcher and submitit's local executor."""
    sweep = tmp_path / "sweep"
    missing = tmp_path / "no_such_dataset"
    launcher_args = ["hydra/launcher=submitit_local", "hydra.launcher.timeout_min=10"] if launcher == "submitit_local" else ["hydra/launcher=basic"]
    proc = run_sweep(sweep, f"dataset.root={missing},{small_dataset}", *launcher_args)
    assert proc.returncode != 0
    table = collect_sweep(sweep)
    assert list(table["status"]) == ["failed", "ok"]
    assert table["error"].iloc[0] == f"DatasetError: dataset {missing}: not found (no such directory)"


def test_a_job_log_named_in_hydra_yaml_must_be_a_file_of_the_job(tmp_path):
    """The log's name comes from the job's .hydra/hydra.yaml (hydra.job.name): it may not lead outside the job folder."""
    (tmp_path / "secret.log").write_text("[2026-12-13 14:55:29,586][x][ERROR] - the secret\n")
    job = make_job(tmp_path / "sweep", "0", ["seed=0"])
    (job / ".hydra" / "hydra.yaml").write_text(yaml.safe_dump({"hydra": {"job": {"name": "../../secret", "num": 0}}}))
    with pytest.raises(SweepError, match=r"hydra\.yaml field 'hydra\.job\.name' is '\.\./\.\./secret\.log': it must be a path inside"):
        collect_sweep(tmp_path / "sweep")

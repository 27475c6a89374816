"""Hydra multirun sweeps: record failed jobs, collect every job's results into one table, plot.

A sweep (``lfud-run --multirun seed=0,1,2 segmenter=bparhmm,arhmm``, any launcher) leaves one
folder per job under the sweep directory::

    <sweep_dir>/<job_num>/.hydra/overrides.yaml   the job's own overrides (``seed=1``, ...)
    <sweep_dir>/<job_num>/.hydra/config.yaml      its composed config
    <sweep_dir>/<job_num>/metrics.json            written by ``lfud-run`` when the job succeeded
    <sweep_dir>/<job_num>/learn.json              ... by ``lfud-learn`` (``lfud-run`` writes it too, before metrics.json)
    <sweep_dir>/<job_num>/replay.json             ... by ``lfud-replay``
    <sweep_dir>/<job_num>/dataset/                ... by ``lfud-record`` (its ``output``; no metrics)
    <sweep_dir>/<job_num>/lfud.rrd                ... by ``lfud-viz`` (its ``output``; no metrics)
    <sweep_dir>/<job_num>/error.txt               written by :class:`RecordFailure` when it raised
    <sweep_dir>/<job_num>/<task_name>.log         Hydra's job log

Hydra 1.3.8 catches an exception of the task function inside ``run_job``, so every launcher
(basic, joblib, submitit) runs all the other jobs of the batch; the sweeper re-raises the first
failure only after the batch, and the process exits non-zero. The exception is printed only by the
launching process, not into the job's folder: :class:`RecordFailure` (a Hydra callback, enabled by
``hydra.callbacks.record_failure._target_=lfud.sweeps.RecordFailure``) writes it into the job's
``error.txt`` so that :func:`collect_sweep` can report it beside the jobs that succeeded.

    lfud-sweep-collect multirun/2026-12-13/14-55-00 --plot segmenter.kappa --hue segmenter
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import re
import sys
import textwrap
import traceback
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml
from hydra.core.utils import JobReturn, JobStatus
from hydra.experimental.callback import Callback
from lfud.errors import InputError
from lfud.files import atomic_output, contained_path, read_json
from lfud.outputs import LEARN_JSON, METRICS_JSON, REPLAY_JSON, RERUN_RECORDING

#: The file :class:`RecordFailure` writes into a failed job's output directory.
ERROR_FILE = "error.txt"
#: The metrics file of ``lfud-run``.
METRICS_FILE = METRICS_JSON
#: The file each app writes when its job succeeded, by the app's config (``hydra.job.config_name`` in the
#: job's ``.hydra/hydra.yaml``: unlike ``hydra.job.name``, a user's override does not change it).
RESULT_FILES = {"run": METRICS_JSON, "replay_app": REPLAY_JSON, "learn": LEARN_JSON}
#: The apps whose result is the output they write (the ``output`` of their config), by config name, and
#: the file in the job's folder they write when ``output`` is null (None: they need an output).
OUTPUT_APPS = {"record": None, "viz_app": RERUN_RECORDING}
#: Job status values in the ``status`` column.
STATUS_OK, STATUS_FAILED, STATUS_MISSING = "ok", "failed", "missing"
#: Metric plotted when the requested one is absent, in order of preference.
FALLBACK_METRICS = ("replay.success_rate", "learn.evaluation.nmi", "learn.evaluation.ari", "learn.num_skills", "time.total")
#: Columns every collected table has (metrics named like these are renamed ``metrics.<key>``).
META_COLUMNS = ("job", "job.num", "status", "error")
OVERRIDE_PREFIX = "override."
CONFIG_PREFIX = "config."
_DELETED = "<deleted>"


class SweepError(InputError):
    """A sweep directory, table or plot request that cannot be used as asked."""


# --------------------------------------------------------------------------- recording failures


def write_error_file(out_dir: str | Path, exc: BaseException) -> Path:
    """Write ``error.txt`` into ``out_dir``: ``<ExceptionType>: <message>``, a blank line, the traceback.

    The first line is what :func:`collect_sweep` reports in the ``error`` column. Written through a
    temporary file and renamed, so a reader never sees half of it.
    """
    out_dir = Path(out_dir)
    message = f"{type(exc).__name__}: {exc}".replace("\n", " ").strip()
    trace = "".join(traceback.format_exception(exc))
    return _write_text_atomic(out_dir / ERROR_FILE, f"{message}\n\n{trace}")


class RecordFailure(Callback):
    """Hydra callback: a job whose task function raised gets an ``error.txt`` in its output directory.

    Enable it in a config (``hydra: {callbacks: {record_failure: {_target_: lfud.sweeps.RecordFailure}}}``)
    or on the command line (``++hydra.callbacks.record_failure._target_=lfud.sweeps.RecordFailure``).
    It runs where the job runs (a joblib worker, a SLURM node), after the task function returned or
    raised; the exception still propagates to Hydra as before (non-zero exit at the end of the sweep).
    A stale ``error.txt`` left by an earlier run in the same directory is removed when the job starts.
    """

    def on_job_start(self, config: Any, **kwargs: Any) -> None:
        (_job_output_dir(config) / ERROR_FILE).unlink(missing_ok=True)

    def on_job_end(self, config: Any, job_return: JobReturn, **kwargs: Any) -> None:
        if job_return.status != JobStatus.FAILED:
            return
        try:
            # The public way to get the exception: accessing it re-raises. It also prints "Error executing
            # job ..." to stderr, which Hydra prints itself right after: keep that one.
            with contextlib.redirect_stderr(io.StringIO()):
                job_return.return_value
        except Exception as exc:  # noqa: BLE001 - whatever the job raised is what we record
            write_error_file(_job_output_dir(config), exc)


def _job_output_dir(config: Any) -> Path:
    return Path(str(config.hydra.runtime.output_dir))


# --------------------------------------------------------------------------- collecting


def find_job_dirs(sweep_dir: str | Path) -> list[Path]:
    """Every job directory under ``sweep_dir`` (a folder holding ``.hydra/overrides.yaml``), in natural order.

    Nested sweeps (``<sweep_dir>/<sub>/<job_num>/``, e.g. several sweeps collected together) are
    found too; a job directory is not searched further, and hidden folders (``.submitit``) are skipped.
    ``sweep_dir`` may itself be a single run's directory.
    """
    root = Path(sweep_dir)
    if not root.is_dir():
        what = "is a file, not a folder" if root.exists() else "does not exist"
        raise SweepError(f"sweep directory {root} {what} (expected a Hydra multirun directory, e.g. multirun/<date>/<time>)")
    jobs = []
    for current, subdirs, _files in os.walk(root):
        here = Path(current)
        if (here / ".hydra" / "overrides.yaml").is_file():
            jobs.append(here)
            subdirs.clear()
            continue
        subdirs[:] = [d for d in subdirs if not d.startswith(".")]
    return sorted(jobs, key=lambda p: _natural_key(p.relative_to(root)))


def _natural_key(path: Path) -> tuple:
    return tuple((0, int(part), "") if part.isdigit() else (1, 0, part) for part in path.parts)


def parse_overrides(overrides: Sequence[str]) -> dict[str, Any]:
    """Hydra override strings to ``{key: value}``, values typed as Hydra types them.

    ``["seed=1", "segmenter=arhmm", "+x.y=[1,2]", "~z"]`` -> ``{"seed": 1, "segmenter": "arhmm",
    "x.y": "[1, 2]", "z": "<deleted>"}``; a package override keeps it in the key (``group@pkg``);
    lists and dicts become JSON strings so that every value fits one table cell.
    """
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parser = OverridesParser.create()
    parsed: dict[str, Any] = {}
    for text in overrides:
        override = parser.parse_override(str(text))
        key = override.key_or_group + (f"@{override.package}" if override.package else "")
        parsed[key] = _DELETED if override.is_delete() else _cell(override.value())
    return parsed


def flatten_metrics(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts to flat dotted keys; lists (and anything not a scalar) to JSON strings.

    ``{"learn.evaluation": {"nmi": 0.5}, "learn.skills": [1, 2]}`` ->
    ``{"learn.evaluation.nmi": 0.5, "learn.skills": "[1, 2]"}``.
    """
    flat: dict[str, Any] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            if value:
                flat.update(flatten_metrics(value, prefix=f"{name}."))
            else:
                flat[name] = None  # an empty dict (e.g. no evaluation) still names the metric
        else:
            flat[name] = _cell(value)
    return flat


def _cell(value: Any) -> Any:
    """A value for one table cell: scalars as they are, containers as JSON text."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, np.generic):
        return value.item()
    return json.dumps(value, sort_keys=True, default=str)


def read_job(job_dir: str | Path, sweep_dir: str | Path | None = None, config_keys: Iterable[str] = ()) -> dict[str, Any]:
    """One job's row: ``job``, ``job.num``, ``status``, ``error``, ``override.<key>``, metrics, ``config.<key>``.

    ``status`` is ``"ok"`` (the app's result file, no ``error.txt``), ``"failed"`` (``error.txt``: the
    job raised; ``error`` is its first line; or an unreadable result file) or ``"missing"`` (neither: the job was killed, crashed
    without :class:`RecordFailure`, or is still running; ``error`` is the last error in its log, if any).
    The result file is the one of the app that ran the job, known by its config name (:data:`RESULT_FILES`:
    ``metrics.json`` of ``lfud-run``, ``replay.json`` of ``lfud-replay``, ``learn.json`` of ``lfud-learn``,
    whose numbers get the names ``lfud-run`` gives them, see :func:`learn_metrics`); for another config
    (``--config-name``), the first of them present. An ``lfud-record`` or ``lfud-viz`` job
    (:data:`OUTPUT_APPS`) is ``"ok"`` when its output (the dataset, the ``.rrd``) was written after the job
    started; its row has no metrics, only ``output`` (the path) and ``time.total`` (s from the job's start,
    its ``.hydra/config.yaml``, to the output's last change).
    """
    job_dir = Path(job_dir)
    hydra_dir = job_dir / ".hydra"
    overrides = _read_yaml(hydra_dir / "overrides.yaml", default=[])
    if not isinstance(overrides, list):
        raise SweepError(f"{hydra_dir / 'overrides.yaml'} holds a {type(overrides).__name__}, expected a list of override strings")
    hydra_cfg = _read_yaml(hydra_dir / "hydra.yaml", default={}) or {}
    job_cfg = (hydra_cfg.get("hydra") or {}).get("job") or {}
    num = job_cfg.get("num")
    row: dict[str, Any] = {
        "job": str(job_dir.relative_to(sweep_dir)) if sweep_dir is not None else str(job_dir),
        "job.num": num if isinstance(num, int) else None,
    }
    error_file, app = job_dir / ERROR_FILE, job_cfg.get("config_name")
    if app in OUTPUT_APPS:
        metrics, bad_metrics = _read_output(job_dir, hydra_cfg, OUTPUT_APPS[app])
        done = bool(metrics)
    else:
        metrics_file = _result_file(job_dir, app)
        metrics, bad_metrics = _read_metrics(metrics_file)
        done = metrics_file.is_file()
    if error_file.is_file():
        row["status"], row["error"] = STATUS_FAILED, _first_line(error_file.read_text()) or "error.txt is empty"
    elif bad_metrics:  # one unreadable file fails its job, not the whole collection
        row["status"], row["error"] = STATUS_FAILED, bad_metrics
    elif done:
        row["status"], row["error"] = STATUS_OK, None
    else:
        row["status"], row["error"] = STATUS_MISSING, _last_log_error(job_dir, job_cfg.get("name"))
    try:
        swept = parse_overrides(overrides)
    except Exception as exc:  # Hydra's OverrideParseException and friends
        raise SweepError(f"{hydra_dir / 'overrides.yaml'}: cannot parse the overrides ({exc})") from exc
    row.update({OVERRIDE_PREFIX + key: value for key, value in swept.items()})
    for key, value in metrics.items():
        clashes = key in META_COLUMNS or key.startswith((OVERRIDE_PREFIX, CONFIG_PREFIX))
        row[f"metrics.{key}" if clashes else key] = value
    config_keys = list(config_keys)
    if config_keys:
        config = _read_yaml(hydra_dir / "config.yaml", default={}) or {}
        for key in config_keys:
            row[CONFIG_PREFIX + key] = _cell(_select(config, key))
    return row


def collect_sweep(sweep_dir: str | Path, config_keys: Iterable[str] = ()) -> pd.DataFrame:
    """One row per job under a Hydra multirun directory (see :func:`read_job` for the columns).

    Failed and unfinished jobs are rows too (``status`` ``"failed"`` / ``"missing"``, metrics NaN),
    so a sweep with failures keeps every other job's results. ``config_keys`` (dotted, e.g.
    ``"segmenter._target_"``) add ``config.<key>`` columns read from each job's composed config.
    Columns: the meta columns, then ``override.*`` sorted, then the rest sorted.
    """
    root = Path(sweep_dir)
    jobs = find_job_dirs(root)
    if not jobs:
        raise SweepError(f"no Hydra jobs under {root} (no <job>/.hydra/overrides.yaml found): is this the sweep's output directory?")
    config_keys = list(config_keys)
    table = pd.DataFrame([read_job(job, root, config_keys) for job in jobs])
    overrides = sorted(c for c in table.columns if c.startswith(OVERRIDE_PREFIX))
    rest = sorted(c for c in table.columns if c not in META_COLUMNS and c not in overrides)
    table = table[list(META_COLUMNS) + overrides + rest]
    return table.astype({"job.num": "Int64"})


def _result_file(job_dir: Path, config_name: Any) -> Path:
    """The result file of the app that ran the job (:data:`RESULT_FILES`), or for another config the first present."""
    if config_name in RESULT_FILES:
        return job_dir / RESULT_FILES[config_name]
    return next((job_dir / name for name in RESULT_FILES.values() if (job_dir / name).is_file()), job_dir / METRICS_FILE)


def _read_output(job_dir: Path, hydra_cfg: Mapping[str, Any], default_name: str | None) -> tuple[dict[str, Any], str | None]:
    """``{"output": path, "time.total": s}`` of an :data:`OUTPUT_APPS` job whose output was written after it
    started (empty if not), and what stops telling, if anything (an ``output`` that cannot be resolved here).

    ``output`` comes from the job's ``.hydra/config.yaml`` as the app reads it: ``${hydra:runtime.output_dir}``
    is the job's folder (wherever the sweep now lies), other interpolations are resolved against the
    job's config and ``.hydra/hydra.yaml``, a relative path is taken from ``hydra.runtime.cwd``, and a
    null ``output`` means ``<job>/<default_name>`` (``lfud-viz spawn=true`` writes no file: never ok).
    """
    from omegaconf import OmegaConf

    config_file = job_dir / ".hydra" / "config.yaml"
    config = _read_yaml(config_file, default={}) or {}
    output = config.get("output") if isinstance(config, Mapping) else None
    if output is None:
        if default_name is None or config.get("spawn"):
            return {}, None
        path = job_dir / default_name
    else:
        text = str(output).replace("${hydra:runtime.output_dir}", str(job_dir))
        if "${" in text:  # e.g. output=datasets/seed_${seed}: resolve as the job did (hydra:x is the hydra node's x)
            try:
                node = OmegaConf.create({**config, "hydra": hydra_cfg.get("hydra") or {}, "output": text.replace("${hydra:", "${hydra.")})
                text = str(node.output)
            except Exception as exc:  # noqa: BLE001 - OmegaConf's interpolation and resolver errors
                return {}, f"{config_file.name}: cannot tell where the job wrote its output: output={output!r} ({type(exc).__name__}: {exc})"
        cwd = ((hydra_cfg.get("hydra") or {}).get("runtime") or {}).get("cwd")
        path = Path(text).expanduser()
        path = path if path.is_absolute() or not cwd else Path(cwd) / path
    if not path.exists():
        return {}, None
    changed = max([path.stat().st_mtime] + [(Path(d) / f).stat().st_mtime for d, _, files in os.walk(path) for f in files])
    started = config_file.stat().st_mtime if config_file.is_file() else -math.inf
    if changed < started:  # an earlier run's output, not this job's
        return {}, None
    return {"output": str(path), "time.total": round(changed - started, 3) if math.isfinite(started) else None}, None


def learn_metrics(learned: Mapping[str, Any]) -> dict[str, Any]:
    """The numbers of an ``lfud-learn`` job's ``learn.json`` under the names of ``lfud-run``'s ``metrics.json``:
    ``learn.num_demonstrations``, ``learn.num_labels``, ``learn.num_skills``, ``learn.log_likelihood``,
    ``learn.evaluation``, ``time.<stage>`` and ``time.total`` (so learn and run sweeps plot alike)."""
    seconds = learned.get("seconds") or {}
    metrics = {
        "learn.num_demonstrations": len(learned.get("labels_used") or {}),
        "learn.num_labels": learned.get("num_labels"),
        "learn.num_skills": len(learned.get("skills") or []),
        "learn.log_likelihood": learned.get("log_likelihood"),
        "learn.evaluation": learned.get("evaluation") or {},
        **{f"time.{stage}": t for stage, t in seconds.items()},
    }
    if all(isinstance(t, (int, float)) for t in seconds.values()):
        metrics["time.total"] = float(sum(seconds.values()))
    return metrics


def _read_metrics(path: Path) -> tuple[dict[str, Any], str | None]:
    """The flattened metrics of ``path`` (empty if absent), and what is wrong with the file, if anything."""
    if not path.is_file():
        return {}, None
    try:
        loaded = read_json(path, path.name)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        return {}, f"{path.name} is not valid JSON ({exc})"
    except InputError as exc:  # too large to read
        return {}, str(exc)
    if not isinstance(loaded, dict):
        return {}, f"{path.name} holds a JSON {type(loaded).__name__}, expected an object of metrics"
    return flatten_metrics(learn_metrics(loaded) if path.name == RESULT_FILES["learn"] else loaded), None


def _read_yaml(path: Path, default: Any) -> Any:
    if not path.is_file():
        return default
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise SweepError(f"{path} is not valid YAML ({exc})") from exc


def _select(config: Any, dotted: str) -> Any:
    node = config
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def _first_line(text: str) -> str:
    return next((line.strip() for line in text.splitlines() if line.strip()), "")


_LOG_ERROR = re.compile(r"\]\[(ERROR|CRITICAL)\] - (.*)$")


def _last_log_error(job_dir: Path, task_name: str | None) -> str | None:
    """The last ``[ERROR]``/``[CRITICAL]`` message of the job's Hydra log, if there is one.

    ``task_name`` comes from the job's ``.hydra/hydra.yaml``: its log must be a file of the job's folder.
    """
    where = f"{job_dir / '.hydra' / 'hydra.yaml'} field 'hydra.job.name'"
    logs = [contained_path(job_dir, f"{task_name}.log", where, SweepError)] if task_name else []
    logs = [p for p in logs if p.is_file()] or sorted(job_dir.glob("*.log"))
    found = None
    for log in logs:
        for line in log.read_text(errors="replace").splitlines():
            match = _LOG_ERROR.search(line)
            if match:
                found = match.group(2).strip()
    return found


# --------------------------------------------------------------------------- writing


def write_table(table: pd.DataFrame, path: str | Path) -> Path:
    """Write the table as CSV (``.csv``) or Parquet (``.parquet``), atomically (temporary file + rename).

    For Parquet, a column holding values of several Python types (e.g. ints and strings from an
    override swept over ``1,auto``) is written as strings, since Parquet needs one type per column.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".parquet"):
        raise SweepError(f"cannot write a table to {path}: expected a file name ending in .csv or .parquet")
    with atomic_output(path) as tmp:
        if suffix == ".csv":
            table.to_csv(tmp, index=False)
        else:
            _parquet_safe(table).to_parquet(tmp, index=False)
    return path


def _parquet_safe(table: pd.DataFrame) -> pd.DataFrame:
    table = table.copy()
    for column in table.columns:
        if table[column].dtype == object:
            types = {type(v) for v in table[column] if v is not None and not (isinstance(v, float) and math.isnan(v))}
            if len(types) > 1:
                table[column] = [None if v is None or (isinstance(v, float) and math.isnan(v)) else str(v) for v in table[column]]
    return table


def _write_text_atomic(path: Path, text: str) -> Path:
    with atomic_output(path) as tmp:
        tmp.write_text(text)
    return path


# --------------------------------------------------------------------------- plotting


def resolve_column(table: pd.DataFrame, name: str) -> str:
    """The table column meant by ``name``: itself, ``override.<name>`` or ``config.<name>``."""
    for candidate in (name, OVERRIDE_PREFIX + name, CONFIG_PREFIX + name):
        if candidate in table.columns:
            return candidate
    swept = [c[len(OVERRIDE_PREFIX):] for c in table.columns if c.startswith(OVERRIDE_PREFIX)]
    raise SweepError(f"no column {name!r} (nor override.{name}, config.{name}) in the sweep table; swept keys: {swept}")


def choose_metric(table: pd.DataFrame, y: str | None) -> str:
    """``y`` if the table has it with at least one value, else the first of :data:`FALLBACK_METRICS` that does."""
    def usable(column: str) -> bool:
        return column in table.columns and pd.to_numeric(table[column], errors="coerce").notna().any()

    if y is not None and usable(y):
        return y
    for candidate in FALLBACK_METRICS:
        if usable(candidate):
            return candidate
    raise SweepError(f"the sweep table has no values of {y!r} nor of any fallback metric {list(FALLBACK_METRICS)}")


def aggregate_over_seeds(table: pd.DataFrame, x: str, y: str, hue: str | None = None, spread: str = "std") -> pd.DataFrame:
    """Per (hue, x): the centre and spread of ``y`` over the jobs that succeeded, and how many there were.

    ``spread="std"``: centre = mean, bars = mean ± sample standard deviation (ddof 1; 0 for one job).
    ``spread="minmax"``: centre = median, bars = min and max. Returns columns ``hue`` (if given),
    ``x``, ``center``, ``low``, ``high``, ``n``. Raises if an override other than x, hue and
    ``seed`` varies within a group, since pooling over it would mix different settings.
    """
    if spread not in ("std", "minmax"):
        raise SweepError(f"spread must be 'std' (mean ± std) or 'minmax' (median, min-max), got {spread!r}")
    ok = table[(table["status"] == STATUS_OK)].copy()
    ok[y] = pd.to_numeric(ok[y], errors="coerce")
    ok = ok[ok[y].notna()]
    keys = [hue, x] if hue else [x]
    pooled = [c for c in ok.columns if c.startswith(OVERRIDE_PREFIX) and c not in keys and c != OVERRIDE_PREFIX + "seed"]
    for column in pooled:
        varying = ok.groupby(keys, dropna=False)[column].nunique(dropna=False)
        if (varying > 1).any():
            name = column[len(OVERRIDE_PREFIX):]
            raise SweepError(
                f"override {name!r} also varies within the groups of {[k.removeprefix(OVERRIDE_PREFIX) for k in keys]}: "
                f"plot it as the hue, or keep one value (--where {name}=VALUE)"
            )
    rows = []
    for group, values in ok.groupby(keys, dropna=False, sort=False)[y]:
        group = group if isinstance(group, tuple) else (group,)
        v = values.to_numpy(dtype=float)
        if spread == "std":
            center = float(v.mean())
            sd = float(v.std(ddof=1)) if len(v) > 1 else 0.0
            low, high = center - sd, center + sd
        else:
            center, low, high = float(np.median(v)), float(v.min()), float(v.max())
        rows.append(dict(zip(keys, group)) | {"center": center, "low": low, "high": high, "n": len(v)})
    return pd.DataFrame(rows, columns=keys + ["center", "low", "high", "n"])


def plot_sweep(
    table: pd.DataFrame,
    x: str,
    y: str | None = "replay.success_rate",
    hue: str | None = None,
    path: str | Path = "sweep.png",
    spread: str = "std",
    title: str | None = None,
) -> Path:
    """A PNG of metric ``y`` against hyperparameter ``x`` (one line per ``hue`` value), bars over seeds.

    ``x`` and ``hue`` name a column or a swept key (``segmenter.kappa`` -> ``override.segmenter.kappa``).
    ``y`` falls back to the first available of :data:`FALLBACK_METRICS` if the table lacks it (the
    axis says which was plotted). Each job that succeeded is drawn as a faint dot; the line is the
    mean with ± one sample standard deviation (``spread="std"``) or the median with min–max bars
    (``spread="minmax"``) over the jobs of a point (the seeds). Numeric ``x`` is drawn on a numeric
    axis (logarithmic when all positive and spanning a factor of 10 or more), other ``x`` as categories.
    Failed and missing jobs are counted in the title. Written atomically; returns the path.
    """
    from matplotlib.figure import Figure  # no pyplot: no global figure state

    x_col = resolve_column(table, x)
    hue_col = resolve_column(table, hue) if hue else None
    y_col = choose_metric(table, y)
    stats = aggregate_over_seeds(table, x_col, y_col, hue_col, spread)
    if stats.empty:
        raise SweepError(f"no job of the sweep succeeded with a value of {y_col!r}: nothing to plot")
    ok = table[(table["status"] == STATUS_OK)].copy()
    ok[y_col] = pd.to_numeric(ok[y_col], errors="coerce")
    ok = ok[ok[y_col].notna()]

    x_numeric = pd.to_numeric(stats[x_col], errors="coerce")
    numeric = bool(x_numeric.notna().all()) and stats[x_col].map(lambda v: not isinstance(v, bool)).all()
    if numeric:
        positions = dict(zip(stats[x_col], x_numeric))
        log_x = bool((x_numeric > 0).all() and x_numeric.max() / x_numeric.min() >= 10)
    else:
        categories = sorted(stats[x_col].unique(), key=str)
        positions = {c: float(i) for i, c in enumerate(categories)}
        log_x = False
    hues = list(dict.fromkeys(stats[hue_col])) if hue_col else [None]
    hues = sorted(hues, key=str) if hue_col else hues

    fig = Figure(figsize=(6.4, 4.2), dpi=120, layout="constrained")
    ax = fig.subplots()
    markers = "osD^vP*X"
    span = float(np.ptp(np.log10(list(positions.values())) if log_x else list(positions.values()))) or 1.0

    def shifted(value: Any, k: float) -> float:
        """Position of x value ``value`` for hue ``k``: hue groups side by side so their bars do not overlap."""
        offset = k - (len(hues) - 1) / 2
        base = positions[value]
        if not numeric:
            return base + 0.12 * offset
        return base * 10 ** (0.02 * span * offset) if log_x else base + 0.02 * span * offset

    uneven = stats["n"].nunique() > 1
    for k, value in enumerate(hues):
        sel = stats if hue_col is None else stats[stats[hue_col] == value]
        runs = ok if hue_col is None else ok[ok[hue_col] == value]
        sel = sel.assign(_pos=[shifted(v, k) for v in sel[x_col]]).sort_values("_pos")
        center = sel["center"].to_numpy(float)
        line = ax.errorbar(
            sel["_pos"].to_numpy(float), center, yerr=np.vstack([center - sel["low"].to_numpy(float), sel["high"].to_numpy(float) - center]),
            color=f"C{k % 10}", marker=markers[k % len(markers)], linestyle="-" if numeric else "none",
            capsize=4, linewidth=1.5, markersize=6, label=None if hue_col is None else str(value), zorder=3,
        )
        # single jobs just right of their bar, so the bar does not hide them
        ax.scatter([shifted(v, k + 0.35) for v in runs[x_col]], runs[y_col], color=line[0].get_color(), alpha=0.35, s=14, zorder=2, linewidths=0)
        if uneven:  # a point over fewer jobs than the others (failures) says so
            for pos, c, n in zip(sel["_pos"], center, sel["n"]):
                ax.annotate(f"n={n}", (pos, c), textcoords="offset points", xytext=(6, -10), fontsize=7, color=line[0].get_color())
    if log_x:
        from matplotlib.ticker import NullFormatter

        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
    if not numeric:
        ax.set_xticks(list(positions.values()), [str(c) for c in positions])
        ax.set_xlim(-0.5, len(positions) - 0.5)
    else:
        ax.margins(x=0.08)  # room for the n= labels at the ends
    if numeric and len(positions) <= 10:
        ticks = sorted(set(positions.values()))
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    if y_col.endswith("success_rate"):
        ax.set_ylim(-0.03, 1.03)
    ax.set_xlabel(x_col.removeprefix(OVERRIDE_PREFIX).removeprefix(CONFIG_PREFIX))
    ax.set_ylabel(y_col)
    ax.grid(True, alpha=0.3)
    seeds = OVERRIDE_PREFIX + "seed" in table.columns
    how = "mean ± sample std" if spread == "std" else "median, min–max"
    over = "seeds" if seeds else "jobs"
    counts = table["status"].value_counts()
    not_ok = ", ".join(f"{counts[s]} {s}" for s in (STATUS_FAILED, STATUS_MISSING) if counts.get(s, 0))
    subtitle = f"{len(table)} jobs" + (f" ({not_ok}, not plotted)" if not_ok else "") + f"; bars: {how} over {over}, dots: single jobs"
    if y is not None and y_col != y:
        subtitle += f"\n{y} is absent from the table: {y_col} shown instead"
    ax.set_title((textwrap.fill(title, 80) + "\n" if title else "") + subtitle, fontsize=9)
    if hue_col:
        ax.legend(title=hue_col.removeprefix(OVERRIDE_PREFIX).removeprefix(CONFIG_PREFIX), fontsize=8, title_fontsize=8)

    path = Path(path)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png")
    return path


# --------------------------------------------------------------------------- command line


def _parse_where(items: Sequence[str]) -> list[tuple[str, str]]:
    pairs = []
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SweepError(f"--where expects KEY=VALUE (e.g. frames.distance_threshold=0.05), got {item!r}")
        pairs.append((key, value))
    return pairs


def filter_table(table: pd.DataFrame, where: Sequence[tuple[str, str]]) -> pd.DataFrame:
    """Rows whose column (resolved as in :func:`resolve_column`) equals the value, compared as text."""
    for key, value in where:
        column = resolve_column(table, key)
        table = table[table[column].map(lambda v: _same_value(v, value))]
    return table


def _same_value(cell: Any, text: str) -> bool:
    if isinstance(cell, (int, float)) and not isinstance(cell, bool):
        try:
            return float(cell) == float(text)
        except ValueError:
            return False
    return str(cell).lower() == text.lower() if isinstance(cell, bool) else str(cell) == text


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lfud-sweep-collect",
        description="Collect the jobs of a Hydra multirun sweep into one table (CSV and Parquet) and optionally plot a metric against a hyperparameter.",
    )
    parser.add_argument("sweep_dir", type=Path, help="the sweep's output directory (hydra.sweep.dir), e.g. multirun/2026-12-13/14-55-00")
    parser.add_argument("--out", type=Path, action="append", help="table file(s), .csv or .parquet (repeatable); default <sweep_dir>/sweep.csv and <sweep_dir>/sweep.parquet")
    parser.add_argument("--plot", metavar="X", help="plot against this swept key (segmenter.kappa, or x=segmenter.kappa)")
    parser.add_argument("--y", default="replay.success_rate", help="metric to plot (default replay.success_rate; falls back to another metric if absent)")
    parser.add_argument("--hue", help="one line per value of this swept key (e.g. segmenter)")
    parser.add_argument("--spread", choices=("std", "minmax"), default="std", help="error bars over seeds: mean ± std (std) or median with min-max (minmax)")
    parser.add_argument("--where", action="append", default=[], metavar="KEY=VALUE", help="plot only the jobs with this value (repeatable)")
    parser.add_argument("--plot-out", type=Path, help="PNG path; default <sweep_dir>/sweep.png")
    parser.add_argument("--title", help="plot title")
    parser.add_argument("--config-key", action="append", default=[], metavar="KEY", help="add config.<KEY> columns from each job's composed config (repeatable)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """``lfud-sweep-collect``: exit status 0 when collected (failed jobs are reported, not fatal), 2 on bad input."""
    args = build_parser().parse_args(argv)
    try:
        table = collect_sweep(args.sweep_dir, config_keys=args.config_key)
        outs = args.out or [args.sweep_dir / "sweep.csv", args.sweep_dir / "sweep.parquet"]
        for out in outs:
            write_table(table, out)
        counts = table["status"].value_counts()
        print(f"{len(table)} jobs in {args.sweep_dir}: " + ", ".join(f"{n} {s}" for s, n in counts.items()))
        for _, row in table[table["status"] != STATUS_OK].iterrows():
            print(f"  job {row['job']} {row['status']}: {row['error'] or 'no error recorded'}")
        print("table: " + ", ".join(str(o) for o in outs))
        if args.plot:
            x = args.plot.removeprefix("x=")
            selected = filter_table(table, _parse_where(args.where))
            png = plot_sweep(selected, x, args.y, args.hue, args.plot_out or args.sweep_dir / "sweep.png", args.spread, args.title)
            metric = choose_metric(selected, args.y)
            if args.y is not None and metric != args.y:  # a typo and a metric these jobs never wrote look alike: say so
                print(f"lfud-sweep-collect: warning: no job has values of {args.y!r}; plotted {metric!r} instead", file=sys.stderr)
            print(f"plot: {png} ({metric} against {x})")
    except SweepError as exc:
        print(f"lfud-sweep-collect: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

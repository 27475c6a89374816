"""Benchmark: lfud's main job on MetaWorld tasks, beside MetaWorld's expert and a nearest-demonstration replay.

Per task (MetaWorld v3 name), the README's commands, as a user runs them:

1. ``lfud-record robot=metaworld task=metaworld task.name=<task> num_demonstrations=10 output=<out>/<task>/dataset``: the
   expert with human-like variability, 10 demonstrations, each in its own configuration (a failed one is
   skipped and counted);
2. ``lfud-run robot=metaworld task=metaworld task.name=<task> dataset.root=<out>/<task>/dataset replay.num_configs=100``:
   segment, infer frames, fit DMPs, replay in 100 novel configurations (seeds 1000..1099), success by
   MetaWorld's own ``info["success"]``.

Beside it, on the same 100 configurations:

* **expert**: MetaWorld's scripted policy itself (``metaworld.policies``, no variability), up to
  ``--expert-steps`` steps; the ceiling.
* **nearest demo**: the demonstration whose start object positions are nearest to the configuration's
  (:func:`lfud.replay.start_distance`, the measure lfud's replay uses), its recorded tool path and gripper
  replayed unchanged, without frames; what segmentation and frames add is the difference.

Writes ``<out>/results.json`` and ``<out>/results.md`` (the table, the skills and frames of each task from
its ``summary.txt``, the commands). The README's MetaWorld table comes from:

    .venv/bin/python tools/bench_metaworld.py --out /tmp/bench_mw
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
DEFAULT_TASKS = ("pick-place-v3", "assembly-v3", "bin-picking-v3", "hammer-v3")


def run_app(app: str, args: list[str], log: Path) -> float:
    """Run a console script of the venv with Hydra overrides; its output goes to ``log``. Returns seconds."""
    start = time.perf_counter()
    with open(log, "w") as out:
        done = subprocess.run([str(BIN / app), *args], stdout=out, stderr=subprocess.STDOUT, cwd=REPO)
    if done.returncode:
        raise RuntimeError(f"{app} {' '.join(args)} failed (exit {done.returncode}); see {log}")
    return time.perf_counter() - start


def expert_successes(task, configs, max_steps: int) -> list[bool]:
    """MetaWorld's expert on each configuration: success at any step within ``max_steps``."""
    from metaworld.policies import ENV_POLICY_MAP

    from lfud.plugins.robots.metaworld_backend import MetaWorldBackend

    import warnings

    warnings.filterwarnings("ignore", message="Constant", category=UserWarning)  # metaworld.policies, on every action
    policy = ENV_POLICY_MAP[task.name]()
    backend = MetaWorldBackend(task=task)
    results = []
    try:
        for config in configs:
            backend.reset(config)
            obs, success = backend.observation(), False
            for _ in range(max_steps):
                obs, info = backend.step(np.clip(policy.get_action(obs), -1.0, 1.0))
                if info["success"]:
                    success = True
                    break
            results.append(success)
    finally:
        backend.close()
    return results


def nearest_demo_successes(task, configs, dataset: Path, settle_s: float = 0.3) -> list[bool]:
    """Replay, unchanged, the recorded tool path + gripper of the demonstration that started nearest."""
    from lfud.dataset import load_demonstrations
    from lfud.plugins.robots.metaworld_backend import MetaWorldBackend
    from lfud.replay import start_distance

    demos = load_demonstrations(dataset)
    backend = MetaWorldBackend(task=task)
    results = []
    try:
        for config in configs:
            backend.reset(config)
            seen = backend.object_poses()
            demo = demos[int(np.argmin([start_distance(seen, d.object_poses) for d in demos]))]
            path = np.column_stack([demo.ee_pose, demo.gripper])
            hold = int(round(settle_s * backend.control_rate_hz))
            path = np.vstack([path, np.repeat(path[-1:], hold, axis=0)])
            log = backend.execute(path, rate_hz=demo.fps)
            results.append(bool(task.check_success(log, config).success))
    finally:
        backend.close()
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="folder for datasets, runs and the results")
    parser.add_argument("--tasks", nargs="+", default=list(DEFAULT_TASKS))
    parser.add_argument("--num-demos", type=int, default=10)
    parser.add_argument("--num-configs", type=int, default=100)
    parser.add_argument("--config-seed", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0, help="seed of the recording and of learning")
    parser.add_argument("--expert-steps", type=int, default=500, help="MetaWorld's own episode length")
    parser.add_argument("--extra", nargs="*", default=[], help="more overrides for lfud-run (e.g. segmenter.num_chains=2)")
    args = parser.parse_args(argv)

    from lfud.plugins.tasks.metaworld import MetaWorldTask
    from lfud.task import novel_configurations

    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in args.tasks:
        folder = args.out / name
        folder.mkdir(exist_ok=True)
        task_args = ["robot=metaworld", "task=metaworld", f"task.name={name}", f"seed={args.seed}"]
        record = task_args + [f"num_demonstrations={args.num_demos}", f"output={folder / 'dataset'}", "overwrite=true",
                              f"hydra.run.dir={folder / 'record'}"]
        print(f"[{name}] lfud-record ...", file=sys.stderr, flush=True)
        t_record = run_app("lfud-record", record, folder / "record.log")
        run = task_args + [f"dataset.root={folder / 'dataset'}", f"replay.num_configs={args.num_configs}",
                           f"replay.config_seed={args.config_seed}", f"hydra.run.dir={folder / 'run'}", "overwrite=true", *args.extra]
        print(f"[{name}] lfud-run ...", file=sys.stderr, flush=True)
        t_run = run_app("lfud-run", run, folder / "run.log")
        metrics = json.loads((folder / "run" / "metrics.json").read_text())
        task = MetaWorldTask(name=name)
        configs = novel_configurations(task, args.num_configs, args.config_seed)
        print(f"[{name}] expert and nearest-demo baselines ...", file=sys.stderr, flush=True)
        expert = expert_successes(task, configs, args.expert_steps)
        nearest = nearest_demo_successes(task, configs, folder / "dataset")
        skipped = [line for line in (folder / "record.log").read_text().splitlines() if line.startswith("recorded ")]
        row = {
            "task": name, "lfud": metrics["replay.successes"], "expert": int(sum(expert)), "nearest_demo": int(sum(nearest)),
            "trials": metrics["replay.trials"], "skills": metrics["learn.skills"], "num_skills": metrics["learn.num_skills"],
            "failure_reasons": metrics["replay.failure_reasons"], "recording": skipped[-1] if skipped else "",
            "seconds": {"record": t_record, "run": t_run, **{k[5:]: v for k, v in metrics.items() if k.startswith("time.")}},
            "commands": {"record": "lfud-record " + " ".join(record), "run": "lfud-run " + " ".join(run)},
        }
        rows.append(row)
        print(f"[{name}] lfud {row['lfud']}/{row['trials']}, expert {row['expert']}, nearest demo {row['nearest_demo']}",
              file=sys.stderr, flush=True)
        (args.out / "results.json").write_text(json.dumps(rows, indent=2) + "\n")
    lines = ["| task | lfud | expert | nearest demo | skills (label, frame) | run time |", "|---|---|---|---|---|---|"]
    for r in rows:
        skills = ", ".join(f"{s['label']}:{s['frame']}" for s in r["skills"])
        lines.append(f"| {r['task']} | **{r['lfud']}/{r['trials']}** | {r['expert']}/{r['trials']} | {r['nearest_demo']}/{r['trials']} "
                     f"| {r['num_skills']}: {skills} | {r['seconds']['run']:.0f} s |")
    for r in rows:
        lines += ["", f"### {r['task']}", "", r["recording"], "", "```", (args.out / r["task"] / "run" / "summary.txt").read_text().rstrip(), "```"]
    (args.out / "results.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[: 2 + len(rows)]))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark of ``lfud-generate`` on the whiteboard survey: learn from the 7 embedded demonstrations, then generate
``--episodes`` new successful ones (default 1000), and report the yield, the time, the dataset's size and the coverage.

    python tools/bench_generate.py                       # 1000 episodes, n_jobs=2
    python tools/bench_generate.py --episodes 100 --n-jobs 2 --output /tmp/bench_generate

Runs the app as a user does (``python -m lfud.apps.generate dataset=whiteboard_survey ...``, default settings
otherwise), then writes ``tools/results/generate_benchmark.{json,md}`` from its ``generate.json``. A run killed
half-way is continued by running the same command again with ``--resume``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from lfud.files import write_report  # noqa: E402

RESULTS = REPO / "tools" / "results"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--output", default="/tmp/lfud_bench_generate/dataset")
    parser.add_argument("--resume", action="store_true", help="continue a killed run at --output")
    parser.add_argument("--name", default="generate_benchmark", help="results file name (without extension)")
    parser.add_argument("overrides", nargs="*", help="more lfud-generate overrides")
    args = parser.parse_args(argv)
    output = Path(args.output).absolute()
    run_dir = output.parent / "run"
    command = [sys.executable, "-m", "lfud.apps.generate", "dataset=whiteboard_survey", f"output={output}",
               f"num_episodes={args.episodes}", f"n_jobs={args.n_jobs}", f"hydra.run.dir={run_dir}",
               *(["resume=true"] if args.resume else ["overwrite=true"] if output.exists() else []), *args.overrides]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    print(" ".join(command), flush=True)
    start = time.perf_counter()
    done = subprocess.run(command, env=env, cwd=REPO)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        print(f"lfud-generate exited with {done.returncode}", file=sys.stderr)
        return done.returncode
    report = json.loads((run_dir / "generate.json").read_text())
    shown = ["lfud-generate", *command[3:]]
    result = {"command": " ".join(shown), "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores (shared)",
              "wall_seconds": wall, "report": report}
    cov = report["coverage"]
    lines = [
        f"# lfud-generate benchmark: whiteboard survey, {report['episodes']} episodes from the 7 embedded demonstrations", "",
        f"Command: `{' '.join(shown)}` (from `tools/bench_generate.py --episodes {args.episodes} --n-jobs {args.n_jobs}`)", "",
        f"Machine: {result['machine']}, no GPU; other jobs shared the cores, so times are ±50 %.", "",
        "| measure | value |", "|---|---|",
        f"| episodes / attempts | {report['episodes']} / {report['attempts']} |",
        f"| yield | {100 * report['yield']:.1f} % |",
        f"| failure reasons | {'; '.join(f'{n} x {k}' for k, n in report['failure_reasons'].items()) or 'none'} |",
        f"| learning (bparhmm, defaults) | {report['seconds']['learn']:.0f} s |",
        f"| generating, n_jobs={report['n_jobs']} | {report['seconds']['generate']:.0f} s ({report['episodes_per_minute']:.2f} episodes per minute) |",
        f"| assembling (merge shards, skill labels) | {report['seconds']['assemble']:.0f} s |",
        f"| wall time of the app | {wall:.0f} s |",
        f"| frames | {report['frames']} at {report['fps']} Hz |",
        f"| dataset size | {report['dataset_bytes'] / 1e6:.1f} MB ({report['dataset_bytes'] / max(report['episodes'], 1) / 1e6:.2f} MB per episode) |",
        f"| camera | {report['camera']} |" if report.get("camera") else "| camera | none |",
        f"| coverage: span of the sampler's range (mean over objects and axes) | generated {100 * cov['generated']['span_fraction']:.0f} %, "
        f"source demonstrations {100 * cov['source']['span_fraction']:.0f} % |",
        f"| distance to the nearest source demonstration (sum over objects, m) | generated mean {cov['distance_to_nearest_source']['generated']['mean']:.3f}, "
        f"max {cov['distance_to_nearest_source']['generated']['max']:.3f}; sampler mean {cov['distance_to_nearest_source']['sampler']['mean']:.3f} |",
    ]
    if cov.get("success_rate_by_distance"):
        lines += ["", "Yield by distance of the configuration to the nearest source demonstration (quartiles of the attempts):", "",
                  "| distance (m) | attempts | yield |", "|---|---|---|"]
        lines += [f"| {q['from']:.3f}-{q['to']:.3f} | {q['attempts']} | {100 * q['success_rate']:.0f} % |" for q in cov["success_rate_by_distance"]]
    lines += ["", "Per object and axis (span = the set's range / the sampler's range):", "", "| object | axis | sampler range (m) | generated span | source span |", "|---|---|---|---|---|"]
    for obj in cov["objects"]:
        for axis in "xyz":
            s = cov["sampler"][obj][axis]
            lines.append(f"| {obj} | {axis} | {s['min']:.3f} .. {s['max']:.3f} | {100 * cov['generated'][obj][axis]['span']:.0f} % | "
                         f"{100 * cov['source'][obj][axis]['span']:.0f} % |")
    write_report(RESULTS / args.name, "\n".join(lines), result)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Regenerate the README's sweep figure, docs/images/sweep.png, from a real lfud-run sweep.

Runs, on the embedded whiteboard-survey demonstrations, with the joblib launcher:

    lfud-run --multirun segmenter=bparhmm,arhmm segmenter.num_iterations=10,30,100,300 seed=0,1,2
             segmenter.num_chains=2 segmenter.n_jobs=1 segmenter.progress=false replay.n_jobs=1   (24 jobs)

then collects the jobs (lfud.sweeps.collect_sweep), writes sweep.csv / sweep.parquet into the
sweep directory and plots ``--y`` (default replay.success_rate) against the number of Gibbs
sweeps, one line per segmenter, median with min-max bars over the 3 seeds (``--spread std``:
mean ± sample std).

    .venv/bin/python tools/plot_sweep.py                    # run the sweep, write docs/images/sweep.png
    .venv/bin/python tools/plot_sweep.py --collect-only DIR # re-plot an existing sweep directory
    .venv/bin/python tools/plot_sweep.py -- replay.num_configs=5   # extra overrides for every job
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SWEEP = [
    "segmenter=bparhmm,arhmm",
    "segmenter.num_iterations=10,30,100,300",
    "seed=0,1,2",
    "segmenter.num_chains=2",
    "segmenter.n_jobs=1",
    "segmenter.progress=false",
    "replay.num_configs=10",
    "replay.n_jobs=1",  # the jobs run two at a time already: one process each
]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "images" / "sweep.png", help="PNG to write")
    parser.add_argument("--sweep-dir", type=Path, help="where the sweep's jobs go (default multirun/readme_sweep/<time>)")
    parser.add_argument("--n-jobs", type=int, default=2, help="joblib workers (jobs at a time)")
    parser.add_argument("--y", default="replay.success_rate", help="metric to plot (falls back to another if absent)")
    parser.add_argument("--spread", choices=["std", "minmax"], default="minmax",
                        help="bars: mean ± sample std, or median with min-max (default: success rates are often 0 or 1 per job)")
    parser.add_argument("--collect-only", type=Path, metavar="DIR", help="skip running; plot this existing sweep directory")
    parser.add_argument("overrides", nargs="*", help="extra lfud-run overrides for every job (after --)")
    args = parser.parse_args(argv)

    from lfud.sweeps import choose_metric, collect_sweep, plot_sweep, write_table

    sweep_dir = args.collect_only
    elapsed = None
    if sweep_dir is None:
        sweep_dir = args.sweep_dir or REPO / "multirun" / "readme_sweep" / datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
        command = [
            str(Path(sys.executable).parent / "lfud-run"), "--multirun",
            "hydra/launcher=joblib", f"hydra.launcher.n_jobs={args.n_jobs}", f"hydra.sweep.dir={sweep_dir}",
            "++hydra.callbacks.record_failure._target_=lfud.sweeps.RecordFailure",
            *SWEEP, *args.overrides,
        ]
        print(" ".join(command), flush=True)
        env = dict(os.environ, OMP_NUM_THREADS="1", HF_HUB_OFFLINE="1")
        start = time.perf_counter()
        proc = subprocess.run(command, cwd=REPO, env=env)
        elapsed = time.perf_counter() - start
        if proc.returncode != 0:
            print(f"the sweep reported failed jobs (exit status {proc.returncode}); plotting the jobs that succeeded", file=sys.stderr)
    table = collect_sweep(sweep_dir)
    write_table(table, sweep_dir / "sweep.csv")
    write_table(table, sweep_dir / "sweep.parquet")
    y = choose_metric(table, args.y)
    readable = {"learn.evaluation.nmi": "segmentation NMI against the true phases",
                "replay.success_rate": "task success rate in new configurations"}
    title = f"lfud-run on the whiteboard-survey demonstrations (2 chains per job): {readable.get(y, y)}"
    png = plot_sweep(table, "segmenter.num_iterations", args.y, hue="segmenter", path=args.out, title=title, spread=args.spread)
    counts = ", ".join(f"{n} {s}" for s, n in table["status"].value_counts().items())
    timing = f" in {elapsed:.0f} s wall with {args.n_jobs} joblib workers" if elapsed is not None else ""
    print(f"{len(table)} jobs ({counts}){timing}; table {sweep_dir / 'sweep.csv'}; plot {png} ({y})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

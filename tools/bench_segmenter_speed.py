"""Sampler speed with the shipped settings (``conf/segmenter/<config>.yaml``): sweeps per second per chain,
and wall time of the paper protocol on the real whiteboard demonstrations.

Measures:
* iterations per second of one chain, in-process (after a warm-up that loads the numba cache), on
  Mocap6 (if its folder exists) and on the whiteboard demonstrations (``--dataset``, preprocessed
  with ``lfud.preprocess.Preprocessor`` defaults: 7 sequences x 117-189 steps x 8 dims at 10 Hz);
* wall time of ``--chains`` chains x ``--iterations`` sweeps with ``--n-jobs`` worker processes on
  the whiteboard data: the whole ``segment`` call, worker start-up and numba cache loading included,
  plus the CPU seconds the workers used (independent of what else runs on the machine) and the
  1-minute load average before the run (other processes share the cores).
Writes tools/results/segmentation_speed.md/.json.

    .venv/bin/python tools/bench_segmenter_speed.py [--mocap6 ../shared/benchmarks/mocap6] [--dataset datasets/whiteboard_survey]
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import shlex
import sys
import time
from pathlib import Path

START = time.perf_counter()
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hydra.utils import instantiate

from lfud.files import write_report
from lfud.plugins import load_plugin_yaml


def load_mocap6(root: Path) -> list[np.ndarray]:
    names = (root / "SeqNames.txt").read_text().split()
    return [np.loadtxt(root / f"{n}.dat") for n in names]


def whiteboard_sequences(path: Path) -> list[np.ndarray]:
    """The demonstrations of an lfud dataset, preprocessed as ``lfud-learn`` does (8-D, 10 Hz, normalised)."""
    from lfud.dataset import load_demonstrations
    from lfud.preprocess import Preprocessor

    return Preprocessor().transform(load_demonstrations(path)).normalized


def one_chain_rate(cfg, sequences: list[np.ndarray], iterations: int) -> float:
    """Sweeps per second of one in-process chain with the YAML settings (warm-up run first)."""
    instantiate(cfg, seed=0, num_chains=1, num_iterations=3, n_jobs=1, progress=False).segment(sequences)
    seg = instantiate(cfg, seed=0, num_chains=1, num_iterations=iterations, n_jobs=1, progress=False).segment(sequences)
    return float(seg.diagnostics["iterations_per_second"][0])


def _shape(sequences: list[np.ndarray]) -> str:
    lengths = [len(s) for s in sequences]
    return f"{len(sequences)} x {min(lengths)}-{max(lengths)} steps x {sequences[0].shape[1]} dims"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="bparhmm", help="conf/segmenter/<config>.yaml")
    parser.add_argument("--mocap6", type=Path, default=REPO / ".." / "shared" / "benchmarks" / "mocap6")
    parser.add_argument("--dataset", type=Path, default=REPO / "datasets" / "whiteboard_survey")
    parser.add_argument("--rate-iterations", type=int, default=300)
    parser.add_argument("--chains", type=int, default=10)
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--n-jobs", type=int, default=2)
    args = parser.parse_args()
    command = " ".join(shlex.quote(a) for a in sys.argv)
    cfg = load_plugin_yaml(REPO / "conf" / "segmenter" / f"{args.config}.yaml")
    record: dict = {"command": command, "config": args.config, "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs"}
    rows = []
    whiteboard = whiteboard_sequences(args.dataset)
    record["script_start_seconds"] = time.perf_counter() - START  # imports + dataset loading and preprocessing
    if (args.mocap6 / "SeqNames.txt").exists():
        mocap = load_mocap6(args.mocap6)
        record["mocap6_iterations_per_second"] = one_chain_rate(cfg, mocap, args.rate_iterations)
        rows.append(f"| Mocap6 ({_shape(mocap)}) | 1 chain, in-process | {record['mocap6_iterations_per_second']:.0f} it/s |")
    record["whiteboard_iterations_per_second"] = one_chain_rate(cfg, whiteboard, args.rate_iterations)
    rows.append(f"| whiteboard ({_shape(whiteboard)}) | 1 chain, in-process | {record['whiteboard_iterations_per_second']:.0f} it/s |")
    record["load_average_before_protocol"] = os.getloadavg()[0]
    children_before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    seg = instantiate(cfg, seed=0, num_chains=args.chains, num_iterations=args.iterations, n_jobs=args.n_jobs, progress=False).segment(whiteboard)
    record["protocol_wall_seconds"] = time.perf_counter() - start
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    record["protocol_worker_cpu_seconds"] = (children.ru_utime - children_before.ru_utime) + (children.ru_stime - children_before.ru_stime)
    record["protocol_iterations_per_second_per_chain"] = seg.diagnostics["iterations_per_second"].tolist()
    rows.append(
        f"| whiteboard | {args.chains} chains x {args.iterations} it, n_jobs={args.n_jobs}, worker start-up included | "
        f"{record['protocol_wall_seconds']:.1f} s wall ({record['protocol_worker_cpu_seconds']:.0f} CPU s in the workers; load average {record['load_average_before_protocol']:.1f} before) |"
    )
    text = "\n".join([
        f"BP-AR-HMM sampler speed, `conf/segmenter/{args.config}.yaml` settings ({record['machine']})", "",
        "| data | run | result |", "|---|---|---|", *rows, "",
        f"Script start-up (imports, loading and preprocessing the dataset): {record['script_start_seconds']:.1f} s.", "",
        f"Command: `{command}`",
    ])
    print(text)
    write_report(REPO / "tools" / "results" / "segmentation_speed", text, record)


if __name__ == "__main__":
    main()

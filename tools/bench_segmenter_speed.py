"""Sampler speed: sweeps per second per chain, and wall time of the multi-chain protocol.

Measures, for bparhmm (conf/segmenter/bparhmm.yaml defaults):
* iterations per second of one chain, in-process, on Mocap6 (if its folder exists) and on a
  whiteboard-like proxy: 7 sequences x ~250 steps x 8 dims (switching VAR(1) data from
  ``lfud.synthetic`` with 6 states; the real whiteboard demonstrations do not exist yet);
* wall time of ``--chains`` chains x ``--iterations`` sweeps with ``--n-jobs`` processes on the proxy
  (or on ``--dataset``: an lfud LeRobot dataset folder; its end-effector pose and gripper, 8 dims,
  taken at ``--rate`` Hz, centred and scaled by the spread of first differences).
Writes tools/results/segmentation_speed.md/.json.

    .venv/bin/python tools/bench_segmenter_speed.py [--mocap6 ../shared/benchmarks/mocap6] [--dataset PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from lfud.plugins.segmenters import BPARHMM  # noqa: E402
from lfud.synthetic import generate_synthetic_ar  # noqa: E402


def whiteboard_proxy(seed: int = 0) -> list[np.ndarray]:
    """7 sequences of ~250 steps (Poisson lengths), 8 dims, 6 switching AR(1) states."""
    return generate_synthetic_ar(seed=seed, num_sequences=7, length=-250, num_states=6, dim=8).sequences


def dataset_sequences(path: Path, rate: float) -> list[np.ndarray]:
    """End-effector pose (7) + gripper (1) of every episode of an lfud LeRobot dataset, at ``rate`` Hz, normalised."""
    from lfud.dataset import load_demonstrations

    sequences = []
    for demo in load_demonstrations(path):
        if demo.ee_pose is None:
            raise ValueError(f"{path}: episode without observation.ee_pose; run the preprocessing stage first")
        step = max(1, int(round(demo.fps / rate)))
        sequences.append(np.column_stack([demo.ee_pose, demo.gripper])[::step])
    flat = np.concatenate(sequences)
    scale = np.concatenate([np.diff(s, axis=0) for s in sequences]).std(axis=0)
    return [(s - flat.mean(axis=0)) / np.where(scale > 0, scale, 1.0) for s in sequences]


def one_chain_rate(sequences: list[np.ndarray], iterations: int) -> float:
    BPARHMM(seed=0, num_chains=1, num_iterations=3).segment(sequences)  # numba compile / cache load
    seg = BPARHMM(seed=0, num_chains=1, num_iterations=iterations).segment(sequences)
    return float(seg.diagnostics["iterations_per_second"][0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mocap6", type=Path, default=REPO / ".." / "shared" / "benchmarks" / "mocap6")
    parser.add_argument("--dataset", type=Path, default=None, help="lfud LeRobot dataset instead of the proxy")
    parser.add_argument("--rate", type=float, default=10.0)
    parser.add_argument("--rate-iterations", type=int, default=300)
    parser.add_argument("--chains", type=int, default=10)
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--n-jobs", type=int, default=2)
    args = parser.parse_args()
    command = " ".join(shlex.quote(a) for a in sys.argv)
    record = {"command": command, "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs"}
    rows = []
    if (args.mocap6 / "SeqNames.txt").exists():
        names = (args.mocap6 / "SeqNames.txt").read_text().split()
        mocap = [np.loadtxt(args.mocap6 / f"{n}.dat") for n in names]
        record["mocap6_iterations_per_second"] = one_chain_rate(mocap, args.rate_iterations)
        rows.append(f"| Mocap6 (6 x 206-447 steps x 12 dims) | 1 chain, in-process | {record['mocap6_iterations_per_second']:.1f} it/s |")
    if args.dataset is not None:
        sequences, what = dataset_sequences(args.dataset, args.rate), f"dataset {args.dataset.name}"
    else:
        sequences, what = whiteboard_proxy(), "whiteboard proxy"
    shape = f"{len(sequences)} x {min(len(s) for s in sequences)}-{max(len(s) for s in sequences)} steps x {sequences[0].shape[1]} dims"
    record["proxy_iterations_per_second"] = one_chain_rate(sequences, args.rate_iterations)
    rows.append(f"| {what} ({shape}) | 1 chain, in-process | {record['proxy_iterations_per_second']:.1f} it/s |")
    start = time.perf_counter()
    seg = BPARHMM(seed=0, num_chains=args.chains, num_iterations=args.iterations, n_jobs=args.n_jobs).segment(sequences)
    record["protocol_wall_seconds"] = time.perf_counter() - start
    record["protocol_iterations_per_second_per_chain"] = seg.diagnostics["iterations_per_second"].tolist()
    rows.append(f"| {what} | {args.chains} chains x {args.iterations} it, n_jobs={args.n_jobs} | {record['protocol_wall_seconds']:.1f} s wall |")
    text = "\n".join([f"BP-AR-HMM sampler speed ({record['machine']})", "", "| data | run | result |", "|---|---|---|", *rows, "", f"Command: `{command}`"])
    print(text)
    (REPO / "tools" / "results" / "segmentation_speed.md").write_text(text + "\n")
    (REPO / "tools" / "results" / "segmentation_speed.json").write_text(json.dumps(record, indent=1))


if __name__ == "__main__":
    main()

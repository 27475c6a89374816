"""Recovery on Hughes' synthetic switching-AR data (``lfud.synthetic``, defaults of his 'synthar' case).

Fraction of time steps correctly labelled after the optimal one-to-one matching (1 - Hamming),
first (conditioning) step of each sequence dropped, for bparhmm and arhmm (K = true K), and the
same score of an oracle: the Viterbi path under the true parameters,
which bounds what any segmenter can reach on this data. Writes tools/results/segmentation_synthetic.md/.json.

    .venv/bin/python tools/bench_synthetic.py [--seeds 3] [--chains 2] [--iterations 300]
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from lfud.metrics import hamming_distance  # noqa: E402
from lfud.plugins.segmenters import ARHMM, BPARHMM  # noqa: E402
from lfud.plugins.segmenters.ar_emissions import lagged_regressors, log_likelihood_matrix  # noqa: E402
from lfud.synthetic import SyntheticARData, generate_synthetic_ar  # noqa: E402


def oracle_labels(data: SyntheticARData) -> list[np.ndarray]:
    """Viterbi path of each sequence under the true A, Sigma, F and transitions (first step: label of step 1)."""
    out = []
    for y, f in zip(data.sequences, data.features):
        owned = np.flatnonzero(f)
        targets, regs = lagged_regressors(y, 1)
        ll = log_likelihood_matrix(targets, regs, data.a[owned], data.sigma[owned])
        trans = data.transition[np.ix_(owned, owned)]
        log_trans = np.log(trans / trans.sum(1, keepdims=True))
        score = ll[0] - np.log(owned.size)
        back = np.zeros(ll.shape, dtype=np.int64)
        for t in range(1, ll.shape[0]):
            cand = score[:, None] + log_trans
            back[t] = cand.argmax(0)
            score = cand.max(0) + ll[t]
        path = np.empty(ll.shape[0], dtype=np.int64)
        path[-1] = score.argmax()
        for t in range(ll.shape[0] - 1, 0, -1):
            path[t - 1] = back[t, path[t]]
        z = owned[path]
        out.append(np.concatenate([[z[0]], z]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=3, help="data sets (data seed = sampler seed)")
    parser.add_argument("--chains", type=int, default=2)
    parser.add_argument("--iterations", type=int, default=300)
    parser.add_argument("--n-jobs", type=int, default=2)
    args = parser.parse_args()
    command = " ".join(shlex.quote(a) for a in sys.argv)
    results = []
    for seed in range(args.seeds):
        data = generate_synthetic_ar(seed=seed)
        truth = [z[1:] for z in data.labels]
        k_true = data.features.shape[1]
        row = {"seed": seed, "oracle_viterbi": 1.0 - hamming_distance(truth, [z[1:] for z in oracle_labels(data)])}
        for name, seg in (
            ("bparhmm", BPARHMM(seed=seed, num_chains=args.chains, num_iterations=args.iterations, n_jobs=args.n_jobs)),
            ("arhmm", ARHMM(num_states=k_true, seed=seed, num_chains=args.chains, num_iterations=args.iterations, n_jobs=args.n_jobs)),
        ):
            start = time.perf_counter()
            out = seg.segment(data.sequences)
            row[name] = 1.0 - hamming_distance(truth, [z[1:] for z in out.labels])
            row[f"{name}_labels"] = out.num_labels
            row[f"{name}_seconds"] = time.perf_counter() - start
        results.append(row)
        print(row, flush=True)
    mean = lambda key: float(np.mean([r[key] for r in results]))  # noqa: E731
    lines = [
        f"Hughes synthetic AR (50 sequences x 100 steps, K=8, d=2, AR(1)); {args.seeds} data seeds; {args.chains} chains x {args.iterations} iterations",
        "",
        "| model | fraction correctly labelled (mean) | min | labels used (mean) |",
        "|---|---|---|---|",
        f"| oracle Viterbi (true parameters) | {mean('oracle_viterbi'):.3f} | {min(r['oracle_viterbi'] for r in results):.3f} | 8 |",
        f"| bparhmm | {mean('bparhmm'):.3f} | {min(r['bparhmm'] for r in results):.3f} | {mean('bparhmm_labels'):.1f} |",
        f"| arhmm (K=8) | {mean('arhmm'):.3f} | {min(r['arhmm'] for r in results):.3f} | {mean('arhmm_labels'):.1f} |",
        "",
        f"Command: `{command}`",
    ]
    text = "\n".join(lines)
    print(text)
    (REPO / "tools" / "results" / "segmentation_synthetic.md").write_text(text + "\n")
    (REPO / "tools" / "results" / "segmentation_synthetic.json").write_text(json.dumps({"command": command, "per_seed": results}, indent=1))


if __name__ == "__main__":
    main()

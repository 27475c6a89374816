"""Recovery on Hughes' synthetic switching-AR data (``lfud.synthetic``).

Two data sets from Hughes' generator: ``synthar``, the defaults of his 'synthar' case (50 x 100
steps, K = 8, d = 2), and ``feat_creation``, the AR data of his ``RunFeatCreationExperiment.m``
(100 x 200 steps, K = 8, d = 5: longer segments, three extra dimensions whose noise variances are
drawn from his fixed list).

Fraction of time steps correctly labelled after the optimal one-to-one matching (1 - Hamming),
first (conditioning) step of each sequence dropped, for bparhmm and arhmm (K = true K), and the
same score of an oracle: the Viterbi path under the true parameters,
which bounds what any segmenter can reach on this data. Writes tools/results/segmentation_synthetic.md/.json.

    .venv/bin/python tools/bench_synthetic.py [--seeds 3] [--chains 2] [--iterations 300] [--variants synthar feat_creation]
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hydra.utils import instantiate

from lfud.files import write_report
from lfud.metrics import hamming_distance, optimal_label_mapping
from lfud.plugins import load_plugin_yaml
from lfud.plugins.segmenters import ARHMM
from lfud.plugins.segmenters.ar_emissions import (
    lagged_regressors,
    log_likelihood_matrix,
)
from lfud.synthetic import SyntheticARData, generate_synthetic_ar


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


def feature_recovery(data: SyntheticARData, truth: list[np.ndarray], est: list[np.ndarray]) -> float:
    """Fraction of the entries of the true ``(N, K)`` feature matrix that the estimate gets right:
    estimated labels are mapped to true states by the optimal matching, and sequence ``i`` has
    state ``k`` when one of its steps carries a label mapped to ``k`` (unmatched labels own nothing)."""
    mapping = optimal_label_mapping(truth, est)
    recovered = np.zeros_like(data.features, dtype=bool)
    for i, labels in enumerate(est):
        for label in np.unique(labels):
            if int(label) in mapping:
                recovered[i, mapping[int(label)]] = True
    return float(np.mean(recovered == data.features.astype(bool)))


def oracle_marginal_labels(data: SyntheticARData) -> list[np.ndarray]:
    """Per-step most probable state under the true parameters (forward-backward marginals): the
    decoder with the highest expected fraction of correct steps, i.e. the Bayes ceiling of the score."""
    out = []
    for y, f in zip(data.sequences, data.features):
        owned = np.flatnonzero(f)
        targets, regs = lagged_regressors(y, 1)
        ll = log_likelihood_matrix(targets, regs, data.a[owned], data.sigma[owned])
        trans = data.transition[np.ix_(owned, owned)]
        trans = trans / trans.sum(1, keepdims=True)
        emit = np.exp(ll - ll.max(axis=1, keepdims=True))
        T, K = emit.shape
        fwd, bwd = np.empty((T, K)), np.ones((T, K))
        fwd[0] = emit[0] / K
        fwd[0] /= fwd[0].sum()
        for t in range(1, T):
            fwd[t] = (fwd[t - 1] @ trans) * emit[t]
            fwd[t] /= fwd[t].sum()
        for t in range(T - 2, -1, -1):
            bwd[t] = trans @ (emit[t + 1] * bwd[t + 1])
            bwd[t] /= bwd[t].sum()
        z = owned[np.argmax(fwd * bwd, axis=1)]
        out.append(np.concatenate([[z[0]], z]))
    return out


#: generator arguments of each data set (Hughes' getDataPreprocInfo.m 'synthar'; RunFeatCreationExperiment.m 'AR')
VARIANTS = {
    "synthar": {"num_sequences": 50, "length": 100, "num_states": 8, "dim": 2},
    "feat_creation": {"num_sequences": 100, "length": 200, "num_states": 8, "dim": 5},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=3, help="data sets (data seed = sampler seed)")
    parser.add_argument("--chains", type=int, default=2)
    parser.add_argument("--iterations", type=int, default=300)
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=list(VARIANTS))
    args = parser.parse_args()
    command = " ".join(shlex.quote(a) for a in sys.argv)
    results = []
    for variant in args.variants:
        for seed in range(args.seeds):
            data = generate_synthetic_ar(seed=seed, **VARIANTS[variant])
            truth = [z[1:] for z in data.labels]
            k_true = data.features.shape[1]
            row = {
                "variant": variant,
                "seed": seed,
                "oracle_viterbi": 1.0 - hamming_distance(truth, [z[1:] for z in oracle_labels(data)]),
                "oracle_marginal": 1.0 - hamming_distance(truth, [z[1:] for z in oracle_marginal_labels(data)]),
                "self_transition_frequency": float(np.mean(np.concatenate([z[2:] == z[1:-1] for z in data.labels]))),
                # the ceiling of feature recovery: a sequence need not visit every state its F allows
                "true_labels_features": feature_recovery(data, truth, truth),
                "oracle_marginal_features": feature_recovery(data, truth, [z[1:] for z in oracle_marginal_labels(data)]),
            }
            for name, seg in (
                ("bparhmm", instantiate(load_plugin_yaml(REPO / "conf" / "segmenter" / "bparhmm.yaml"), seed=seed, num_chains=args.chains, num_iterations=args.iterations, n_jobs=args.n_jobs, progress=False)),
                ("arhmm", ARHMM(num_states=k_true, seed=seed, num_chains=args.chains, num_iterations=args.iterations, n_jobs=args.n_jobs,
                                sigma_scale=0.5)),  # the prior scale the README figure was measured with (the default is 1)
            ):
                start = time.perf_counter()
                out = seg.segment(data.sequences)
                row[name] = 1.0 - hamming_distance(truth, [z[1:] for z in out.labels])
                row[f"{name}_features"] = feature_recovery(data, truth, [z[1:] for z in out.labels])
                row[f"{name}_labels"] = out.num_labels
                row[f"{name}_seconds"] = time.perf_counter() - start
            results.append(row)
            print(row, flush=True)
    lines = [f"Hughes' synthetic AR data, {args.seeds} data seeds per data set; {args.chains} chains x {args.iterations} iterations; fraction of steps correctly labelled after matching, mean (min)", ""]
    for variant in args.variants:
        rows = [r for r in results if r["variant"] == variant]
        v = VARIANTS[variant]
        cell = lambda key: f"{np.mean([r[key] for r in rows]):.3f} ({min(r[key] for r in rows):.3f})"
        lines += [
            f"**{variant}**: {v['num_sequences']} sequences x {v['length']} steps, K={v['num_states']}, d={v['dim']}, AR(1); "
            f"observed self-transition frequency {np.mean([r['self_transition_frequency'] for r in rows]):.3f}",
            "",
            "| model | steps correctly labelled, mean (min) | feature-matrix entries right, mean (min) | labels used (mean) |",
            "|---|---|---|---|",
            f"| the true labels (F read off the states each sequence visits) | 1.000 (1.000) | {cell('true_labels_features')} | {v['num_states']} |",
            f"| oracle Viterbi (true parameters) | {cell('oracle_viterbi')} | | {v['num_states']} |",
            f"| oracle per-step marginal (true parameters; the Bayes ceiling) | {cell('oracle_marginal')} | {cell('oracle_marginal_features')} | {v['num_states']} |",
            f"| bparhmm (conf/segmenter/bparhmm.yaml) | {cell('bparhmm')} | {cell('bparhmm_features')} | {np.mean([r['bparhmm_labels'] for r in rows]):.1f} |",
            f"| arhmm (K={v['num_states']}) | {cell('arhmm')} | {cell('arhmm_features')} | {np.mean([r['arhmm_labels'] for r in rows]):.1f} |",
            "",
        ]
    lines += [
        (
            "On synthar even the Bayes-optimal decoder with the true parameters labels only the fraction in its per-step marginal row correctly: "
            "segments are short (Hughes' self-transition 1 - 2K/T = 0.84 before masking by F) and states sharing a noise matrix differ only in the AR coefficient, "
            "so no segmenter can reach 0.95 there."
        ),
        "",
        f"Command: `{command}`",
    ]
    text = "\n".join(lines)
    print(text)
    write_report(REPO / "tools" / "results" / "segmentation_synthetic", text, {"command": command, "per_seed": results})


if __name__ == "__main__":
    main()

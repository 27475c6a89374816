"""Mocap6 benchmark: Hamming distance (after optimal matching), NMI and ARI of bparhmm and arhmm.

Protocol: for each seed, run ``num_chains`` chains and pick one state sequence by the model's own
criterion, never by the labels; score it against the ground truth with each sequence's first step
(and label) dropped (VAR(1) conditioning step, ``reference/bparhmm.md`` §7). Report the median (and
min/max) over seeds. Both of the segmenters' ``chain_selection`` rules are scored on the same
chains: the chains run with samples kept (keeping them draws no random numbers, so the chains are
those of either setting); the log-likelihood rule's pick is the final state of the chain with the
highest final log-likelihood (``diagnostics["chain_final_labels"]``), the other rule's is the
segmentation returned. NMI, ARI and the label count are those of the rule in the model's YAML. Prints a markdown table and writes it with a JSON of all numbers
to ``tools/results/segmentation_mocap6*``.

    .venv/bin/python tools/bench_mocap6.py [../shared/benchmarks/mocap6 | --data DIR] [--seeds 5]
        [--chains 10] [--iterations 1000] [--models bparhmm arhmm] [--set key=value ...] [--keep]

``--keep``: models already in the result JSON that this run does not measure keep their rows
(each model's row records the command that measured it), so a preset can be added to the table
without re-running the others.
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

import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hydra.utils import instantiate

from lfud.files import write_report
from lfud.metrics import ari, hamming_distance, nmi
from lfud.plugins import load_plugin_yaml
from lfud.plugins.segmenters.base import CHAIN_SELECTIONS


def load_mocap6(root: Path) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The six ``(T_i, 12)`` sequences and their ``(T_i,)`` true labels, in ``SeqNames.txt`` order."""
    if not (root / "SeqNames.txt").is_file():
        raise SystemExit(f"Mocap6 not found: {root} has no SeqNames.txt (the benchmark folder holds SeqNames.txt, zTrue.dat and "
                         "one <name>.dat per sequence; give its path: bench_mocap6.py PATH, or --mocap6 PATH for the panel tools)")
    names = (root / "SeqNames.txt").read_text().split()
    sequences = [np.loadtxt(root / f"{n}.dat") for n in names]
    truth = [np.array(line.split(), dtype=np.int64) for line in (root / "zTrue.dat").read_text().strip().splitlines()]
    for n, y, z in zip(names, sequences, truth):
        if y.shape[0] != z.shape[0]:
            raise ValueError(f"{n}: {y.shape[0]} steps but {z.shape[0]} labels")
    return sequences, truth


def picks_by_rule(segmentation) -> tuple[dict[str, list[np.ndarray]], dict[str, int]]:
    """Every ``chain_selection`` rule's pick from one run made with ``aligned_majority`` (it keeps samples and
    reports the medoid it starts from; the chains do not depend on the rule): per rule the per-sequence labels
    and the chain they come from (for the majority: its medoid's). The final-state rules take ``chain_final_labels``
    of the chain with the highest ``final_log_likelihoods`` / ``final_log_joints``, the min-expected-Hamming rule
    ``medoid_labels``, as :func:`~lfud.plugins.segmenters.chains.select_chain` does."""
    d = segmentation.diagnostics
    if d.get("chain_selection") != "aligned_majority":
        raise ValueError(f"picks_by_rule needs a segmentation made with chain_selection='aligned_majority', got {d.get('chain_selection')!r}")
    chains = {"log_likelihood": int(np.argmax(d["final_log_likelihoods"])), "log_joint": int(np.argmax(d["final_log_joints"])),
              "min_expected_hamming": int(d["chosen_chain"]), "aligned_majority": int(d["chosen_chain"])}
    labels = {rule: d["chain_final_labels"][chains[rule]] for rule in ("log_likelihood", "log_joint")}
    return {**labels, "min_expected_hamming": d["medoid_labels"], "aligned_majority": segmentation.labels}, chains


def parse_overrides(items: list[str]) -> dict:
    out = {}
    for item in items:
        key, _, value = item.partition("=")
        out[key] = yaml.safe_load(value)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("data_path", nargs="?", type=Path, help="the Mocap6 folder (same as --data)")
    parser.add_argument("--data", type=Path, default=REPO / ".." / "shared" / "benchmarks" / "mocap6")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--chains", type=int, default=10)
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--models", nargs="+", default=["bparhmm", "arhmm"], help="conf/segmenter/<name>.yaml")
    parser.add_argument("--set", nargs="*", default=[], help="constructor overrides key=value for every model")
    parser.add_argument("--tag", default="", help="suffix of the result file names")
    parser.add_argument("--keep", action="store_true", help="keep the rows of models in the existing result JSON that this run does not measure")
    args = parser.parse_args()
    out = REPO / "tools" / "results" / f"segmentation_mocap6{args.tag}"

    sequences, truth = load_mocap6(args.data_path or args.data)
    scored_truth = [z[1:] for z in truth]
    overrides = parse_overrides(args.set)
    command = " ".join(shlex.quote(a) for a in sys.argv)
    rows, record = [], {"command": command, "models": {}}
    earlier = out.parent / f"{out.name}.json"  # the name write_report gives it (a dot in --tag stays)
    if args.keep and earlier.exists():
        old = json.loads(earlier.read_text())
        for name, entry in old["models"].items():
            if name not in args.models:
                entry.setdefault("command", old.get("command", ""))
                record["models"][name] = entry
    for name in args.models:
        cfg = load_plugin_yaml(REPO / "conf" / "segmenter" / f"{name}.yaml")
        per_seed = []
        for seed in range(args.seeds):
            params = {"seed": seed, "num_chains": args.chains, "num_iterations": args.iterations, "n_jobs": args.n_jobs, "progress": False, **overrides}
            rule = params.get("chain_selection", cfg.get("chain_selection", "log_likelihood"))
            segmenter = instantiate(cfg, **{**params, "chain_selection": "aligned_majority"})
            start = time.perf_counter()
            seg = segmenter.segment(sequences)
            wall = time.perf_counter() - start
            order = getattr(segmenter, "ar_order", 1)
            ref = [z[order:] for z in truth] if order != 1 else scored_truth
            d = seg.diagnostics
            picks, chosen_chains = picks_by_rule(seg)
            est = [z[order:] for z in picks[rule]]
            result = {
                "seed": seed,
                "chain_selection": rule,
                "hamming": hamming_distance(ref, est),
                "hamming_by_rule": {r: hamming_distance(ref, [z[order:] for z in lab]) for r, lab in picks.items()},
                "nmi": nmi(ref, est),
                "ari": ari(ref, est),
                "num_labels": int(np.unique(np.concatenate(est)).size),
                "chosen_chain_by_rule": chosen_chains,
                "chosen_sweep_min_expected_hamming": d["chosen_sweep"],
                "chain_final_log_likelihoods": d["final_log_likelihoods"].tolist(),
                "chain_final_log_joints": d["final_log_joints"].tolist(),
                "chain_final_hamming": [hamming_distance(ref, [z[order:] for z in lab]) for lab in d["chain_final_labels"]],
                "wall_seconds": wall,
                "iterations_per_second_per_chain": float(np.mean(d["iterations_per_second"])),
            }
            per_seed.append(result)
            by_rule = result["hamming_by_rule"]
            print(f"{name} seed {seed}: hamming {by_rule['log_likelihood']:.3f} (log-likelihood rule) {by_rule['log_joint']:.3f} (log-joint rule) "
                  f"{by_rule['min_expected_hamming']:.3f} (min expected Hamming) {by_rule['aligned_majority']:.3f} (aligned majority); "
                  f"{rule}: nmi {result['nmi']:.3f} ari {result['ari']:.3f} labels {result['num_labels']} ({wall:.0f} s)", flush=True)
        record["models"][name] = {"overrides": overrides, "per_seed": per_seed, "command": command,
                                  "protocol": {"seeds": args.seeds, "chains": args.chains, "iterations": args.iterations}}
    def spread(values) -> str:
        v = np.asarray(values)
        return f"{v.min():.3f} / **{np.median(v):.3f}** / {v.max():.3f}"

    for name, entry in record["models"].items():
        per_seed = entry["per_seed"]
        by_rule = {r: [s["hamming_by_rule"][r] for s in per_seed] if all("hamming_by_rule" in s for s in per_seed) else None
                   for r in CHAIN_SELECTIONS}
        rows.append((name, per_seed[0].get("chain_selection", "log_likelihood"),
                     spread(by_rule["log_likelihood"] or [s["hamming"] for s in per_seed]),
                     spread(by_rule["log_joint"]) if by_rule["log_joint"] else "",  # not in rows from before the rule
                     spread(by_rule["min_expected_hamming"]) if by_rule["min_expected_hamming"] else "",
                     spread(by_rule["aligned_majority"]) if by_rule["aligned_majority"] else "",  # not before the rule
                     np.median([r["nmi"] for r in per_seed]), np.median([r["ari"] for r in per_seed]),
                     np.median([r["num_labels"] for r in per_seed]), np.median([r["wall_seconds"] for r in per_seed])))

    table = [
        f"Mocap6, {args.seeds} seeds x {args.chains} chains x {args.iterations} iterations; Hamming min / **median** / max over seeds, "
        "of the final state of the chain with the highest final log-likelihood, of the final state of the chain with the highest "
        "collapsed joint log-probability, of the kept sample with the smallest expected Hamming "
        "distance to the others (10 per chain from the second half of the sweeps) and of the aligned majority of those samples, from the same chains",
        "",
        "| model | its chain_selection | Hamming, log-likelihood rule | Hamming, log-joint rule | Hamming, min expected Hamming rule | Hamming, aligned majority rule | NMI median | ARI median | labels median | wall s per seed |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    table += [f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {r[4]} | {r[5]} | {r[6]:.3f} | {r[7]:.3f} | {r[8]:.0f} | {r[9]:.0f} |" for r in rows]
    table += [
        "| hmmlearn GaussianHMM K=12 (README baseline) | | 0.445 / **0.454** / 0.536 | | | | | | | |",
        "| ssm AR-HMM EM K=12 (README baseline) | | 0.576 / **0.586** / 0.622 | | | | | | | |",
        "| pyhsmm sticky HDP-AR-HMM 2000 it (README baseline) | | 0.486 / **0.596** / 0.600 | | | | | | | |",
        "| Fox MATLAB BP-AR-HMM, Niekum settings, 2 chains x 1600 it (README) | | **0.382** | | | | 0.617 | 0.481 | | |",
        "",
    ]
    table += [f"Command ({name}): `{entry['command']}`" for name, entry in record["models"].items()]
    text = "\n".join(table)
    print(text)
    write_report(out, text, record)


if __name__ == "__main__":
    main()

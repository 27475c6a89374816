"""Sampler variants of the default BP-AR-HMM: how probable are the states their chains reach?

The panel (``tools/bench_segmentation_panel.py``) scores configs by Hamming distance to true labels. This
asks a question the model answers by itself: with the model fixed (the default's prior and
hyperpriors), does a change to the sampler (its start, its moves, its length) reach states of higher
collapsed joint log-probability ``log p(y, z, F)`` (:meth:`~lfud.plugins.segmenters.bparhmm.BPARHMMChain.log_joint`)?
If it does, the default loses to other configs at least in part by search, not by its model. Give
only sampler options as variants (the start, the moves, ``num_iterations``): a prior option changes the
model, and the joints are then of different models. Each chain's joint is at its own sampled
``alpha``, ``kappa`` and ``gamma`` (their hyperpriors are not in it).

Per set of the panel (``--sets``, ``--metaworld-tasks``, as the panel builds them), seed and variant
(``--variant NAME:key=value,key=value``; ``default`` always runs first), the chains run once and every
chain's final joint, final log-likelihood, Hamming distance and number of labels are kept, with the
Hamming distance of the chain each final-state rule (``log_likelihood``, ``log_joint``) keeps.

``--score-picks-of CONFIG ...`` (e.g. ``bparhmm_niekum2013 arhmm``) also runs those configs (same seed, chains and
iterations, their own chain rule) and scores the segmentation each keeps under the default's model
(:func:`~lfud.plugins.segmenters.bparhmm.collapsed_log_joint`), beside the default's own chains' final states,
all at the hyperparameters of the default's most probable chain, each sequence owning the labels it uses:
where another config's pick is more probable than every chain of the default, the default lost it by search.

Summary per variant, over the (set, seed) runs: the median of its best chain's joint minus the
default's best chain's (nats; > 0: the variant's best state is more probable), the same for the
median chain, the mean Hamming distance of the two rules' picks and of all chains, and the median wall time.

    .venv/bin/python tools/bench_chain_search.py [--sets ...] [--seeds 2] [--chains 4] [--iterations 500]
        [--variant blockinit:init_shared_features=0 ...] [--score-picks-of bparhmm_niekum2013 arhmm] [--tag NAME]

Writes ``tools/results/chain_search<tag>.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tools"))

from bench_mocap6 import parse_overrides  # noqa: E402
from bench_segmentation_panel import METAWORLD_TASKS, PanelSet, build_sets  # noqa: E402
from hydra.utils import instantiate  # noqa: E402

from lfud.files import write_report  # noqa: E402
from lfud.plugins import load_plugin_yaml  # noqa: E402
from lfud.plugins.segmenters.bparhmm import collapsed_log_joint  # noqa: E402
from lfud.plugins.segmenters.chains import compact_labels, model_inputs  # noqa: E402
from lfud.segmentation import Segmentation  # noqa: E402

#: the final-state rules, by the per-chain quantity each maximises
PICKS = {"log_likelihood": "final_log_likelihoods", "log_joint": "final_log_joints"}


def parse_variant(text: str) -> tuple[str, dict]:
    """``NAME:key=value,key=value`` -> (name, overrides)."""
    name, _, spec = text.partition(":")
    if not name or not spec:
        raise SystemExit(f"--variant {text!r}: expected NAME:key=value[,key=value...]")
    return name, parse_overrides(spec.split(","))


def segmenter(name: str, seed: int, args: argparse.Namespace, overrides: dict):
    """``conf/segmenter/<name>.yaml`` at this run's seed, chains and iterations, with ``overrides``."""
    params = {"seed": seed, "num_chains": args.chains, "num_iterations": args.iterations, "n_jobs": args.n_jobs, "progress": False}
    return instantiate(load_plugin_yaml(REPO / "conf" / "segmenter" / f"{name}.yaml"), **{**params, **overrides})


def joint_scorer(model, diagnostics: dict, sequences: list[np.ndarray]) -> Callable[[list[np.ndarray]], float]:
    """``labels -> log p(y, z, F)``: per-sequence ``(T_i,)`` labels scored under the BP-AR-HMM ``model`` (the
    segmenter that produced ``diagnostics``), at the hyperparameters of its chain with the highest final joint;
    each sequence owns the labels it uses. In the modelled (standardised) data's units. The model's inputs and
    those hyperparameters are prepared once, for every segmentation scored."""
    _, data, prior = model_inputs(sequences, model.settings())
    chain = int(np.argmax(diagnostics["final_log_joints"]))
    hyper = [float(diagnostics["hyperparameter_traces"][name][chain, -1]) for name in ("alpha", "kappa", "gamma", "ibp_concentration")]

    def score(labels: list[np.ndarray]) -> float:
        z, _ = compact_labels([np.asarray(lab)[data.order:] for lab in labels])
        return collapsed_log_joint(data, prior, z, Segmentation(z).usage_matrix(), *hyper)

    return score


def run_chains_of(panel: PanelSet, seed: int, args: argparse.Namespace, overrides: dict, score_picks_of: list[str] = ()) -> dict:
    """One seed of the default config with ``overrides``: every chain's final joint, log-likelihood, Hamming, labels
    (and, for each config in ``score_picks_of``, its pick scored under this model beside this model's chains)."""
    model = segmenter("bparhmm", seed, args, overrides)
    d = model.segment(panel.sequences).diagnostics
    hamming = [panel.score(labels)[0] for labels in d["chain_final_labels"]]
    row = {"seed": seed, "log_joints": d["final_log_joints"].tolist(), "log_likelihoods": d["final_log_likelihoods"].tolist(),
           "hamming": hamming, "num_labels": [int(np.unique(np.concatenate(lab)).size) for lab in d["chain_final_labels"]],
           "wall_seconds": float(d["wall_seconds"])}
    row["picked_hamming"] = {rule: hamming[int(np.argmax(d[key]))] for rule, key in PICKS.items()}
    if score_picks_of:
        joint_under_default = joint_scorer(model, d, panel.sequences)
        row["chains_under_default"] = [joint_under_default(lab) for lab in d["chain_final_labels"]]
        row["picks_of"] = {}
        for name in score_picks_of:
            labels = segmenter(name, seed, args, {}).segment(panel.sequences).labels
            row["picks_of"][name] = {"log_joint_under_default": joint_under_default(labels),
                                     "hamming": panel.score(labels)[0], "num_labels": int(np.unique(np.concatenate(labels)).size)}
    return row


def summarize(record: dict) -> list[str]:
    """Per variant, paired with the default's run of the same set and seed (see the module docstring)."""
    runs = {v: {(s, row["seed"]): row for s, entry in record["sets"].items() for row in entry[v]} for v in record["variants"]}
    base = runs["default"]
    lines = ["| variant | overrides | best chain's joint - default's (median, nats) | median chain's joint - default's | "
             "Hamming of the LL pick / joint pick / all chains (mean) | wall s (median) |", "|---|---|---|---|---|---|"]
    for name, overrides in record["variants"].items():
        rows = runs[name]
        best = [max(rows[k]["log_joints"]) - max(base[k]["log_joints"]) for k in rows]
        middle = [float(np.median(rows[k]["log_joints"]) - np.median(base[k]["log_joints"])) for k in rows]
        picks = " / ".join(f"{np.mean([r['picked_hamming'][rule] for r in rows.values()]):.3f}" for rule in PICKS)
        spread = np.mean([np.mean(r["hamming"]) for r in rows.values()])
        lines.append(f"| {name} | {' '.join(f'{k}={v}' for k, v in overrides.items()) or '(none)'} | {np.median(best):+.1f} | "
                     f"{np.median(middle):+.1f} | {picks} / {spread:.3f} | {np.median([r['wall_seconds'] for r in rows.values()]):.1f} |")
    scored = [r for r in runs["default"].values() if "picks_of" in r]
    if scored:
        lines += ["", "Other configs' picks under the default's model (the default's runs above): joint of the pick minus that of the "
                  "default's most probable chain, same hyperparameters (median, nats); runs where the pick is more probable than "
                  "every chain of the default (lost by search); Hamming of the pick and of the default's most probable chain (mean):", "",
                  "| config | joint - default's best chain (median) | more probable than all the default's chains | Hamming, its pick / the default's best chain |",
                  "|---|---|---|---|"]
        for name in scored[0]["picks_of"]:
            diff = [r["picks_of"][name]["log_joint_under_default"] - max(r["chains_under_default"]) for r in scored]
            best_h = np.mean([r["hamming"][int(np.argmax(r["chains_under_default"]))] for r in scored])
            lines.append(f"| {name} | {np.median(diff):+.1f} | {sum(x > 0 for x in diff)} of {len(diff)} | "
                         f"{np.mean([r['picks_of'][name]['hamming'] for r in scored]):.3f} / {best_h:.3f} |")
    lines += ["", "Per set (Hamming of the LL pick / joint pick, per seed):", ""]
    for set_name, entry in record["sets"].items():
        cells = "; ".join(f"{v} " + ", ".join(f"{r['picked_hamming']['log_likelihood']:.2f}/{r['picked_hamming']['log_joint']:.2f}" for r in entry[v])
                          for v in record["variants"])
        lines.append(f"- {set_name}: {cells}")
    return lines


def main() -> None:
    all_sets = ["mocap6", "synthar", "feat_creation", "whiteboard", "whiteboard_reseeded", "metaworld", "metaworld_raw"]
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sets", nargs="+", choices=all_sets, default=["mocap6", "metaworld", "metaworld_raw"])
    parser.add_argument("--metaworld-tasks", nargs="+", default=list(METAWORLD_TASKS))
    parser.add_argument("--variant", nargs="*", default=[], help="NAME:key=value[,key=value...], constructor overrides of bparhmm")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--chains", type=int, default=4)
    parser.add_argument("--iterations", type=int, default=500)
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--mocap6", type=Path, default=REPO / ".." / "shared" / "benchmarks" / "mocap6")
    parser.add_argument("--whiteboard-seeds", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--metaworld-demos", type=int, default=5)
    parser.add_argument("--cache", type=Path, default=Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "lfud" / "segmentation_panel")
    parser.add_argument("--score-picks-of", nargs="*", default=[], help="conf/segmenter/<name>.yaml: score their picks under the default's model")
    parser.add_argument("--tag", default="")
    args = parser.parse_args()
    variants = {"default": {}, **dict(parse_variant(v) for v in args.variant)}
    if len(variants) != len(args.variant) + 1:
        raise SystemExit("--variant: every variant needs its own name, and 'default' is taken (the default config runs anyway)")
    command = " ".join(shlex.quote(a) for a in sys.argv)
    record = {"command": command, "protocol": {"seeds": args.seeds, "chains": args.chains, "iterations": args.iterations},
              "variants": variants, "sets": {}}
    for panel in build_sets(args):
        entry = record["sets"][panel.name] = {}
        for name, overrides in variants.items():
            entry[name] = []
            for seed in range(args.seeds):
                row = run_chains_of(panel, seed, args, overrides, args.score_picks_of if name == "default" else ())
                entry[name].append(row)
                print(f"{panel.name} {name} seed {seed}: best joint {max(row['log_joints']):.1f}, picks "
                      + " / ".join(f"{h:.3f}" for h in row["picked_hamming"].values()) + f" ({row['wall_seconds']:.0f} s)", flush=True)
    text = "\n".join([
        f"Chain search: {args.seeds} seeds x {args.chains} chains x {args.iterations} iterations per set and variant of `bparhmm` "
        "(the model fixed; only the sampler varies). Joint: each chain's final collapsed log p(y, z, F), in the data's units.", "",
        *summarize(record), "", f"Command: `{command}`"])
    print(text)
    write_report(REPO / "tools" / "results" / f"chain_search{args.tag}", text, record)


if __name__ == "__main__":
    main()

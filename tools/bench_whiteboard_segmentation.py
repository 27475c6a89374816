"""Whiteboard-survey segmentation: does the chosen chain find the paper's skills?

For each seed: preprocess the demonstrations of the dataset (``conf/preprocess/<name>.yaml``, plus
``--preprocess`` overrides: FK pose + gripper, 10 Hz, smoothing, normalisation), segment them with
``conf/segmenter/<config>.yaml`` (plus ``--set`` overrides), map the labels back to the recorded
rate (``PreprocessedDemos.labels_to_original``) and score them against ``Demonstration.true_phase``.
These are the segmenter's own labels: ``lfud-run``'s learn stage then also cuts every segment at the
gripper's grasps and releases (``preprocess.gripper_boundaries``, :func:`lfud.segmentation.split_at_gripper_events`),
which can add labels, so its label count for the same seed may be higher than this tool's.

* Hamming distance after the optimal one-to-one label matching, NMI, ARI (all demos jointly);
* **overhead lift unique**: the label covering most of demonstration 6's ``lift_overhead`` phase
  covers at least half of it and labels no step of any other demonstration;
* **twitch separate**: the label covering most of the ``twitch`` steps (demos 0, 3, 5) covers at
  least half of them, and at least half of that label's steps are twitch steps.

Prints a markdown table and writes it with a JSON of every number to
``tools/results/segmentation_whiteboard<tag>.md/.json``.

    .venv/bin/python tools/bench_whiteboard_segmentation.py [--seeds 5] [--chains 10] [--iterations 1000]
        [--config bparhmm] [--set key=value ...] [--preprocess-config default] [--preprocess key=value ...] [--tag NAME]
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
from omegaconf import OmegaConf

from lfud.files import write_report
from lfud.metrics import ari, hamming_distance, nmi
from lfud.plugins import load_plugin_yaml

OVERHEAD_DEMO = 6


def _parse_overrides(items: list[str]) -> dict:
    import yaml

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set expects key=value, got {item!r}")
        out[key] = yaml.safe_load(value)
    return out


def skill_checks(truth: list[np.ndarray], estimate: list[np.ndarray], phase_names: list[str]) -> dict:
    """The overhead-lift and twitch checks (module docstring) on per-demo ``(T_i,)`` true / estimated labels."""
    out: dict = {}
    overhead = phase_names.index("lift_overhead")
    in_demo = truth[OVERHEAD_DEMO] == overhead
    if in_demo.any():
        labels, counts = np.unique(estimate[OVERHEAD_DEMO][in_demo], return_counts=True)
        label = int(labels[np.argmax(counts)])
        elsewhere = sum(int(np.sum(e == label)) for i, e in enumerate(estimate) if i != OVERHEAD_DEMO)
        out["overhead_coverage"] = float(counts.max() / in_demo.sum())
        out["overhead_steps_elsewhere"] = elsewhere
        out["overhead_unique"] = bool(out["overhead_coverage"] >= 0.5 and elsewhere == 0)
    twitch = phase_names.index("twitch")
    true_flat, est_flat = np.concatenate(truth), np.concatenate(estimate)
    is_twitch = true_flat == twitch
    if is_twitch.any():
        labels, counts = np.unique(est_flat[is_twitch], return_counts=True)
        label = int(labels[np.argmax(counts)])
        out["twitch_recall"] = float(counts.max() / is_twitch.sum())
        out["twitch_precision"] = float(np.mean(is_twitch[est_flat == label]))
        out["twitch_separate"] = bool(out["twitch_recall"] >= 0.5 and out["twitch_precision"] >= 0.5)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", type=Path, default=REPO / "datasets" / "whiteboard_survey")
    parser.add_argument("--config", default="bparhmm", help="conf/segmenter/<config>.yaml")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--chains", type=int, default=10)
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--set", nargs="*", default=[], help="constructor overrides key=value")
    parser.add_argument("--preprocess-config", default="default", help="conf/preprocess/<name>.yaml")
    parser.add_argument("--preprocess", nargs="*", default=[], help="preprocessing overrides key=value")
    parser.add_argument("--tag", default="", help="suffix of the result file names")
    args = parser.parse_args()
    command = " ".join(shlex.quote(a) for a in sys.argv)

    from lfud.dataset import load_demonstrations

    demos = load_demonstrations(args.dataset)
    if len(demos) <= OVERHEAD_DEMO or any(d.true_phase is None for d in demos):
        raise ValueError(f"{args.dataset}: need >= {OVERHEAD_DEMO + 1} demonstrations with true_phase labels")
    phase_names = list(demos[0].phase_names)
    preprocess_cfg = OmegaConf.load(REPO / "conf" / "preprocess" / f"{args.preprocess_config}.yaml")
    pre = instantiate(preprocess_cfg, **_parse_overrides(args.preprocess)).transform(demos)
    truth = [d.true_phase for d in demos]
    cfg = load_plugin_yaml(REPO / "conf" / "segmenter" / f"{args.config}.yaml")
    overrides = _parse_overrides(args.set)
    per_seed = []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        params = {"seed": seed, "num_chains": args.chains, "num_iterations": args.iterations, "n_jobs": args.n_jobs, "progress": False, **overrides}
        start = time.perf_counter()
        seg = instantiate(cfg, **params).segment(pre.segmenter_input)
        wall = time.perf_counter() - start
        estimate = [pre.labels_to_original(lab, i) for i, lab in enumerate(seg.labels)]
        row = {
            "seed": seed,
            "hamming": hamming_distance(truth, estimate),
            "nmi": nmi(truth, estimate),
            "ari": ari(truth, estimate),
            "num_labels": seg.num_labels,
            "log_likelihood": seg.log_likelihood,
            "wall_seconds": wall,
            "labels_per_demo": [np.unique(e).tolist() for e in estimate],
            **skill_checks(truth, estimate, phase_names),
        }
        per_seed.append(row)
        print(f"seed {seed}: hamming {row['hamming']:.3f} nmi {row['nmi']:.3f} labels {row['num_labels']} overhead unique {row.get('overhead_unique')} "
              f"twitch separate {row.get('twitch_separate')} ({wall:.0f} s)", flush=True)

    def med(key: str) -> float:
        return float(np.median([r[key] for r in per_seed]))

    n = len(per_seed)
    lines = [
        f"Whiteboard survey ({len(demos)} demonstrations), segmenter `{args.config}` {overrides or ''}, {n} seeds x {args.chains} chains x {args.iterations} iterations, chain chosen by final log-likelihood; scored at the recorded rate against the true phases",
        "",
        "| Hamming min / median / max | NMI median | ARI median | labels median | overhead lift unique to demo 6 | twitch its own label | wall s per seed (median) |",
        "|---|---|---|---|---|---|---|",
        (f"| {min(r['hamming'] for r in per_seed):.3f} / {med('hamming'):.3f} / {max(r['hamming'] for r in per_seed):.3f} | {med('nmi'):.3f} | {med('ari'):.3f} | {med('num_labels'):.0f} "
         f"| {sum(r.get('overhead_unique', False) for r in per_seed)} of {n} | {sum(r.get('twitch_separate', False) for r in per_seed)} of {n} | {med('wall_seconds'):.0f} |"),
        "",
        "Per seed: " + "; ".join(f"{r['seed']}: H {r['hamming']:.3f}, {r['num_labels']} labels, overhead {'yes' if r.get('overhead_unique') else 'no'} "
                                 f"(coverage {r.get('overhead_coverage', 0):.2f}, {r.get('overhead_steps_elsewhere', 0)} steps elsewhere), twitch {'yes' if r.get('twitch_separate') else 'no'} "
                                 f"(recall {r.get('twitch_recall', 0):.2f}, precision {r.get('twitch_precision', 0):.2f})" for r in per_seed),
        "",
        f"Command: `{command}`",
    ]
    text = "\n".join(lines)
    print(text)
    write_report(REPO / "tools" / "results" / f"segmentation_whiteboard{args.tag}", text,
                 {"command": command, "overrides": overrides, "per_seed": per_seed})


if __name__ == "__main__":
    main()

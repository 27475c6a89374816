"""Segmentation panel: every segmenter config on every labelled data set the project has, every chain rule.

The sets (``--sets``; each scored against its own true labels, which no segmenter ever sees):

* ``mocap6``: the six CMU exercise sequences (12 joint angles in degrees, raw), ``../shared/benchmarks/mocap6``.
* ``synthar``, ``feat_creation``: Hughes' synthetic switching-AR sets (:mod:`lfud.synthetic`), data seed 0;
  ``feat_creation`` with 25 of its 100 sequences (:data:`SYNTHETIC_SEQUENCES`), so that no set dominates the run time.
* ``whiteboard``: the embedded whiteboard demonstrations (``datasets/whiteboard_survey``) through the
  pipeline's preprocessing (``conf/preprocess/default.yaml``: tool pose + gripper, 10 Hz, smoothed,
  normalised), scored at the recorded rate against the demonstrator's true phases.
* ``whiteboard_seed<S>``: the same task re-recorded by its demonstrator with seed ``S`` (``--whiteboard-seeds``).
* ``metaworld/<task>``: ``--metaworld-demos`` demonstrations of each MetaWorld task (``--metaworld-tasks``) by
  its human-like expert, through the pipeline's preprocessing, scored against the expert's own phases
  (:class:`lfud.plugins.tasks.metaworld.ExpertPhases`).
* ``metaworld_raw/<task>``: the same demonstrations in physical units as lerobot's MetaWorld environment
  presents them: hand position (m) and finger gap at the 80 Hz control rate, no preprocessing at all.

Recorded sets are cached as lfud datasets under ``--cache`` (recorded once, then read back).

Per set and segmenter config (``conf/segmenter/<name>.yaml`` with ``--chains``/``--iterations``), for each
seed: the chains run once, with samples kept, and every ``chain_selection`` rule picks from the same chains
(the final state of the chain with the highest final log-likelihood, or log-joint; the kept sample with the
smallest expected Hamming distance to the others; the aligned majority of the kept samples). Scored: Hamming distance after the optimal one-to-one label
matching (the first ``ar_order`` steps of every sequence dropped for the unprocessed sets), NMI. The
summary gives each set's median over seeds, and per rule the worst ratio over sets of the first config
(the default) to the best of the others and Fox's MATLAB toolbox where it is known (Mocap6: 0.382, README).

    .venv/bin/python tools/bench_segmentation_panel.py [--sets ...] [--models bparhmm arhmm bparhmm_niekum2013]
        [--seeds 3] [--chains 10] [--iterations 1000] [--set key=value ...] [--tag NAME] [--reuse PANEL.json ...]

``--reuse`` takes rows from earlier panels' jsons, seed by seed, where that panel ran the same chains and
iterations on the same set (same name and number of steps) with the same config and overrides (the first
config's ``--set``; the others have none); the samplers are seeded, so a seed's row is the one a rerun would
give (on the same code). Only the seeds that are missing run: screening a candidate default against the
others costs one config's time, and ``--seeds 4`` after a 2-seed panel runs seeds 2 and 3.

Writes ``tools/results/segmentation_panel<tag>.md`` and ``.json`` (every number, per seed; a row's
``final_hyperparameters`` are the sampled hyperparameters at the last sweep, median over chains).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tools"))

from bench_mocap6 import load_mocap6, parse_overrides, picks_by_rule  # noqa: E402
from bench_synthetic import VARIANTS  # noqa: E402
from hydra.utils import instantiate  # noqa: E402

from lfud.files import write_report  # noqa: E402
from lfud.metrics import hamming_distance, nmi  # noqa: E402
from lfud.plugins import load_plugin_yaml  # noqa: E402
from lfud.plugins.segmenters.base import CHAIN_SELECTIONS  # noqa: E402
from lfud.synthetic import generate_synthetic_ar  # noqa: E402

#: Known medians of other implementations (set -> (what, Hamming)): compared with, never run here.
KNOWN = {"mocap6": ("Fox's MATLAB toolbox, Niekum's settings (README)", 0.382)}
#: MetaWorld tasks of the panel: multi-phase experts (4-6 phases each), grasping and non-grasping.
METAWORLD_TASKS = ("pick-place-v3", "assembly-v3", "bin-picking-v3", "hammer-v3", "box-close-v3", "stick-push-v3")
RULES = CHAIN_SELECTIONS  # every chain_selection rule, each scored from the same chains
#: how the tables name the rules
SHORT = {"log_likelihood": "LL", "log_joint": "joint", "min_expected_hamming": "minEH", "aligned_majority": "majority"}
#: sequences of each synthetic set (Hughes' feat_creation has 100 of 200 steps: 20000 steps, 4 x Mocap6's run time)
SYNTHETIC_SEQUENCES = {"synthar": 50, "feat_creation": 25}


@dataclass
class PanelSet:
    """One labelled data set: what the segmenter gets and how its labels are scored.

    Attributes:
        name: the set's name in the table.
        sequences: ``(T_i, D)`` segmenter input.
        truth: ``(T'_i,)`` true labels at the scoring rate.
        to_scored: labels ``(T_i,)`` of sequence ``i`` -> ``(T'_i,)`` labels at the scoring rate.
        drop_first: steps dropped at the start of every sequence before scoring (the AR conditioning steps).
        about: how the set was made, for the table.
    """

    name: str
    sequences: list[np.ndarray]
    truth: list[np.ndarray]
    to_scored: Callable[[np.ndarray, int], np.ndarray]
    drop_first: int
    about: str

    def score(self, labels: list[np.ndarray]) -> tuple[float, float]:
        """(Hamming, NMI) of per-sequence labels of the segmenter's input against the truth."""
        est = [self.to_scored(z, i)[self.drop_first:] for i, z in enumerate(labels)]
        ref = [z[self.drop_first:] for z in self.truth]
        return hamming_distance(ref, est), nmi(ref, est)


def _unchanged(labels: np.ndarray, index: int) -> np.ndarray:
    return labels


def pipeline_set(name: str, demos: list, about: str) -> PanelSet:
    """Demonstrations through the pipeline's own preprocessing, scored at their recorded rate."""
    from omegaconf import OmegaConf

    pre = instantiate(OmegaConf.load(REPO / "conf" / "preprocess" / "default.yaml")).transform(demos)
    return PanelSet(name, list(pre.segmenter_input), [d.true_phase for d in demos], pre.labels_to_original, 0, about)


def raw_metaworld_set(name: str, demos: list, about: str) -> PanelSet:
    """Hand position (m) + gripper opening at the control rate, as lerobot's MetaWorld environment presents them."""
    sequences = [np.column_stack([d.ee_pose[:, :3], d.gripper]) for d in demos]
    return PanelSet(name, sequences, [d.true_phase for d in demos], _unchanged, 1, about)


def recorded(cache: Path, key: str, overrides: list[str], seed: int, count: int | None) -> list:
    """The demonstrations the task's demonstrator records with ``lfud-record``'s config and ``overrides``,
    cached as an lfud dataset ``cache/key`` (recorded on first use)."""
    from lfud.dataset import load_demonstrations, save_demonstrations

    root = cache / key
    if not (root / "meta" / "info.json").exists():
        from hydra import compose, initialize_config_dir

        from lfud.pipeline import build_task, robot_factory
        from lfud.recording import record_demonstrations

        with initialize_config_dir(version_base="1.3", config_dir=str(REPO / "conf")):
            cfg = compose("record", overrides=[*overrides, f"seed={seed}"], return_hydra_config=False)
        task = build_task(cfg)
        backend = robot_factory(cfg, task)()
        try:
            result = record_demonstrations(backend, task, None, seed=seed, num_demonstrations=count, progress=True)
        finally:
            backend.close()
        print(f"{key}: {result.summary()}", flush=True)
        save_demonstrations(result.demos, root, repo_id=f"lfud/panel_{key.replace('/', '_')}", overwrite=False, progress=False)
    return load_demonstrations(root)


def build_sets(args: argparse.Namespace) -> list[PanelSet]:
    from lfud.dataset import load_demonstrations

    sets = []
    wanted = set(args.sets)
    if "mocap6" in wanted:
        sequences, truth = load_mocap6(args.mocap6)
        sets.append(PanelSet("mocap6", sequences, truth, _unchanged, 1, "6 sequences, 12 joint angles (degrees), raw"))
    for variant in ("synthar", "feat_creation"):
        if variant in wanted:
            spec = {**VARIANTS[variant], "num_sequences": SYNTHETIC_SEQUENCES[variant]}
            data = generate_synthetic_ar(seed=0, **spec)
            sets.append(PanelSet(variant, data.sequences, data.labels, _unchanged, 1,
                                 f"Hughes' generator: {spec['num_sequences']} x {spec['length']} steps, K = {spec['num_states']}, d = {spec['dim']}"))
    if "whiteboard" in wanted:
        demos = load_demonstrations(REPO / "datasets" / "whiteboard_survey")
        sets.append(pipeline_set("whiteboard", demos, f"embedded dataset, {len(demos)} demonstrations, true phases"))
    for seed in args.whiteboard_seeds if "whiteboard_reseeded" in wanted else ():
        demos = recorded(args.cache, f"whiteboard_seed{seed}", ["perception=ground_truth"], seed, None)
        sets.append(pipeline_set(f"whiteboard_seed{seed}", demos, f"re-recorded, demonstrator seed {seed}, {len(demos)} demonstrations"))
    for family in ("metaworld", "metaworld_raw"):
        if family not in wanted:
            continue
        for task in args.metaworld_tasks:
            demos = recorded(args.cache, f"metaworld_{task}_{args.metaworld_demos}", ["robot=metaworld", "task=metaworld", f"task.name={task}"], 0, args.metaworld_demos)
            if any(d.true_phase is None for d in demos):
                raise ValueError(f"{task}: the expert's demonstrations have no phases to score against")
            about = f"{len(demos)} expert demonstrations, {len(demos[0].phase_names)} expert phases"
            make = pipeline_set if family == "metaworld" else raw_metaworld_set
            sets.append(make(f"{family}/{task}", demos, about + (", pipeline preprocessing" if family == "metaworld" else ", hand xyz (m) + gripper at 80 Hz")))
    return sets


def run_model(panel: PanelSet, name: str, seed: int, args: argparse.Namespace, overrides: dict) -> dict:
    """One seed of one config on one set: every rule's Hamming and NMI from the same chains."""
    cfg = load_plugin_yaml(REPO / "conf" / "segmenter" / f"{name}.yaml")
    params = {"seed": seed, "num_chains": args.chains, "num_iterations": args.iterations, "n_jobs": args.n_jobs, "progress": False, **overrides}
    start = time.perf_counter()
    segmentation = instantiate(cfg, **{**params, "chain_selection": "aligned_majority"}).segment(panel.sequences)
    wall = time.perf_counter() - start
    picks, _ = picks_by_rule(segmentation)
    scores = {rule: panel.score(labels) for rule, labels in picks.items()}
    # the hyperparameters at the last sweep, median over chains: what the data chose where they are sampled
    traces = segmentation.diagnostics.get("hyperparameter_traces", {})
    final = {name: float(np.median(trace[:, -1])) for name, trace in traces.items()}
    return {"seed": seed, "hamming": {r: s[0] for r, s in scores.items()}, "nmi": {r: s[1] for r, s in scores.items()},
            "num_labels": {r: int(np.unique(np.concatenate(lab)).size) for r, lab in picks.items()}, "wall_seconds": wall,
            "final_hyperparameters": final}


def overrides_key(overrides: dict) -> str:
    """The overrides a config ran with, as a key that does not depend on their order."""
    return json.dumps(overrides, sort_keys=True)


def reusable_rows(path: Path, protocol: dict) -> dict:
    """(set name, steps, config, overrides key) -> {seed: row} of an earlier panel json run with the same
    chains and iterations as ``protocol`` (any number of seeds: each seed's row stands alone)."""
    earlier = json.loads(path.read_text())
    theirs = earlier.get("protocol") or {}
    if any(theirs.get(k) != protocol[k] for k in ("chains", "iterations")):
        raise SystemExit(f"{path}: protocol {theirs} differs from this run's {protocol} in chains or iterations; nothing can be reused")
    first = earlier["models"][0]
    return {(name, e["steps"], model, overrides_key((earlier.get("overrides_of_first_model") or {}) if model == first else {})):
            {row["seed"]: row for row in rows if all(r in row["hamming"] for r in RULES)}
            for name, e in earlier["sets"].items() for model, rows in e["models"].items()}


def ratio_interval(default: list[float], others: list[list[float]], known: float | None = None, level: float = 0.9,
                   draws: int = 4000, seed: int = 0) -> tuple[float, float]:
    """Percentile-bootstrap interval of ``median(default) / min(median(other) for other in others, known)``.

    Each config's seeds are independent runs, so each is resampled on its own (with replacement, as many
    values as it has); ``known`` (Fox's toolbox) is a fixed number. With a handful of seeds it is rough
    and too narrow (a bootstrap median cannot leave the observed values; nothing corrects for many sets and
    rules): a guide to which ratios are far from 1, not a test. Returns ``(low, high)``.
    """
    rng = np.random.default_rng(seed)

    def medians(values: list[float]) -> np.ndarray:
        v = np.asarray(values, dtype=float)
        return np.median(v[rng.integers(len(v), size=(draws, len(v)))], axis=1)

    best = np.min([medians(o) for o in others], axis=0)
    if known is not None:
        best = np.minimum(best, known)
    default_medians = medians(default)
    ratio = np.divide(default_medians, best, out=np.full(draws, np.inf), where=best > 0)  # as set_scores: a best of 0 is inf
    low, high = np.quantile(ratio, [(1 - level) / 2, (1 + level) / 2], method="inverted_cdf")  # drawn values: no inf - inf
    return float(low), float(high)


def scored_rules(entries: list[dict]) -> list[str]:
    """The rules every row of these set entries was scored by (a panel json from before the
    ``log_joint`` or ``aligned_majority`` rule lacks it)."""
    return [r for r in RULES if all(r in row["hamming"] for e in entries for rows in e["models"].values() for row in rows)]


def pair(values: dict, rules: list[str], fmt: str = ".3f") -> str:
    """``values[rule]`` for each rule, joined with `` / `` (the tables' cells)."""
    return " / ".join(format(values[r], fmt) for r in rules)


def set_scores(entry: dict, set_name: str, models: list[str]) -> dict:
    """One set's medians over seeds per config and rule, the best of the other configs (and Fox's toolbox
    where known) per rule, and the first config's ratio to it."""
    default, others = models[0], models[1:]
    rules = scored_rules([entry])
    med = {m: {r: float(np.median([s["hamming"][r] for s in entry["models"][m]])) for r in rules} for m in models}
    nmi_ll = {m: float(np.median([s["nmi"]["log_likelihood"] for s in entry["models"][m]])) for m in models}
    known = KNOWN.get(set_name)
    best_other = {r: min([med[m][r] for m in others] + ([known[1]] if known else [])) for r in rules}
    ratio = {r: med[default][r] / best_other[r] if best_other[r] > 0 else float("inf") for r in rules}
    labels = max(s["num_labels"]["log_likelihood"] for s in entry["models"][default])
    hamming = {r: [s["hamming"][r] for s in entry["models"][default]] for r in rules}
    spread = {r: f"{min(hamming[r]):.3f}-{max(hamming[r]):.3f}" for r in rules}
    interval = {r: ratio_interval(hamming[r], [[s["hamming"][r] for s in entry["models"][m]] for m in others], known and known[1]) for r in rules}
    return {"median": med, "nmi": nmi_ll, "best_other": best_other, "ratio": ratio, "known": known is not None, "max_labels": labels, "spread": spread,
            "interval": interval}


def summarize(record: dict, models: list[str]) -> list[str]:
    """The markdown table: per set and config the median over seeds by rule; then the default's worst ratio."""
    default = models[0]
    rules = scored_rules(list(record["sets"].values()))
    names = pair(SHORT, rules, "")
    lines = ["| set | " + " | ".join(f"{m}: Hamming {names} (NMI LL)" for m in models) + f" | best other ({names}) | default / best other ({names}) | default's range over seeds ({names}) |",
             "|---|" + "---|" * (len(models) + 3)]
    ratios = {r: [] for r in rules}
    above = {r: [] for r in rules}  # sets whose whole 90 % interval of the ratio lies above 1
    for set_name, entry in record["sets"].items():
        sc = set_scores(entry, set_name, models)
        med, best_other, ratio = sc["median"], sc["best_other"], sc["ratio"]
        for r in rules:
            ratios[r].append((ratio[r], set_name))
            if sc["interval"][r][0] > 1.0:
                above[r].append(set_name)
        cells = [f"{pair(med[m], rules)} ({sc['nmi'][m]:.2f})" for m in models]
        ratio_cells = " / ".join(f"{ratio[r]:.2f} [{sc['interval'][r][0]:.2f}, {sc['interval'][r][1]:.2f}]" for r in rules)
        lines.append(f"| {set_name} | " + " | ".join(cells) + f" | {pair(best_other, rules)}"
                     f"{' (incl. Fox)' if sc['known'] else ''} | {ratio_cells} | {pair(sc['spread'], rules, '')} |")
    lines += ["", "Ratio cells: the ratio of medians [its 90 % bootstrap interval over seeds, each config's seeds resampled on their own; rough, and too narrow with few seeds].", ""]
    for r in rules:
        worst = max(ratios[r])
        at_or_below = sum(v <= 1.0 for v, _ in ratios[r])
        lines.append(f"- {r} rule: `{default}` at or below the best other on {at_or_below} of {len(ratios[r])} sets; "
                     f"worst set {worst[1]} (ratio {worst[0]:.2f}); median ratio {np.median([v for v, _ in ratios[r]]):.2f}; "
                     f"its 90 % interval wholly above 1 on {len(above[r])}" + (f" ({', '.join(above[r])})" if above[r] else ""))
    return lines


def screening(paths: list[Path]) -> list[str]:
    """Several panel runs of candidate defaults (their first config, with its ``--set``) side by side: per
    set the median Hamming by each rule and the most labels over seeds, then the worst and median ratio
    to the best of the others, per rule. The candidates must share their sets."""
    records = [json.loads(p.read_text()) for p in paths]
    names = [" ".join(f"{k}={v}" for k, v in r["overrides_of_first_model"].items()) or "(defaults)" for r in records]
    sets = list(records[0]["sets"])
    scores = [{name: set_scores(r["sets"][name], name, r["models"]) for name in sets if name in r["sets"]} for r in records]
    rules = scored_rules([r["sets"][name] for r in records for name in sets if name in r["sets"]])
    rule_names = pair(SHORT, rules, "")
    lines = [f"| set | best other ({rule_names}) | " + " | ".join(f"candidate {i + 1}" for i in range(len(records))) + " |",
             "|---|---|" + "---|" * len(records)]

    def cell(sc: dict, candidate: str) -> str:
        return f"{pair(sc['median'][candidate], rules)} ({sc['max_labels']})"

    for name in sets:
        best = scores[0][name]["best_other"]
        cells = [cell(sc[name], r["models"][0]) if name in sc else "-" for sc, r in zip(scores, records)]
        lines.append(f"| {name} | {pair(best, rules)} | " + " | ".join(cells) + " |")
    for label, reduce in (("worst ratio", max), ("median ratio", np.median)):
        cells = [pair({rule: reduce([sc[n]["ratio"][rule] for n in sc]) for rule in rules}, rules, ".2f") for sc in scores]
        lines.append(f"| **{label}** ({rule_names}) | | " + " | ".join(cells) + " |")
    lines += ["", f"Cells: median Hamming over seeds, by rule ({rule_names}: {', '.join(rules)}; most labels over seeds).", ""]
    lines += [f"- candidate {i + 1}: `{name}` ({p})" for i, (name, p) in enumerate(zip(names, paths))]
    return lines


def main() -> None:
    all_sets = ["mocap6", "synthar", "feat_creation", "whiteboard", "whiteboard_reseeded", "metaworld", "metaworld_raw"]
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sets", nargs="+", choices=all_sets, default=all_sets)
    parser.add_argument("--models", nargs="+", default=["bparhmm", "arhmm", "bparhmm_niekum2013"],
                        help="conf/segmenter/<name>.yaml; the first is the one compared with the others")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--chains", type=int, default=10)
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--set", nargs="*", default=[], help="constructor overrides key=value for the first model only")
    parser.add_argument("--mocap6", type=Path, default=REPO / ".." / "shared" / "benchmarks" / "mocap6")
    parser.add_argument("--whiteboard-seeds", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--metaworld-tasks", nargs="+", default=list(METAWORLD_TASKS))
    parser.add_argument("--metaworld-demos", type=int, default=5)
    parser.add_argument("--cache", type=Path, default=Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "lfud" / "segmentation_panel")
    parser.add_argument("--tag", default="")
    parser.add_argument("--screening", nargs="+", type=Path, help="only summarise these panel jsons side by side (candidate defaults), run nothing")
    parser.add_argument("--reuse", nargs="+", type=Path, default=[],
                        help="earlier panels' jsons: their rows, seed by seed, where the chains, iterations, set, config and overrides match (later files win)")
    args = parser.parse_args()
    if args.screening:
        print("\n".join(screening(args.screening)))
        return
    command = " ".join(shlex.quote(a) for a in sys.argv)
    overrides = parse_overrides(args.set)
    sets = build_sets(args)
    protocol = {"seeds": args.seeds, "chains": args.chains, "iterations": args.iterations}
    reused: dict = {}
    for path in args.reuse:
        for key, rows in reusable_rows(path, protocol).items():
            reused.setdefault(key, {}).update(rows)
    record = {"command": command, "overrides_of_first_model": overrides, "models": args.models,
              "protocol": protocol, "reused_from": [str(p) for p in args.reuse] or None, "sets": {}}
    for panel in sets:
        entry = record["sets"][panel.name] = {"about": panel.about, "steps": int(sum(len(y) for y in panel.sequences)),
                                              "dims": int(panel.sequences[0].shape[1]), "models": {}}
        for k, name in enumerate(args.models):
            own = overrides if k == 0 else {}
            earlier = reused.get((panel.name, entry["steps"], name, overrides_key(own)), {})
            taken = [seed for seed in range(args.seeds) if seed in earlier]
            if taken:
                print(f"{panel.name} {name}: seeds {taken} reused from {' '.join(map(str, args.reuse))}", flush=True)
            rows = entry["models"][name] = []
            for seed in range(args.seeds):
                if seed in earlier:
                    rows.append(earlier[seed])
                    continue
                row = run_model(panel, name, seed, args, own)
                rows.append(row)
                print(f"{panel.name} {name} seed {seed}: Hamming " + " ".join(f"{row['hamming'][r]:.3f} ({SHORT[r]})" for r in RULES) + ", "
                      f"NMI {row['nmi']['log_likelihood']:.2f}, {row['num_labels']['log_likelihood']} labels ({row['wall_seconds']:.0f} s)", flush=True)
    lines = [
        f"Segmentation panel: {args.seeds} seeds x {args.chains} chains x {args.iterations} iterations per set and config; "
        "median Hamming over seeds (after the optimal label matching) by the log-likelihood rule (LL), the collapsed joint "
        "log-probability rule (joint) and the minimum expected Hamming rule (minEH), from the same chains; NMI by the LL rule. "
        f"Default compared: `{args.models[0]}`"
        + (f" with {overrides}" if overrides else ""),
        "",
        *summarize(record, args.models),
        "",
        "Sets: " + "; ".join(f"{name}: {e['about']} ({e['steps']} steps, {e['dims']} dims)" for name, e in record["sets"].items()),
        "",
        f"Command: `{command}`",
    ]
    text = "\n".join(lines)
    print(text)
    write_report(REPO / "tools" / "results" / f"segmentation_panel{args.tag}", text, record)


if __name__ == "__main__":
    main()

"""How the min-expected-Hamming pick depends on its pool, and an aligned-majority estimate, on panel sets.

The segmenters return one labelling from their chains' kept samples (``chain_selection: min_expected_hamming``:
the medoid, the kept sample with the smallest mean Hamming distance to the others). This screen asks whether
the choice of samples (``selection_burn_in``, ``selection_samples_per_chain``) or the estimator matters:

* ``medoid B/S``: the medoid of ``S`` samples per chain after the first ``B`` fraction of the sweeps, as the
  segmenters pick (``medoid 0.5/10`` is the default and reproduces the panel's min-expected-Hamming rows);
* ``majority B/S``: the per-step majority label over the same pool, every sample's labels first matched
  one-to-one to the medoid's (the Hungarian matching of the Hamming distance; steps of a sample's unmatched
  labels do not vote), then matched again to the majority until it stops changing (Stephens-style
  relabelling; :func:`lfud.plugins.segmenters.chains.aligned_majority`, ``chain_selection: aligned_majority``
  at ``majority 0.5/10``). It need not be one of the samples, and its mean Hamming distance to the pool is never above
  the medoid's (matched to the medoid, each sample disagrees with it at exactly their Hamming distance; the
  vote and each new matching can only lower the count): a closer approach to the minimum-risk estimate under
  Hamming loss. No label is used.

With ``--other-losses``, four point estimates of the partition under other losses join them, from the ``0.5/10``
pool (Wade and Ghahramani 2018 on summarising a clustering posterior; none is a segmenter's rule):

* ``VI medoid`` / ``Binder medoid``: the kept sample with the smallest mean variation of information
  (``2 H(A, B) - H(A) - H(B)``, nats) / Binder loss (the fraction of ordered step pairs whose co-labelling differs)
  to the pool;
* ``majority from VI medoid``: the aligned majority started from the VI medoid instead;
* ``majority, VI merges``: the aligned majority, then greedily the merge of two of its labels that lowers the mean
  variation of information to the pool most, until none does (VI estimates are coarser than Hamming ones).

Per panel set (:mod:`bench_segmentation_panel`'s sets and scoring), config and seed, the chains run once with
every sweep's labels kept from ``--first-kept`` on (cached as ``.npz`` under ``--cache``'s ``pick_rules/``; the
recorded sets under ``--cache`` itself, shared with the panel tool), and every variant
picks from them. The summary has each variant's median Hamming over seeds against the truth, its median
posterior risk (mean Hamming distance to its pool) and, per variant, the first config's worst and median
ratio to the best other config under the same variant.

    .venv/bin/python tools/bench_pick_rules.py [--sets ...] [--models bparhmm arhmm bparhmm_niekum2013]
        [--seeds 4] [--chains 10] [--iterations 500] [--set key=value ...] [--baseline PICK_RULES.json] [--tag NAME]

A candidate default: ``--set`` overrides the first config's options (its chains cached apart); ``--baseline``
takes the other configs' rows from an earlier run's json of the same chains and iterations (e.g. the 18-set
``tools/results/pick_rules_panel.json``) instead of running them again.

Writes ``tools/results/pick_rules<tag>.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shlex
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tools"))

import bench_segmentation_panel as panel_tool  # noqa: E402
from hydra.utils import instantiate  # noqa: E402

from lfud.files import write_report  # noqa: E402
from lfud.metrics import entropy, hamming_distance, pairwise_hamming_distances  # noqa: E402
from lfud.plugins import load_plugin_yaml  # noqa: E402
from lfud.plugins.segmenters import arhmm, bparhmm  # noqa: E402
from lfud.plugins.segmenters.chains import aligned_majority, kept_sweeps, select_chain  # noqa: E402

#: variant -> (estimator, burn-in fraction, samples per chain)
VARIANTS = {
    "medoid 0.5/10": ("medoid", 0.5, 10),
    "medoid 0.5/25": ("medoid", 0.5, 25),
    "medoid 0.25/10": ("medoid", 0.25, 10),
    "medoid 0.75/10": ("medoid", 0.75, 10),
    "majority 0.5/10": ("majority", 0.5, 10),
    "majority 0.5/25": ("majority", 0.5, 25),
}
#: the estimates under other losses (``--other-losses``), all from the 0.5/10 pool
OTHER_LOSSES = {
    "VI medoid": ("vi_medoid", 0.5, 10),
    "Binder medoid": ("binder_medoid", 0.5, 10),
    "majority from VI medoid": ("majority_from_vi", 0.5, 10),
    "majority, VI merges": ("majority_vi_merges", 0.5, 10),
}


def mean_variation_of_information(estimate: np.ndarray, pool: list[np.ndarray]) -> float:
    """Mean over ``pool`` of the variation of information ``2 H(E, Z) - H(E) - H(Z)`` (nats) between ``estimate`` and
    each labelling ``Z``; all ``(T,)`` int ``0..K-1``."""
    k = int(estimate.max()) + 1
    own = entropy(np.bincount(estimate))
    total = 0.0
    for z in pool:
        size = int(z.max()) + 1
        total += 2 * entropy(np.bincount(estimate * size + z, minlength=k * size)) - own - entropy(np.bincount(z))
    return total / len(pool)


def mean_binder_loss(estimate: np.ndarray, pool: list[np.ndarray]) -> float:
    """Mean over ``pool`` of Binder's loss: the fraction of the ``T^2`` ordered step pairs labelled together by one of
    ``estimate`` and the labelling but apart by the other; all ``(T,)`` int ``0..K-1``."""
    k, steps = int(estimate.max()) + 1, estimate.size
    own = float(np.sum(np.bincount(estimate).astype(float) ** 2))
    total = 0.0
    for z in pool:
        size = int(z.max()) + 1
        joint = np.bincount(estimate * size + z, minlength=k * size).astype(float)
        total += own + float(np.sum(np.bincount(z).astype(float) ** 2)) - 2 * float(np.sum(joint ** 2))
    return total / len(pool) / steps ** 2


def merged_by_variation_of_information(estimate: np.ndarray, pool: list[np.ndarray]) -> np.ndarray:
    """``estimate`` ``(T,)`` with, repeatedly, the two labels merged whose merge lowers
    :func:`mean_variation_of_information` to ``pool`` most, until no merge lowers it; labels ``0..K'-1``."""
    estimate = compact(estimate)
    loss = mean_variation_of_information(estimate, pool)
    while estimate.max() > 0:
        k, best = int(estimate.max()) + 1, None
        for a in range(k):
            for b in range(a + 1, k):
                merged = compact(np.where(estimate == b, a, estimate))
                value = mean_variation_of_information(merged, pool)
                if value < loss - 1e-12 and (best is None or value < best[0]):
                    best = value, merged
        if best is None:
            break
        loss, estimate = best
    return estimate


def compact(labels: np.ndarray) -> np.ndarray:
    """``(T,)`` labels -> ``0..K-1``."""
    return np.unique(labels, return_inverse=True)[1].astype(np.int64)


@contextlib.contextmanager
def capturing_chains(store: dict):
    """The segmenters hand their chains' results (with the kept samples) to ``select_chain``; keep them in
    ``store["results"]`` and pick by the cheap log-likelihood rule (this tool picks itself)."""

    def capture(results, rule):
        store["results"] = results
        return select_chain(results, "log_likelihood")

    saved = bparhmm.select_chain, arhmm.select_chain
    bparhmm.select_chain = arhmm.select_chain = capture
    try:
        yield
    finally:
        bparhmm.select_chain, arhmm.select_chain = saved


def chain_samples(panel, name: str, seed: int, args: argparse.Namespace, overrides: dict | None = None) -> dict:
    """Every sweep's labels from ``args.first_kept`` on, of every chain of config ``name`` with ``seed`` and constructor
    ``overrides``: ``labels`` ``(chains, sweeps, sum_i (T_i - r))`` int16, ``sweeps``, ``order`` (cached, per overrides)."""
    overrides = overrides or {}
    variant = "".join(f"_{k}={overrides[k]}" for k in sorted(overrides))
    path = (args.cache / "pick_rules" / f"{name}_c{args.chains}_i{args.iterations}_f{args.first_kept}{variant}"
            / f"{panel.name.replace('/', '__')}_n{sum(map(len, panel.sequences))}_s{seed}.npz")
    if path.exists():
        with np.load(path) as saved:
            return {k: saved[k] for k in saved.files}
    cfg = load_plugin_yaml(REPO / "conf" / "segmenter" / f"{name}.yaml")
    store: dict = {}
    segmenter = instantiate(cfg, seed=seed, num_chains=args.chains, num_iterations=args.iterations, n_jobs=args.n_jobs, progress=False,
                            chain_selection="min_expected_hamming", selection_burn_in=args.first_kept / args.iterations,
                            selection_samples_per_chain=args.iterations - args.first_kept, **overrides)
    with capturing_chains(store):
        segmenter.segment(panel.sequences)
    order = int(segmenter.ar_order)
    results = store["results"]
    out = {"labels": np.stack([np.stack([np.concatenate(z) for _, z in r.samples]) for r in results]).astype(np.int16),
           "sweeps": np.array([s for s, _ in results[0].samples]), "order": np.array(order)}
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_suffix(".partial.npz")
    np.savez_compressed(temporary, **out)
    temporary.replace(path)
    return out


def scored(panel, modelled: np.ndarray, order: int) -> list[np.ndarray]:
    """Concatenated modelled-step labels -> the set's per-sequence labels at its scoring rate (as the panel scores)."""
    steps = np.cumsum([0] + [len(y) - order for y in panel.sequences])
    full = [np.concatenate([np.full(order, modelled[a]), modelled[a:b]]) for a, b in zip(steps[:-1], steps[1:])]
    return [panel.to_scored(z, i)[panel.drop_first:] for i, z in enumerate(full)]


def consensus(estimator: str, pool: list[np.ndarray], medoid: np.ndarray, done: dict) -> np.ndarray:
    """The ``(T,)`` estimate of ``estimator`` (a non-medoid variant's) from ``pool`` and its Hamming ``medoid``;
    ``done`` keeps what two variants share (the majority, the VI medoid), made once per pool."""
    if estimator in ("majority", "majority_vi_merges") and "majority" not in done:
        done["majority"] = aligned_majority(pool, medoid)
    if estimator in ("vi_medoid", "majority_from_vi") and "vi_medoid" not in done:
        done["vi_medoid"] = pool[int(np.argmin([mean_variation_of_information(z, pool) for z in pool]))]
    if estimator == "majority_vi_merges":
        return merged_by_variation_of_information(done["majority"], pool)
    if estimator == "majority_from_vi":
        return aligned_majority(pool, done["vi_medoid"])
    if estimator == "binder_medoid":
        return pool[int(np.argmin([mean_binder_loss(z, pool) for z in pool]))]
    return done[estimator]


def pick_scores(panel, samples: dict, iterations: int, variants: dict = VARIANTS) -> dict:
    """Every variant's (Hamming to the truth, mean Hamming to its pool, number of labels) from one seed's chains."""
    sweeps, order = list(samples["sweeps"]), int(samples["order"])
    truth = [z[panel.drop_first:] for z in panel.truth]
    medoids: dict = {}  # (burn-in, samples per chain) -> (pool, medoid, its risk): the pairwise distances once per pool
    estimates: dict = {}  # (burn-in, samples per chain) -> the consensus estimates made from that pool
    out = {}
    for variant, (estimator, burn_in, per_chain) in variants.items():
        if (burn_in, per_chain) not in medoids:
            rows = [sweeps.index(s) for s in kept_sweeps("min_expected_hamming", iterations, burn_in, per_chain)]
            pool = [compact(chain[r].astype(np.int64)) for chain in samples["labels"] for r in rows]
            distance = pairwise_hamming_distances(pool)
            best = int(np.argmin(distance.sum(axis=1)))
            medoids[burn_in, per_chain] = pool, pool[best], float(distance[best].mean())
        pool, medoid, risk = medoids[burn_in, per_chain]
        if estimator == "medoid":
            estimate = medoid
        else:
            estimate = consensus(estimator, pool, medoid, estimates.setdefault((burn_in, per_chain), {}))
            risk = float(np.mean([hamming_distance([estimate], [z]) for z in pool]))
        out[variant] = {"hamming": hamming_distance(truth, scored(panel, estimate, order)), "risk": risk, "num_labels": int(estimate.max() + 1)}
    return out


def summarize(record: dict, models: list[str]) -> list[str]:
    rows_of = [row for entry in record["sets"].values() for rows in entry.values() for row in rows]
    variants = [v for v in {**VARIANTS, **OTHER_LOSSES} if all(v in row for row in rows_of)]  # those every row has
    median = {(s, m, v, key): float(np.median([row[v][key] for row in rows]))
              for s, entry in record["sets"].items() for m, rows in entry.items() for v in variants for key in ("hamming", "risk")}
    lines = ["| set | " + " | ".join(f"{m}: Hamming (risk)" for m in models) + " |", "|---|" + "---|" * len(models)]
    for s in record["sets"]:
        cells = [" / ".join(f"{median[s, m, v, 'hamming']:.3f} ({median[s, m, v, 'risk']:.3f})" for v in variants) for m in models]
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    lines += ["", "Cells: " + " / ".join(variants) + "; median over seeds of the Hamming distance to the truth (of the mean distance to the pool).", ""]
    if len(models) > 1:
        lines += [f"| variant | {models[0]}: worst ratio to the best other (set) [90 % interval] | median ratio | sets at or below | sets with the interval wholly above 1 |",
                  "|---|---|---|---|---|"]
        for v in variants:
            ratios = {s: median[s, models[0], v, "hamming"] / min(median[s, m, v, "hamming"] for m in models[1:]) for s in record["sets"]}
            hamming = {(s, m): [row[v]["hamming"] for row in rows] for s, entry in record["sets"].items() for m, rows in entry.items()}
            interval = {s: panel_tool.ratio_interval(hamming[s, models[0]], [hamming[s, m] for m in models[1:]]) for s in record["sets"]}
            worst = max(ratios, key=ratios.get)
            above = [s for s in record["sets"] if interval[s][0] > 1.0]
            lines.append(f"| {v} | {ratios[worst]:.2f} ({worst}) [{interval[worst][0]:.2f}, {interval[worst][1]:.2f}] | {np.median(list(ratios.values())):.2f} | "
                         f"{sum(r <= 1.0 for r in ratios.values())} of {len(ratios)} | {len(above)}{' (' + ', '.join(above) + ')' if above else ''} |")
        lines += ["", "Intervals: 90 % percentile bootstrap of the ratio of medians, each config's seeds resampled on their own "
                  "(`bench_segmentation_panel.ratio_interval`; rough, and too narrow with few seeds: a guide, not a test).", ""]
    return lines


def combined(paths: list[Path], models: list[str], command: str) -> dict:
    """One record of the sets in earlier runs' jsons that every one of ``models`` was scored on (their rows
    for those models); the runs must share their protocol (seeds, chains, iterations)."""
    record: dict = {"command": command, "protocol": None, "sets": {}, "runs": []}
    for path in paths:
        try:
            earlier = json.loads(Path(path).read_text())
            protocol, sets = earlier["protocol"], earlier["sets"]
        except (OSError, ValueError, KeyError) as error:
            raise SystemExit(f"--combine {path}: not a bench_pick_rules json ({error})") from None
        if record["protocol"] not in (None, protocol):
            raise SystemExit(f"--combine {path}: protocol {protocol} differs from {record['protocol']} of the runs before it")
        record["protocol"] = protocol
        record["runs"].append({"path": str(path), "command": earlier.get("command", "")})
        record["sets"].update({name: {m: entry[m] for m in models} for name, entry in sets.items() if all(m in entry for m in models)})
    if not record["sets"]:
        raise SystemExit(f"--combine: no set of {', '.join(map(str, paths))} was scored by every one of {', '.join(models)}")
    return record


def baseline_rows(path: Path, protocol: dict, first_model: str) -> dict:
    """(set, config) -> rows of an earlier run's json (``--combine``'s too) for every config but ``first_model``
    (whose rows there may be another candidate's), where it ran the same chains and iterations."""
    try:
        earlier = json.loads(Path(path).read_text())
        theirs, sets = earlier["protocol"], earlier["sets"]
    except (OSError, ValueError, KeyError) as error:
        raise SystemExit(f"--baseline {path}: not a bench_pick_rules json ({error})") from None
    if any(theirs.get(k) != protocol[k] for k in ("chains", "iterations")):
        raise SystemExit(f"--baseline {path}: protocol {theirs} differs from this run's {protocol} in chains or iterations")
    return {(name, model): rows for name, entry in sets.items() for model, rows in entry.items() if model != first_model}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    all_sets = ["mocap6", "synthar", "feat_creation", "whiteboard", "whiteboard_reseeded", "metaworld", "metaworld_raw"]
    parser.add_argument("--sets", nargs="+", choices=all_sets, default=all_sets)
    parser.add_argument("--models", nargs="+", default=["bparhmm", "arhmm", "bparhmm_niekum2013"])
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--chains", type=int, default=10)
    parser.add_argument("--iterations", type=int, default=500)
    parser.add_argument("--first-kept", type=int, default=None, help="first sweep whose labels are kept (default: a quarter of --iterations)")
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--mocap6", type=Path, default=REPO / ".." / "shared" / "benchmarks" / "mocap6")
    parser.add_argument("--whiteboard-seeds", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--metaworld-tasks", nargs="+", default=list(panel_tool.METAWORLD_TASKS))
    parser.add_argument("--metaworld-demos", type=int, default=5)
    parser.add_argument("--cache", type=Path, default=Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "lfud" / "segmentation_panel")
    parser.add_argument("--set", nargs="*", default=[], help="constructor overrides key=value for the first model only (a candidate default)")
    parser.add_argument("--other-losses", action="store_true", help="also the VI and Binder estimates (module docstring)")
    parser.add_argument("--tag", default="")
    parser.add_argument("--baseline", type=Path, default=None, metavar="PICK_RULES.json",
                        help="take the configs after the first from an earlier run's json (the same chains and iterations, "
                             "at least --seeds seeds of the set) instead of running them; the first config always runs")
    parser.add_argument("--combine", nargs="+", type=Path, default=None, metavar="PICK_RULES.json",
                        help="run nothing: summarise earlier runs' jsons together (their sets scored by every one of --models, "
                             "the same chains and iterations; a set in several: the last one's)")
    args = parser.parse_args()
    args.first_kept = args.iterations // 4 if args.first_kept is None else args.first_kept
    if not 0 <= args.first_kept <= args.iterations // 4:
        parser.error(f"--first-kept must be in [0, {args.iterations // 4}] (the variants keep from a quarter of the sweeps on)")
    configs = sorted(p.stem for p in (REPO / "conf" / "segmenter").glob("*.yaml"))
    if unknown := [m for m in args.models if m not in configs]:
        parser.error(f"--models {' '.join(unknown)}: no such conf/segmenter/<name>.yaml (there are {', '.join(configs)})")
    command = " ".join(shlex.quote(a) for a in sys.argv)
    if args.combine:
        record = combined(args.combine, args.models, command)
        protocol = record["protocol"]
        text = "\n".join([f"Pick rules from the same chains: {protocol['seeds']} seeds x {protocol['chains']} chains x {protocol['iterations']} iterations "
                          f"per set and config, {len(record['sets'])} sets from {len(args.combine)} runs.", "", *summarize(record, args.models), "",
                          f"Command: `{command}`", "", *[f"- `{r['command']}` ({r['path']})" for r in record["runs"]]])
        print(text)
        write_report(REPO / "tools" / "results" / f"pick_rules{args.tag}", text, record)
        return
    overrides = panel_tool.parse_overrides(args.set)
    protocol = {"seeds": args.seeds, "chains": args.chains, "iterations": args.iterations, **({"overrides_of_first_model": overrides} if overrides else {})}
    record = {"command": command, "protocol": protocol, "sets": {}, **({"baseline": str(args.baseline)} if args.baseline else {})}
    baseline = baseline_rows(args.baseline, protocol, args.models[0]) if args.baseline else {}
    variants = {**VARIANTS, **(OTHER_LOSSES if args.other_losses else {})}
    for panel in panel_tool.build_sets(args):
        entry = record["sets"][panel.name] = {}
        for name in args.models:
            if len(earlier := baseline.get((panel.name, name), [])) >= args.seeds:
                entry[name] = earlier[: args.seeds]
                print(f"{panel.name} {name}: {args.seeds} seeds from {args.baseline}", flush=True)
                continue
            entry[name] = []
            for seed in range(args.seeds):
                start = time.perf_counter()
                samples = chain_samples(panel, name, seed, args, overrides if name == args.models[0] else None)
                row = pick_scores(panel, samples, args.iterations, variants)
                entry[name].append(row)
                print(f"{panel.name} {name} seed {seed}: " + ", ".join(f"{v} {r['hamming']:.3f}" for v, r in row.items())
                      + f" ({time.perf_counter() - start:.0f} s)", flush=True)
    text = "\n".join([f"Pick rules from the same chains: {args.seeds} seeds x {args.chains} chains x {args.iterations} iterations per set and config"
                      + (f"; {args.models[0]} with {' '.join(args.set)}" if overrides else "")
                      + (f"; {', '.join(args.models[1:])} from {args.baseline} where it has them." if args.baseline else "."),
                      "", *summarize(record, args.models), "", f"Command: `{command}`"])
    print(text)
    write_report(REPO / "tools" / "results" / f"pick_rules{args.tag}", text, record)


if __name__ == "__main__":
    main()

"""Segmenting LeRobot datasets lfud did not record: lfud-learn's segmentation against the true phases.

Two datasets are written the way lerobot writes them (``tests/lerobot_fixtures.py``, never lfud's schema), and
each is segmented exactly as a user's would be, ``lfud-learn dataset=lerobot ...`` (:func:`lfud.pipeline.learn`
on the composed config), with the default ``bparhmm`` segmenter and with the ``arhmm`` baseline, over several
seeds; a trivial cut of every episode into equal blocks (as many as there are true phases, labelled in order)
is the floor. Scored at the dataset's rate against the true phases (evaluation only, never learnt from): Hamming
distance after the optimal one-to-one label matching, NMI, ARI, all episodes jointly.

* ``whiteboard``: lfud's seven whiteboard-survey demonstrations (100 Hz) re-exported with joints only and
  lerobot-record's names (``<joint>.pos``, ``gripper.pos`` 0-100), robot_type ``pr2``, no tool pose, no object
  poses: the tool pose comes from the PR2's forward kinematics; 8 true phases.
  ``lfud-learn dataset=lerobot dataset.root=<whiteboard> dataset.true_phase=true_phase``
* ``metaworld``: MetaWorld's pick-place-v3 expert in lerobot's own MetaWorld environment (80 Hz, every frame
  rendered), stored as ``lerobot/metaworld_mt50`` stores it (``observation.state`` = hand x y z + gripper gap,
  no element names); 4 true phases, the branches of the expert's plan.
  ``lfud-learn dataset=lerobot_metaworld dataset.root=<metaworld> dataset.true_phase=true_phase preprocess.rate_hz=null``

Writes ``tools/results/label_foreign_benchmark<tag>.md`` and ``.json``.

    .venv/bin/python tools/bench_label_foreign.py [--seeds 3] [--metaworld-episodes 10] [--segmenters bparhmm arhmm]
        [--set key=value ...] [--work DIR] [--tag NAME]
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import tempfile
import time
import warnings
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ["HF_HUB_OFFLINE"] = "1"

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))  # the dataset writers the tests use

from lerobot_fixtures import compose_learn as compose, metaworld_phase_names, write_metaworld_rollouts, write_whiteboard_joints_only  # noqa: E402

from lfud.files import write_report  # noqa: E402
from lfud.metrics import ari, hamming_distance, nmi  # noqa: E402

DATASETS = {
    "whiteboard": ["dataset=lerobot", "dataset.true_phase=true_phase"],
    "metaworld": ["dataset=lerobot_metaworld", "dataset.true_phase=true_phase", "preprocess.rate_hz=null"],
}


def equal_blocks(lengths: list[int], blocks: int) -> list[np.ndarray]:
    """Every episode cut into ``blocks`` blocks of (nearly) equal length, labelled ``0 .. blocks-1`` in order."""
    return [np.minimum((np.arange(T) * blocks) // max(T, 1), blocks - 1) for T in lengths]


def scores(truth: list[np.ndarray], labels: list[np.ndarray]) -> dict[str, float]:
    return {"hamming": hamming_distance(truth, labels), "nmi": nmi(truth, labels), "ari": ari(truth, labels),
            "labels": int(np.unique(np.concatenate(labels)).size)}


def summary_row(dataset: str, method: str, runs: list[dict]) -> str:
    h = [r["hamming"] for r in runs]
    spread = f"{np.median(h):.3f} ({min(h):.3f}-{max(h):.3f})" if len(h) > 1 else f"{h[0]:.3f}"
    wall = f"{np.median([r['seconds'] for r in runs]):.0f}" if "seconds" in runs[0] else "-"
    return (f"| {dataset} | {method} | {len(runs)} | {spread} | {np.median([r['nmi'] for r in runs]):.3f} | {np.median([r['ari'] for r in runs]):.3f} "
            f"| {np.median([r['labels'] for r in runs]):.0f} | {wall} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=3, help="seeds per segmenter (seed=0..N-1)")
    parser.add_argument("--metaworld-episodes", type=int, default=10, help="pick-place rollouts (reset seeds 0..N-1)")
    parser.add_argument("--segmenters", nargs="*", default=["bparhmm", "arhmm"], help="conf/segmenter/<name>.yaml, as configured")
    parser.add_argument("--set", nargs="*", default=[], help="extra lfud-learn overrides for every run, e.g. segmenter.num_iterations=20")
    parser.add_argument("--datasets", nargs="*", default=list(DATASETS), choices=list(DATASETS))
    parser.add_argument("--work", type=Path, default=None, help="folder for the written datasets (default: a temporary one)")
    parser.add_argument("--tag", default="", help="suffix of the result file names")
    args = parser.parse_args()
    command = " ".join(shlex.quote(a) for a in sys.argv)

    from lfud.pipeline import build, learn

    work = args.work or Path(tempfile.mkdtemp(prefix="lfud-foreign-"))
    work.mkdir(parents=True, exist_ok=True)
    roots, written = {}, {}
    for name in args.datasets:
        root = work / name
        start = time.perf_counter()
        if not root.exists():
            if name == "whiteboard":
                write_whiteboard_joints_only(REPO / "datasets" / "whiteboard_survey", root)
            else:
                write_metaworld_rollouts(root, seeds=range(args.metaworld_episodes), image_size=32)
        roots[name], written[name] = root, time.perf_counter() - start
        print(f"{name}: {root} ({written[name]:.0f} s to write)", flush=True)

    results: dict = {"command": command, "datasets": {}}
    rows = []
    for name in args.datasets:
        base = [*DATASETS[name], f"dataset.root={roots[name]}"]
        entry: dict = {"overrides": base, "runs": {}}
        for segmenter in args.segmenters:
            runs = []
            for seed in range(args.seeds):
                cfg = compose([*base, f"segmenter={segmenter}", f"seed={seed}", "segmenter.progress=false", *args.set])
                start = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # metaworld's still orientation, said once per run
                    result = learn(cfg)
                run = {"seed": seed, **scores([d.true_phase for d in result.demos], result.labels_original),
                       "skills": result.assignment.num_skills, "seconds": time.perf_counter() - start}
                runs.append(run)
                print(f"{name} {segmenter} seed {seed}: H {run['hamming']:.3f} NMI {run['nmi']:.3f} ARI {run['ari']:.3f} "
                      f"{run['labels']} labels, {run['seconds']:.0f} s", flush=True)
            entry["runs"][segmenter] = runs
            rows.append(summary_row(name, f"`{segmenter}`", runs))
        demos = build(compose(base), "dataset").load()  # the dataset as the runs read it
        truth = [d.true_phase for d in demos]
        phases = int(np.unique(np.concatenate(truth)).size)
        blocks = {"blocks": phases, **scores(truth, equal_blocks([len(t) for t in truth], phases))}
        entry["equal_blocks"] = blocks
        entry["episodes"], entry["frames"], entry["fps"] = len(demos), int(sum(len(t) for t in truth)), demos[0].fps
        rows.append(summary_row(name, f"equal blocks ({phases})", [blocks]))
        results["datasets"][name] = entry

    lines = [
        "Segmenting LeRobot datasets lfud did not record (written by `tests/lerobot_fixtures.py` with `LeRobotDataset.create` and lerobot's "
        "feature names), each segmented as `lfud-learn dataset=lerobot ...` would; scored at the dataset's rate against the true phases "
        "(Hamming after the optimal one-to-one matching, NMI, ARI; all episodes jointly). Equal blocks: every episode cut into as many "
        "equal blocks as there are true phases, in order: it is told the number of phases and their order, which the segmenters "
        "are not, and both tasks perform their phases in one order with similar durations, so it is a strong floor. `arhmm`: a "
        "fixed 12 states; `bparhmm`: lfud's default. Wall times on a shared 2-core VM.",
        "",
        *(f"* `{name}`: {results['datasets'][name]['episodes']} episodes, {results['datasets'][name]['frames']} frames at "
          f"{results['datasets'][name]['fps']:g} Hz; `lfud-learn {' '.join(DATASETS[name])} dataset.root=...`" for name in args.datasets),
        "",
        "| dataset | segmentation | runs | Hamming median (min-max) | NMI median | ARI median | labels median | wall s per run |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        f"MetaWorld phases (the expert's branches): {'; '.join(metaworld_phase_names('pick-place-v3'))}. Command: `{command}`",
    ]
    text = "\n".join(lines)
    print(text)
    out = REPO / "tools" / "results" / f"label_foreign_benchmark{args.tag}"
    write_report(out, text, results)


if __name__ == "__main__":
    main()

"""Learn and replay as ``lfud-run`` does, with an oracle option and a JSON summary for the README.

The same pipeline as the main job (``lfud.pipeline.learn`` then ``replay``, the same config tree
``conf/run.yaml``; any Hydra override can follow the options), plus:

* ``--oracle``: segment with the demonstrations' true phases instead of the configured segmenter
  (:func:`lfud.segmentation.true_phase_segmentation`), to measure replay on its own;
* a JSON summary with the skills, the true phases each covers, every trial and the stage times
  (``--out``, default ``tools/results/replay_<segmenter or oracle>_<perception>.json``).

    .venv/bin/python tools/bench_replay.py --oracle perception=ground_truth
    .venv/bin/python tools/bench_replay.py perception=ground_truth replay.num_configs=30 replay.config_seed=5000
    .venv/bin/python tools/bench_replay.py segmenter=arhmm perception=ground_truth
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hydra import compose, initialize_config_dir  # noqa: E402
from omegaconf import OmegaConf, open_dict  # noqa: E402

from lfud import pipeline  # noqa: E402
from lfud.apps.common import CONFIG_DIR  # noqa: E402  (also registers the config resolvers and plugins)
from lfud.files import write_json_atomic  # noqa: E402
from lfud.segmentation import true_phase_segmentation  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("overrides", nargs="*", help="Hydra overrides of conf/run.yaml, e.g. perception=ground_truth seed=3")
    parser.add_argument("--oracle", action="store_true", help="segment with the true phases (evaluation data) instead of the segmenter")
    parser.add_argument("--library-out", type=Path, default=None, help="also save the skill library there (overwrites)")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)

    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose(config_name="run", overrides=args.overrides, return_hydra_config=True)
    choices = dict(cfg.hydra.runtime.choices)  # the option chosen in each config group, e.g. perception: aruco
    with open_dict(cfg):
        cfg.pop("hydra")
    segment = true_phase_segmentation if args.oracle else None
    learned = pipeline.learn(cfg, segment=segment)
    if args.library_out is not None:
        learned.library.save(args.library_out, overwrite=True)
    print(learned.summary(), flush=True)

    start = time.perf_counter()
    trials = pipeline.replay(cfg, learned.library)
    seconds = {**learned.seconds, "replay": time.perf_counter() - start}
    metrics = pipeline.run_metrics(learned, trials, seconds)
    print(f"\nsuccess rate {metrics['replay.successes']}/{metrics['replay.trials']} = {metrics['replay.success_rate']:.1%}")
    for reason, count in metrics["replay.failure_reasons"].items():
        print(f"  {count:3d} x {reason}")

    segmenter = "oracle" if args.oracle else choices["segmenter"]
    payload = {
        "command": "python tools/bench_replay.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "machine": {"platform": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count()},
        "segmenter": segmenter,
        "config": OmegaConf.to_container(cfg, resolve=True),
        "metrics": metrics,
        "trials": [t.as_dict() for t in trials],
    }
    out = args.out or REPO / "tools" / "results" / f"replay_{segmenter}_{choices['perception']}.json"
    write_json_atomic(out, payload)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

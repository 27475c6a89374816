"""The full learn-and-replay protocol on the whiteboard-survey task, with a success rate at the end.

Steps: demonstrations (``datasets/whiteboard_survey`` if it exists, else recorded with the scripted
demonstrator, or ``--record`` to force that) → preprocessing (``conf/preprocess/default.yaml``
defaults; skill examples and frame endpoints from the same preprocessing without smoothing) →
segmentation (``--segmenter bparhmm | arhmm | oracle``; ``oracle`` = the true phases, for
debugging replay independently of the segmenters) → frame inference (``--frames
endpoint_cluster | endpoint_variance``, their YAML defaults) → skill library (DMP policies,
``conf/policy/dmp.yaml`` defaults) → replay with ``--perception`` (ground truth or ArUco) in ``--num-configs`` novel
configurations (``sample_configuration(config_seed + i)``) → success rate, failure reasons,
time per trial. Writes a JSON summary (``--out``, default ``tools/results/replay_<segmenter>.json``).

    .venv/bin/python tools/bench_replay.py --segmenter oracle --num-configs 100
    .venv/bin/python tools/bench_replay.py --segmenter bparhmm --chains 2 --iterations 200
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import yaml  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from lfud.files import StageTimer, write_json_atomic  # noqa: E402
from lfud.preprocess import Preprocessor  # noqa: E402
from lfud.replay import Replayer, novel_configurations, summarize_trials  # noqa: E402
from lfud.skills import build_library, true_phase_segmentation  # noqa: E402


def yaml_defaults(group: str, name: str) -> dict:
    """Constructor arguments of ``conf/<group>/<name>.yaml`` (without ``_target_``)."""
    cfg = yaml.safe_load((REPO / "conf" / group / f"{name}.yaml").read_text())
    return {k: v for k, v in cfg.items() if k != "_target_"}


def load_or_record(args, timer: StageTimer):
    dataset = REPO / "datasets" / "whiteboard_survey"
    if dataset.exists() and not args.record:
        from lfud.dataset import load_demonstrations

        with timer("load"):
            return load_demonstrations(dataset), f"dataset {dataset.relative_to(REPO)}"
    from lfud.demonstrator import record_default_demonstrations
    from lfud.plugins.robots.mujoco_backend import MujocoBackend

    with timer("record"):
        backend = MujocoBackend(**yaml_defaults("robot", "mujoco"))
        demos = record_default_demonstrations(backend, seed=args.demo_seed)
        backend.close()
    return demos, f"recorded with the scripted demonstrator, seed {args.demo_seed}"


def make_segmenter(args):
    if args.segmenter == "bparhmm":
        from lfud.plugins.segmenters import BPARHMM as cls
    else:
        from lfud.plugins.segmenters import ARHMM as cls
    settings = yaml_defaults("segmenter", args.segmenter)
    settings.update(seed=args.seed, num_chains=args.chains, num_iterations=args.iterations, n_jobs=args.n_jobs, progress=False)
    return cls(**settings)


def make_frames(name: str):
    if name == "endpoint_cluster":
        from lfud.plugins.frames.endpoint_cluster import EndpointClusterFrames as cls
    else:
        from lfud.plugins.frames.endpoint_variance import EndpointVarianceFrames as cls
    return cls(**yaml_defaults("frames", name))


def phase_report(demos, pre, segmentation, library) -> list[dict]:
    """Per skill: its label, frame, and the true phases (evaluation only) its examples cover."""
    rows = []
    for sk in library.skills:
        phases: dict[str, int] = {}
        for s in library.segments:
            if s.skill != sk.index:
                continue
            demo = demos[s.demo]
            if demo.true_phase is None:
                continue
            steps = np.clip(np.rint(pre.timestamps[s.demo][s.start : s.end] * demo.fps).astype(int), 0, demo.num_steps - 1)
            for p in demo.true_phase[steps]:
                name = demo.phase_names[p] if p < len(demo.phase_names) else str(p)
                phases[name] = phases.get(name, 0) + 1
        n = sum(1 for s in library.segments if s.skill == sk.index)
        rows.append({"skill": sk.index, "label": sk.label, "frame": sk.frame, "examples": n,
                     "true_phase_steps": dict(sorted(phases.items(), key=lambda kv: -kv[1]))})
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--segmenter", choices=["bparhmm", "arhmm", "oracle"], default="bparhmm")
    parser.add_argument("--frames", choices=["endpoint_cluster", "endpoint_variance"], default="endpoint_cluster")
    parser.add_argument("--chains", type=int, default=2)
    parser.add_argument("--iterations", type=int, default=200)
    parser.add_argument("--n-jobs", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0, help="segmenter seed")
    parser.add_argument("--record", action="store_true", help="record demonstrations even if the dataset exists")
    parser.add_argument("--demo-seed", type=int, default=0)
    parser.add_argument("--num-configs", type=int, default=None, help="default: conf/replay/default.yaml num_configs")
    parser.add_argument("--config-seed", type=int, default=None, help="default: conf/replay/default.yaml config_seed")
    parser.add_argument("--translation-only", action="store_true")
    parser.add_argument("--perception", choices=["ground_truth", "aruco"], default="ground_truth",
                        help="how replay observes the scene (conf/perception/<name>.yaml)")
    parser.add_argument("--ik-restarts", type=int, default=None, help="default: conf/replay/default.yaml ik_restarts")
    parser.add_argument("--policies-in", choices=["skill", "torso"], default="skill",
                        help="fit DMPs in their skill's object frame (default) or in the torso frame (Niekum)")
    parser.add_argument("--segmentation-cache", type=Path, default=None,
                        help="npz of labels: loaded if it exists (segmenter not run), else written after segmenting")
    parser.add_argument("--library-out", type=Path, default=None, help="also save the skill library there (overwrites)")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)

    replay_settings = yaml.safe_load((REPO / "conf" / "replay" / "default.yaml").read_text())
    if args.num_configs is not None:
        replay_settings["num_configs"] = args.num_configs
    if args.config_seed is not None:
        replay_settings["config_seed"] = args.config_seed
    if args.translation_only:
        replay_settings["translation_only"] = True
    if args.ik_restarts is not None:
        replay_settings["ik_restarts"] = args.ik_restarts

    timer = StageTimer()
    demos, source = load_or_record(args, timer)
    print(f"{len(demos)} demonstrations ({source})", flush=True)
    with timer("preprocess"):
        pre = Preprocessor(**yaml_defaults("preprocess", "default")).transform(demos)
        unsmoothed = Preprocessor(**{**yaml_defaults("preprocess", "default"), "smoothing_radius": 0}).transform(demos)
    with timer("segment"):
        cache = args.segmentation_cache
        if args.segmenter == "oracle":
            segmentation = true_phase_segmentation(demos, pre)
        elif cache is not None and cache.exists():
            from lfud.segmentation import Segmentation

            with np.load(cache) as npz:
                segmentation = Segmentation(labels=[npz[f"labels_{i}"] for i in range(len(demos))], diagnostics={"cache": str(cache)})
        else:
            segmentation = make_segmenter(args).segment(pre.normalized)
            if cache is not None:
                np.savez(cache, **{f"labels_{i}": lab for i, lab in enumerate(segmentation.labels)})
    print(f"segmentation ({args.segmenter}): {segmentation.num_labels} labels, {len(segmentation.segments)} segments, "
          f"{timer.seconds['segment']:.1f} s", flush=True)
    with timer("frames"):
        assignment = make_frames(args.frames).infer(segmentation, [r[:, :7] for r in unsmoothed.raw], [d.object_poses for d in demos])
    with timer("library"):
        from lfud.plugins.policies.dmp import DMPPolicy

        policy_settings = yaml_defaults("policy", "dmp")
        library = build_library(demos, pre, segmentation, assignment, lambda: DMPPolicy(**policy_settings), examples=unsmoothed,
                                policies_in_skill_frames=args.policies_in == "skill")
        if args.library_out is not None:
            library.save(args.library_out, overwrite=True)
    print(library.summary(), flush=True)
    skills = phase_report(demos, pre, segmentation, library)
    for row in skills:
        print(f"  skill {row['skill']} (label {row['label']}, {row['frame']}): true phases {row['true_phase_steps']}")

    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from lfud.plugins.robots.mujoco_backend import MujocoBackend

    configs = novel_configurations(replay_settings["num_configs"], replay_settings["config_seed"])
    replayer = Replayer.from_config(library, replay_settings)
    backend = MujocoBackend(**yaml_defaults("robot", "mujoco"))
    perception = instantiate(OmegaConf.load(REPO / "conf" / "perception" / f"{args.perception}.yaml"))
    with timer("replay"):
        results = replayer.replay_trials(backend, perception, configs, progress=True)
    backend.close()

    summary = summarize_trials(results)
    print(f"\nsuccess rate {summary['successes']}/{summary['trials']} = {summary['success_rate']:.1%} "
          f"({args.segmenter} segmentation, {args.frames} frames, translation_only={replay_settings['translation_only']})")
    for reason, count in summary["failure_reasons"].items():
        print(f"  {count:3d} x {reason}")
    per_trial = summary["seconds"].get("total", {})
    print(f"time per trial: mean {per_trial.get('mean', float('nan')):.2f} s, max {per_trial.get('max', float('nan')):.2f} s; "
          "stages: " + ", ".join(f"{k} {v:.1f} s" for k, v in timer.seconds.items()))
    payload = {
        "command": "python tools/bench_replay.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "machine": {"platform": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count()},
        "source": source, "segmenter": args.segmenter,
        "segmenter_settings": None if args.segmenter == "oracle" else {"chains": args.chains, "iterations": args.iterations, "seed": args.seed},
        "frames": args.frames, "perception": args.perception, "policies_in": args.policies_in, "replay_settings": replay_settings, "num_labels": segmentation.num_labels,
        "num_skills": library.num_skills, "skills": skills, "stage_seconds": timer.seconds, "summary": summary,
        "trials": [r.as_dict() for r in results],
    }
    out = args.out or REPO / "tools" / "results" / f"replay_{args.segmenter}_{args.perception}.json"
    write_json_atomic(out, payload)
    print(f"wrote {out}")
    return 0



if __name__ == "__main__":
    sys.exit(main())

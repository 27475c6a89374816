"""Benchmark of ArUco perception (``perception=aruco``) against the simulator's ground truth.

Over ``--num-configs`` random task configurations (:func:`lfud.plugins.tasks.whiteboard_survey.task.sample_configuration` with
seeds ``seed-start ...``) the MuJoCo backend (``conf/robot/mujoco.yaml``) renders the head RGB-D
frame of each configuration once; the configured sensor noise (``sensor_noise`` of that file,
applied exactly as the backend applies it) makes the noisy frame. Conditions (table rows):

* every corner refinement method in ``--refinements`` with ``conf/perception/aruco.yaml``, noisy;
* the configured method on the perfect frame (what the noise costs);
* variants of the configured perception (``--variant``; default: OpenCV's default
  ``DetectorParameters``, and the adaptive-threshold windows without the 3 px one), on both frames.

Reported per condition:

* detection rate (tags found / tags in the scene) and the share refined with depth;
* position error (mm) of the reported (depth-refined) tag poses: median, 95th percentile, max;
* normal error (deg, angle between the tag z axes): median, p95; full rotation error (deg);
* the same for **PnP alone** (``solvePnP`` IPPE-square on the same corners, ``details["pnp_pose"]``);
* the time per frame (all tags: grey conversion, detection, PnP, depth refinement, frame change),
  median over repeated calls on ``--timing-frames`` frames.

Writes ``tools/results/perception.md`` and ``perception.json``.
Usage: ``python tools/bench_perception.py [--num-configs 100] [--refinements SUBPIX APRILTAG NONE]``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import zlib  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import hydra.utils  # noqa: E402
import numpy as np  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from lfud.files import write_report  # noqa: E402
from lfud.geometry import quaternion_angle  # noqa: E402
from lfud.plugins.tasks.whiteboard_survey.sensing import SensorNoise  # noqa: E402

#: The task (conf/task/whiteboard_survey.yaml): its objects, its tag table (given to perception), its configurations.
TASK = hydra.utils.instantiate(OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "task" / "whiteboard_survey.yaml"))
OBJECT_NAMES = TASK.object_names

ROOT = Path(__file__).resolve().parents[1]


def normal_error_deg(q: np.ndarray, q_true: np.ndarray) -> float:
    """Angle (deg) between the z axes of two ``(4,)`` xyzw orientations."""
    z, z_true = Rotation.from_quat(q).apply([0, 0, 1]), Rotation.from_quat(q_true).apply([0, 0, 1])
    return float(np.degrees(np.arccos(np.clip(z @ z_true, -1.0, 1.0))))


def pose_errors(pose: np.ndarray, truth: np.ndarray) -> tuple[float, float, float]:
    """``(position mm, normal deg, rotation deg)`` errors of a ``(7,)`` pose."""
    return (float(np.linalg.norm(pose[:3] - truth[:3]) * 1000), normal_error_deg(pose[3:], truth[3:]),
            float(np.degrees(quaternion_angle(pose[3:], truth[3:]))))


def summary(values: list[float]) -> dict[str, float]:
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return {"n": 0}
    return {"n": int(v.size), "median": float(np.median(v)), "p95": float(np.percentile(v, 95)), "max": float(v.max()),
            "mean": float(v.mean())}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--num-configs", type=int, default=100)
    parser.add_argument("--seed-start", type=int, default=0)
    parser.add_argument("--refinements", nargs="+", default=["SUBPIX", "APRILTAG", "NONE"])
    parser.add_argument("--timing-frames", type=int, default=10, help="frames (evenly spread) timed per method")
    parser.add_argument("--timing-repeats", type=int, default=10, help="perceive calls per timed frame")
    parser.add_argument("--variant", action="append", default=None, metavar="LABEL|KEY=VALUE|...",
                        help="a variant of the configured perception measured on both sensors (repeatable); default: "
                             "OpenCV's default detector parameters, and without the 3 px threshold window")
    parser.add_argument("--no-variants", action="store_true", help="measure only the --refinements rows")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                        help="overrides of conf/perception/aruco.yaml, e.g. detector_parameters.adaptiveThreshWinSizeMin=23")
    parser.add_argument("--output-dir", type=Path, default=ROOT / "tools" / "results")
    parser.add_argument("--name", default="perception", help="output file stem")
    args = parser.parse_args(argv)

    robot_cfg = OmegaConf.load(ROOT / "conf" / "robot" / "mujoco.yaml")
    noise_cfg = robot_cfg.sensor_noise
    # Render perfect frames and add the configured sensor noise here, exactly as the backend would
    # (same SensorNoise, same per-configuration stream; tests/test_perception.py checks the
    # equality), so both sensors are measured on one render per configuration.
    robot_cfg.sensor_noise = None
    backend = hydra.utils.instantiate(robot_cfg, task=TASK)
    # the task's tag table filled in where the config leaves it to the app (tags: ???), as lfud-run does
    perception_cfg = OmegaConf.merge(OmegaConf.load(ROOT / "conf" / "perception" / "aruco.yaml"), {"tags": TASK.tags},
                                     OmegaConf.from_dotlist(args.set))
    configured = str(perception_cfg.corner_refinement)
    conditions: dict[str, tuple[object, str]] = {}  # label -> (perception, "noisy" | "perfect")
    for method in args.refinements:
        cfg = perception_cfg.copy()
        cfg.corner_refinement = method
        conditions[f"{method}{' (configured)' if method == configured else ''}"] = (hydra.utils.instantiate(cfg), "noisy")
    variants = args.variant if args.variant is not None else [
        "OpenCV's default detector parameters|detector_parameters=null",
        "threshold windows 13..23 px (no 3 px)|detector_parameters.adaptiveThreshWinSizeMin=13",
    ]
    if not args.no_variants:
        conditions[f"{configured} (configured), perfect sensing"] = (hydra.utils.instantiate(perception_cfg.copy()), "perfect")
        for spec in variants:
            label, *dotlist = spec.split("|")
            cfg = OmegaConf.merge(perception_cfg, OmegaConf.from_dotlist(dotlist))
            for sensing in ("noisy", "perfect"):
                suffix = ", perfect sensing" if sensing == "perfect" else ""
                conditions[f"{configured}, {label}{suffix}"] = (hydra.utils.instantiate(cfg), sensing)

    seeds = list(range(args.seed_start, args.seed_start + args.num_configs))
    timed = set(np.linspace(0, len(seeds) - 1, min(args.timing_frames, len(seeds))).round().astype(int).tolist())
    errors = {c: {k: [] for k in ("pos", "normal", "rot", "pnp_pos", "pnp_normal", "pnp_rot")} for c in conditions}
    per_object = {c: {o: [] for o in OBJECT_NAMES} for c in conditions}
    found = {c: 0 for c in conditions}
    refined = {c: 0 for c in conditions}
    times = {c: [] for c in conditions}
    missed: dict[str, list[str]] = {c: [] for c in conditions}
    render_s = []
    start = time.perf_counter()
    for k, seed in enumerate(seeds):
        config = TASK.sample_configuration(seed)
        backend.reset(config)
        t0 = time.perf_counter()
        frames = {"perfect": backend.camera_frame()}
        render_s.append(time.perf_counter() - t0)
        sensor = SensorNoise(**OmegaConf.to_container(noise_cfg))
        sensor.reset(key=zlib.crc32(config.name.encode()))
        frames["noisy"] = sensor.apply(frames["perfect"])
        truth = backend.object_poses()
        for label, (perception, sensing) in conditions.items():
            frame = frames[sensing]
            obs = perception.perceive(backend, frame)
            if k in timed:
                calls = []
                for _ in range(args.timing_repeats):
                    t0 = time.perf_counter()
                    perception.perceive(backend, frame)
                    calls.append(time.perf_counter() - t0)
                times[label].append(float(np.median(calls)))
            for name in OBJECT_NAMES:
                o = obs[name]
                if o.pose is None:
                    missed[label].append(f"{config.name}:{name}")
                    continue
                found[label] += 1
                e = errors[label]
                if o.method == "aruco_depth":
                    refined[label] += 1
                pos, nrm, rot = pose_errors(o.pose, truth[name])
                e["pos"].append(pos)
                e["normal"].append(nrm)
                e["rot"].append(rot)
                per_object[label][name].append(pos)
                pos, nrm, rot = pose_errors(o.details["pnp_pose"], truth[name])
                e["pnp_pos"].append(pos)
                e["pnp_normal"].append(nrm)
                e["pnp_rot"].append(rot)
        if (k + 1) % 20 == 0:
            print(f"{k + 1}/{len(seeds)} configurations ({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    backend.close()

    total = len(seeds) * len(OBJECT_NAMES)
    result = {
        "command": "python tools/bench_perception.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "num_configs": len(seeds), "seeds": [seeds[0], seeds[-1]], "sensor_noise": OmegaConf.to_container(noise_cfg),
        "perception": OmegaConf.to_container(perception_cfg),
        "machine": {"python": platform.python_version(), "opencv": cv2.__version__, "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count(), "load_average_1min": os.getloadavg()[0]},
        "render_s_median": float(np.median(render_s)), "conditions": {},
    }
    for label, (_, sensing) in conditions.items():
        e = errors[label]
        result["conditions"][label] = {
            "sensor": sensing, "detection_rate": found[label] / total, "depth_refined_share": refined[label] / max(found[label], 1),
            "missed": missed[label],
            "refined": {"position_mm": summary(e["pos"]), "normal_deg": summary(e["normal"]), "rotation_deg": summary(e["rot"])},
            "pnp": {"position_mm": summary(e["pnp_pos"]), "normal_deg": summary(e["pnp_normal"]), "rotation_deg": summary(e["pnp_rot"])},
            "position_mm_by_object": {o: summary(v) for o, v in per_object[label].items()},
            "time_per_frame_ms": {"median": 1000 * float(np.median(times[label])), "min": 1000 * float(np.min(times[label])),
                                  "max_of_medians": 1000 * float(np.max(times[label])),
                                  "frames": len(times[label]), "repeats": args.timing_repeats},
        }
    markdown = to_markdown(result)
    write_report(args.output_dir / args.name, markdown, result)
    print(markdown)
    return result


def timing(method_result: dict) -> str:
    t = method_result["time_per_frame_ms"]
    return f"{t['median']:.1f} ({t['min']:.1f})"


def to_markdown(result: dict) -> str:
    m = result["machine"]
    lines = [
        "# Perception benchmark: ArUco + depth-plane refinement vs PnP alone",
        "",
        (f"`{result['command']}` — {result['num_configs']} random configurations (`sample_configuration` seeds "
         f"{result['seeds'][0]}–{result['seeds'][1]}), 4 tags each, head camera 640×480 (fx = fy = 525 px), tags at ~0.8–1.1 m."),
        f"Sensor (rows not marked *perfect sensing*): `conf/robot/mujoco.yaml` `sensor_noise` = `{json.dumps(result['sensor_noise'])}`.",
        f"Perception: `conf/perception/aruco.yaml` = `{json.dumps(result['perception'])}`; rows change only what they name.",
        (f"Machine: {m['processor']}, {m['cpus']} CPUs (shared; 1-min load average at the end {m['load_average_1min']:.1f}), "
         f"Python {m['python']}, OpenCV {m['opencv']}. Render (not included in the times) {1000 * result['render_s_median']:.0f} ms/frame."),
        "",
        ("Time per frame: median over the timed frames of the median of repeated `perceive` calls; in brackets the "
         "fastest frame's median (least disturbed by the other jobs on the machine)."),
        "",
        ("Errors against the simulator's true tag poses (torso frame). *Refined* = what `perception=aruco` reports "
         "(`aruco_depth`; `aruco_pnp` where depth refinement was impossible); *PnP* = `solvePnP` IPPE-square alone on the same corners."),
        "",
        ("| condition | detected | depth-refined | position mm median / p95 / max | normal ° median / p95 | rotation ° median / p95 "
         "| PnP position mm median / p95 / max | PnP normal ° median / p95 | PnP rotation ° median / p95 | time / frame ms median (fastest frame) |"),
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for method, r in result["conditions"].items():
        ref, pnp = r["refined"], r["pnp"]
        if ref["position_mm"]["n"] == 0:
            lines.append(f"| {method} | {100 * r['detection_rate']:.1f} % | – | – | – | – | – | – | – | {timing(r)} |")
            continue
        fmt3 = lambda s: f"{s['median']:.2f} / {s['p95']:.2f} / {s['max']:.2f}"  # noqa: E731
        fmt2 = lambda s: f"{s['median']:.2f} / {s['p95']:.2f}"  # noqa: E731
        lines.append(
            f"| {method} | {100 * r['detection_rate']:.1f} % | {100 * r['depth_refined_share']:.1f} % | {fmt3(ref['position_mm'])} | "
            f"{fmt2(ref['normal_deg'])} | {fmt2(ref['rotation_deg'])} | {fmt3(pnp['position_mm'])} | {fmt2(pnp['normal_deg'])} | "
            f"{fmt2(pnp['rotation_deg'])} | {timing(r)} |")
    lines += ["", "Refined position error by object (mm, median / p95):", "",
              "| condition | " + " | ".join(OBJECT_NAMES) + " |", "|---|" + "---|" * len(OBJECT_NAMES)]
    for method, r in result["conditions"].items():
        cells = []
        for o in OBJECT_NAMES:
            s = r["position_mm_by_object"][o]
            cells.append("–" if s["n"] == 0 else f"{s['median']:.2f} / {s['p95']:.2f}")
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    missed = {m: r["missed"] for m, r in result["conditions"].items() if r["missed"]}
    if missed:
        lines += ["", "Missed tags: " + "; ".join(f"{m}: {', '.join(v[:10])}{' …' if len(v) > 10 else ''}" for m, v in missed.items())]
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    main()

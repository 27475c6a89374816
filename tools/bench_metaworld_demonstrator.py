"""Measure the MetaWorld demonstrator: expert success rate, demonstration durations, variability; execute() speed.

Per task: ``--seeds`` demonstrations from ``MetaWorldTask.demonstration_plan(0)`` (each in its own
configuration), with the demonstrator settings of ``conf/task/metaworld.yaml`` unless overridden. Success
rate (a failure is :class:`lfud.task.DemonstrationFailed`), duration median and range (s), first-success
step. Variability: ``--same-config`` demonstrations in one configuration with different demonstrator seeds,
their durations and the mean distance (m) between their tool paths resampled to a common length. Speed:
``execute()`` of the first demonstration's own ``action`` on its configuration (env steps per second, one
core), and whether that replay succeeds and reproduces the tool path. ``--tracking``: how well three ways of
turning a tool target into MetaWorld's mocap action track a still target 7 cm away and a 15 cm minimum-jerk
move in 1.5 s (pick-place-v3, gripper open): the mocap put at the target, the hand error fed back
(``(target - hand) / action_scale``), and the backend's ``execute`` (mocap at target + filtered offset).

    PYTHONPATH=$PWD MUJOCO_GL=egl python tools/bench_metaworld_demonstrator.py --seeds 20 \\
        --tasks pick-place-v3 assembly-v3 bin-picking-v3 hammer-v3 --out /tmp/mw_demo.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import yaml

from lfud.plugins.robots.metaworld_backend import MetaWorldBackend
from lfud.plugins.tasks.metaworld import ExpertDemonstrator, MetaWorldTask
from lfud.task import DemonstrationFailed, DemonstrationRequest

ROOT = Path(__file__).resolve().parents[1]


def resample(path: np.ndarray, n: int = 100) -> np.ndarray:
    """``(n, 3)``: ``path`` ``(T, 3)`` linearly resampled in normalised time."""
    s = np.linspace(0.0, 1.0, len(path))
    t = np.linspace(0.0, 1.0, n)
    return np.column_stack([np.interp(t, s, path[:, i]) for i in range(path.shape[1])])


def run_task(name: str, settings: dict, seeds: int, same_config: int) -> dict:
    task = MetaWorldTask(name, demonstrator=settings)
    backend = MetaWorldBackend(task)
    demonstrator = ExpertDemonstrator(name, task.demonstrator)
    plan = task.demonstration_plan(0)
    durations, first_steps, failures, records, paces = [], [], [], [], {}
    t0 = time.perf_counter()
    steps = 0
    for _ in range(seeds):
        request = next(plan)
        try:
            record = demonstrator.run(backend, request)  # what task.demonstrate() records, with the demonstrator's facts
        except DemonstrationFailed:
            failures.append(request.config.seed)
            continue
        records.append((request, record))
        n = len(record["gripper"])
        durations.append((n - 1) / backend.control_rate_hz)
        first_steps.append(record["first_success_step"])
        paces[record["pace"]] = paces.get(record["pace"], 0) + 1
        steps += n
    wall = time.perf_counter() - t0

    # variability in one configuration: different demonstrator seeds
    config = records[0][0].config if records else task.sample_configuration(0)
    paths, same_durations, same_ok = [], [], 0
    for j in range(same_config):
        try:
            demo = task.demonstrate(backend, DemonstrationRequest(config=config, seed=7_000 + j))
        except DemonstrationFailed:
            continue
        same_ok += 1
        paths.append(resample(demo.ee_pose[:, :3]))
        same_durations.append(demo.duration)
    pair = [float(np.mean(np.linalg.norm(a - b, axis=1))) for i, a in enumerate(paths) for b in paths[i + 1:]]

    # execute() speed, and replay of a demonstration's own commanded targets on its configuration
    replay = {}
    if records:
        request, record = records[0]
        backend.reset(request.config)
        t = time.perf_counter()
        log = backend.execute(record["action"])
        elapsed = time.perf_counter() - t
        replay = {"steps": log.num_steps, "steps_per_s": log.num_steps / elapsed,
                  "success": task.check_success(log, request.config).success,
                  "max_tool_deviation_m": float(np.max(np.linalg.norm(log.tool_poses[:, :3] - record["ee_pose"][:, :3], axis=1))),
                  "mean_tracking_error_m": float(np.mean(log.tracking_error))}
    backend.close()
    return {
        "task": name, "demonstrations": seeds, "successes": len(records), "failed_config_seeds": failures,
        "paces": paces, "first_success_step_median": float(np.median(first_steps)) if first_steps else None,
        "duration_s": {"median": float(np.median(durations)), "min": float(np.min(durations)),
                       "max": float(np.max(durations))} if durations else None,
        "demonstrate_steps_per_s": steps / wall if wall else None,
        "same_config": {"successes": same_ok, "of": same_config, "durations_s": [round(d, 2) for d in same_durations],
                        "mean_pairwise_path_distance_m": float(np.mean(pair)) if pair else None,
                        "min_pairwise_path_distance_m": float(np.min(pair)) if pair else None},
        "replay_own_action": replay,
    }


def tracking_comparison(name: str = "pick-place-v3", seed: int = 0) -> dict:
    """Tool position error (mm) of three controllers on a still target and on a minimum-jerk move (see the docstring)."""
    task = MetaWorldTask(name)
    backend = MetaWorldBackend(task)
    env, config = backend.env, task.sample_configuration(seed)
    backend.reset(config)
    start = backend.tool_pose()
    s = np.linspace(0.0, 1.0, 120)
    shape = s**3 * (10 - 15 * s + 6 * s**2)
    move = np.vstack([start[:3] + np.outer(shape, [0.10, 0.08, -0.10]), np.tile(start[:3] + [0.10, 0.08, -0.10], (80, 1))])
    still = np.tile(start[:3] + [0.05, 0.03, -0.04], (120, 1))
    out = {}
    for path_name, path in (("still", still), ("move", move)):
        for method in ("mocap_at_target", "hand_error_feedback", "execute"):
            backend.reset(config)
            if method == "execute":
                traj = np.column_stack([path, np.tile(start[3:], (len(path), 1)), np.ones(len(path))])
                err = backend.execute(traj).tracking_error
            else:
                err = []
                for target in backend.to_world(path):
                    hand, mocap = env.data.body("hand").xpos.copy(), env.data.mocap_pos[0].copy()
                    delta = (target - mocap) if method == "mocap_at_target" else (target - hand)
                    backend.step(np.concatenate([np.clip(delta / env.action_scale, -1, 1), [-1.0]]))
                    err.append(np.linalg.norm(env.data.body("hand").xpos - target))
                err = np.asarray(err)
            moving = err[:120] if path_name == "move" else err[40:]
            out[f"{path_name}/{method}"] = {"final_mm": 1e3 * float(err[-1]), "mean_mm": 1e3 * float(np.mean(moving)),
                                           "max_mm": 1e3 * float(np.max(moving))}
    backend.close()
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", nargs="*", default=["pick-place-v3", "assembly-v3", "bin-picking-v3", "hammer-v3"])
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--same-config", type=int, default=5)
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=YAML", help="demonstrator setting overrides, e.g. speed=[0.3,0.6]")
    p.add_argument("--tracking", action="store_true", help="also compare tool-target controllers (see the docstring)")
    p.add_argument("--out", default=None)
    a = p.parse_args()
    settings = yaml.safe_load((ROOT / "conf" / "task" / "metaworld.yaml").read_text())["demonstrator"]
    for item in a.set:
        key, value = item.split("=", 1)
        settings[key] = yaml.safe_load(value)
    print("settings", settings, flush=True)
    results = {"settings": settings, "tasks": []}
    if a.tracking:
        results["tracking"] = tracking_comparison()
        for key, value in results["tracking"].items():
            print(f"tracking {key:32s} final {value['final_mm']:6.2f} mm, mean {value['mean_mm']:6.2f} mm, max {value['max_mm']:6.2f} mm "
                  "(move: over the move; still: after 0.5 s)", flush=True)
    for name in a.tasks:
        t = time.perf_counter()
        r = run_task(name, settings, a.seeds, a.same_config)
        r["wall_s"] = time.perf_counter() - t
        results["tasks"].append(r)
        d, sc, rp = r["duration_s"] or {}, r["same_config"], r["replay_own_action"]
        print(f"{name:24s} {r['successes']:2d}/{r['demonstrations']} pace {r['paces']} duration median {d.get('median', float('nan')):.2f} s "
              f"[{d.get('min', float('nan')):.2f}, {d.get('max', float('nan')):.2f}] fails {r['failed_config_seeds']} | "
              f"same config {sc['successes']}/{sc['of']} durations {sc['durations_s']} path dist mean "
              f"{(sc['mean_pairwise_path_distance_m'] or float('nan')) * 1e3:.1f} mm min {(sc['min_pairwise_path_distance_m'] or float('nan')) * 1e3:.1f} mm | "
              f"execute {rp.get('steps_per_s', float('nan')):.0f} steps/s, replay of own action success {rp.get('success')} "
              f"max dev {rp.get('max_tool_deviation_m', float('nan')) * 1e3:.3f} mm | {r['wall_s']:.0f} s", flush=True)
    if a.out:
        Path(a.out).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()

"""Benchmark of the MuJoCo whiteboard-survey simulation; prints a markdown table.

Measures: physics throughput of :meth:`MujocoBackend.execute` (control steps/s and physics
steps/s, including the controller, contact scan and grasp logic), head-camera render time per
frame (RGB, and RGB + depth), scene build time, and the wall time to record the seven default
demonstrations (plan + IK + execution + the first camera frame of each).

Usage: ``python tools/bench_simulation.py [--repeats 3]`` (best of ``repeats`` where it applies).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # this script imports mujoco before lfud (which sets it too)
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import mujoco  # noqa: E402

from lfud.plugins.robots.mujoco_backend import MujocoBackend  # noqa: E402
from lfud.plugins.tasks.whiteboard_survey import WhiteboardSurvey  # noqa: E402
from lfud.task import DemonstrationRequest  # noqa: E402


def best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    task = WhiteboardSurvey()
    config = task.named_configurations()["config_a"]
    rows: list[tuple[str, str]] = []

    backend = MujocoBackend(task=task)
    rows.append(("scene build + reset (s)", f"{best_of(lambda: backend.reset(config), args.repeats):.3f}"))

    # Execution throughput on a real demonstration trajectory (with pen contacts and a grasp).
    demo = task.demonstrate(backend, DemonstrationRequest(config, 0))
    steps = demo.num_steps
    substeps = int(round(1 / (backend.control_rate_hz * backend.physics_timestep)))

    def replay():
        backend.reset(config)
        log = backend.execute(demo.state)
        assert task.check_success(log, config).success

    t_exec = best_of(replay, args.repeats) - best_of(lambda: backend.reset(config), 1)
    rows.append((f"execute: control steps/s (100 Hz, {substeps} physics steps each)", f"{steps / t_exec:.0f}"))
    rows.append(("execute: physics steps/s (incl. controller, contacts, grasp)", f"{steps * substeps / t_exec:.0f}"))
    rows.append(("execute: real-time factor", f"{demo.duration / t_exec:.1f}x"))

    data = backend.data
    raw = best_of(lambda: [mujoco.mj_step(backend.model, data) for _ in range(1000)], args.repeats)
    rows.append(("bare mj_step/s (same model, no controller)", f"{1000 / raw:.0f}"))

    backend.reset(config)
    backend.camera_frame()  # renderer construction, not timed below
    backend.render_depth = False
    t_rgb = best_of(backend.camera_frame, max(args.repeats, 5))
    backend.render_depth = True
    t_rgbd = best_of(backend.camera_frame, max(args.repeats, 5))
    rows.append((f"render head camera {backend.width}x{backend.height} RGB (ms)", f"{1000 * t_rgb:.1f}"))
    rows.append((f"render head camera {backend.width}x{backend.height} RGB + depth (ms)", f"{1000 * t_rgbd:.1f}"))

    t0 = time.perf_counter()
    plan = task.demonstration_plan(0)
    demos = [task.demonstrate(backend, request) for request in plan]
    t_demos = time.perf_counter() - t0
    total_s = sum(d.duration for d in demos)
    rows.append(("record the 7 default demonstrations (s, wall)", f"{t_demos:.1f}"))
    rows.append(("  per demonstration (s, wall)", f"{t_demos / len(demos):.2f}"))
    rows.append(("  demonstrated time (s, sum of 7)", f"{total_s:.1f}"))
    rows.append(("  demonstration lengths (s)", ", ".join(f"{d.duration:.1f}" for d in demos)))
    backend.close()

    print(f"Simulation benchmark — {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"mujoco {mujoco.__version__}, MUJOCO_GL={os.environ['MUJOCO_GL']}, best of {args.repeats}\n")
    print("| measure | value |\n|---|---|")
    for name, value in rows:
        print(f"| {name} | {value} |")


if __name__ == "__main__":
    main()

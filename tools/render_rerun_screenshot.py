"""Screenshot of the rerun viewer showing an lfud recording (the README's docs/images/rerun_viewer.png).

    .venv/bin/python tools/render_rerun_screenshot.py                       # learn (short sampler) + replay, record, render
    .venv/bin/python tools/render_rerun_screenshot.py --rrd outputs/.../lfud.rrd   # render an existing recording
    .venv/bin/python tools/render_rerun_screenshot.py --contents-only       # no rendering: the recording's entity table

Without ``--rrd`` the recording is made here: the embedded dataset is learned with a short
BP-AR-HMM run (``--chains``, ``--iterations``), everything is logged with
:class:`lfud.viz.RerunVisualizer` (series coloured by skill, 3-D paths and frames, cameras,
sampler traces), and with ``--replay`` one replay trial in the MuJoCo simulation adds its plans
and executed tool path.

Rendering uses rerun's own viewer, headless (``rerun.experimental.ViewerClient.spawn(headless=True)``),
which needs a Vulkan adapter; on a machine without a GPU install Mesa's software rasteriser
(Debian: ``apt-get install mesa-vulkan-drivers``, "lavapipe"). The viewer is given time to load
and paint, then asked for a screenshot. If rendering fails, the tool says so and writes the
recording's contents (rows per entity) to ``--contents`` instead.
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

REPO = Path(__file__).resolve().parents[1]


def make_recording(path: Path, chains: int, iterations: int, seed: int, replay: bool) -> None:
    """Learn on the embedded dataset and record it (plus one replay trial with ``replay``)."""
    from hydra import compose, initialize_config_dir

    import lfud.apps.common  # noqa: F401  (registers the lfud_path resolver)
    from lfud.pipeline import build_task, learn
    from lfud.viz import RerunVisualizer

    overrides = [f"segmenter.num_chains={chains}", f"segmenter.num_iterations={iterations}", "segmenter.n_jobs=1",
                 "segmenter.progress=false", f"seed={seed}"]
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(config_name="run" if replay else "learn", overrides=overrides)
    t0 = time.perf_counter()
    learned = learn(cfg)
    print(f"learned in {time.perf_counter() - t0:.1f} s: {learned.segmentation.num_labels} labels, {learned.assignment.num_skills} skills")
    with RerunVisualizer(path, application_id="lfud", recording_id="lfud_example") as viz:
        task = build_task(cfg) if "task" in cfg else None  # the tags' sizes in the camera images (lfud-learn has no task)
        viz.log_demonstrations(learned.demos, learned.preprocessed, learned.segmentation, learned.assignment, task=task)
        viz.log_sampler_traces(learned.segmentation)
        if replay:
            replay_one_trial(viz, cfg, learned)
    print(f"recording written to {path} ({path.stat().st_size / 1e6:.1f} MB)")


def replay_one_trial(viz, cfg, learned) -> None:
    """One replay trial in the simulation, its plans and execution logged."""
    from hydra.utils import instantiate

    from lfud.perception import observed_poses
    from lfud.pipeline import build_task, perception_config, robot_factory
    from lfud.replay import Replayer
    from lfud.skills import build_library

    library = build_library(learned.demos, learned.preprocessed, learned.segmentation, learned.assignment, lambda: instantiate(cfg.policy))
    task = build_task(cfg)  # the run's task (the whiteboard survey): its configurations, tags and drawings
    replayer = Replayer(library, task=task)
    config = task.named_configurations()["config_b"]
    backend = robot_factory(cfg, task)()
    try:
        backend.reset(config)
        frame = backend.camera_frame()
        observations = instantiate(perception_config(cfg, task)).perceive(backend, frame)
        viz.log_camera(frame, observations, name="replay_config_b", task=task)
        observed = observed_poses(observations)
        choice = replayer.choose_demo(observed)
        if choice.demo is None:
            print(f"replay: no demonstration qualifies ({choice.excluded}); no replay logged")
            return
        q0, g0 = backend.joint_state()
        plan = replayer.plan_task(choice.demo, observed, q0, gripper_start=g0)
        viz.log_plans(plan.plans, library.replayed_segments(choice.demo), trial="config_b")
        if not plan.ok:
            print(f"replay: planning failed ({plan.reason}); plans logged, nothing executed")
            return
        trajectory, _ = replayer.joint_trajectory(plan, backend.control_rate_hz)
        execution = backend.execute(trajectory, rate_hz=backend.control_rate_hz)
        viz.log_execution(execution, trial="config_b", config=config, task=task)
        print(f"replay: demo {choice.demo}, {execution.num_steps} control steps, {task.execution_summary(execution)['contacts']} pen contacts")
    finally:
        backend.close()


def contents_table(path: Path) -> str:
    """Rows per entity (static and temporal) and timelines, one line per entity."""
    from rerun.chunk import RrdReader

    rows: dict[str, dict] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        entry = rows.setdefault(chunk.entity_path, {"static": 0, "temporal": 0, "timelines": set()})
        entry["static" if chunk.is_static else "temporal"] += chunk.num_rows
        entry["timelines"].update(chunk.timeline_names)
    lines = [f"{'entity':<44} {'static':>6} {'rows':>7}  timelines", "-" * 80]
    for entity in sorted(rows):
        e = rows[entity]
        lines.append(f"{entity:<44} {e['static']:>6} {e['temporal']:>7}  {', '.join(sorted(e['timelines']))}")
    return "\n".join(lines)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def render(path: Path, out: Path, settle: float, timeout: float) -> None:
    """Open ``path`` in a headless rerun viewer and save a screenshot to ``out``."""
    from rerun.experimental import ViewerClient

    executable = Path(sys.executable).with_name("rerun")
    viewer = ViewerClient.spawn(headless=True, port=_free_port(), hide_welcome_screen=True,
                                executable_path=str(executable) if executable.exists() else None)
    try:
        viewer.open(str(path.resolve()))
        deadline = time.monotonic() + timeout
        while True:  # until the recording is loaded (recordings present, nothing loading)
            state = viewer.get_state()
            if state.recordings and not state.loading:
                break
            if time.monotonic() > deadline:
                raise TimeoutError(f"the viewer did not load {path} within {timeout:.0f} s (still loading: {state.loading})")
            time.sleep(0.5)
        time.sleep(settle)  # chunks are fetched on demand and notifications fade: let it paint
        out.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory() as tmp:
            shot = Path(tmp) / "shot.png"
            viewer.save_screenshot(str(shot))
            shutil.copyfile(shot, out)
    finally:
        viewer.quit()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rrd", type=Path, help="an existing recording to render (default: make one)")
    parser.add_argument("--save-rrd", type=Path, help="where to keep the recording made here (default: a temporary file)")
    parser.add_argument("--out", type=Path, default=REPO / "docs/images/rerun_viewer.png")
    parser.add_argument("--contents", type=Path, default=REPO / "docs/images/rerun_contents.txt",
                        help="written when rendering fails, or with --contents-only")
    parser.add_argument("--contents-only", action="store_true", help="do not render; write the contents table")
    parser.add_argument("--chains", type=int, default=2)
    parser.add_argument("--iterations", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--replay", action=argparse.BooleanOptionalAction, default=True, help="also replay one trial in simulation")
    parser.add_argument("--settle", type=float, default=12.0, help="seconds the viewer paints before the screenshot")
    parser.add_argument("--timeout", type=float, default=120.0)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        path = args.rrd
        if path is None:
            path = args.save_rrd or Path(tmp) / "lfud_example.rrd"
            make_recording(path, args.chains, args.iterations, args.seed, args.replay)
        table = contents_table(path)
        print(table)
        if args.contents_only:
            args.contents.parent.mkdir(parents=True, exist_ok=True)
            args.contents.write_text(table + "\n")
            print(f"contents written to {args.contents}")
            return
        try:
            render(path, args.out, args.settle, args.timeout)
        except Exception as e:  # no graphics adapter, viewer crash, timeout: fall back to the table
            args.contents.parent.mkdir(parents=True, exist_ok=True)
            args.contents.write_text(table + "\n")
            print(f"could not render the viewer ({type(e).__name__}: {e}); contents written to {args.contents}", file=sys.stderr)
            sys.exit(1)
        print(f"screenshot written to {args.out}")


if __name__ == "__main__":
    main()

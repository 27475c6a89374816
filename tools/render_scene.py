"""Figures of the simulated whiteboard-survey task.

Writes into ``--out`` (default ``docs/images/``):

* ``scene_head_camera.png`` — the head RGB-D camera's view of a configuration at the start,
  with the detected ArUco tags outlined;
* ``scene_head_camera_after.png`` — the same view after a demonstration (the X in ink);
* ``scene_third_person.png`` — a third-person view of the robot drawing;
* ``demo_trajectory.png`` — one demonstration's 8-D trajectory (tool position, quaternion
  x y z w, gripper) against time, true phases shaded. The tool pose is MuJoCo's own
  ``l_gripper_tool_frame`` pose as recorded by the backend (no lfud.kinematics involved).

Usage: ``python tools/render_scene.py [--out DIR] [--config config_a] [--seed 0] [--twitch]``
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # this script imports mujoco before lfud (which sets it too)
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from lfud.geometry import make_quaternions_continuous  # noqa: E402
from lfud.plugins.robots.mujoco_backend import MujocoBackend  # noqa: E402
from lfud.plugins.tasks.whiteboard_survey import WhiteboardSurvey  # noqa: E402
from lfud.plugins.tasks.whiteboard_survey.demonstrator import PHASE_NAMES  # noqa: E402
from lfud.task import DemonstrationRequest  # noqa: E402

TASK = WhiteboardSurvey()

_PHASE_COLOURS = {
    "twitch": "#9e9e9e", "reach": "#64b5f6", "grasp": "#ffb74d", "lift": "#81c784", "move_to_box": "#ba68c8",
    "draw": "#e57373", "retract": "#4db6ac", "lift_overhead": "#fff176",
}


def annotate_tags(rgb: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """Outline the ArUco tags cv2 finds in ``rgb`` ``(H, W, 3)``; returns the image and the ids."""
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), cv2.aruco.DetectorParameters())
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    corners, ids, _ = detector.detectMarkers(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
    if ids is not None:
        cv2.aruco.drawDetectedMarkers(bgr, corners, ids)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), ([] if ids is None else sorted(ids.ravel().tolist()))


def plot_trajectory(demo, path: Path) -> None:
    """Save the 8-D trajectory of ``demo`` with its true phases shaded."""
    t = demo.timestamps
    quat = make_quaternions_continuous(demo.ee_pose[:, 3:])
    rows = [("tool position (m)", demo.ee_pose[:, :3], ["x", "y", "z"]),
            ("tool quaternion", quat, ["qx", "qy", "qz", "qw"]),
            ("gripper opening", demo.gripper[:, None], ["gripper"])]
    fig, axes = plt.subplots(3, 1, figsize=(11, 7.5), sharex=True, gridspec_kw={"height_ratios": [3, 3, 1.4]})
    phases = demo.true_phase
    cuts = np.concatenate([[0], np.flatnonzero(np.diff(phases)) + 1, [len(phases)]])
    for ax, (title, values, names) in zip(axes, rows):
        for a, b in zip(cuts[:-1], cuts[1:]):
            ax.axvspan(t[a], t[min(b, len(t) - 1)], color=_PHASE_COLOURS[PHASE_NAMES[phases[a]]], alpha=0.35, lw=0)
        for i, name in enumerate(names):
            ax.plot(t, values[:, i], lw=1.4, label=name)
        ax.set_ylabel(title)
        ax.legend(loc="upper right", ncol=len(names), fontsize=8)
        ax.grid(alpha=0.3)
    for a, b in zip(cuts[:-1], cuts[1:]):
        axes[0].text((t[a] + t[min(b, len(t) - 1)]) / 2, 1.02, PHASE_NAMES[phases[a]], transform=axes[0].get_xaxis_transform(),
                     ha="center", va="bottom", fontsize=8, rotation=0)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"Demonstration in {demo.config_name}: tool pose (torso frame) and gripper, true phases shaded", y=0.995)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("docs/images"))
    parser.add_argument("--config", default="config_a", choices=sorted(TASK.named_configurations()))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--twitch", action="store_true", help="begin the demonstration with the shoulder twitch")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    config = TASK.named_configurations()[args.config]

    backend = MujocoBackend(task=TASK)
    backend.reset(config)
    rgb, ids = annotate_tags(backend.camera_frame().rgb)
    cv2.imwrite(str(args.out / "scene_head_camera.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    print(f"head camera: tags detected {ids}")

    demo = TASK.demonstrate(backend, DemonstrationRequest(config, args.seed, {"twitch": args.twitch}))
    plan_phase = demo.true_phase
    # Third-person view mid-draw: replay the recording up to the middle of the second stroke.
    draw_steps = np.flatnonzero(plan_phase == PHASE_NAMES.index("draw"))
    backend.reset(config)
    backend.execute(demo.state[: draw_steps[int(0.8 * len(draw_steps))]])
    camera = mujoco.MjvCamera()
    camera.lookat[:] = [0.45, 0.25, 0.9]
    camera.distance, camera.azimuth, camera.elevation = 1.45, 210.0, -32.0
    cv2.imwrite(str(args.out / "scene_third_person.png"), cv2.cvtColor(backend.render_view(camera, 640, 480), cv2.COLOR_RGB2BGR))
    backend.execute(demo.state[draw_steps[int(0.8 * len(draw_steps))]:])
    after, _ = annotate_tags(backend.camera_frame().rgb)
    cv2.imwrite(str(args.out / "scene_head_camera_after.png"), cv2.cvtColor(after, cv2.COLOR_RGB2BGR))
    plot_trajectory(demo, args.out / "demo_trajectory.png")
    backend.close()
    print(f"wrote {sorted(p.name for p in args.out.glob('*.png'))} to {args.out}")


if __name__ == "__main__":
    main()

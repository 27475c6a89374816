"""The robot backend interface: what the pipeline needs from a robot, simulated or real.

A backend is reset to a task configuration, reports its joint state, executes joint-space
trajectories at its control rate (reporting what physically happened), and gives a head
camera frame. :meth:`RobotBackend.object_poses` is ground truth for evaluation only; a real
backend may raise ``NotImplementedError`` there.

Conventions: arm joints in :data:`ARM_JOINTS` order (rad), gripper opening in ``[0, 1]`` (0 closed,
1 open), poses ``(7,)`` ``(x, y, z, qx, qy, qz, qw)`` in the ``torso_lift_link`` frame, time in s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from lfud.task import TaskConfiguration

from lfud.pr2 import ARM_JOINTS, TOOL_FRAME  # noqa: E402,F401  (re-exported: the arm the backends drive)


@dataclass
class CameraFrame:
    """One RGB-D frame of the head camera.

    Attributes:
        rgb: ``(H, W, 3)`` uint8.
        depth: ``(H, W)`` float32 metric z-depth along the optical axis (m).
        intrinsics: ``(3, 3)`` pinhole matrix K (pixels), no distortion.
        pose: ``(7,)`` camera pose in the torso frame, OpenCV optical convention (z forward,
            x right, y down).
        time: simulation / robot time of the frame (s).
    """

    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: np.ndarray
    pose: np.ndarray
    time: float = 0.0

    def as_dict(self) -> dict[str, np.ndarray]:
        """The ``Demonstration.camera`` form: keys ``rgb``, ``depth``, ``intrinsics``, ``pose``."""
        return {"rgb": self.rgb, "depth": self.depth, "intrinsics": self.intrinsics, "pose": self.pose}


@dataclass
class ExecutionLog:
    """What happened while a trajectory was executed (one entry per control step).

    Attributes:
        rate_hz: control rate the trajectory was executed at (Hz).
        commanded: ``(N, 8)`` the commanded joint positions (rad) + gripper, as given.
        joint_positions: ``(N, 7)`` measured arm joint angles (rad) at the end of each step.
        gripper: ``(N,)`` measured gripper opening in ``[0, 1]``.
        tool_poses: ``(N, 7)`` measured tool-frame pose (torso frame).
        pen_contact_steps: ``(K,)`` int, steps at which the pen tip touched the board.
        pen_contact_points: ``(K, 3)`` contact positions on the board (m, torso frame).
        marker_attached: ``(N,)`` bool, the marker was held by the gripper at the end of the step.
        grasp_step: first step at which the marker was grasped, -1 if never.
        release_steps: steps at which a held marker was released.
        marker_lift_height: highest rise (m) of the marker above its resting pose in the holder.
        tracking_error: ``(N,)`` max absolute arm joint error (rad) commanded vs measured.
        events: ``(step, description)`` pairs in time order (grasp, release, contacts begin/end).
    """

    rate_hz: float
    commanded: np.ndarray
    joint_positions: np.ndarray
    gripper: np.ndarray
    tool_poses: np.ndarray
    pen_contact_steps: np.ndarray
    pen_contact_points: np.ndarray
    marker_attached: np.ndarray
    grasp_step: int = -1
    release_steps: list[int] = field(default_factory=list)
    marker_lift_height: float = 0.0
    tracking_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    events: list[tuple[int, str]] = field(default_factory=list)

    @property
    def num_steps(self) -> int:
        return int(self.commanded.shape[0])

    @property
    def max_tracking_error(self) -> float:
        """Largest arm joint tracking error over the run (rad)."""
        return float(self.tracking_error.max()) if self.tracking_error.size else 0.0


@runtime_checkable
class RobotBackend(Protocol):
    """A robot (simulated or real) the pipeline can record on and replay on."""

    #: Control rate (Hz) at which :meth:`execute` takes trajectory points.
    control_rate_hz: float

    def reset(self, config: TaskConfiguration) -> None:
        """Arrange the scene as ``config`` (simulation) or check it is (real robot) and move the
        robot to its start pose."""
        ...

    def joint_state(self) -> tuple[np.ndarray, float]:
        """``(q, gripper)``: ``(7,)`` arm joint angles (rad) and opening in ``[0, 1]``."""
        ...

    def execute(self, trajectory: np.ndarray, rate_hz: float | None = None) -> ExecutionLog:
        """Execute ``(N, 8)`` joint positions (rad) + gripper at ``rate_hz`` (default: the
        control rate) from the current state; return what happened."""
        ...

    def camera_frame(self) -> CameraFrame:
        """The current head RGB-D frame."""
        ...

    def object_poses(self) -> dict[str, np.ndarray]:
        """Ground-truth ``(7,)`` tag pose of every object in :data:`lfud.task.OBJECT_NAMES`
        (evaluation only)."""
        ...

    def close(self) -> None:
        """Release resources (renderers, connections)."""
        ...

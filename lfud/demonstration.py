"""The project's in-memory demonstration type.

A :class:`Demonstration` is one episode: what the robot did (joint positions, gripper), what
it saw at the start (object poses), and evaluation-only ground truth that learning must never
read (true phase labels, true object poses). The same type comes out of the simulator's
demonstrator, the conversion tools and :func:`lfud.dataset.load_demonstrations`.

Conventions: positions in metres, angles in radians, quaternions ``(x, y, z, w)``, every pose a
7-vector ``(x, y, z, qx, qy, qz, qw)`` expressed in the robot's base frame
(:attr:`lfud.robot.RobotDescription.base_link`), time in seconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np


def first_non_finite(values: np.ndarray, names: Sequence[str] | None = None) -> tuple[int, str] | None:
    """Where one episode's ``(T, ...)`` float ``values`` first hold a NaN or an infinity; None if nowhere.

    Returns ``(frame, what)``: the row, and ``"element '<name>' is nan (expected a finite number)"``
    (``names``: of a row's elements; ``element <k>`` without them; no element for ``(T,)`` values),
    followed by `` (<n> non-finite values in the episode)`` when there are several. The callers add
    the file, episode and field (:func:`lfud.dataset.load_demonstrations`, :meth:`lfud.preprocess.Preprocessor.transform`).
    """
    values = np.asarray(values)
    flat = values.reshape(len(values), -1)
    bad = np.argwhere(~np.isfinite(flat))
    if bad.size == 0:
        return None
    row, element = (int(i) for i in bad[0])
    if names is not None and len(names) == flat.shape[1]:
        label = f"element '{names[element]}' "
    else:
        label = "" if values.ndim == 1 else f"element {element} "
    count = f" ({len(bad)} non-finite values in the episode)" if len(bad) > 1 else ""
    return row, f"{label}is {flat[row, element]} (expected a finite number){count}"


@dataclass
class Demonstration:
    """One demonstration (one LeRobot episode).

    Attributes:
        joint_positions: ``(T, J)`` arm joint angles (rad), in ``joint_names`` order.
        gripper: ``(T,)`` gripper opening in ``[0, 1]`` (0 closed, 1 open).
        fps: sampling rate of the arrays (Hz).
        object_poses: perceived pose ``(7,)`` of every tagged object at the episode start, by object name.
        ee_pose: ``(T, 7)`` tool pose from forward kinematics, or ``None`` (then computed on demand).
        action: ``(T, C)`` the commands as the robot took them (joint positions + gripper for a joint-controlled
            robot, tool pose + gripper for an end-effector-controlled one), or ``None`` (then taken equal to the state).
        task: the natural-language task string.
        config_name: name of the task configuration the episode was recorded in ("" if unknown).
        episode_index: index of the episode in its dataset (-1 if not from a dataset).
        true_phase: ``(T,)`` int ground-truth phase index, evaluation only, or ``None``.
        phase_names: names of the phase indices used by ``true_phase``.
        true_object_poses: ground-truth object poses ``(7,)`` at the start, evaluation only.
        robot: name of the robot description it was recorded with (:class:`lfud.robot.RobotDescription`; ""
            if unknown).
        joint_names: the arm joints of ``joint_positions`` (default: the robot description's; empty if unknown).
        action_names: element names of ``action`` (empty: the state's names).
        camera: first-frame head camera data (``rgb`` ``(H, W, 3)`` uint8, ``depth`` ``(H, W)``
            float32 metres, ``intrinsics`` ``(3, 3)``, ``pose`` ``(7,)`` camera pose in the torso
            frame, OpenCV optical convention), or empty.
    """

    joint_positions: np.ndarray
    gripper: np.ndarray
    fps: float
    object_poses: dict[str, np.ndarray] = field(default_factory=dict)
    ee_pose: np.ndarray | None = None
    action: np.ndarray | None = None
    task: str = ""
    config_name: str = ""
    episode_index: int = -1
    true_phase: np.ndarray | None = None
    phase_names: list[str] = field(default_factory=list)
    true_object_poses: dict[str, np.ndarray] = field(default_factory=dict)
    camera: dict[str, np.ndarray] = field(default_factory=dict)
    robot: str = ""
    joint_names: tuple[str, ...] = ()
    action_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self.joint_positions = np.asarray(self.joint_positions, dtype=np.float64)
        self.gripper = np.asarray(self.gripper, dtype=np.float64).reshape(-1)
        if self.joint_positions.ndim != 2:
            raise ValueError(f"joint_positions must be (T, J), got shape {self.joint_positions.shape}")
        T = self.joint_positions.shape[0]
        if self.gripper.shape != (T,):
            raise ValueError(f"gripper must have shape ({T},), got {self.gripper.shape}")
        self.joint_names = tuple(self.joint_names)
        if self.robot and not self.joint_names:  # a known robot names its joints
            from lfud.robot import load_description

            self.joint_names = load_description(self.robot).joint_names
        self.action_names = tuple(self.action_names)
        if self.joint_names and len(self.joint_names) != self.joint_positions.shape[1]:
            raise ValueError(f"joint_names has {len(self.joint_names)} names for {self.joint_positions.shape[1]} joint columns")
        action_width = len(self.action_names) if self.action_names else (self.joint_positions.shape[1] + 1 if self.action is None else None)
        for name, arr, width in (("ee_pose", self.ee_pose, 7), ("action", self.action, action_width)):
            if arr is not None:
                arr = np.asarray(arr, dtype=np.float64)
                if arr.ndim != 2 or arr.shape[0] != T or (width is not None and arr.shape[1] != width):
                    raise ValueError(f"{name} must have shape ({T}, {width if width is not None else 'C'}), got {arr.shape}")
                setattr(self, name, arr)
        if self.true_phase is not None:
            self.true_phase = np.asarray(self.true_phase, dtype=np.int64).reshape(-1)
            if self.true_phase.shape != (T,):
                raise ValueError(f"true_phase must have shape ({T},), got {self.true_phase.shape}")
        self.object_poses = {k: np.asarray(v, dtype=np.float64).reshape(7) for k, v in self.object_poses.items()}
        self.true_object_poses = {k: np.asarray(v, dtype=np.float64).reshape(7) for k, v in self.true_object_poses.items()}

    @property
    def num_steps(self) -> int:
        return int(self.joint_positions.shape[0])

    @property
    def duration(self) -> float:
        """Length in seconds, ``(T - 1) / fps``."""
        return (self.num_steps - 1) / self.fps

    @property
    def timestamps(self) -> np.ndarray:
        """``(T,)`` seconds from the episode start."""
        return np.arange(self.num_steps) / self.fps

    @property
    def state(self) -> np.ndarray:
        """``(T, J + 1)``: joint positions followed by the gripper."""
        return np.column_stack([self.joint_positions, self.gripper])

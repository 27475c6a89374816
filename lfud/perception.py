"""Perception: where the tagged objects are, as the robot sees them.

A perception plugin (``conf/perception/<name>.yaml``) turns what a backend offers (its camera
frame, or, for evaluation, its ground truth) into one :class:`ObjectObservation` per object of the
task (:attr:`lfud.task.Task.object_names`; a task whose objects carry fiducial tags gives their
table, ``Task.tags``, to the plugin that reads them). Poses ``(7,)`` ``(x, y, z, qx, qy, qz, qw)`` in
the robot's base frame, metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from lfud.robot import CameraFrame, RobotBackend


@dataclass
class ObjectObservation:
    """What perception found out about one object.

    Attributes:
        name: object name (one of the task's :attr:`~lfud.task.Task.object_names`).
        pose: ``(7,)`` pose in the robot's base frame, or ``None`` if the object was not found.
        method: how the pose was obtained (``"ground_truth"``, ``"aruco_pnp"``, ``"aruco_depth"``, ...).
        quality: confidence in ``[0, 1]`` (1 = exact); 0 when missing.
        details: method-specific extras (reprojection error px, pixel corners, ...).
    """

    name: str
    pose: np.ndarray | None
    method: str
    quality: float = 1.0
    details: dict | None = None

    def __post_init__(self) -> None:
        if self.pose is not None:
            self.pose = np.asarray(self.pose, dtype=np.float64).reshape(7)
        if not 0.0 <= self.quality <= 1.0:
            raise ValueError(f"quality must be in [0, 1], got {self.quality}")

    @property
    def found(self) -> bool:
        return self.pose is not None


@runtime_checkable
class Perception(Protocol):
    """A perception plugin: hyperparameters in the constructor, work in :meth:`perceive`."""

    def perceive(self, backend: "RobotBackend", frame: "CameraFrame | None" = None) -> dict[str, ObjectObservation]:
        """Observe every object of the task.

        Args:
            backend: the robot (gives the camera frame if ``frame`` is None, and ground truth).
            frame: a camera frame already taken, to perceive without rendering again.
        Returns:
            One observation per object name; a missing object has ``pose=None``, ``quality=0``.
        """
        ...


def observed_poses(observations: dict[str, ObjectObservation]) -> dict[str, np.ndarray]:
    """The ``(7,)`` poses of the objects that were found, by name."""
    return {name: obs.pose for name, obs in observations.items() if obs.pose is not None}

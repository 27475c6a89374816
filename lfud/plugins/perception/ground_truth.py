"""Ground-truth perception: the backend's exact object poses (simulation / evaluation only)."""

from __future__ import annotations

import numpy as np

from lfud.errors import ConfigError
from lfud.perception import ObjectObservation


class GroundTruthPerception:
    """Reports :meth:`lfud.robot.RobotBackend.object_poses` (every object the backend has), optionally with
    Gaussian noise.

    Args:
        position_noise: std (m) of isotropic noise added to each position (0 = exact).
        seed: seed of the noise (same seed, same observations).
    """

    def __init__(self, position_noise: float = 0.0, seed: int = 0) -> None:
        self.position_noise = position_noise
        self.seed = seed

    def perceive(self, backend, frame=None) -> dict[str, ObjectObservation]:
        """One :class:`~lfud.perception.ObjectObservation` per object of ``backend.object_poses()``, in its
        order (``frame`` is not needed); noise is drawn object after object in that order."""
        if self.position_noise < 0:
            raise ConfigError(f"position_noise must be >= 0 m, got {self.position_noise}")
        poses = backend.object_poses()
        rng = np.random.default_rng(self.seed)
        out = {}
        for name, given in poses.items():
            pose = np.array(given, dtype=np.float64)
            if pose.shape != (7,):
                raise ValueError(f"backend.object_poses()[{name!r}] must be a (7,) pose (x, y, z, qx, qy, qz, qw), got shape {pose.shape}")
            if self.position_noise > 0:
                pose[:3] += rng.normal(0.0, self.position_noise, 3)
            out[name] = ObjectObservation(name=name, pose=pose, method="ground_truth", quality=1.0,
                                          details={"position_noise": self.position_noise})
        return out

"""Skill policies: a motion model fitted to one demonstrated segment, planned to a new goal.

A :class:`Policy` plugin (``conf/policy/<name>.yaml``) is fitted to the end-effector pose series
of one segment (the example of a skill) and then plans from a start pose to a goal pose, the goal
having been moved along with the skill's frame (:func:`lfud.frames.transfer_pose`). The plan also
carries the gripper command, so replay has everything it needs per time step.

Conventions: poses ``(x, y, z, qx, qy, qz, qw)`` in the torso frame, metres, scalar-last unit
quaternions; time in seconds from the plan's start; gripper opening in ``[0, 1]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

#: The most integration steps (output steps times sub-steps per step) any plan may take. A plan's arrays
#: and loops grow with it, so a policy refuses a plan over it before allocating anything, and a skill
#: library whose state or settings imply one is refused at load. 2·10⁶ is 400 times a 100 s plan at
#: 50 Hz, and keeps a plan's arrays within a few hundred megabytes.
MAX_PLAN_STEPS = 2_000_000


@dataclass
class Plan:
    """A planned end-effector motion.

    Attributes:
        times: ``(N,)`` seconds from the plan start, uniformly spaced, ``times[0] == 0``.
        poses: ``(N, 7)`` end-effector poses; ``poses[0]`` is the start. Quaternions unit norm.
        velocities: ``(N, 7)`` time derivatives of the pose components (m/s, 1/s).
        gripper: ``(N,)`` gripper command in ``[0, 1]``, or ``None`` if the policy was fitted
            without one.
        at_goal: the plan ran at least its duration ``tau`` and ended within the goal threshold
            (False when it was cut at the maximum duration).
    """

    times: np.ndarray
    poses: np.ndarray
    velocities: np.ndarray
    gripper: np.ndarray | None
    at_goal: bool

    @property
    def num_steps(self) -> int:
        return int(self.times.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the first to the last pose."""
        return float(self.times[-1])


@runtime_checkable
class Policy(Protocol):
    """A skill policy plugin. The constructor takes hyperparameters only; ``fit`` learns."""

    def fit(self, times: np.ndarray, poses: np.ndarray, gripper: np.ndarray | None = None) -> "Policy":
        """Fit to one demonstrated segment.

        Args:
            times: ``(T,)`` strictly increasing sample times (s); only differences matter.
            poses: ``(T, 7)`` end-effector poses.
            gripper: ``(T,)`` gripper opening, or ``None``.
        Returns:
            ``self``.
        """
        ...

    def plan(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        dt: float | None = None,
        tau: float | None = None,
        start_velocity: np.ndarray | None = None,
    ) -> Plan:
        """Plan from ``start`` ``(7,)`` to ``goal`` ``(7,)`` at step ``dt`` (s) over at least ``tau`` (s).

        ``dt`` and ``tau`` default to the demonstration's sample interval and duration;
        ``start_velocity`` ``(7,)`` (pose-component derivatives) defaults to rest.
        """
        ...

    def get_state(self) -> dict[str, "np.ndarray | float | str"]:
        """The learned state (what :meth:`fit` produced) as named arrays, floats and strings.

        Hyperparameters are not part of it: they are the constructor arguments, saved with the
        policy's config. The skill library stores this (``lfud.skills``), never a pickle.
        """
        ...

    def state_arrays(self, num_samples: int, gripper: bool) -> dict[str, tuple[int, ...]]:
        """The array entries of :meth:`get_state` and their shapes, for a policy with these hyperparameters
        fitted to ``num_samples`` samples (with a gripper series or not). The skill library reads exactly these
        from a file, each checked against its declared shape before it is decompressed."""
        ...

    def set_state(self, state: dict) -> "Policy":
        """Restore a :meth:`get_state` result into a policy built with the same hyperparameters;
        afterwards :meth:`plan` gives bit-identical plans. Returns ``self``."""
        ...

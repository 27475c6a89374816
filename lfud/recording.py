"""Recording demonstrations in simulation: the demonstrator acts, perception sees the start.

The demonstrator (:class:`lfud.plugins.tasks.whiteboard_survey.demonstrator.ScriptedDemonstrator`) plans and executes each
demonstration of a plan on a robot backend; the object poses stored with each episode are what
the perception plugin reports on the episode's first head-camera frame (as the paper's AR-tag
tracker did), and the simulator's true poses are kept beside them for evaluation only. Without a
perception plugin, the episodes keep the true poses as their object poses.
"""

from __future__ import annotations

from typing import Sequence

from lfud.demonstration import Demonstration
from lfud.plugins.tasks.whiteboard_survey.demonstrator import DemonstrationSpec, ScriptedDemonstrator, default_demonstration_plan
from lfud.errors import LfudError
from lfud.perception import Perception
from lfud.robot import CameraFrame, RobotBackend
from lfud.plugins.tasks.whiteboard_survey.task import named_configurations


class MissingObjectError(LfudError, RuntimeError):
    """Perception did not find an object that a demonstration needs."""


def record_demonstrations(
    backend: RobotBackend,
    perception: Perception | None = None,
    demonstrator: ScriptedDemonstrator | None = None,
    plan: Sequence[DemonstrationSpec] | None = None,
    *,
    seed: int = 0,
    progress: bool = False,
) -> list[Demonstration]:
    """Perform every demonstration of ``plan`` (default: the paper's seven for ``seed``).

    Args:
        backend: the robot the demonstrator acts on.
        perception: reports each episode's object poses on its first camera frame; ``None`` keeps the
            simulator's true poses at the episode start (ground truth, no perception step).
        demonstrator: ``None`` is a default :class:`~lfud.plugins.tasks.whiteboard_survey.demonstrator.ScriptedDemonstrator`.
        plan, seed: the demonstrations; ``plan`` ``None`` is :func:`~lfud.plugins.tasks.whiteboard_survey.demonstrator.default_demonstration_plan` of ``seed``.
        progress: show a progress bar.
    Returns:
        One demonstration per plan entry, ``episode_index`` 0, 1, ... in plan order.

    Raises:
        KeyError: a plan entry names an unknown configuration.
        MissingObjectError: perception missed a tagged object at an episode's start.
    """
    demonstrator = ScriptedDemonstrator() if demonstrator is None else demonstrator
    configs = named_configurations()
    plan = list(plan) if plan is not None else default_demonstration_plan(seed)
    steps = plan
    if progress:
        from tqdm import tqdm

        steps = tqdm(plan, desc="recording demonstrations", unit="demo")
    demos = []
    for k, spec in enumerate(steps):
        if spec.config_name not in configs:
            raise KeyError(f"demonstration {k}: unknown configuration {spec.config_name!r}; expected one of {sorted(configs)}")
        demo = demonstrator.demonstrate(backend, configs[spec.config_name], spec.seed, twitch=spec.twitch, variant=spec.variant)
        if perception is not None:
            demo.object_poses = _perceived_poses(perception, backend, demo, f"demonstration {k} ({spec.config_name})")
        demo.episode_index = k
        demos.append(demo)
    return demos


def _perceived_poses(perception: Perception, backend: RobotBackend, demo: Demonstration, where: str) -> dict:
    """The object poses ``perception`` reports on ``demo``'s first camera frame, one per object the demonstration
    has a true pose of (``where`` names the demonstration in the error)."""
    frame = CameraFrame(**{key: demo.camera[key] for key in ("rgb", "depth", "intrinsics", "pose")}) if demo.camera else None
    observations = perception.perceive(backend, frame=frame)
    missing = [name for name in demo.true_object_poses if name not in observations or observations[name].pose is None]
    if missing:
        raise MissingObjectError(f"{where}: perception did not find {missing} at the episode start")
    return {name: observations[name].pose for name in demo.true_object_poses}

"""Recording demonstrations in simulation: the demonstrator acts, perception sees the start.

The demonstrator (:class:`lfud.demonstrator.ScriptedDemonstrator`) plans and executes each
demonstration of a plan on a robot backend; the object poses stored with each episode are what
the perception plugin reports on the episode's first head-camera frame (as the paper's AR-tag
tracker did), and the simulator's true poses are kept beside them for evaluation only.
"""

from __future__ import annotations

from typing import Sequence

from lfud.demonstration import Demonstration
from lfud.demonstrator import DemonstrationSpec, ScriptedDemonstrator, default_demonstration_plan
from lfud.errors import LfudError
from lfud.perception import Perception
from lfud.robot import CameraFrame, RobotBackend
from lfud.task import named_configurations


class MissingObjectError(LfudError, RuntimeError):
    """Perception did not find an object that a demonstration needs."""


def record_demonstrations(
    backend: RobotBackend,
    perception: Perception,
    demonstrator: ScriptedDemonstrator,
    plan: Sequence[DemonstrationSpec] | None = None,
    *,
    seed: int = 0,
    progress: bool = False,
) -> list[Demonstration]:
    """Perform every demonstration of ``plan`` (default: the paper's seven for ``seed``).

    Raises:
        KeyError: a plan entry names an unknown configuration.
        MissingObjectError: perception missed a tagged object at an episode's start.
    """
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
        frame = CameraFrame(**{key: demo.camera[key] for key in ("rgb", "depth", "intrinsics", "pose")}) if demo.camera else None
        observations = perception.perceive(backend, frame=frame)
        missing = [name for name in demo.true_object_poses if name not in observations or observations[name].pose is None]
        if missing:
            raise MissingObjectError(f"demonstration {k} ({spec.config_name}): perception did not find {missing} at the episode start")
        demo.object_poses = {name: observations[name].pose for name in demo.true_object_poses}
        demo.episode_index = k
        demos.append(demo)
    return demos

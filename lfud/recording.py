"""Recording demonstrations in simulation: the task's demonstrator acts, perception sees the start.

The task (:class:`lfud.task.Task`) plans the demonstrations (:meth:`~lfud.task.Task.demonstration_plan`)
and performs each on a robot backend (:meth:`~lfud.task.Task.demonstrate`); one that does not achieve the
task (:class:`lfud.task.DemonstrationFailed`) is skipped and counted, never recorded. The object poses
stored with each episode are what the perception plugin reports at the episode's start (on its first
camera frame, as the paper's AR-tag tracker did, or the backend's ground truth); the simulator's true
poses are kept beside them for evaluation only. Without a perception plugin, the episodes keep the true
poses as their object poses.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lfud.demonstration import Demonstration
from lfud.errors import ConfigError, LfudError
from lfud.perception import Perception
from lfud.robot import CameraFrame, RobotBackend
from lfud.task import DemonstrationFailed, Task


class MissingObjectError(LfudError, RuntimeError):
    """Perception did not find an object that a demonstration needs."""


class TooManyFailuresError(LfudError, RuntimeError):
    """The demonstrator failed more often than allowed: the task is likely beyond its expert."""


@dataclass
class RecordingResult:
    """The recorded demonstrations and what was skipped.

    Attributes:
        demos: the successful demonstrations, ``episode_index`` 0, 1, ... in plan order.
        skipped: per skipped demonstration ``(configuration name, why)``.
    """

    demos: list[Demonstration]
    skipped: list[tuple[str, str]] = field(default_factory=list)

    def summary(self) -> str:
        """One line: how many were recorded, and how many skipped because the demonstrator failed."""
        line = f"recorded {len(self.demos)} demonstrations"
        if self.skipped:
            line += f"; skipped {len(self.skipped)} whose demonstrator did not achieve the task (" + ", ".join(name for name, _ in self.skipped[:5])
            line += ", ..." if len(self.skipped) > 5 else ""
            line += ")"
        return line


def record_demonstrations(
    backend: RobotBackend,
    task: Task,
    perception: Perception | None = None,
    *,
    seed: int = 0,
    num_demonstrations: int | None = None,
    max_failures: int | None = None,
    progress: bool = False,
) -> RecordingResult:
    """Record the task's demonstrations for ``seed`` on ``backend``.

    Args:
        backend: the robot the demonstrator acts on (built with this ``task``).
        task: plans and performs the demonstrations.
        perception: reports each episode's object poses at its start; ``None`` keeps the simulator's true
            poses at the episode start (ground truth, no perception step).
        seed: the demonstrations' seed (same seed, same demonstrations).
        num_demonstrations: how many to record (``None``: the task's whole plan, which must then be finite);
            skipped ones do not count.
        max_failures: give up after this many skipped demonstrations (default: as many as requested, at least 10).
        progress: show a progress bar.
    Returns:
        :class:`RecordingResult`.

    Raises:
        ConfigError: an endless plan without ``num_demonstrations``, or a count below 1.
        MissingObjectError: perception missed an object at an episode's start.
        TooManyFailuresError: more than ``max_failures`` demonstrations failed.
    """
    if num_demonstrations is not None and (isinstance(num_demonstrations, bool) or not isinstance(num_demonstrations, int) or num_demonstrations < 1):
        raise ConfigError(f"num_demonstrations must be a whole number >= 1 (or null: the task's plan), got {num_demonstrations!r}")
    plan = task.demonstration_plan(seed)
    if num_demonstrations is None and not hasattr(plan, "__len__"):
        raise ConfigError(f"the task {task.name!r} plans demonstrations without end: say how many to record (num_demonstrations=N)")
    wanted = num_demonstrations if num_demonstrations is not None else len(plan)  # type: ignore[arg-type]
    max_failures = max(wanted, 10) if max_failures is None else max_failures
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=wanted, desc="recording demonstrations", unit="demo")
    result = RecordingResult([])
    try:
        for request in plan:
            if len(result.demos) == wanted:
                break
            name = getattr(request.config, "name", str(request.config))
            try:
                demo = task.demonstrate(backend, request)
            except DemonstrationFailed as err:
                result.skipped.append((name, str(err)))
                if len(result.skipped) > max_failures:
                    raise TooManyFailuresError(f"the {task.name!r} demonstrator failed {len(result.skipped)} times "
                                               f"({len(result.demos)} recorded); last: {name}: {err}") from None
                continue
            k = len(result.demos)
            if perception is not None:
                demo.object_poses = _perceived_poses(perception, backend, demo, request.config, f"demonstration {k} ({name})")
            demo.episode_index = k
            result.demos.append(demo)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    if len(result.demos) < wanted:
        raise ConfigError(f"the task {task.name!r} plans only {len(result.demos) + len(result.skipped)} demonstrations "
                          f"({len(result.demos)} recorded), fewer than the {wanted} asked for")
    return result


def _perceived_poses(perception: Perception, backend: RobotBackend, demo: Demonstration, config, where: str) -> dict:
    """The object poses ``perception`` reports on ``demo``'s first camera frame, or, for a demonstration
    without one, on the backend reset again to the episode's configuration ``config`` (the demonstration
    moved the objects; a reset arranges them as the episode started); one per object the demonstration has
    a true pose of (``where`` names the demonstration in the error)."""
    if demo.camera:
        frame = CameraFrame(**{key: demo.camera[key] for key in ("rgb", "depth", "intrinsics", "pose")})
        observations = perception.perceive(backend, frame=frame)
    else:
        backend.reset(config)
        observations = perception.perceive(backend)
    missing = [name for name in demo.true_object_poses if name not in observations or observations[name].pose is None]
    if missing:
        raise MissingObjectError(f"{where}: perception did not find {missing} at the episode start")
    return {name: observations[name].pose for name in demo.true_object_poses}

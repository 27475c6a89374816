"""The task interface: what the pipeline needs to know about a task, whichever robot performs it.

A task is a plugin (``conf/task/<name>.yaml``, ``lfud/plugins/tasks/``): the objects whose frames skills can
be about, configurations (arrangements of the objects) sampled from a seed, the success check, judged from
what the backend reported while executing (:class:`lfud.robot.ExecutionLog`), and optionally a scripted
demonstrator that records demonstrations in simulation. Replay, perception and visualisation use only this
interface, never a task's own code.

The backend is built with the task (``task=`` keyword): a simulator builds the task's scene, and the task's
success check reads the signals that scene reports (:attr:`lfud.robot.ExecutionLog.signals`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from lfud.errors import LfudError


@dataclass
class SuccessReport:
    """Outcome of :meth:`Task.check_success`.

    Attributes:
        success: the task was done.
        reason: one sentence saying why (the first failed condition, or what succeeded).
        details: measured facts, task-specific (JSON-ready values).
    """

    success: bool
    reason: str
    details: dict[str, Any] = field(default_factory=dict)


class DemonstrationFailed(LfudError, RuntimeError):
    """A scripted demonstration did not achieve the task: it is skipped, never recorded."""


@dataclass
class DemonstrationRequest:
    """One demonstration a task's plan asks for: in which configuration, with which seed, how.

    Attributes:
        config: the task configuration to demonstrate in.
        seed: seed of the demonstrator's variability.
        options: task-specific options of this demonstration (e.g. a deliberate mistake to correct).
    """

    config: Any
    seed: int
    options: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class Task(Protocol):
    """A task plugin: hyperparameters in the constructor (``conf/task/<name>.yaml``), no global state.

    Optional members (looked up with ``getattr``; a task without them still is a :class:`Task`):

    * ``tags: dict[str, dict]``: the tag table, object name -> ``{"id": marker id, "size": side of the
      tag's black square (m)}``; given to a perception plugin whose config leaves ``tags: ???``, and to
      visualisers. Written once, here.
    * ``named_configurations() -> dict[str, Any]``: fixed configurations by name (those a
      demonstration plan uses).
    * ``scene_geometry(config, log=None) -> list[lfud.viz.Drawing]``: what a visualiser draws of this
      task in ``config`` (and of an execution ``log``), in the robot's base frame.
    """

    #: The task's name (``"whiteboard_survey"``, ``"pick-place-v3"``).
    name: str
    #: The natural-language task stored with every demonstration (LeRobot's ``task``).
    description: str

    @property
    def object_names(self) -> tuple[str, ...]:
        """The objects whose frames skills can be about, in the order used everywhere (datasets, frames)."""
        ...

    def sample_configuration(self, seed: int) -> Any:
        """A configuration drawn from ``seed`` (same seed, same configuration; ``name`` says the seed)."""
        ...

    def check_success(self, log: Any, config: Any) -> SuccessReport:
        """Was the task done in the execution ``log`` (an :class:`lfud.robot.ExecutionLog`) in ``config``?"""
        ...

    def execution_summary(self, log: Any) -> dict[str, Any]:
        """Task facts of an execution worth reporting per trial (JSON-ready; may be empty)."""
        ...

    def demonstration_plan(self, seed: int) -> Iterable[DemonstrationRequest]:
        """The demonstrations to record for ``seed``, in order. A finite plan is recorded whole; an endless
        one (seeded configurations, say) until ``num_demonstrations`` succeeded. ``NotImplementedError``: the
        task has no scripted demonstrator."""
        ...

    def demonstrate(self, backend: Any, request: DemonstrationRequest) -> Any:
        """Perform ``request`` on ``backend`` and return the :class:`lfud.demonstration.Demonstration`.

        Raises:
            DemonstrationFailed: the demonstrator did not achieve the task (the demonstration is skipped).
        """
        ...


def novel_configurations(task: Task, num_configs: int, config_seed: int) -> list[Any]:
    """``num_configs`` configurations of ``task``, the ``i``-th ``task.sample_configuration(config_seed + i)``."""
    from lfud.replay_options import check_num_configs

    return [task.sample_configuration(int(config_seed) + i) for i in range(check_num_configs(num_configs))]


"""Recording through the task interface: the plan, skipped failures, perception at the episode start."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pytest

from lfud.demonstration import Demonstration
from lfud.errors import ConfigError
from lfud.perception import ObjectObservation
from lfud.recording import MissingObjectError, TooManyFailuresError, record_demonstrations
from lfud.task import DemonstrationFailed, DemonstrationRequest


@dataclass
class Config:
    name: str
    seed: int


class FakeBackend:
    """The object sits at x = seed / 100 after a reset; a demonstration moves it to x = 1."""

    def reset(self, config):
        self.object = np.array([config.seed / 100, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])

    def object_poses(self):
        return {"cube": self.object.copy()}


class FakeTask:
    """Demonstrations fail in configurations whose seed is a multiple of ``fail_every``."""

    name = "fake"
    description = "move the cube"
    object_names = ("cube",)

    def __init__(self, fail_every: int = 3, endless: bool = True, plan_length: int = 4) -> None:
        self.fail_every, self.endless, self.plan_length = fail_every, endless, plan_length

    def demonstration_plan(self, seed):
        requests = (DemonstrationRequest(Config(f"c{seed}_{k}", 100 * seed + k), seed=k) for k in itertools.count())
        return requests if self.endless else list(itertools.islice(requests, self.plan_length))

    def demonstrate(self, backend, request):
        backend.reset(request.config)
        start = backend.object_poses()
        if self.fail_every and request.config.seed % self.fail_every == 0:
            raise DemonstrationFailed(f"the expert dropped the cube in {request.config.name}")
        backend.object[0] = 1.0  # the demonstration moves the object
        return Demonstration(joint_positions=np.zeros((5, 2)), gripper=np.ones(5), fps=10.0, true_object_poses=start,
                             object_poses=start, config_name=request.config.name)


class GroundTruth:
    def perceive(self, backend, frame=None):
        return {name: ObjectObservation(name, pose, "ground_truth") for name, pose in backend.object_poses().items()}


def test_failed_demonstrations_are_skipped_and_counted():
    result = record_demonstrations(FakeBackend(), FakeTask(fail_every=3), seed=0, num_demonstrations=4)
    assert [d.config_name for d in result.demos] == ["c0_1", "c0_2", "c0_4", "c0_5"]
    assert [d.episode_index for d in result.demos] == [0, 1, 2, 3]
    assert [name for name, _ in result.skipped] == ["c0_0", "c0_3"]
    assert result.summary() == "recorded 4 demonstrations; skipped 2 whose demonstrator did not achieve the task (c0_0, c0_3)"


def test_objects_are_perceived_at_the_start_of_the_episode_not_after_it():
    result = record_demonstrations(FakeBackend(), FakeTask(fail_every=0), GroundTruth(), seed=1, num_demonstrations=2)
    assert [d.object_poses["cube"][0] for d in result.demos] == [1.0, 1.01]  # seeds 100 and 101, before the cube moved


def test_an_endless_plan_needs_a_count_and_a_finite_one_is_recorded_whole():
    with pytest.raises(ConfigError, match="plans demonstrations without end: say how many to record"):
        record_demonstrations(FakeBackend(), FakeTask(), seed=0)
    finite = record_demonstrations(FakeBackend(), FakeTask(fail_every=0, endless=False, plan_length=3), seed=0)
    assert len(finite.demos) == 3
    with pytest.raises(ConfigError, match="plans only 3 demonstrations .*fewer than the 5 asked for"):
        record_demonstrations(FakeBackend(), FakeTask(fail_every=0, endless=False, plan_length=3), seed=0, num_demonstrations=5)
    with pytest.raises(ConfigError, match="num_demonstrations must be a whole number >= 1"):
        record_demonstrations(FakeBackend(), FakeTask(), seed=0, num_demonstrations=0)


def test_a_demonstrator_that_keeps_failing_stops_the_recording():
    with pytest.raises(TooManyFailuresError, match=r"the 'fake' demonstrator failed 4 times \(0 recorded\)"):
        record_demonstrations(FakeBackend(), FakeTask(fail_every=1), seed=0, num_demonstrations=2, max_failures=3)


def test_an_object_perception_misses_is_named():
    class Blind:
        def perceive(self, backend, frame=None):
            return {"cube": ObjectObservation("cube", None, "aruco", quality=0.0)}

    with pytest.raises(MissingObjectError, match=r"demonstration 0 \(c0_0\): perception did not find \['cube'\]"):
        record_demonstrations(FakeBackend(), FakeTask(fail_every=0), Blind(), seed=0, num_demonstrations=1)

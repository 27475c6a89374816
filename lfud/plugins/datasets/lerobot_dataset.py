"""``dataset=<name>``: demonstrations stored as an lfud LeRobot v3.0 dataset on disk."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from lfud.dataset import load_demonstrations
from lfud.demonstration import Demonstration
from lfud.files import user_path


class LeRobotDemonstrations:
    """Demonstrations read from a local LeRobot dataset with the lfud schema.

    Args:
        root: the dataset folder (absolute, or relative to the current directory; ``~`` is expanded).
        episodes: episode indices to use (default: all).
    """

    def __init__(self, root: str | Path, episodes: Sequence[int] | None = None) -> None:
        self.root = root
        self.episodes = episodes

    def load(self) -> list[Demonstration]:
        return load_demonstrations(user_path(self.root), episodes=self.episodes)

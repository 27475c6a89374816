"""What every Hydra app shares: the config directory, resolvers, plugin discovery, output files."""

from __future__ import annotations

import json
import os
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

from omegaconf import OmegaConf

from lfud.plugins import register_entry_point_plugins

#: The repository root (lfud is installed in editable mode: the config tree lives beside the package).
REPO_ROOT = Path(__file__).resolve().parents[2]
CONFIG_DIR = str(REPO_ROOT / "conf")

if not (REPO_ROOT / "conf").is_dir():  # pragma: no cover - only a non-editable install hits this
    raise RuntimeError(f"lfud's config tree was not found at {REPO_ROOT / 'conf'}; install lfud with 'pip install -e .' from its repository")


def _repo_path(relative: str) -> str:
    """``${lfud_path:datasets/x}``: a path relative to the repository root, made absolute."""
    path = Path(relative)
    return str(path if path.is_absolute() else REPO_ROOT / path)


if not OmegaConf.has_resolver("lfud_path"):
    OmegaConf.register_new_resolver("lfud_path", _repo_path)

# Pattern A: third-party plugins register their configs before @hydra.main composes anything.
# A top-level call, so launcher workers that unpickle the task function register them too.
register_entry_point_plugins()


def output_dir() -> Path:
    """The running app's Hydra output directory."""
    from hydra.core.hydra_config import HydraConfig

    return Path(HydraConfig.get().runtime.output_dir)


def write_json_atomic(path: Path, payload: dict) -> None:
    """Write JSON to ``path`` through a temporary file in the same folder, then rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(payload, f, indent=2, sort_keys=True)
            f.write("\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class StageTimer:
    """Wall time per pipeline stage, in seconds: ``with timer("segment"): ...``."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - start

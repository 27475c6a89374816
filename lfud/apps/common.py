"""What every Hydra app shares: the config directory, resolvers, plugin discovery, output files."""

from __future__ import annotations

from pathlib import Path

from omegaconf import OmegaConf

from lfud.plugins import register_entry_point_plugins

#: The repository root (lfud is installed in editable mode: the config tree lives beside the package).
REPO_ROOT = Path(__file__).resolve().parents[2]
CONFIG_DIR = str(REPO_ROOT / "conf")

if not (REPO_ROOT / "conf").is_dir():  # pragma: no cover - only a non-editable install hits this
    raise RuntimeError(f"lfud's config tree was not found at {REPO_ROOT / 'conf'}; install lfud with 'pip install -e .' from its repository")


def repo_path(path: str | Path) -> Path:
    """A path from the config: absolute as given, relative ones taken from the repository root."""
    path = Path(path)
    return path if path.is_absolute() else REPO_ROOT / path


if not OmegaConf.has_resolver("lfud_path"):  # ${lfud_path:datasets/x} in configs
    OmegaConf.register_new_resolver("lfud_path", lambda relative: str(repo_path(relative)))

# Pattern A: third-party plugins register their configs before @hydra.main composes anything.
# A top-level call, so launcher workers that unpickle the task function register them too.
register_entry_point_plugins()


def output_dir() -> Path:
    """The running app's Hydra output directory."""
    from hydra.core.hydra_config import HydraConfig

    return Path(HydraConfig.get().runtime.output_dir)

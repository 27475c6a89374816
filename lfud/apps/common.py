"""What every Hydra app shares: the config directory, resolvers, plugin discovery, output files."""

from __future__ import annotations

import contextlib
import logging
import os
import re
import sys
from collections.abc import Iterator
from pathlib import Path

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue

from lfud.errors import ConfigError
from lfud.plugins import REPO_ROOT, register_entry_point_plugins

CONFIG_DIR = str(REPO_ROOT / "conf")

if not (REPO_ROOT / "conf").is_dir():  # pragma: no cover - only a non-editable install hits this
    raise RuntimeError(f"lfud's config tree was not found at {REPO_ROOT / 'conf'}; install lfud with 'pip install -e .' from its repository")


def repo_path(path: str | Path) -> Path:
    """A path inside the repository (``${lfud_path:datasets/x}`` in a config's defaults): relative ones from its root."""
    path = Path(path)
    return path if path.is_absolute() else REPO_ROOT / path


if not OmegaConf.has_resolver("lfud_path"):  # ${lfud_path:datasets/x} in configs
    OmegaConf.register_new_resolver("lfud_path", lambda relative: str(repo_path(relative)))

# PyOpenGL (imported by mujoco's renderer) announces at INFO that an optional speed-up is absent.
logging.getLogger("OpenGL.acceleratesupport").setLevel(logging.WARNING)

# Pattern A: third-party plugins register their configs before @hydra.main composes anything.
# A top-level call, so launcher workers that unpickle the task function register them too.
register_entry_point_plugins()


def output_dir() -> Path:
    """The running app's Hydra output directory."""
    from hydra.core.hydra_config import HydraConfig

    return Path(HydraConfig.get().runtime.output_dir)


@contextlib.contextmanager
def user_errors_reported(cfg: DictConfig) -> Iterator[None]:
    """Around a Hydra task function's body: a user's mistake is reported in one line, not a traceback.

    An :class:`lfud.errors.LfudError` (or an error raised from one, as ``hydra.utils.instantiate``
    wraps a constructor's), or a required setting left out (``???`` in the config), prints ``<program>: error: <message>`` on stderr, is written into the
    run's ``error.txt`` as :class:`lfud.sweeps.RecordFailure` would, and exits with status 1.
    A plugin names its own option (``kappa must be ...``); where that name is an option of just one
    config group of ``cfg``, the message gets the group (``segmenter.kappa must be ...``).
    Any other exception is a bug and keeps Hydra's report; so does everything with
    ``HYDRA_FULL_ERROR=1``, and in a multirun, where Hydra records each failed job and goes on.
    """
    try:
        yield
    except Exception as err:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        from lfud.errors import user_error_in
        from lfud.sweeps import write_error_file

        user_error = err if isinstance(err, MissingMandatoryValue) else user_error_in(err)
        if user_error is None or os.environ.get("HYDRA_FULL_ERROR") == "1" or HydraConfig.get().mode == RunMode.MULTIRUN:
            raise
        write_error_file(output_dir(), err)
        message = str(user_error)
        if isinstance(user_error, MissingMandatoryValue):  # a ``???`` in the app's config
            message = f"{user_error.full_key} is required: add {user_error.full_key}=... to the command line"
        elif isinstance(user_error, ConfigError):
            message = with_config_group(message, cfg)
        print(f"{Path(sys.argv[0]).name}: error: {message}", file=sys.stderr)
        raise SystemExit(1) from None


def with_config_group(message: str, cfg: DictConfig) -> str:
    """``message`` with ``<group>.`` before its first word if that word is an option of exactly one group of
    ``cfg`` and not a top-level option too (``seed`` is both, and a plugin's ``seed`` comes from it)."""
    match = re.match(r"[A-Za-z_]\w*", message)
    if match is None or match.group() in cfg:
        return message
    groups = [key for key, node in cfg.items() if isinstance(node, DictConfig) and match.group() in node]
    return f"{groups[0]}.{message}" if len(groups) == 1 else message

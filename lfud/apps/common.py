"""What every Hydra app shares: the config directory, resolvers, plugin discovery, output files."""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import re
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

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


def misspelled_option(config_name: str, arguments: Sequence[str]) -> str | None:
    """The first override of a key that the app's config lacks, as ``segmenter.num_chain is not an option of
    segmenter; did you mean segmenter.num_chains?``; None if there is none. Anything this check cannot
    compose is left to Hydra.

    * A plain dotted override (``segmenter.num_chain=2``): Hydra refuses it with the hint "To append to your
      config use +segmenter.num_chain=2", which would add a misspelled option. It is looked up in the config
      composed with the group choices and the additions (``+sweep=example``, ``++x.y=1``) of ``arguments``
      (the first value of a sweep).
    * A top-level key: a plain ``sed=3`` (Hydra says "use +sed=3"), and an addition whose top-level key is
      close to an existing one (``+segmentr.num_chains=3``, ``+sed=3``), which Hydra accepts and nothing
      reads, so the run would silently use the defaults. An addition of a new key that resembles none
      (``+my_root=/data``, for interpolations) and of a config group (``+sweep=example``) is left alone.

    The app's config is composed once, and once more only when the overrides choose groups or add keys.
    """
    import difflib

    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.override_parser.types import OverrideType

    from lfud.errors import unknown_option

    try:
        overrides = OverridesParser.create().parse_overrides([a for a in arguments if "=" in a and not a.startswith("-")])
    except Exception:  # noqa: BLE001 - a syntax error is Hydra's to report
        return None
    overrides = [o for o in overrides if o.package is None and not o.key_or_group.startswith("hydra")]
    adds = (OverrideType.ADD, OverrideType.FORCE_ADD)
    is_group = {o.key_or_group: (Path(CONFIG_DIR) / o.key_or_group.split(".")[0]).is_dir() for o in overrides}
    tops = [o for o in overrides if not is_group[o.key_or_group]
            and (o.type == OverrideType.CHANGE and "." not in o.key_or_group or o.type in adds)]
    plain = [o for o in overrides if o.type == OverrideType.CHANGE and "." in o.key_or_group]
    if not (tops or plain):
        return None

    def composed(choices: list[str]) -> DictConfig | None:
        GlobalHydra.instance().clear()
        try:
            with initialize_config_dir(version_base="1.3", config_dir=CONFIG_DIR):
                return compose(config_name, overrides=choices)
        except Exception:  # noqa: BLE001 - Hydra reports a bad group choice itself
            return None
        finally:
            GlobalHydra.instance().clear()

    base = composed([])
    if base is None:
        return None
    known = [str(k) for k in base]
    for override in tops:
        top = override.key_or_group.split(".")[0]
        if top not in known and (override.type == OverrideType.CHANGE or difflib.get_close_matches(top, known, n=1)):
            return str(unknown_option("", top, known, config_name))
    # group choices and additions change what is composed (``+sweep=example``, ``++seed=1``: with their prefix);
    # plain values of existing keys and deletions do not
    choices = [f"{o.get_key_element()}={next(iter(o.sweep_string_iterator()), '') if o.is_sweep_override() else o.get_value_element_as_str()}"
               for o in overrides if (is_group[o.key_or_group] and "." not in o.key_or_group and o.type != OverrideType.DEL) or o.type in adds]
    cfg = composed(choices) if choices else base
    if cfg is None:
        return None
    for override in plain:
        parent, _, name = override.key_or_group.rpartition(".")
        node = OmegaConf.select(cfg, parent, default=None)
        if node is None:  # a misspelled group (segmenterr.kappa): name the top-level key
            first = override.key_or_group.split(".")[0]
            if first not in cfg:
                return str(unknown_option("", first, [str(k) for k in cfg], config_name))
            continue
        if isinstance(node, DictConfig) and name not in node:
            return str(unknown_option(parent, name, [str(k) for k in node], parent))
    return None


def check_overrides(config_name: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Decorate an app's ``@hydra.main`` function: a misspelled plain override is named with the closest option
    (:func:`misspelled_option`), ``<program>: error: ...`` and exit 1, before Hydra composes."""
    def decorate(hydra_main: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(hydra_main)
        def main(*args: Any, **kwargs: Any) -> Any:
            if not args and not kwargs and os.environ.get("HYDRA_FULL_ERROR") != "1":
                problem = misspelled_option(config_name, sys.argv[1:])
                if problem:
                    print(f"{Path(sys.argv[0]).name}: error: {problem}", file=sys.stderr)
                    raise SystemExit(1)
            return hydra_main(*args, **kwargs)
        return main
    return decorate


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


def flag(cfg: Any, key: str) -> bool:
    """A true/false app option (``overwrite``, ``spawn``, ``cameras``): ``overwrite=no`` is a string, not false."""
    value = OmegaConf.select(cfg, key)
    if not isinstance(value, bool):
        raise ConfigError(f"{key} must be true or false, got {value!r}")
    return value


try:
    from hydra.experimental.callback import Callback as _HydraCallback
except ImportError:  # pragma: no cover - hydra-core is a dependency
    _HydraCallback = object


class RefuseEarlierRun(_HydraCallback):
    """Hydra callback of ``lfud-learn`` and ``lfud-run``: an explicit ``hydra.run.dir`` that already holds an earlier
    run's outputs is refused (unless ``overwrite=true``, and then only if they are lfud's) before Hydra writes
    anything into it. Hydra saves the new run's ``.hydra/`` and opens its log before the task function runs, so a
    check there would already have changed the earlier run's folder; ``on_run_start`` comes before both.

    One line on stderr and exit status 1, like every user error of the apps (with ``HYDRA_FULL_ERROR=1``, the
    exception and Hydra's report of it).
    """

    def on_run_start(self, config: Any, **kwargs: Any) -> None:
        from lfud.errors import LfudError
        from lfud.pipeline import check_run_folder

        try:
            run_dir = OmegaConf.select(config, "hydra.run.dir")
            check_run_folder(Path(str(run_dir)).expanduser().absolute(), flag(config, "overwrite"))
        except LfudError as err:
            if os.environ.get("HYDRA_FULL_ERROR") == "1":
                raise
            print(f"{Path(sys.argv[0]).name}: error: {err}", file=sys.stderr)
            raise SystemExit(1) from None

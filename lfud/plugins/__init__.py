"""Plugin implementations, one subpackage per kind, and discovery of third-party plugins.

Each kind is a Hydra config group (``conf/<group>/``) and an entry-point group:

==============  =====================  ==================================
config group    entry-point group      protocol
==============  =====================  ==================================
``segmenter``   ``lfud.segmenters``    :class:`lfud.segmentation.Segmenter`
``frames``      ``lfud.frames``        :class:`lfud.frames.FrameInferer`
``policy``      ``lfud.policies``      :class:`lfud.policy.Policy`
``robot``       ``lfud.robots``        :class:`lfud.robot.RobotBackend`
``perception``  ``lfud.perception``    :class:`lfud.perception.Perception`
``dataset``     ``lfud.datasets``      :class:`lfud.dataset.DemonstrationSource`
==============  =====================  ==================================

A third-party package adds an option without touching lfud by declaring, in its pyproject::

    [project.entry-points."lfud.segmenters"]
    hsmm = "my_package.segmenter:HSMMSegmenter"      # a class: becomes segmenter=hsmm
    # or
    hsmm = "my_package.segmenter:register"           # a function that stores its own config

An entry point naming a class is registered as ``{_target_: <class path>, <arg>: <default>...}``
with every constructor argument that has a plain default, so ``segmenter.<arg>=...`` overrides it
on the command line; an argument the run fills in (:data:`RUN_ARGUMENTS`: ``seed``) is registered
as ``seed: ${seed}``, the run's seed, as lfud's own configs say, so ``seed=S`` seeds it. An
entry point naming a function is called with no arguments and is expected to store its
config(s) in Hydra's ``ConfigStore`` itself (e.g. a dataclass with ``_target_``). Discovery
runs once per process before any Hydra app composes its config; a plugin that fails to load
produces a warning and is skipped, so one broken plugin cannot break the command line.

lfud's own option files list only what differs from their class's constructor: each starts with
``defaults: [/constructor/<group>/<name>@_here_, _self_]``, a node that
:func:`register_constructor_configs` stores as :func:`class_config` of the file's ``_target_``.
The composed config (and so ``.hydra/config.yaml``, ``segmenter.<option>=...`` overrides and
their misspelling hints) still holds every constructor option; :func:`load_plugin_yaml` reads
one such file alone the same way (tools, tests).
"""

from __future__ import annotations

import importlib.metadata
import inspect
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: config group -> entry-point group
PLUGIN_GROUPS: dict[str, str] = {
    "segmenter": "lfud.segmenters",
    "frames": "lfud.frames",
    "policy": "lfud.policies",
    "robot": "lfud.robots",
    "perception": "lfud.perception",
    "dataset": "lfud.datasets",
    "task": "lfud.tasks",
}


@dataclass(frozen=True)
class DiscoveredPlugin:
    """One third-party plugin found through an entry point."""

    group: str  #: Hydra config group, e.g. "segmenter"
    name: str  #: option name, e.g. "hsmm"
    value: str  #: "module:attribute" the entry point names
    distribution: str | None  #: the installed distribution that declares it


#: The repository root: lfud is installed in editable mode, and its config tree ``conf/`` lives beside the package.
REPO_ROOT = Path(__file__).resolve().parents[2]

_registered: dict[tuple[str, str], DiscoveredPlugin] | None = None
_CONFIG_VALUE_TYPES = (bool, int, float, str, type(None))
#: Constructor arguments the run fills in, and what a registered class's config says for them: the
#: run's own value (every app config has a top-level ``seed``), never the constructor's default,
#: which would seed every job of a sweep ``seed=0,1,2`` alike.
RUN_ARGUMENTS = {"seed": "${seed}"}


def class_config(cls: type) -> dict:
    """A Hydra config for ``cls``: its ``_target_`` and every constructor argument with a plain default.

    An argument of :data:`RUN_ARGUMENTS` (``seed``), with a default or without, gets the run's value
    (``seed: ${seed}``). Other arguments without a default, or with a default Hydra cannot hold, are
    left to the user (``+group.arg=value``).
    """
    node: dict = {"_target_": f"{cls.__module__}.{cls.__qualname__}"}
    for name, param in inspect.signature(cls).parameters.items():
        if param.kind in (param.VAR_POSITIONAL, param.VAR_KEYWORD):
            continue
        if name in RUN_ARGUMENTS:
            node[name] = RUN_ARGUMENTS[name]
            continue
        if param.default is param.empty:
            continue
        default = param.default
        if isinstance(default, tuple):
            default = list(default)
        if isinstance(default, _CONFIG_VALUE_TYPES) or (isinstance(default, list) and all(isinstance(v, _CONFIG_VALUE_TYPES) for v in default)):
            node[name] = default
    return node


#: the config group of the constructors' defaults: ``constructor/<group>/<name>``
CONSTRUCTOR_GROUP = "constructor"


def _constructor_entry(group: str, name: str) -> str:
    """The defaults-list entry by which ``conf/<group>/<name>.yaml`` extends its class's constructor."""
    return f"/{CONSTRUCTOR_GROUP}/{group}/{name}@_here_"


def _extends_constructor(path: Path, node: Any) -> bool:
    """Whether the option file ``conf/<group>/<name>.yaml`` (parsed: ``node``) extends its constructor's
    defaults; a ConfigError for a defaults list this module would compose wrongly."""
    from lfud.errors import ConfigError

    defaults = node.get("defaults") if isinstance(node, dict) else None
    if defaults is None:
        return False
    entry = _constructor_entry(path.parent.name, path.stem)
    # Other groups' choices may be overridden too ("override /perception@_global_.perception: ground_truth").
    own = [d for d in defaults if not (isinstance(d, dict) and len(d) == 1 and str(next(iter(d))).startswith("override "))]
    if own == ["_self_"]:
        return False
    if own != [entry, "_self_"] or not isinstance(node.get("_target_"), str):
        raise ConfigError(f"{path}: defaults must be [{entry}, _self_] (the constructor's defaults, then this file's "
                          f"values; overrides of other groups may come before _self_) beside a _target_, got {defaults!r}")
    return True


def register_constructor_configs() -> None:
    """Store ``constructor/<group>/<name>`` = :func:`class_config` of the ``_target_`` of each lfud option
    file ``conf/<group>/<name>.yaml`` that extends it, in Hydra's ConfigStore (imports those classes)."""
    import yaml
    from hydra.core.config_store import ConfigStore
    from hydra.utils import get_class

    store = ConfigStore.instance()
    for group in PLUGIN_GROUPS:
        for path in sorted((REPO_ROOT / "conf" / group).glob("*.yaml")):
            node = yaml.safe_load(path.read_text())
            if _extends_constructor(path, node):
                store.store(group=f"{CONSTRUCTOR_GROUP}/{group}", name=path.stem, node=class_config(get_class(node["_target_"])), provider="lfud")


def load_plugin_yaml(path: str | Path) -> Any:
    """The option file ``conf/<group>/<name>.yaml`` as Hydra composes it, read alone (an OmegaConf
    ``DictConfig``): its class's constructor defaults (:func:`class_config`), then the file's values over them.
    ``seed: ${seed}`` stays an interpolation: pass ``seed=`` to ``instantiate``."""
    from hydra.utils import get_class
    from omegaconf import OmegaConf

    path = Path(path)
    cfg = OmegaConf.load(path)
    if not _extends_constructor(path, OmegaConf.to_container(cfg)):  # the file's own text, interpolations unresolved
        return cfg
    del cfg["defaults"]
    return OmegaConf.merge(class_config(get_class(cfg._target_)), cfg)


def register_entry_point_plugins(*, refresh: bool = False) -> list[DiscoveredPlugin]:
    """Register lfud's constructor defaults (:func:`register_constructor_configs`), then find every
    installed lfud plugin and register its config with Hydra's ConfigStore.

    Idempotent: later calls return the plugins found by the first (``refresh=True`` looks again).
    """
    global _registered
    if _registered is not None and not refresh:
        return list(_registered.values())
    from hydra.core.config_store import ConfigStore

    register_constructor_configs()
    store = ConfigStore.instance()
    found: dict[tuple[str, str], DiscoveredPlugin] = {}
    for group, ep_group in PLUGIN_GROUPS.items():
        for ep in importlib.metadata.entry_points(group=ep_group):
            dist = ep.dist.name if ep.dist is not None else None
            try:
                obj = ep.load()
                if inspect.isclass(obj):
                    store.store(group=group, name=ep.name, node=class_config(obj), provider=dist)
                elif callable(obj):
                    obj()
                else:
                    raise TypeError(f"{ep.value} is neither a class nor a registration function")
            except Exception as err:  # a broken plugin must not break every app
                warnings.warn(f"lfud: skipping plugin '{ep.name}' of group '{ep_group}' ({ep.value}, from {dist}): {type(err).__name__}: {err}", stacklevel=2)
                continue
            found[(group, ep.name)] = DiscoveredPlugin(group, ep.name, ep.value, dist)
    _registered = found
    return list(found.values())


def registered_targets(group: str) -> dict[str, str]:
    """The ``_target_`` of every option of config group ``group`` that lfud knows, by option name.

    These are lfud's own (``conf/<group>/<name>.yaml``) and those of the installed plugins (their
    entry points, registered by :func:`register_entry_point_plugins`): code the user chose to
    install. A file a user is handed (a skill library's ``policy._target_``) may name only one of
    these, so it can never make lfud import a module of its choosing.
    """
    import yaml
    from hydra.core.config_store import ConfigNode, ConfigStore

    targets: dict[str, str] = {}
    for path in sorted((REPO_ROOT / "conf" / group).glob("*.yaml")):
        node = yaml.safe_load(path.read_text())
        if isinstance(node, dict) and isinstance(node.get("_target_"), str):
            targets[path.stem] = node["_target_"]
    register_entry_point_plugins()
    for name, entry in ConfigStore.instance().repo.get(group, {}).items():
        target = entry.node.get("_target_") if isinstance(entry, ConfigNode) and hasattr(entry.node, "get") else None
        if isinstance(target, str):
            targets.setdefault(name.removesuffix(".yaml"), target)
    return targets

"""Hydra plugin architecture: every config option instantiates its class, overrides select the
right one, and a third-party plugin installed as a package is found by its entry point."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.utils import get_class
from omegaconf import OmegaConf

import lfud.apps.common as common
from lfud.plugins import PLUGIN_GROUPS

REPO = Path(common.CONFIG_DIR).parent
CONF = Path(common.CONFIG_DIR)


def _options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


def test_every_plugin_group_has_options():
    for group in PLUGIN_GROUPS:
        assert _options(group), f"conf/{group}/ has no options"


@pytest.mark.parametrize("group", sorted(PLUGIN_GROUPS))
def test_every_option_names_a_class_in_lfud_plugins(group):
    for name in _options(group):
        cfg = OmegaConf.load(CONF / group / f"{name}.yaml")
        target = cfg.get("_target_")
        assert target and target.startswith("lfud.plugins."), f"conf/{group}/{name}.yaml: _target_ {target!r} is not in lfud.plugins"
        cls = get_class(target)
        assert isinstance(cls, type)


def _compose(config_name: str, overrides: list[str]):
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(version_base="1.3", config_dir=str(CONF)):
            return compose(config_name, overrides=overrides)
    finally:
        GlobalHydra.instance().clear()


@pytest.mark.parametrize("name", _options("segmenter"))
def test_segmenter_override_instantiates_that_class(name):
    from hydra.utils import instantiate

    from lfud.segmentation import Segmenter

    cfg = _compose("learn", [f"segmenter={name}"])
    expected = get_class(OmegaConf.load(CONF / "segmenter" / f"{name}.yaml")._target_)
    seg = instantiate(cfg.segmenter)
    assert type(seg) is expected
    assert isinstance(seg, Segmenter)


@pytest.mark.parametrize("name", _options("segmenter"))
def test_a_segmenter_yaml_lists_only_what_differs_from_its_constructor_and_composes_every_option(name):
    """conf/segmenter/<name>.yaml extends its constructor's defaults and restates none of them (``seed: ${seed}``
    is the run's seed, not a default); the composed node holds every constructor option, each at the file's
    value or the constructor's, as does the file read alone (:func:`lfud.plugins.load_plugin_yaml`)."""
    from lfud.plugins import class_config, load_plugin_yaml

    own = OmegaConf.to_container(OmegaConf.load(CONF / "segmenter" / f"{name}.yaml"))
    assert own.pop("defaults") == [f"/constructor/segmenter/{name}@_here_", "_self_"]
    constructor = class_config(get_class(own["_target_"]))
    restated = {k for k, v in own.items() if k not in ("_target_", "seed") and constructor[k] == v and type(constructor[k]) is type(v)}
    assert not restated, f"conf/segmenter/{name}.yaml restates the constructor's defaults of {sorted(restated)}"
    expected = {**constructor, **own, "seed": 7}
    composed = OmegaConf.to_container(_compose("learn", [f"segmenter={name}", "seed=7"]).segmenter, resolve=True)
    assert composed == expected
    alone = load_plugin_yaml(CONF / "segmenter" / f"{name}.yaml")
    assert OmegaConf.to_container(OmegaConf.merge(alone, {"seed": 7})) == expected


def test_a_constructor_option_a_yaml_leaves_out_is_overridden_without_a_plus():
    """``segmenter.anneal=linear`` (an option kept out of the YAMLs as of no gain) and an option that Niekum's preset
    leaves at the constructor's default compose plainly, as every option did when the YAMLs restated them."""
    cfg = _compose("learn", ["segmenter=bparhmm_niekum2013", "segmenter.anneal=linear", "segmenter.unique_z_moves=true", "segmenter.init_window=20"])
    assert (cfg.segmenter.anneal, cfg.segmenter.unique_z_moves, cfg.segmenter.init_window) == ("linear", True, 20)
    assert common.misspelled_option("learn", ["segmenter=arhmm", "segmenter.afine=true"]) == (
        "segmenter.afine is not an option of segmenter; did you mean segmenter.affine?")


def test_an_option_file_with_another_defaults_list_is_named(tmp_path):
    from lfud.errors import ConfigError
    from lfud.plugins import load_plugin_yaml

    path = tmp_path / "segmenter" / "copy.yaml"
    path.parent.mkdir()
    path.write_text("defaults:\n  - /constructor/segmenter/bparhmm@_here_\n  - _self_\n_target_: lfud.plugins.segmenters.bparhmm.BPARHMM\n")
    with pytest.raises(ConfigError, match=r"copy.yaml: defaults must be \[/constructor/segmenter/copy@_here_, _self_\]"):
        load_plugin_yaml(path)


def test_unknown_option_is_refused():
    from hydra.errors import MissingConfigException

    with pytest.raises(MissingConfigException, match="segmenter"):
        _compose("learn", ["segmenter=does_not_exist"])


PLUGIN_PYPROJECT = """
[build-system]
requires = ["setuptools"]
build-backend = "setuptools.build_meta"

[project]
name = "lfud-toy-plugin"
version = "0.0.1"

[project.entry-points."lfud.segmenters"]
toy_blocks = "lfud_toy_plugin:ToyBlockSegmenter"
toy_registered = "lfud_toy_plugin:register"

[project.entry-points."lfud.frames"]
broken = "lfud_toy_plugin:does_not_exist"
"""

PLUGIN_MODULE = '''
from dataclasses import dataclass

import numpy as np

from lfud.segmentation import Segmentation


class ToyBlockSegmenter:
    """Cuts every sequence into `num_blocks` equal blocks, labelled 0..num_blocks-1."""

    def __init__(self, num_blocks: int = 2):
        self.num_blocks = num_blocks

    def segment(self, sequences):
        return Segmentation([np.minimum(np.arange(len(s)) * self.num_blocks // len(s), self.num_blocks - 1) for s in sequences])


@dataclass
class ToyRegisteredConf:
    _target_: str = "lfud_toy_plugin.ToyBlockSegmenter"
    num_blocks: int = 3


def register():
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(group="segmenter", name="toy_registered", node=ToyRegisteredConf)
'''


@pytest.fixture(scope="module")
def installed_plugin(tmp_path_factory) -> Path:
    """Build and install a throwaway plugin package into a private site directory."""
    src = tmp_path_factory.mktemp("plugin_src")
    (src / "pyproject.toml").write_text(PLUGIN_PYPROJECT)
    (src / "lfud_toy_plugin.py").write_text(textwrap.dedent(PLUGIN_MODULE))
    site = tmp_path_factory.mktemp("plugin_site")
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation", "--no-index", "--target", str(site), str(src)],
        check=True, capture_output=True, text=True,
    )
    assert any(p.name.startswith("lfud_toy_plugin") and p.suffix == ".dist-info" for p in site.iterdir())
    return site


def _run_with_plugin(site: Path, args: list[str]) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(site)}
    return subprocess.run(args, capture_output=True, text=True, env=env, cwd=REPO, timeout=300)


def test_entry_point_plugin_is_selectable_on_the_command_line(installed_plugin, tmp_path):
    lfud_learn = Path(sys.executable).with_name("lfud-learn")
    res = _run_with_plugin(installed_plugin, [str(lfud_learn), "segmenter=toy_blocks", "segmenter.num_blocks=4", f"hydra.run.dir={tmp_path}", "--cfg", "job"])
    assert res.returncode == 0, res.stderr
    assert "_target_: lfud_toy_plugin.ToyBlockSegmenter" in res.stdout and "num_blocks: 4" in res.stdout
    # the broken entry point is reported and skipped, not fatal
    assert "skipping plugin 'broken'" in res.stderr


def test_entry_point_plugins_register_and_instantiate(installed_plugin):
    script = textwrap.dedent(
        f"""
        import numpy as np
        from hydra import compose, initialize_config_dir
        from hydra.utils import instantiate
        import lfud.apps.common
        from lfud.plugins import register_entry_point_plugins
        names = sorted((p.group, p.name) for p in register_entry_point_plugins())
        print(names)
        with initialize_config_dir(version_base="1.3", config_dir={str(CONF)!r}):
            for option in ("toy_blocks", "toy_registered"):
                cfg = compose("learn", overrides=["segmenter=" + option])
                seg = instantiate(cfg.segmenter)
                print(option, type(seg).__name__, seg.segment([np.zeros((12, 2))]).labels[0].tolist())
        """
    )
    res = _run_with_plugin(installed_plugin, [sys.executable, "-c", script])
    assert res.returncode == 0, res.stderr
    lines = res.stdout.strip().splitlines()
    assert lines[0] == "[('segmenter', 'toy_blocks'), ('segmenter', 'toy_registered')]"
    assert lines[1] == "toy_blocks ToyBlockSegmenter [0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1]"
    assert lines[2] == "toy_registered ToyBlockSegmenter [0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2]"


class SeededToySegmenter:
    """A plugin that takes a seed, as a third-party entry point would register it (:func:`lfud.plugins.class_config`)."""

    def __init__(self, seed: int = 0, num_blocks: int = 2):
        self.seed, self.num_blocks = seed, num_blocks


class RequiredSeedToyDataset:
    """A dataset plugin whose seed has no default."""

    def __init__(self, seed: int, num_episodes: int = 1):
        self.seed, self.num_episodes = seed, num_episodes


@pytest.fixture
def seeded_plugins():
    """The two classes above registered as ``segmenter=seeded_toy`` and ``dataset=seeded_toy``, as an entry point registers them."""
    from hydra.core.config_store import ConfigStore

    from lfud.plugins import class_config

    store = ConfigStore.instance()
    store.store(group="segmenter", name="seeded_toy", node=class_config(SeededToySegmenter))
    store.store(group="dataset", name="seeded_toy", node=class_config(RequiredSeedToyDataset))
    yield
    for group in ("segmenter", "dataset"):
        store.repo[group].pop("seeded_toy.yaml", None)


def test_a_registered_class_is_seeded_by_the_runs_seed(seeded_plugins):
    """``seed=S`` reaches an entry-point plugin (not its constructor default), so a sweep seed=0,1,2 gives
    three different jobs; ``segmenter.seed=5`` still seeds it alone; a seed without a default is filled too."""
    from lfud.pipeline import plugin_config
    from lfud.plugins import class_config

    assert class_config(SeededToySegmenter) == {"_target_": f"{__name__}.SeededToySegmenter", "seed": "${seed}", "num_blocks": 2}
    seeds = [plugin_config(cfg, "segmenter", seed=cfg.seed)["seed"]
             for cfg in (_compose("learn", ["segmenter=seeded_toy", f"seed={s}"]) for s in (0, 1, 2))]
    assert seeds == [0, 1, 2]
    cfg = _compose("run", ["segmenter=seeded_toy", "seed=1", "segmenter.seed=5"])
    assert plugin_config(cfg, "segmenter", seed=cfg.seed)["seed"] == 5
    for app in ("learn", "run", "viz_app"):  # the apps with a dataset group, viz (no seed of its own) too
        cfg = _compose(app, ["dataset=seeded_toy", "seed=7"])
        assert plugin_config(cfg, "dataset") == {"_target_": f"{__name__}.RequiredSeedToyDataset", "seed": 7, "num_episodes": 1}


@pytest.mark.parametrize("app", sorted(p.stem for p in CONF.glob("*.yaml")))
def test_every_app_config_has_the_seed_plugins_are_given(app):
    """A registered class's ``seed: ${seed}`` must resolve in whichever app composes it."""
    assert isinstance(_compose(app, []).seed, int)

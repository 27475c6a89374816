"""``lfud-replay``: replay a saved skill library in novel configurations, without re-learning.

    lfud-replay library=outputs/<date>/<time>/library
    lfud-replay library=... replay.num_configs=10 replay.translation_only=true

Writes ``replay.json`` (the same ``replay.*`` keys as ``lfud-run``'s ``metrics.json``) into the
Hydra output directory and prints the success rate.
"""

from __future__ import annotations

import lfud.apps  # noqa: F401  (process environment first)

import hydra
from omegaconf import DictConfig

from lfud.apps.common import CONFIG_DIR, check_overrides
from lfud.files import user_path


@lfud.apps.safe_children
@check_overrides("replay_app")
@hydra.main(version_base="1.3", config_path=CONFIG_DIR, config_name="replay_app")
def main(cfg: DictConfig) -> None:
    from lfud.apps.common import output_dir, user_errors_reported
    from lfud.files import write_json_atomic
    from lfud.outputs import REPLAY_JSON
    from lfud.pipeline import build, replay, replay_metrics, replay_summary_lines
    from lfud.skills import SkillLibrary

    with user_errors_reported(cfg):
        from lfud.files import check_writable

        check_writable(output_dir() / REPLAY_JSON, "output")  # before the trials, not after
        library = SkillLibrary.load(user_path(cfg.library))
        with build(cfg, "viz") as viz:
            trials = replay(cfg, library, viz)
        metrics = replay_metrics(trials)
        write_json_atomic(output_dir() / REPLAY_JSON, metrics)
        print("\n".join(replay_summary_lines(metrics)))
        print(f"outputs in {output_dir()}")


if __name__ == "__main__":
    main()

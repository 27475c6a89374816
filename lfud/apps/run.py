"""``lfud-run``, the main job: learn from the demonstrations, then replay and evaluate.

    lfud-run
    lfud-run seed=3 segmenter=arhmm

Writes ``metrics.json`` (documented keys, see :func:`lfud.pipeline.run_metrics`) and
``summary.txt`` into the Hydra output directory, plus the learning outputs of ``lfud-learn``.
"""

from __future__ import annotations

import lfud.apps  # noqa: F401  (process environment first)

import hydra
from omegaconf import DictConfig

from lfud.apps.common import CONFIG_DIR, check_overrides, flag


@lfud.apps.safe_children
@check_overrides("run")
@hydra.main(version_base="1.3", config_path=CONFIG_DIR, config_name="run")
def main(cfg: DictConfig) -> None:
    from lfud.apps.common import output_dir, user_errors_reported
    from lfud.pipeline import build, check_run_folder, run

    with user_errors_reported(cfg):
        out = output_dir()
        check_run_folder(out, flag(cfg, "overwrite"))  # before minutes of learning, not after
        with build(cfg, "viz") as viz:
            summary = run(cfg, out, viz)
        print(summary)
        print(f"outputs in {out}")


if __name__ == "__main__":
    main()

"""``lfud-learn``: demonstrations -> preprocessing -> segmentation, written to the output directory.

    lfud-learn                                  # the embedded dataset, default segmenter
    lfud-learn segmenter=arhmm segmenter.num_states=6
    lfud-learn dataset.root=/path/to/lerobot/dataset seed=3

Writes into the Hydra output directory: ``segmentation.npz`` (labels per demonstration at the
segmentation rate and at the demonstration's own rate), ``learn.json`` (segments, labels used
per demonstration, log-likelihood, times) and prints a summary. A run folder that holds an earlier
run's outputs (``hydra.run.dir=`` an existing one) is refused unless ``overwrite=true``, which
replaces them all together (:func:`lfud.pipeline.save_learn_outputs`).
"""

from __future__ import annotations

import lfud.apps  # noqa: F401  (process environment first)

import logging

import hydra
from omegaconf import DictConfig

from lfud.apps.common import CONFIG_DIR, check_overrides, flag
from lfud.pipeline import learn

log = logging.getLogger("lfud.learn")


@lfud.apps.safe_children
@check_overrides("learn")
@hydra.main(version_base="1.3", config_path=CONFIG_DIR, config_name="learn")
def main(cfg: DictConfig) -> None:
    from lfud.apps.common import output_dir, user_errors_reported
    from lfud.pipeline import build, check_run_folder

    with user_errors_reported(cfg):
        check_run_folder(output_dir(), flag(cfg, "overwrite"))  # before minutes of learning, not after
        with build(cfg, "viz") as viz:
            result = learn(cfg, output_dir(), viz)
        print(result.summary())
        print(f"outputs in {output_dir()}")


if __name__ == "__main__":
    main()

"""``lfud-record``: record the paper's seven demonstrations in simulation into a LeRobot dataset.

    lfud-record                                                  # into the run's output directory
    lfud-record output=datasets/whiteboard_survey overwrite=true # regenerate the embedded default
    lfud-record seed=3 demonstrator.time_scale=0.8

The object poses stored with each episode are what the configured perception plugin reports on
the episode's first camera frame; the simulator's true poses are stored beside them for
evaluation.
"""

from __future__ import annotations

import lfud.apps  # noqa: F401  (process environment first)

import hydra
from omegaconf import DictConfig

from lfud.apps.common import CONFIG_DIR, check_overrides, flag
from lfud.files import user_path
from lfud.recording import record_demonstrations


@lfud.apps.safe_children
@check_overrides("record")
@hydra.main(version_base="1.3", config_path=CONFIG_DIR, config_name="record")
def main(cfg: DictConfig) -> None:
    from lfud.apps.common import user_errors_reported
    from lfud.dataset import check_output, save_demonstrations, summarize
    from lfud.pipeline import build

    with user_errors_reported(cfg):
        output = user_path(cfg.output)
        check_output(output, flag(cfg, "overwrite"), "overwrite=true")  # say so before minutes of recording, not after
        backend = build(cfg, "robot")
        try:
            demos = record_demonstrations(backend, build(cfg, "perception", seed=cfg.seed), build(cfg, "demonstrator"), seed=cfg.seed, progress=True)
        finally:
            backend.close()
        with build(cfg, "viz") as viz:
            for k, demo in enumerate(demos):
                if demo.camera:
                    viz.log_camera(demo.camera, object_poses=demo.object_poses, name=f"demo_{k}")
        root = save_demonstrations(demos, output, repo_id=cfg.repo_id, overwrite=flag(cfg, "overwrite"), progress=False)
        print(summarize(demos))
        print(f"dataset written to {root}")


if __name__ == "__main__":
    main()

"""``lfud-record``: record a task's demonstrations in simulation into a LeRobot dataset.

    lfud-record                                                  # into the run's output directory
    lfud-record output=datasets/whiteboard_survey overwrite=true # regenerate the embedded default
    lfud-record robot=metaworld task=metaworld task.name=pick-place-v3 perception=ground_truth num_demonstrations=10

The task's demonstrator performs the demonstrations (the whiteboard survey: the paper's seven); one
that does not achieve the task is skipped and counted. The object poses stored with each episode are
what the configured perception plugin reports at the episode's start; the simulator's true poses are
stored beside them for evaluation.
"""

from __future__ import annotations

import lfud.apps  # noqa: F401  (process environment first)

import hydra
from omegaconf import DictConfig

from lfud.apps.common import CONFIG_DIR, check_overrides, flag
from lfud.files import user_path


@lfud.apps.safe_children
@check_overrides("record")
@hydra.main(version_base="1.3", config_path=CONFIG_DIR, config_name="record")
def main(cfg: DictConfig) -> None:
    from hydra.utils import instantiate

    from lfud.apps.common import user_errors_reported
    from lfud.dataset import check_output, save_demonstrations, summarize
    from lfud.pipeline import build, build_task, perception_config, robot_factory
    from lfud.recording import record_demonstrations

    with user_errors_reported(cfg):
        output = user_path(cfg.output)
        check_output(output, flag(cfg, "overwrite"), "overwrite=true")  # say so before minutes of recording, not after
        task = build_task(cfg)
        perception = instantiate(perception_config(cfg, task))
        backend = robot_factory(cfg, task)()
        try:
            recorded = record_demonstrations(backend, task, perception, seed=cfg.seed, num_demonstrations=cfg.num_demonstrations,
                                             progress=True)
        finally:
            backend.close()
        demos = recorded.demos
        with build(cfg, "viz") as viz:
            for k, demo in enumerate(demos):
                if demo.camera:
                    viz.log_camera(demo.camera, object_poses=demo.object_poses, name=f"demo_{k}", task=task)
        root = save_demonstrations(demos, output, repo_id=cfg.repo_id, overwrite=flag(cfg, "overwrite"), progress=False)
        print(summarize(demos))
        print(recorded.summary())
        print(f"dataset written to {root}")


if __name__ == "__main__":
    main()

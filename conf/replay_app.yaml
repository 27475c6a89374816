# lfud-replay: replay a saved skill library (written by lfud-learn / lfud-run into <output>/library)
# in novel configurations, without re-learning.
#   lfud-replay library=outputs/2026-12-13/15-00-00/library replay.num_configs=10
defaults:
  - perception: ground_truth
  - robot: mujoco
  - task: whiteboard_survey
  - replay: default
  - viz: none
  - _self_

library: ???               # folder of a saved skill library
seed: 0

hydra:
  job:
    chdir: false
  callbacks:
    record_failure:
      _target_: lfud.sweeps.RecordFailure

# lfud-run, the main job: learn from the dataset (segment, infer frames, build the skill library),
# then replay the task in novel configurations and report the success rate.
#   lfud-run                                  # embedded default dataset, default plugins
#   lfud-run replay.num_configs=10 seed=3
#   lfud-run segmenter=arhmm segmenter.num_states=8
defaults:
  - dataset: whiteboard_survey
  - preprocess: default
  - segmenter: bparhmm
  - frames: endpoint_cluster
  - policy: dmp
  - perception: aruco         # the tags as the head camera sees them (perception=ground_truth: the simulator's poses)
  - robot: mujoco             # the robot backend (mujoco: the simulated PR2; metaworld: MetaWorld's Sawyer)
  - task: whiteboard_survey   # what is done, and its success check; task=metaworld task.name=<v3 task> also picks robot=metaworld, perception=ground_truth
  - replay: default
  - viz: none             # viz=rerun writes lfud.rrd into the output directory
  - _self_

seed: 0
overwrite: false           # true: replace an earlier run's outputs in this run folder (hydra.run.dir=...), all together

hydra:
  job:
    chdir: false
  callbacks:
    refuse_earlier_run:        # an earlier run's folder (hydra.run.dir=...) is refused before Hydra writes into it
      _target_: lfud.apps.common.RefuseEarlierRun
    record_failure:            # a failed job leaves error.txt in its output directory (sweeps report it)
      _target_: lfud.sweeps.RecordFailure

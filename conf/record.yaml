# lfud-record: the scripted demonstrator performs the paper's seven demonstrations in the simulator
# and they are written as a LeRobot dataset.
#   lfud-record                                        # into this run's output directory
#   lfud-record output=datasets/whiteboard_survey overwrite=true   # regenerate the embedded default
defaults:
  - robot: mujoco
  - perception: aruco         # the tags as the head camera sees them (perception=ground_truth: the simulator's poses)
  - viz: none             # viz=rerun writes lfud.rrd into the output directory
  - _self_

demonstrator:
  _target_: lfud.plugins.tasks.whiteboard_survey.demonstrator.ScriptedDemonstrator
  time_scale: 1.0          # < 1 records faster, shorter demonstrations

seed: 0                    # variability of the demonstrations (same seed, same dataset)
output: ${hydra:runtime.output_dir}/dataset   # relative paths are taken from the current directory
overwrite: false           # refuse to replace an existing dataset unless true
repo_id: lfud/whiteboard_survey

hydra:
  job:
    chdir: false
  callbacks:
    record_failure:            # a failed job leaves error.txt in its output directory (sweeps report it)
      _target_: lfud.sweeps.RecordFailure

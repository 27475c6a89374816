# lfud-record: the task's scripted demonstrator performs its demonstrations in the simulator (the
# whiteboard survey: the paper's seven) and they are written as a LeRobot dataset.
#   lfud-record                                        # into this run's output directory
#   lfud-record output=datasets/whiteboard_survey overwrite=true   # regenerate the embedded default
defaults:
  - perception: aruco         # the tags as the head camera sees them (perception=ground_truth: the simulator's poses)
  - robot: mujoco
  - task: whiteboard_survey   # the task whose demonstrator records (task=metaworld task.name=<v3 task>: MetaWorld, its expert)
  - viz: none             # viz=rerun writes lfud.rrd into the output directory
  - _self_

seed: 0                    # variability of the demonstrations (same seed, same dataset)
num_demonstrations: null   # how many (null: the task's own plan; a task with an endless plan needs a number)
output: ${hydra:runtime.output_dir}/dataset   # relative paths are taken from the current directory
overwrite: false           # refuse to replace an existing dataset unless true
repo_id: lfud/${task.name}       # the dataset's LeRobot repository id (nothing is uploaded)

hydra:
  job:
    chdir: false
  callbacks:
    record_failure:            # a failed job leaves error.txt in its output directory (sweeps report it)
      _target_: lfud.sweeps.RecordFailure

# lfud-viz: look at a dataset, and optionally at a learned segmentation, in rerun without
# re-running the sampler.
#   lfud-viz                                          # the embedded dataset -> <output dir>/lfud.rrd
#   lfud-viz learn_dir=outputs/2026-12-13/10-00-00    # + segments coloured by skill, from lfud-learn
#   lfud-viz spawn=true                               # stream to a live viewer instead of a file
#   lfud-viz dataset.root=/path/to/dataset output=/tmp/demos.rrd
# learn_dir is an lfud-learn output folder (segmentation.npz, learn.json); the preprocessing must
# be the one that run used (same preprocess options), so the labels fit the resampled series.
defaults:
  - dataset: whiteboard_survey
  - preprocess: default
  - task: whiteboard_survey   # what is drawn of the scene (checkboxes, tags); task=metaworld for a MetaWorld dataset
  - _self_

output: null      # .rrd path (relative: from the current directory); null: <hydra output dir>/lfud.rrd (none with spawn=true)
overwrite: false  # true: replace an existing .rrd at output (never any other file)
spawn: false      # stream to a rerun viewer (started if none runs)
learn_dir: null   # an lfud-learn output directory, or null
cameras: true     # log each demonstration's first head-camera frame
seed: 0           # the run's seed, for a plugin that takes one (every app has it: seed: ${seed} in a plugin's config)

hydra:
  job:
    chdir: false
  callbacks:
    record_failure:   # a failed job leaves error.txt in its output directory (sweeps report it)
      _target_: lfud.sweeps.RecordFailure

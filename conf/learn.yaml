# lfud-learn: demonstrations -> preprocessing -> segmentation (-> frames, skills in later stages).
defaults:
  - dataset: whiteboard_survey
  - preprocess: default
  - segmenter: bparhmm
  - frames: endpoint_cluster
  - policy: dmp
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

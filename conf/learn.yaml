# lfud-learn: demonstrations -> preprocessing -> segmentation (-> frames, skills in later stages).
defaults:
  - dataset: whiteboard_survey
  - preprocess: default
  - segmenter: bparhmm
  - frames: endpoint_cluster
  - policy: dmp
  - _self_

seed: 0

hydra:
  job:
    chdir: false

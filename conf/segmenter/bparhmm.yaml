# Beta-process AR-HMM (Fox et al. 2009/2014) with Hughes et al.'s data-driven births and split-merge.
# Every option of the constructor (lfud.plugins.segmenters.bparhmm.BPARHMM: its docstring says how
# its defaults were chosen: the moves on the whiteboard demonstrations, then the noise prior and the
# chain rule (chain_selection: aligned_majority) on the segmentation panel, README "The
# segmentation panel") at its default, then only what this config changes. Options screened without
# gain (split_merge_selection, anneal*, unique_z_moves; on the panel also affine and the chain rules
# log_joint, log_likelihood and min_expected_hamming) stay off; the benchmarks' --set and overrides such as
# segmenter.chain_selection=log_likelihood turn them on; so do sigma_shrinkage: ledoit_wolf (the noise prior's
# covariance shrunk towards its diagonal) and sample_sigma_shrinkage: true (that shrinkage sampled), screened on
# the panel and not adopted (README).
defaults:
  - /constructor/segmenter/bparhmm@_here_
  - _self_

_target_: lfud.plugins.segmenters.bparhmm.BPARHMM
seed: ${seed}               # the run's seed (seed=N); segmenter.seed=N seeds the segmenter alone
n_jobs: 2                   # the app runs two chains at a time (the constructor: 1, in-process)
progress: true              # the app shows a progress bar per chain (the constructor: none)

# Mocap6 preset of the BP-AR-HMM. TUNED ON MOCAP6 ITSELF: Mocap6 is therefore NOT held-out data
# for this preset (the default bparhmm.yaml's moves were chosen on the whiteboard demonstrations, its
# noise prior on the segmentation panel, of which Mocap6 is one set). Everything equals bparhmm.yaml as it was before the
# segmentation panel re-chose its noise prior (pinned below, so that the preset's Mocap6 numbers hold),
# except dof_offset.
# Screened on Mocap6 against d+2, d+10, d+14 and other settings (tools/results/segmentation_mocap6.md);
# the moves split_merge_selection, anneal and unique_z_moves were screened too and stay off (the
# constructor's defaults): none improved the Hamming distance there, and each costs time.
defaults:
  - /constructor/segmenter/bparhmm_mocap6@_here_
  - _self_

_target_: lfud.plugins.segmenters.bparhmm.BPARHMM
seed: ${seed}               # the run's seed (seed=N); segmenter.seed=N seeds the segmenter alone
n_jobs: 2                   # the app runs two chains at a time (the constructor: 1, in-process)
progress: true              # the app shows a progress bar per chain (the constructor: none)
# inverse-Wishart dof d + 6 instead of d + 2 (Niekum's getModel.m: "If oversegmenting, try d+6"): the
# prior holds each state's noise covariance nearer its mean sigma_scale * cov(first differences), so a
# behaviour is no longer cut into low-noise sub-phases (17 -> 12 labels on Mocap6)
dof_offset: 6.0
# the noise prior of the default before the panel: E[Sigma] = 1.0 * cov(first differences within sequences)
# (the full covariance, as the constructor's default)
sigma_scale: 1.0
include_junction_differences: false
# the chain rule of the default before the panel chose min_expected_hamming
chain_selection: log_likelihood

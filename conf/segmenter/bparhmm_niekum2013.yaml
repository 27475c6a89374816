# Niekum (2013) settings for Fox's BP-AR-HMM (reference/bparhmm.md §3). Every option of the
# constructor (lfud.plugins.segmenters.bparhmm.BPARHMM) at its default, then what Niekum does
# differently. Kept at the constructor's defaults because his are the same: AR(1), dof = d + 2,
# alpha = 1, c = 1, 2 initial blocks per sequence, 10 chains.
defaults:
  - /constructor/segmenter/bparhmm_niekum2013@_here_
  - _self_

_target_: lfud.plugins.segmenters.bparhmm.BPARHMM
seed: ${seed}               # the run's seed (seed=N); segmenter.seed=N seeds the segmenter alone
n_jobs: 2                   # the app runs two chains at a time (the constructor: 1, in-process)
progress: true              # the app shows a progress bar per chain (the constructor: none)
num_iterations: 500         # his 500 sweeps per chain
chain_selection: log_likelihood  # the chain with the highest final log-likelihood kept, as Fox's toolbox does
# his hyperpriors ("Don't ever change these") and initial values
kappa: 100.0
gamma: 0.1
alpha_prior_shape: 1.0
alpha_prior_rate: 1.0
kappa_prior_shape: 100.0
kappa_prior_rate: 1.0
gamma_prior_shape: 0.1
gamma_prior_rate: 1.0
alpha_proposal_variance: 1.0
kappa_proposal_variance: 100.0
hyperparameter_mh_iterations: 50
# his MNIW prior: K = I, E[Sigma] = 2.0 * diag(cov(first differences)) with the differences across
# sequence junctions included, the adjacent ones of the recorded order (the default's sigma_scale 2,
# include_junction_differences and junction_pairs), the covariance's diagonal only, and MATLAB's
# ddof = 1 (his code)
precision_scale: 1.0
diagonal_sigma_scale: true
difference_ddof: 1
# Fox's moves only: prior birth proposals, the block start, no split-merge
birth_proposal: prior
init_shared_features: 0
split_merge: false
split_merge_trials: 5       # unused while split_merge is off; the count split_merge=true has given this preset

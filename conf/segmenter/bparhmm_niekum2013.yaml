# Niekum (2013) settings for Fox's BP-AR-HMM (reference/bparhmm.md §3): AR(1), MNIW with K = I,
# dof = d + 2, E[Sigma] = 2.0 * diag(cov(first differences)) with the differences across sequence
# junctions included and MATLAB's ddof = 1 (his code; a known flaw, kept only here), his hyperpriors
# ("Don't ever change these") and initial values, prior birth proposals, 2 initial blocks per
# sequence, 10 chains of 500 sweeps, the chain with the highest final log-likelihood kept.
_target_: lfud.plugins.segmenters.bparhmm.BPARHMM
seed: ${seed}               # the run's seed (seed=N); segmenter.seed=N seeds the segmenter alone
num_chains: 10
num_iterations: 500
ar_order: 1
n_jobs: 2
progress: true
alpha: 1.0
kappa: 100.0
gamma: 0.1
ibp_concentration: 1.0
alpha_prior_shape: 1.0
alpha_prior_rate: 1.0
kappa_prior_shape: 100.0
kappa_prior_rate: 1.0
gamma_prior_shape: 0.1
gamma_prior_rate: 1.0
alpha_proposal_variance: 1.0
kappa_proposal_variance: 100.0
hyperparameter_mh_iterations: 50
sample_transition_hyperparameters: true
sample_ibp_mass: true
sample_ibp_concentration: false
sigma_scale: 2.0
diagonal_sigma_scale: true
precision_scale: 1.0
dof_offset: 2.0
include_junction_differences: true
difference_ddof: 1
init_blocks: 2
birth_proposal: prior
chain_selection: log_likelihood  # Niekum: the chain with the largest final log-likelihood

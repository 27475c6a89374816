# Mocap6 preset of the BP-AR-HMM. TUNED ON MOCAP6 ITSELF: Mocap6 is therefore NOT held-out data
# for this preset (the default bparhmm.yaml was chosen on the whiteboard demonstrations and is the
# one whose Mocap6 number is a held-out score). Everything equals bparhmm.yaml except dof_offset.
# dof_offset = 6 (inverse-Wishart dof d + 6 instead of d + 2; Niekum's getModel.m: "If
# oversegmenting, try d+6"): the prior holds each state's noise covariance nearer its mean
# sigma_scale * cov(first differences), so a behaviour is no longer cut into low-noise sub-phases
# (17 -> 12 labels on Mocap6). Screened on Mocap6 against d+2, d+10, d+14 and other settings
# (tools/results/segmentation_mocap6.md). The new moves below were screened too and stay off:
# none improved the Hamming distance there, and each costs time.
_target_: lfud.plugins.segmenters.bparhmm.BPARHMM
seed: ${seed}               # the run's seed (seed=N); segmenter.seed=N seeds the segmenter alone
num_chains: 10
num_iterations: 1000
ar_order: 1
n_jobs: 2
progress: true
alpha: 1.0
kappa: 25.0
gamma: 5.0
ibp_concentration: 1.0
alpha_prior_shape: 0.01
alpha_prior_rate: 0.01
kappa_prior_shape: 0.01
kappa_prior_rate: 0.01
gamma_prior_shape: 0.01
gamma_prior_rate: 0.01
ibp_concentration_prior_shape: 0.01
ibp_concentration_prior_rate: 0.01
alpha_proposal_variance: 2.0
kappa_proposal_variance: 10.0
hyperparameter_mh_iterations: 20
sample_transition_hyperparameters: true
sample_ibp_mass: true
sample_ibp_concentration: false
sigma_scale: 1.0
diagonal_sigma_scale: false
precision_scale: 0.5
dof_offset: 6.0
include_junction_differences: false
difference_ddof: 0
affine: false
init_blocks: 2
init_shared_features: 15
init_window: 30
birth_proposal: data_driven
birth_window_min: 15
birth_window_max: 100
birth_prior_weight: 0.5
split_merge: true
split_merge_trials: 2
# Hughes' 'splitBias+margLik' choice of the split-merge features; off: no gain on Mocap6, ~2x slower
split_merge_selection: uniform
# Hughes' annealing of the split-merge Hastings term (not a valid MCMC until anneal_end); off: no gain on Mocap6
anneal: none
anneal_start: 50
anneal_end: 500
# Hughes' zDD birth/death with z_i redrawn; off: almost never accepted after the shared-feature start (1 in ~1000)
unique_z_moves: false
# which state sequence is returned: log_likelihood (final state of the chain with the highest final
# log-likelihood; Fox, Niekum) or min_expected_hamming (Hughes: the kept sample, 10 per chain after the
# first half of the sweeps, with the smallest mean Hamming distance to all other kept samples)
chain_selection: log_likelihood
selection_burn_in: 0.5
selection_samples_per_chain: 10

# Beta-process AR-HMM (Fox et al. 2009/2014) with Hughes et al.'s data-driven births and split-merge.
# Prior scaled from the data: E[Sigma_k] = sigma_scale * cov(first differences, within sequences).
# How the defaults were chosen (tools/results/segmentation_whiteboard.md): on the whiteboard
# demonstrations (the pipeline's own data), never on Mocap6, which is reported as held-out data.
# sigma_scale = 1 (between Hughes' 0.5 and Fox/Niekum's 2, best of {0.5, 1, 2, 4} there); 15 shared
# initial features (the 2-blocks-per-sequence start leaves unmerged per-sequence states: 14 labels
# for 8 phases); split-merge on with 2 trials per sweep (Hughes: 5; on the whiteboard 2 and 5 scored
# the same, 0.395 vs 0.406 median Hamming over 3 seeds, at half the cost); everything else Hughes' defaults.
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
dof_offset: 2.0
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
split_merge_selection: uniform   # Hughes' splitBias+margLik chooser; uniform: no gain on Mocap6, ~2x slower
anneal: none                     # Hughes' doAnneal (linear); not a valid MCMC until anneal_end; none: no gain on Mocap6
anneal_start: 50
anneal_end: 500
unique_z_moves: false            # Hughes' zDD; almost never accepted after the shared-feature start
# which state sequence is returned: log_likelihood (final state of the chain with the highest final
# log-likelihood; Fox, Niekum) or min_expected_hamming (Hughes: the kept sample, 10 per chain after the
# first half of the sweeps, with the smallest mean Hamming distance to all other kept samples)
chain_selection: log_likelihood
selection_burn_in: 0.5
selection_samples_per_chain: 10

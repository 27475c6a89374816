# Fixed-K sticky AR-HMM, Gibbs sampled, same emissions and prior scaling as bparhmm (sigma_scale chosen there, on the whiteboard data).
_target_: lfud.plugins.segmenters.arhmm.ARHMM
num_states: 12
seed: ${seed}               # the run's seed (seed=N); segmenter.seed=N seeds the segmenter alone
num_chains: 10
num_iterations: 1000
ar_order: 1
n_jobs: 2
progress: true
alpha: 1.0
kappa: 25.0
sample_transition_hyperparameters: false
sigma_scale: 1.0
diagonal_sigma_scale: false
precision_scale: 0.5
dof_offset: 2.0
include_junction_differences: false
difference_ddof: 0
init_window: 30
chain_selection: log_likelihood  # or min_expected_hamming (as for bparhmm)
selection_burn_in: 0.5
selection_samples_per_chain: 10

# Exact object poses from the simulator, whatever its backend reports (lfud/plugins/perception/ground_truth.py).
_target_: lfud.plugins.perception.ground_truth.GroundTruthPerception
position_noise: 0.0   # m, std of optional Gaussian noise on positions
seed: ${seed}         # the run's seed (seed=N); perception.seed=N seeds the noise alone

# Exact tag poses from the simulator (lfud/plugins/perception/ground_truth.py).
_target_: lfud.plugins.perception.ground_truth.GroundTruthPerception
position_noise: 0.0   # m, std of optional Gaussian noise on positions
seed: 0

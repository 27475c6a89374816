# Niekum's per-segment DMP (sniekum/dmp) on the 7 pose dimensions; the gripper follows the
# demonstration's profile in scaled time. See lfud/plugins/policies/dmp.py.
_target_: lfud.plugins.policies.dmp.DMPPolicy
K: 100.0                  # spring gain
D: null                   # damping; null = 2*sqrt(K), critically damped
approximator: linear      # linear (Niekum 2014+) | fourier (Niekum 2012) | rbf
num_bases: 50             # Fourier order or number of Gaussians (ignored by linear)
integrator: implicit      # implicit (backward Euler, exact inverse of the targets) | explicit (Niekum)
integrate_iter: 1         # integration sub-steps per plan step
goal_threshold: 0.01      # per dimension (m / quaternion component); <= 0 ignores a dimension
max_duration_factor: 5.0  # plans are cut at this multiple of tau
orientation: components   # components (the paper) | quaternion (Ude et al. 2014)

# Two jobs at a time on this machine (hydra-joblib-launcher, loky worker processes):
#   lfud-run --multirun seed=0,1,2,3 hydra/launcher=joblib_2
# The same as `hydra/launcher=joblib hydra.launcher.n_jobs=2`. A worker process is reused for
# several jobs, so lerobot/torch are imported once per worker, not once per job. Give each job
# one segmenter process (segmenter.n_jobs=1) and one replay process (replay.n_jobs=1) so that
# 2 jobs use 2 cores.
defaults:
  - joblib

n_jobs: 2

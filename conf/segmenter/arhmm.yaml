# Fixed-K sticky AR-HMM, Gibbs sampled, with the emission code and prior-scaling options of bparhmm at the
# ARHMM constructor's own defaults (sigma_scale 1, no junction differences, likelihood rule): the panel's arhmm rows.
# Every option of the constructor (lfud.plugins.segmenters.arhmm.ARHMM: its docstring) at its
# default, then only what this config changes:
defaults:
  - /constructor/segmenter/arhmm@_here_
  - _self_

_target_: lfud.plugins.segmenters.arhmm.ARHMM
seed: ${seed}               # the run's seed (seed=N); segmenter.seed=N seeds the segmenter alone
n_jobs: 2                   # the app runs two chains at a time (the constructor: 1, in-process)
progress: true              # the app shows a progress bar per chain (the constructor: none)

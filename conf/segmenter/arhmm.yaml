# Fixed-K sticky AR-HMM, Gibbs sampled, same emissions and prior scaling as bparhmm.
# Every option of the constructor (lfud.plugins.segmenters.arhmm.ARHMM: its docstring) at its
# default, then only what this config changes:
defaults:
  - /constructor/segmenter/arhmm@_here_
  - _self_

_target_: lfud.plugins.segmenters.arhmm.ARHMM
seed: ${seed}               # the run's seed (seed=N); segmenter.seed=N seeds the segmenter alone
n_jobs: 2                   # the app runs two chains at a time (the constructor: 1, in-process)
progress: true              # the app shows a progress bar per chain (the constructor: none)

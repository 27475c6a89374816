# @package _global_
# An example sweep of lfud-run, written as config instead of a long command line.
#
#   lfud-run +sweep=example                                     # 12 jobs, one after another
#   lfud-run +sweep=example hydra/launcher=joblib hydra.launcher.n_jobs=2   # 2 at a time
#   lfud-run +sweep=example hydra/launcher=slurm hydra.launcher.partition=cpu  # on a SLURM cluster
#   lfud-sweep-collect multirun/sweep_example/<date>_<time> --plot frames.distance_threshold --hue segmenter
#
# How it works (Hydra 1.3):
# - `+sweep=example` appends this file to lfud-run's defaults list; `# @package _global_` above
#   merges it at the root of the config (so `segmenter:` below is cfg.segmenter, `hydra:` is
#   Hydra's own config), after run.yaml and its group options: the values here win over them.
# - `hydra.mode: MULTIRUN` makes it a sweep without `--multirun` on the command line.
# - `hydra.sweeper.params` is the sweep: the basic sweeper runs the cartesian product of the
#   comma-separated values (2 x 2 x 3 = 12 jobs here). Group options (`segmenter: bparhmm,arhmm`)
#   and plain keys sweep alike. A key given on the command line replaces its entry here
#   (`lfud-run +sweep=example seed=0` runs 4 jobs); other sweep syntax works too:
#   `range(0,5)`, `choice(...)`, `glob(*)` (https://hydra.cc/docs/advanced/override_grammar/extended/).
# - Only sweep keys that every swept option has: `segmenter.kappa` exists in bparhmm and arhmm, but
#   `segmenter.gamma` exists only in bparhmm: Hydra composes every job's config before starting
#   any, and the whole sweep stops with "Could not override 'segmenter.gamma' ... Key 'gamma' is not
#   in struct". Split such a sweep in two (one per segmenter).
# - Each job's overrides land in <job>/.hydra/overrides.yaml, its config in <job>/.hydra/config.yaml,
#   its results in <job>/metrics.json; a job that raises writes <job>/error.txt (the callback below)
#   and the other jobs still run; lfud-run exits non-zero at the end if any job failed.
hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/sweep_example/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  sweeper:
    params:
      segmenter: bparhmm,arhmm
      frames.distance_threshold: 0.03,0.05   # m, endpoint clustering link distance
      seed: 0,1,2
  callbacks:
    # a failed job's exception goes into its own error.txt (lfud.sweeps.RecordFailure)
    record_failure:
      _target_: lfud.sweeps.RecordFailure

# Small settings so that each job takes seconds, not the full 10 chains x 1000 sweeps.
segmenter:
  num_chains: 2
  num_iterations: 100
  n_jobs: 1          # jobs run in parallel already (joblib / SLURM): one chain process each
  progress: false    # no progress bars interleaved from parallel jobs

# Each job replays in a few novel configurations instead of the 100 of the full protocol:
replay:
  num_configs: 5
  n_jobs: 1          # one simulator process per job, as for the segmenter

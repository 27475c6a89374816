# A SLURM cluster through hydra-submitit-launcher: every job of the sweep becomes one task of a
# SLURM job array, submitted with sbatch from the login node; the launching command waits for
# them, like the local launchers, and its exit status is non-zero if any job failed.
#   lfud-run +sweep=example hydra/launcher=slurm hydra.launcher.partition=<your partition>
# The repository and .venv must be on a file system the compute nodes share (jobs run with the
# same Python interpreter). Each job's stdout/stderr go to <sweep_dir>/.submitit/<job id>/.
# Any field of hydra-submitit-launcher's SlurmQueueConf can be overridden the same way
# (qos, account, constraint, gres, additional_parameters, setup: [module load ...]).
defaults:
  - submitit_slurm

partition: null         # the SLURM partition (sinfo lists them); null: the cluster default
timeout_min: 60         # minutes per job before SLURM kills it
cpus_per_task: 2        # = segmenter.n_jobs chains in parallel within one job
mem_gb: 8               # per job; the whiteboard dataset needs ~2 GB, full BP-AR-HMM runs more
nodes: 1
tasks_per_node: 1
array_parallelism: 64   # at most this many jobs of the sweep run at once

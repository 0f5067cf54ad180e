# The analysis app (analysis/run.py). Every key is documented in selfexp/analysis/config.py.
defaults:
  - analysis_schema
  - variant: paper
  - logger: wandb
  - override hydra/job_logging: selfexp
  - override hydra/help: analysis
  - _self_

# where the training app writes runs; analysis outputs go to <runs_root>/analysis/
runs_root: runs
# run directories or sweep folders to compare; empty = the newest sweep or run under runs_root
runs: []
# a study preset: `+experiment=NAME` analyses every run under <runs_root>/studies/NAME/ at the study's tau
study: null
# |R| >= tau links two units (paper: 0.70 for the quadruped, 0.55 for the hexapod, 0.90 for Continual World)
tau: 0.7
# more tau values in the same job for S1/S2, e.g. [0.5,0.55,0.6,0.65,0.75,0.8,0.85,0.9,0.95,0.99,1.0]
tau_sweep: []
# hidden layer indices; null = all
layers: null
# shared reference states T (the authors' notebooks used 150k-500k)
num_states: 50000
seed: 0
# transitions enter the statistics from this source cycle on (from 0); null = 30 % of the cycles (paper: 15 of 50)
min_source_cycle: null
benchmark: 15.0

hydra:
  run:
    dir: ${runs_root}/analysis/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: ${runs_root}/analysis/multirun_${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  callbacks:
    # a folder that cannot be created is refused in one line before the job starts
    output_folder:
      _target_: selfexp.analysis.callbacks.OutputFolderCallback
    # after `-m tau=...`, gathers the jobs into S1/S2 under <sweep dir>/tau_sweep/
    tau_sweep:
      _target_: selfexp.analysis.callbacks.TauSweepCallback

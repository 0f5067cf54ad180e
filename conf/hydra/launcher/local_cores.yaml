# a sweep over this machine's cores (pip install -e ".[launchers]"): hydra/launcher=local_cores
# each job is its own process; give each a share of the cores with profile.threads
defaults:
  - joblib
  - _self_
# jobs at once (-1 = one per core)
n_jobs: -1
backend: loky
prefer: processes

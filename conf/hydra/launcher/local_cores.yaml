# a sweep over this machine's cores (pip install -e ".[launchers]"): hydra/launcher=local_cores
# each job is its own process; joblib sets OMP_NUM_THREADS = cores // n_jobs in each: the learner follows it and
# MuJoCo takes at most as many (train.log names both counts); profile.threads=N overrides it
defaults:
  - joblib
  - _self_
# jobs at once (-1 = one per core)
n_jobs: -1
backend: loky
prefer: processes

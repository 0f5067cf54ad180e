# a sweep on a Ray cluster (pip install -e ".[ray]"): hydra/launcher=ray_cluster hydra.launcher.ray.init.address=auto
# runs_root must be on storage every node sees
defaults:
  - ray
  - _self_
ray:
  init:
    # null starts a local Ray instance; `auto` joins the running cluster
    address: null
  remote:
    num_cpus: 2
    num_gpus: 0

# a sweep as Slurm jobs (pip install -e ".[launchers]"): hydra/launcher=slurm hydra.launcher.partition=gpu
# signal_delay_s before the time limit Slurm sends USR2 (submitit's signal; on preemption it depends on the cluster);
# submitit requeues the same job (same overrides, so the same run directory), which resumes from its last finished
# phase (docs/cluster.md)
defaults:
  - submitit_slurm
  - _self_
timeout_min: 1440
cpus_per_task: 8
gpus_per_node: 1
tasks_per_node: 1
mem_gb: 64
nodes: 1
# requeues after reaching the time limit (preemptions are requeued without counting)
max_num_timeout: 5
signal_delay_s: 120
submitit_folder: ${hydra.sweep.dir}/.submitit/%j

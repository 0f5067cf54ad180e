# a sweep as Slurm jobs (pip install -e ".[launchers]"): hydra/launcher=slurm hydra.launcher.partition=gpu
# a job that hits its time limit is requeued and resumes from its last complete phase
defaults:
  - submitit_slurm
  - _self_
timeout_min: 1440
cpus_per_task: 8
gpus_per_node: 1
tasks_per_node: 1
mem_gb: 64
nodes: 1
# requeue after a timeout (the run directory makes the restart resume)
max_num_timeout: 5
signal_delay_s: 120
submitit_folder: ${hydra.sweep.dir}/.submitit/%j

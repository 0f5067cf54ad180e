# @package _global_
# The arm at the paper profile (selected by train.yaml as ${robot}_${profile}): the paper's Continual World
# settings (paper.tex Table, lines 526-555) for a GPU machine, run with device=cuda. The authors' trainer
# (run_cycles_v10.py) defaulted to 300k steps per phase, batch 128 and 1 env; the paper gives 1M, 256 and 8.
profile:
  # the authors' replicates left 84-100 checkpoints: about 30 cycles of a triplet
  cycles: 30
  num_envs: 8
  max_episode_steps: 200
  steps_per_batch: 50
  # the paper's 0.2 updates per env step, read per transition: 0.2 x 8 worlds per vector step
  updates_per_step: 1.6
  batch_size: 256
  buffer_size: 1000000
  # the paper's warm-up of 1000 steps before updates (the code also took 10k uniform random steps first)
  warmup_steps: 1000
  reference_steps: 200
  log_every: 20000
robot:
  # the task code batched in torch, the physics on every core (docs/metaworld.md): Meta-World's results, faster
  backend: batched
sac:
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  alpha_lr: 1.0e-3
  gamma: 0.99
  # polyak 0.995
  target_tau: 0.005
plateau:
  # 1M steps per task, fixed (no plateau stop)
  min_steps: 1000000
  max_steps: 1000000
  # the authors' plateau window
  window_episodes: 100
  # not in the paper: a phase passes when half of its last 100 episodes succeed, else it is retried
  pass_metric: success
  pass_success: 0.5
  min_return: -1.0e9
  pass_return: -1.0e9

# @package _global_
# the README's main command: the quadruped through walk -> wiggle -> bob on a 2-core CPU in about 15 minutes
profile:
  name: demo
  cycles: 2
  num_envs: 32
  max_episode_steps: 250
  steps_per_batch: 8
  updates_per_step: 4.0
  batch_size: 256
  buffer_size: 300000
  warmup_steps: 6144
  reference_steps: 250
  threads: 0
  log_every: 4000
plateau:
  min_steps: 24576
  max_steps: 40960
  window_episodes: 32
  min_return: -1.0e9
  pass_return: -1.0e9

# @package _global_
# seconds-long runs of the same code, for tests: 2 cycles on 4 worlds, 40-step episodes
profile:
  name: smoke
  cycles: 2
  num_envs: 4
  max_episode_steps: 40
  steps_per_batch: 4
  updates_per_step: 0.5
  batch_size: 64
  buffer_size: 20000
  warmup_steps: 160
  reference_steps: 40
  threads: 1
  log_every: 160
  transfer_steps: 480
plateau:
  min_steps: 480
  max_steps: 800
  window_episodes: 4
  min_return: -1.0e9
  pass_return: -1.0e9

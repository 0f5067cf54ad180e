# @package _global_
# Fig. 4 across cycles on this 2-core CPU: 10 cycles (30 phases) of 1000-step episodes, sized for < 8 hours
# (estimate: 30 phases x 57,600 updates at ~150 updates/s = ~3.2 h, leaving room for retries)
profile:
  name: overnight
  cycles: 10
  num_envs: 32
  max_episode_steps: 1000
  steps_per_batch: 8
  updates_per_step: 12.0
  batch_size: 256
  buffer_size: 1000000
  warmup_steps: 10240
  reference_steps: 1000
  threads: 0
  log_every: 16384
# the SAC loss compiled once per process (inductor where a C++ compiler exists: ~25 s, ~10 s from its
# cache; else aot_eager), then ~1.3x the env-steps/s of eager at these settings
sac:
  compile: true
plateau:
  min_steps: 98304
  max_steps: 163840
  window_episodes: 32
  min_return: -1.0e9
  pass_return: -1.0e9

# @package _global_
# Fig. 4 across cycles on this 2-core CPU: 10 cycles (30 phases) of 1000-step episodes, sized for < 8 hours:
# a phase ends at its plateau or at max_steps (164k env steps, 57,696 updates). Measured over a full run
# (seed 0, December 2026): 24 undisturbed phases that hit the cap took 286-397 s (median 317 s, ~180
# updates/s), 30 phases about 2.6 h. Thresholds are the plateau defaults: no plateau below a recent mean of
# 500 (paper and authors' code), and a phase passes at 1000 (the authors' code; S9 gives no values), else it
# is retried.
# In that run every phase that reached the cap ended at 1,265 or more (walk 3,278-4,799, random 337; wiggle
# 1,265-3,406, random -5,233; bob 1,975-3,013, random -5,242); with thresholds off, one wiggle phase
# plateaued at 92. A retry adds at most one phase's time; set plateau.*_by_behavior for your own.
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
  min_return: 500.0
  pass_return: 1000.0

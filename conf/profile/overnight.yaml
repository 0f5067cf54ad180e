# @package _global_
# Fig. 4 across cycles on this 2-core CPU: 10 cycles (30 phases) of 1000-step episodes, sized for < 8 hours:
# a phase ends at its plateau or at max_steps (164k env steps, 57,696 updates: 283-344 s, median 302 s,
# ~190 updates/s, measured over 19 phases), so 30 phases take about 2.5 h (2.9 h if every phase took the
# slowest). The return thresholds are off, so every phase passes and nothing is retried: the paper gives no
# values (S9: behaviour-specific, set by inspecting rollouts; the authors' code used 1000 for every behaviour). Cycle 0 here, seed 0: walk 3634 (random 337), wiggle 3156
# (random -5233), bob 3013 (random -5242). Set plateau.min_return_by_behavior / pass_return_by_behavior to
# turn retries on; each retry adds at most one phase's time.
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

# @package _global_
# Fig. 4 across cycles on a 2-core CPU: 10 cycles (30 phases) of 1000-step episodes, sized for < 8 hours: a phase
# ends at its plateau or at max_steps (164k env steps, 57,696 updates); phase times: docs/benchmarks.md.
# Thresholds are the plateau defaults: no plateau below a recent mean of 500 (paper and authors' code), and a
# phase passes at 1000 (the authors' code; S9 gives no values), else it is retried; a retry adds at most one
# phase's time. Set plateau.*_by_behavior for your own (the returns a full run reached: docs/results.md).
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
# the SAC loss compiled once per process (inductor where a C++ compiler exists, else aot_eager): the compile
# pays for itself within a run (docs/performance_notes.md)
sac:
  compile: true
plateau:
  min_steps: 98304
  max_steps: 163840
  window_episodes: 32
  min_return: 500.0
  pass_return: 1000.0

# @package _global_
# the README's main command: the quadruped through walk -> wiggle -> bob, 2 cycles, minutes on a 2-core CPU
# (the SAC update, not physics, takes most of the time; docs/benchmarks.md)
profile:
  name: demo
  cycles: 2
  num_envs: 32
  # 250 steps = 4.2 s episodes, so a phase sees enough episodes for two plateau windows
  max_episode_steps: 250
  steps_per_batch: 8
  # 4 updates per vector step of 32 worlds: 0.125 updates per transition
  updates_per_step: 4.0
  batch_size: 256
  buffer_size: 300000
  warmup_steps: 6144
  reference_steps: 250
  threads: 0
  log_every: 4096
# the SAC loss compiled once per process (inductor where a C++ compiler exists, else aot_eager): the compile
# pays for itself within a run (docs/performance_notes.md)
sac:
  compile: true
plateau:
  min_steps: 40960
  max_steps: 57344
  # one episode per world per window
  window_episodes: 32
  # thresholds above a random policy's returns, so a phase that passes beats one (the figures behind them:
  # docs/results.md, "Return thresholds"); the hexapod's are in robot_profile/hexapod_demo.yaml
  min_return: -1.0e9
  pass_return: -1.0e9
  min_return_by_behavior: {walk: 150.0, wiggle: -500.0, bob: -500.0}
  pass_return_by_behavior: {walk: 150.0, wiggle: -500.0, bob: -500.0}

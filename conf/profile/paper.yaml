# @package _global_
# the paper's quadruped settings (Table S8, S9) for a GPU machine: run with device=cuda
profile:
  name: paper
  cycles: 50
  num_envs: 8192
  max_episode_steps: 1000
  steps_per_batch: 1
  # one update of batch 32,768 per vector step of 8192 worlds, what the authors' rl_games 1.6.1 did (it never read
  # their updates_per_step: 32; docs/authors_code.md); profile.updates_per_step=32 gives the paper's text
  updates_per_step: 1.0
  batch_size: 32768
  buffer_size: 1000000
  # 10,000 vector steps of random actions at the start of every phase (rl_games' num_warmup_steps)
  warmup_steps: 81920000
  reference_steps: 1000
  threads: 0
  log_every: 8192000
  # one transfer (freeze / lesion, +experiment=freeze|lesion): the authors' 1e8-5e8 window ends at 5e8 (their
  # freeze runs stopped at 5.5e8, their lesion runs at 7.5e8: profile.transfer_steps=750000000)
  transfer_steps: 500000000
# the update reads nothing on the host only compiled: TorchRL's TanhNormal checks its bounds on the host in eager
# mode, a GPU sync each time (selfexp.training.sac)
sac:
  compile: true
plateau:
  # all in aggregated env steps (summed over the 8192 worlds)
  min_steps: 250000000
  max_steps: 1500000000
  window_episodes: 50000
  min_return: 500.0
  pass_return: 1000.0

# @package _global_
# The arm at the demo profile (selected by train.yaml as ${robot}_${profile}): one cw_triA cycle on a 2-core CPU
# in minutes, each task a fixed budget (no plateau stop) judged on Meta-World's success; Continual World's SAC
# settings where they fit a demo (learning rates 1e-3, Polyak 0.995, 200-step episodes). The 4 x 256 networks
# make the SAC update the cost (docs/metaworld.md), so a task gets 24k transitions and 12k updates: faucet_close
# alone from scratch first succeeds there (docs/metaworld.md; 20k transitions with 5k updates never did).
profile:
  cycles: 1
  num_envs: 8
  max_episode_steps: 200
  # 25 vector steps of 8 worlds per collector batch, then 100 updates: 0.5 updates per transition
  steps_per_batch: 25
  updates_per_step: 4.0
  batch_size: 128
  buffer_size: 100000
  warmup_steps: 2000
  reference_steps: 200
  log_every: 4000
  # one learner thread: on the shared 2-vCPU VM two threads made the updates ~10x slower (they contend with
  # the env and with each other)
  threads: 1
sac:
  # compiling the 4 x 256 update took minutes on the loaded VM, more than it saves in a run this short
  compile: false
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  alpha_lr: 1.0e-3
  target_tau: 0.005
plateau:
  # 24k transitions (120 episodes) per task: min_steps = max_steps, so every phase runs its whole budget
  min_steps: 24000
  max_steps: 24000
  window_episodes: 16
  pass_metric: success
  # a random policy succeeds in none of its episodes on the three tasks (docs/metaworld.md)
  pass_success: 0.1
  max_retries: 0
  # a phase below the threshold still hands its weights on, as Continual World's fixed-budget phases do
  on_fail: accept
  min_return: -1.0e9
  pass_return: -1.0e9

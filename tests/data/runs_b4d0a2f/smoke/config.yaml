robot:
  name: quadruped
  xml_path: null
  terminate_on_fall: false
  reset_noise_scale: 0.1
  cone: null
  backend: mujoco
curriculum:
  name: walk_wiggle_bob
  behaviors:
  - walk
  - wiggle
  - bob
behaviors:
  walk:
    name: walk
    weights:
      progress: 1.0
      alive: 0.5
      upright: 0.1
      heading: 0.5
      action_cost: -0.005
      energy_cost: -0.05
      joint_limit_cost: -1.0
    direction: 1
    streak_eps: 0.1
    streak_cap_s: 200.0
    fall_reward: -2.0
    metaworld_task: null
  wiggle:
    name: wiggle
    weights:
      yaw_rate: 2.0
      backward_yaw: -1.0
      drift: -0.5
      jerk: -1.0
      streak: 0.1
    direction: 1
    streak_eps: 0.1
    streak_cap_s: 200.0
    fall_reward: -2.0
    metaworld_task: null
  bob:
    name: bob
    weights:
      upward_velocity: 8.0
      drift: -2.0
      jerk: -1.0
    direction: 1
    streak_eps: 0.1
    streak_cap_s: 200.0
    fall_reward: -2.0
    metaworld_task: null
network:
  depth: 2
  width: 32
  activation: relu
  layernorm_tanh_first: false
  leaky_relu_slope: 0.01
  layernorm_eps: 1.0e-05
  head: softplus
  init: torch
  critic_like_actor: false
sac:
  gamma: 0.99
  actor_lr: 0.0003
  critic_lr: 0.0003
  alpha_lr: 0.003
  alpha_init: 0.2
  target_entropy: null
  target_tau: 0.003
  grad_clip: 1.0
  carry: actor
  compile: false
  compile_backend: auto
  vmap_qnets: null
plateau:
  min_steps: 480
  max_steps: 800
  window_episodes: 4
  min_return: -1000000000.0
  rel_change: 0.05
  std_coeff: 1.0
  pass_return: -1000000000.0
  min_return_by_behavior: {}
  pass_return_by_behavior: {}
  max_retries: 2
  on_fail: revert
  pass_metric: return
  pass_success: 0.5
logger:
  backend: none
  project: selfexp
  entity: ''
  mode: auto
  tags: []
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
  compile_env: false
  transfer_steps: 480
  keep_cores_awake: false
seed: 0
runs_root: runs
device: cpu
study: null
seeding: sequence
source: null
intervention:
  name: none
  tau: 0.7
  num_states: 50000
  states_seed: 0
  min_std: 1.0e-05
  layers: null
  max_units: null
  pick_seed: 0
transfer:
  family: null
  targets: null
  min_source_cycle: null
monitor:
  self: null
  tau: null
  num_states: null
  seed: 0
  subnetwork_side: target
  layers: null

# IsaacLab's Ant locomotion reward, unmodified (towards a target 1000 m along +x)
defaults: [behavior_schema, _self_]
name: walk
weights:
  progress: 1.0
  alive: 0.5
  upright: 0.1
  heading: 0.5
  action_cost: -0.005
  energy_cost: -0.05
  joint_limit_cost: -1.0
fall_reward: -2.0

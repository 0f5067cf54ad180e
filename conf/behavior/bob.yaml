# vertical hopping: the authors' "jump" reward (no target-height term exists in their code)
defaults: [behavior_schema, _self_]
name: bob
weights:
  upward_velocity: 8.0
  drift: -2.0
  jerk: -1.0
fall_reward: -2.0

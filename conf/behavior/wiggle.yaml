# in-place rotation: the authors' "spin" reward (docs/authors_code.md)
defaults: [behavior_schema, _self_]
name: wiggle
weights:
  yaw_rate: 2.0
  backward_yaw: -1.0
  drift: -0.5
  jerk: -1.0
  streak: 0.1
# +1 counter-clockwise, -1 clockwise
direction: 1
# yaw rate (rad/s) that extends (or, backwards, resets) the streak
streak_eps: 0.1
streak_cap_s: 200.0
fall_reward: -2.0

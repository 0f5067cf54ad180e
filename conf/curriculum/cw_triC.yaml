# Continual World's triplet C, in the order of the authors' runs (robot=sawyer)
defaults:
  - curriculum_schema
  - /behavior@_global_.behaviors.hammer: hammer
  - /behavior@_global_.behaviors.push_wall: push_wall
  - /behavior@_global_.behaviors.window_close: window_close
  - _self_
name: cw_triC
behaviors: [hammer, push_wall, window_close]

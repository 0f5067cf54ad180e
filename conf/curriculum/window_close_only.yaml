# single-task control for the arm: window_close in every phase, 3 per cycle as the Continual World triplets (cw_triA,
# cw_triC); for cw_quadA or cw_pentaA set curriculum.behaviors=[...] to their length
defaults:
  - curriculum_schema
  - /behavior@_global_.behaviors.window_close: window_close
  - _self_
name: window_close_only
behaviors: [window_close, window_close, window_close]

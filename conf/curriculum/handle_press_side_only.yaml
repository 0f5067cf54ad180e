# single-task control for the arm: handle_press_side in every phase, 3 per cycle as the Continual World triplets (cw_triA,
# cw_triC); for cw_quadA or cw_pentaA set curriculum.behaviors=[...] to their length
defaults:
  - curriculum_schema
  - /behavior@_global_.behaviors.handle_press_side: handle_press_side
  - _self_
name: handle_press_side_only
behaviors: [handle_press_side, handle_press_side, handle_press_side]

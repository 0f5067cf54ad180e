# single-task control for the arm: peg_unplug_side in every phase, 3 per cycle as the Continual World triplets (cw_triA,
# cw_triC); for cw_quadA or cw_pentaA set curriculum.behaviors=[...] to their length
defaults:
  - curriculum_schema
  - /behavior@_global_.behaviors.peg_unplug_side: peg_unplug_side
  - _self_
name: peg_unplug_side_only
behaviors: [peg_unplug_side, peg_unplug_side, peg_unplug_side]

# single-task control for the arm: push_wall in every phase, 3 per cycle as the Continual World triplets (cw_triA,
# cw_triC); for cw_quadA or cw_pentaA set curriculum.behaviors=[...] to their length
defaults:
  - curriculum_schema
  - /behavior@_global_.behaviors.push_wall: push_wall
  - _self_
name: push_wall_only
behaviors: [push_wall, push_wall, push_wall]

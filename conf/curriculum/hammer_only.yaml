# single-task control for the arm: hammer in every phase, 3 per cycle as the Continual World triplets (cw_triA,
# cw_triC); for cw_quadA or cw_pentaA set curriculum.behaviors=[...] to their length
defaults:
  - curriculum_schema
  - /behavior@_global_.behaviors.hammer: hammer
  - _self_
name: hammer_only
behaviors: [hammer, hammer, hammer]

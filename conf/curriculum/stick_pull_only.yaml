# single-task control for the arm: stick_pull in every phase, 3 per cycle as the Continual World triplets (cw_triA,
# cw_triC); for cw_quadA or cw_pentaA set curriculum.behaviors=[...] to their length
defaults:
  - curriculum_schema
  - /behavior@_global_.behaviors.stick_pull: stick_pull
  - _self_
name: stick_pull_only
behaviors: [stick_pull, stick_pull, stick_pull]

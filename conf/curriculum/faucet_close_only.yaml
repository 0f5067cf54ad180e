# single-task control for the arm: faucet_close in every phase, 3 per cycle as the Continual World triplets (cw_triA,
# cw_triC); for cw_quadA or cw_pentaA set curriculum.behaviors=[...] to their length
defaults:
  - curriculum_schema
  - /behavior@_global_.behaviors.faucet_close: faucet_close
  - _self_
name: faucet_close_only
behaviors: [faucet_close, faucet_close, faucet_close]

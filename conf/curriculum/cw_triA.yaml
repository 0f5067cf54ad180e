# Continual World's triplet A, in the order of the authors' runs (robot=sawyer)
defaults:
  - curriculum_schema
  - /behavior@_global_.behaviors.faucet_close: faucet_close
  - /behavior@_global_.behaviors.hammer: hammer
  - /behavior@_global_.behaviors.peg_unplug_side: peg_unplug_side
  - _self_
name: cw_triA
behaviors: [hammer, faucet_close, peg_unplug_side]

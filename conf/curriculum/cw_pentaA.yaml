# Continual World's quintuplet A, in the order of the authors' runs (robot=sawyer)
defaults:
  - curriculum_schema
  - /behavior@_global_.behaviors.faucet_close: faucet_close
  - /behavior@_global_.behaviors.hammer: hammer
  - /behavior@_global_.behaviors.peg_unplug_side: peg_unplug_side
  - /behavior@_global_.behaviors.push_wall: push_wall
  - /behavior@_global_.behaviors.stick_pull: stick_pull
  - _self_
name: cw_pentaA
behaviors: [hammer, push_wall, faucet_close, stick_pull, peg_unplug_side]

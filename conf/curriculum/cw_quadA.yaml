# Continual World's quadruplet A, in the order of the authors' runs (robot=sawyer)
defaults:
  - curriculum_schema
  - /behavior@_global_.behaviors.faucet_close: faucet_close
  - /behavior@_global_.behaviors.handle_press_side: handle_press_side
  - /behavior@_global_.behaviors.peg_unplug_side: peg_unplug_side
  - /behavior@_global_.behaviors.window_close: window_close
  - _self_
name: cw_quadA
behaviors: [faucet_close, handle_press_side, window_close, peg_unplug_side]

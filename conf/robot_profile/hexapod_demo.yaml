# @package _global_
# The hexapod's return thresholds at the demo profile (selected by train.yaml as ${robot}_${profile}).
# The demo's own (walk 150, wiggle and bob -500) suit the quadruped: the hexapod's 250-step returns sit on
# another scale, so these lie above a random policy's by a margin and below what a demo phase reached
# (figures and how they were chosen: docs/results.md, "Return thresholds").
plateau:
  min_return_by_behavior: {walk: 10.0, wiggle: -1000.0, bob: -1000.0}
  pass_return_by_behavior: {walk: 10.0, wiggle: -1000.0, bob: -1000.0}

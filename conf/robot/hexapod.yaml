# hexapod: six 3-joint legs, 18 actuated joints, observation 66
defaults:
  - robot_schema
  # the paper's hexapod networks (2 x 250); `network=...` on the command line still wins
  - override /network@_global_.network: hexapod
  - _self_
name: hexapod

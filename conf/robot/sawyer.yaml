# Meta-World v3's Sawyer arm (selfexp.envs.metaworld): 4 actions (hand displacement x, y, z and gripper),
# observation 39 (the authors ran Meta-World v1, whose observation had 12 dims), 7 arm joints recorded
defaults:
  - robot_schema
  # the Continual World agent and task set; `network=...` or `curriculum=...` on the command line still win
  - override /network@_global_.network: continual_world
  - override /curriculum@_global_.curriculum: cw_triA
  - _self_
name: sawyer

# @package _global_
# Lesioning transfers from a finished run: every source checkpoint (from transfer.min_source_cycle on) -> all of its
# behaviours, self lesioned, task lesioned and the unlesioned model, one job per (condition, seed):
#   python launch/train.py -m +experiment=lesion source=runs/quadruped/walk_wiggle_bob/demo/seed_0 seed=0-1
defaults:
  - override /intervention: lesion_self

source: ???
transfer:
  family: lesion

hydra:
  sweeper:
    params:
      intervention: lesion_self,lesion_task,none
  run:
    dir: ${runs_root}/transfers/${selfexp.source_name:${source},${runs_root}}/${intervention.name}/seed_${seed}
  sweep:
    dir: ${runs_root}/transfers/${selfexp.source_name:${source},${runs_root}}
    subdir: ${intervention.name}/seed_${seed}

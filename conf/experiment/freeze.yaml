# @package _global_
# Freezing transfers from a finished run: every source checkpoint (from transfer.min_source_cycle on) -> each
# other behaviour, self against task frozen, one job per (condition, seed):
#   python launch/train.py -m +experiment=freeze source=runs/quadruped/walk_wiggle_bob/demo/seed_0 seed=0-1
# analysed with: python analysis/run.py runs=[runs/transfers/quadruped/walk_wiggle_bob/demo/seed_0]
defaults:
  - override /intervention: freeze_self

# a finished run directory or one checkpoint folder (required)
source: ???
transfer:
  family: freeze

hydra:
  sweeper:
    params:
      intervention: freeze_self,freeze_task
  run:
    dir: ${runs_root}/transfers/${selfexp.source_name:${source},${runs_root}}/${intervention.name}/seed_${seed}
  sweep:
    dir: ${runs_root}/transfers/${selfexp.source_name:${source},${runs_root}}
    subdir: ${intervention.name}/seed_${seed}
